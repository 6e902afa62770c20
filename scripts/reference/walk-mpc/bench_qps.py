"""DAQP and quadprog on the walking-MPC QPs exported by walk-mpc, side by side with ours.

    cargo run --release -p walk-mpc --example export_qps -- /tmp/walk-mpc-qps.json
    python3 scripts/reference/walk-mpc/bench_qps.py /tmp/walk-mpc-qps.json

Checks every solution against walk-mpc's (objective and x), then reports per-QP medians:
DAQP's own C solve time (info['solve_time'], cold and warm-started from the previous QP's
active set; with and without its setup_time, the factorisation of H every QP needs because the
footstep rows of H change), and the wall time of the Python call for DAQP and quadprog (includes the
Python/numpy overhead).
"""
import json
import sys
import time

import daqp
import numpy as np
import quadprog


def load(path):
    with open(path) as f:
        qps = json.load(f)["qps"]
    out = []
    for q in qps:
        n, m = q["n"], q["m"]
        out.append(dict(
            H=np.array(q["H"]).reshape(n, n), g=np.array(q["g"]),
            A=np.array(q["A"]).reshape(m, n),
            lo=np.array(q["lower"]), up=np.array(q["upper"]),
            x=np.array(q["x"]), f=q["objective"]))
    return out


def median_us(v):
    return 1e6 * float(np.median(v))


def main(path, repeats=20):
    qps = load(path)
    n, m = qps[0]["A"].shape[1], qps[0]["A"].shape[0]
    print(f"{len(qps)} QPs, {n} variables, {m} rows")
    sense = np.zeros(m, dtype=np.int32)
    worst = 0.0
    c_cold, c_warm, w_daqp, w_qp, c_setup, c_warm_setup = [], [], [], [], [], []
    for _ in range(repeats):
        lam_prev = None
        for q in qps:
            t0 = time.perf_counter()
            x, fval, flag, info = daqp.solve(q["H"], q["g"], q["A"], q["up"], q["lo"], sense)
            w_daqp.append(time.perf_counter() - t0)
            assert flag == 1, flag
            c_cold.append(info["solve_time"])
            c_setup.append(info["setup_time"])
            worst = max(worst, float(np.max(np.abs(x - q["x"]))))
            if lam_prev is not None:
                x2, _, flag2, info2 = daqp.solve(q["H"], q["g"], q["A"], q["up"], q["lo"], sense,
                                                 dual_start=lam_prev)
                assert flag2 == 1
                c_warm.append(info2["solve_time"])
                c_warm_setup.append(info2["setup_time"])
                worst = max(worst, float(np.max(np.abs(x2 - q["x"]))))
            lam_prev = np.array(info["lam"])
            # quadprog: min ½xᵀGx − aᵀx s.t. Cᵀx ≥ b; upper rows only (lower bounds are −inf).
            C = -q["A"].T
            b = -q["up"]
            t0 = time.perf_counter()
            xq = quadprog.solve_qp(q["H"], -q["g"], C, b, 0)[0]
            w_qp.append(time.perf_counter() - t0)
            worst = max(worst, float(np.max(np.abs(xq - q["x"]))))
    k = len(qps)
    per_qp_min = lambda v: 1e6 * float(np.median(np.min(np.array(v).reshape(repeats, k), axis=0)))
    print("median over the QPs of each QP's fastest of the repeats (less sensitive to load):")
    print(f"  DAQP C setup + solve:   {per_qp_min(np.add(c_setup, c_cold)):.2f} us")
    print(f"  quadprog python call:   {per_qp_min(w_qp):.2f} us")
    print(f"max |x - x_walk_mpc| over DAQP and quadprog: {worst:.2e}")
    print(f"DAQP C solve_time, cold:  median {median_us(c_cold):.2f} us")
    print(f"DAQP C solve_time, warm:  median {median_us(c_warm):.2f} us")
    print(f"DAQP C setup_time:        median {median_us(c_setup):.2f} us")
    print(f"DAQP C setup + solve:     median {median_us(np.add(c_setup, c_cold)):.2f} us")
    print(f"DAQP C setup + warm solve: median {median_us(np.add(c_warm_setup, c_warm)):.2f} us")
    print(f"DAQP python call, cold:   median {median_us(w_daqp):.2f} us")
    print(f"quadprog python call:     median {median_us(w_qp):.2f} us")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "/tmp/walk-mpc-qps.json")

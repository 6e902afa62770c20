"""DAQP's hierarchical mode on the benchmark problems of sot-hqp (issue 3), side by side.

The problems are the ones `benches/hqp.rs` times, exported by
    cargo run --release -p sot-hqp --example export_bench -- /tmp/sot-hqp-bench
then
    python bench_daqp.py /tmp/sot-hqp-bench
prints DAQP's C solve time (``info['solve_time']``, no Python overhead) as the median over
repetitions, cold (active set reset before each solve) and warm (state of the previous solve),
for (a), (b) and the 100-step sequence (c), and each level's squared violation so the solutions
can be compared with `examples/solve`.

DAQP hierarchy: rows stacked level after level, ``break_points`` the cumulative end row of each
level, equalities as sense 5 (lower = upper); H = I, f = 0 (its least-norm regularisation).
"""

import glob
import json
import os
import statistics
import sys

import daqp
import numpy as np

INF = 1e30


def load(path):
    with open(path) as fh:
        p = json.load(fh)
    n = p["n"]
    rows, lo, up, sense, bp, levels = [], [], [], [], [], []
    for lev in p["levels"]:
        start = len(rows)
        if "eq" in lev:
            for a, b in zip(lev["eq"]["A"], lev["eq"]["b"]):
                rows.append(a), lo.append(b), up.append(b), sense.append(5)
        if "ineq" in lev:
            e = lev["ineq"]
            for a, l, u in zip(e["A"], e["lower"], e["upper"]):
                rows.append(a)
                lo.append(-INF if l is None else l)
                up.append(INF if u is None else u)
                sense.append(0)
        if "bounds" in lev:
            b = lev["bounds"]
            for j, (l, u) in enumerate(zip(b["lower"], b["upper"])):
                if l is None and u is None:
                    continue
                a = [0.0] * n
                a[j] = 1.0
                rows.append(a)
                lo.append(-INF if l is None else l)
                up.append(INF if u is None else u)
                sense.append(0)
        levels.append((start, len(rows)))
        bp.append(len(rows))
    A = np.array(rows, dtype=float).reshape(len(rows), n)
    return (n, A, np.array(up), np.array(lo), np.array(sense, dtype=np.int32),
            np.array(bp, dtype=np.int32), levels)


def violations(x, A, up, lo, levels):
    ax = A @ x
    v = np.maximum(ax - up, 0) + np.maximum(lo - ax, 0)
    return [float(np.sum(v[s:e] ** 2)) for s, e in levels]


def model(n, A, up, lo, sense, bp):
    d = daqp.Model()
    d.setup(np.eye(n), np.zeros(n), A, up, lo, sense.copy(), bp)
    return d


def time_single(path, reps):
    n, A, up, lo, sense, bp, levels = load(path)
    d = model(n, A, up, lo, sense, bp)
    cold, warm = [], []
    x = None
    for _ in range(reps):
        d.update(bupper=up, blower=lo, sense=sense.copy())  # reset the active set
        x, _, flag, info = d.solve()
        assert flag >= 1, f"DAQP exitflag {flag}"
        cold.append(info["solve_time"])
        x, _, flag, info = d.solve()  # warm: same data, previous state
        warm.append(info["solve_time"])
    it = info["iterations"]
    return statistics.median(cold), statistics.median(warm), it, violations(x, A, up, lo, levels)


def time_sequence(paths, reps):
    probs = [load(p) for p in paths]
    per_run, each = [], []
    for _ in range(reps):
        n, A, up, lo, sense, bp, _ = probs[0]
        d = model(n, A, up, lo, sense, bp)
        total = 0.0
        for (n, A, up, lo, sense, bp, _) in probs:
            d.update(A=A, bupper=up, blower=lo)
            _, _, flag, info = d.solve()
            assert flag >= 1, f"DAQP exitflag {flag}"
            total += info["solve_time"]
            each.append(info["solve_time"])
        per_run.append(total)
    return statistics.median(per_run), statistics.median(each)


def main():
    root = sys.argv[1] if len(sys.argv) > 1 else "/tmp/sot-hqp-bench"
    reps = int(os.environ.get("REPS", "200"))
    for name in ["a_tsid_shape", "b_inverse_dynamics"]:
        cold, warm, it, viol = time_single(os.path.join(root, name + ".json"), reps)
        print(f"{name}: DAQP cold {cold * 1e6:.1f} us, warm {warm * 1e6:.1f} us, "
              f"iterations {it}, violations {viol}")
    seq = sorted(glob.glob(os.path.join(root, "c_sequence_*.json")))
    total, each = time_sequence(seq, max(reps // 20, 3))
    print(f"c_sequence_100: DAQP warm {total * 1e3:.3f} ms per 100 solves "
          f"({total * 1e6 / len(seq):.1f} us per solve; per-call median {each * 1e6:.1f} us)")


if __name__ == "__main__":
    main()

"""MuJoCo's side of the walk-sim section of docs/benchmarks.md: HRP-2 (same URDF, same sidecar armature and
damping) standing under the same joint PD gains (MuJoCo position actuators with kv), dt = 1 ms,
default Euler integrator (implicit damping), single thread, its own C loop mj_step(m, d, nstep).

Terrains: `flat` is a plane; `gravel` twice: `boxes`, the plane plus walk-sim's own gravel
stones within 1.2 m × 1.0 m of the feet as MuJoCo box geoms (the same solids), and `hfield`, a
MuJoCo heightfield sampled at 5 mm from the true height of the same terrain.

Run: /tmp/venv-walk-sim/bin/python scripts/reference/walk-sim/bench_mujoco.py
(it calls `cargo run --release -p walk-sim --example export_standing` for the state and gains).
"""
import json
import os
import subprocess
import time

import mujoco
import numpy as np

from common import ROOT, from_pinocchio, load_spec, set_armature_damping


def export(terrain):
    out = f"/tmp/walk-sim-standing-{terrain}.json"
    env = dict(os.environ, CARGO_TARGET_DIR=os.environ.get("CARGO_TARGET_DIR", "/tmp/target-walk-sim"))
    subprocess.run(["cargo", "run", "--release", "-q", "-p", "walk-sim", "--example", "export_standing", "--", terrain, out],
                   cwd=ROOT, check=True, env=env)
    return json.loads(open(out).read())


def build(state, mode):
    spec = load_spec(free=True)
    for g in spec.geoms:
        g.contype = 1
        g.conaffinity = 0  # no self-collision, as in walk-sim
        g.friction = [state["friction"], 0.005, 0.0001]
    hf = state["heightfield"]
    fr = [state["friction"], 0.005, 0.0001]
    if mode in ("plane", "boxes"):
        spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_PLANE, size=[10, 10, 0.1], contype=0, conaffinity=1, friction=fr)
    if mode == "boxes":
        for b in state["boxes"]:
            spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, pos=b["pos"], quat=b["quat"], size=b["half"],
                                    contype=0, conaffinity=1, friction=fr)
    if mode == "hfield":
        h = np.array(hf["heights"]).reshape(hf["ny"], hf["nx"])
        top = max(h.max(), 1e-6)
        spec.add_hfield(name="terrain", nrow=hf["ny"], ncol=hf["nx"],
                        size=[0.5 * hf["dx"] * (hf["nx"] - 1), 0.5 * hf["dx"] * (hf["ny"] - 1), top, 0.05],
                        userdata=(h / top).flatten().tolist())
        cx = hf["x0"] + 0.5 * hf["dx"] * (hf["nx"] - 1)
        cy = hf["y0"] + 0.5 * hf["dx"] * (hf["ny"] - 1)
        spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_HFIELD, hfieldname="terrain", pos=[cx, cy, 0.0],
                                contype=0, conaffinity=1, friction=[state["friction"], 0.005, 0.0001])
    for name, kp, kd in zip(state["joint_names"], state["kp"], state["kd"]):
        spec.add_actuator(name=name, target=name, trntype=mujoco.mjtTrn.mjTRN_JOINT,
                          gaintype=mujoco.mjtGain.mjGAIN_FIXED, gainprm=[kp] + [0] * 9,
                          biastype=mujoco.mjtBias.mjBIAS_AFFINE, biasprm=[0, -kp, -kd] + [0] * 7)
    m = spec.compile()
    if mode == "hfield":
        m.hfield_data[:] = (np.array(hf["heights"]) / top).astype(np.float32)
    set_armature_damping(m, damping=True)
    m.opt.timestep = 1e-3
    return m


def run(terrain, mode, nstep=5000, repeats=3):
    state = export(terrain)
    m = build(state, mode)
    d = mujoco.MjData(m)
    # Our state is in model order = joint_names order after the free flyer.
    names = state["joint_names"]
    q = np.array(state["q"])
    q_mj = np.zeros(m.nq)
    q_mj[:7] = q[:7]
    for k, name in enumerate(names):
        j = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)
        q_mj[7 + (m.jnt_qposadr[j] - 7)] = q[7 + k]
    from_pinocchio(m, d, q_mj, np.zeros(m.nv))
    for k, name in enumerate(names):
        a = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, name)
        d.ctrl[a] = state["q_ref"][7 + k]
    mujoco.mj_step(m, d, 500)  # settle 0.5 s
    sole = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, b) for b in ("r_sole", "l_sole")]
    p0 = np.array([d.xpos[b].copy() for b in sole])
    best = float("inf")
    for _ in range(repeats):
        t = time.perf_counter()
        mujoco.mj_step(m, d, nstep)
        best = min(best, time.perf_counter() - t)
    drift = np.abs(np.array([d.xpos[b] for b in sole]) - p0).max()
    print(json.dumps({"terrain": terrain, "mode": mode, "mujoco": mujoco.__version__, "steps_per_s": nstep / best,
                      "us_per_step": best / nstep * 1e6, "ncon": int(d.ncon), "base_z": float(d.qpos[2]),
                      "feet_drift_m": float(drift)}))


if __name__ == "__main__":
    for terrain, mode in (("flat", "plane"), ("gravel", "boxes"), ("gravel", "hfield")):
        run(terrain, mode)

"""Fixtures for walk-sim's comparison with MuJoCo on the HRP-2 URDF (contact-free).

Writes datasets/fixtures/walk-sim/mujoco_hrp2.json:
  * `states`: random states (q, v in Pinocchio conventions, joints in MuJoCo order), torques,
    MuJoCo's forward-dynamics accelerations converted to Pinocchio's v̇ and its mass matrix;
  * `trajectory`: 200 steps of 1 ms with MuJoCo's RK4, gravity on, no damping, no contact,
    constant torques, with the states at steps 50, 100 and 200.

Run: /tmp/venv-walk-sim/bin/python scripts/reference/walk-sim/make_fixtures.py
"""
import json

import mujoco
import numpy as np

from common import ROOT, acc_to_pinocchio, from_pinocchio, joint_names, load_spec, mass_matrix_pinocchio, set_armature_damping, to_pinocchio


def random_state(m, rng, names):
    q = np.zeros(m.nq - 0)
    # Free flyer: position, random unit quaternion (xyzw).
    quat = rng.normal(size=4)
    quat /= np.linalg.norm(quat)
    q_pin = np.concatenate([rng.uniform(-1, 1, 3), quat, np.zeros(len(names))])
    for k, name in enumerate(names):
        j = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)
        lo, hi = m.jnt_range[j]
        if not m.jnt_limited[j]:
            lo, hi = -np.pi, np.pi
        q_pin[7 + k] = rng.uniform(0.8 * lo + 0.2 * hi, 0.2 * lo + 0.8 * hi)
    v_pin = rng.uniform(-1.0, 1.0, m.nv)
    tau = rng.uniform(-30.0, 30.0, m.nv - 6)
    return q_pin, v_pin, tau


def main():
    spec = load_spec(free=True)
    m = spec.compile()
    set_armature_damping(m, damping=False)
    m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT | mujoco.mjtDisableBit.mjDSBL_LIMIT
    m.opt.timestep = 1e-3
    m.opt.gravity[:] = [0.0, 0.0, -9.81]
    d = mujoco.MjData(m)
    names = joint_names(m)
    rng = np.random.default_rng(7)
    states = []
    for _ in range(10):
        q, v, tau = random_state(m, rng, names)
        from_pinocchio(m, d, q, v)
        d.qfrc_applied[:] = np.concatenate([np.zeros(6), tau])
        mujoco.mj_forward(m, d)
        states.append({
            "q": q.tolist(), "v": v.tolist(), "tau": tau.tolist(),
            "a": acc_to_pinocchio(m, d).tolist(),
            "mass_matrix": mass_matrix_pinocchio(m, d).flatten().tolist(),
        })
    # Trajectory with RK4.
    m.opt.integrator = mujoco.mjtIntegrator.mjINT_RK4
    q0, v0, tau = random_state(m, rng, names)
    q0[2] = 20.0
    v0 *= 0.5
    from_pinocchio(m, d, q0, v0)
    d.qfrc_applied[:] = np.concatenate([np.zeros(6), tau])
    samples = []
    for step in range(1, 201):
        mujoco.mj_step(m, d)
        if step in (50, 100, 200):
            q, v = to_pinocchio(m, d)
            samples.append({"step": step, "q": q.tolist(), "v": v.tolist()})
    out = {
        "generator": "scripts/reference/walk-sim/make_fixtures.py",
        "mujoco_version": mujoco.__version__,
        "urdf": "models/hrp2/hrp2.urdf",
        "conventions": "q: [x y z qx qy qz qw, joints]; v: base-frame linear, base-frame angular, joints; joints in the order of joint_names",
        "joint_names": names,
        "gravity": [0.0, 0.0, -9.81],
        "states": states,
        "trajectory": {"dt": 1e-3, "integrator": "RK4", "q0": q0.tolist(), "v0": v0.tolist(), "tau": tau.tolist(), "samples": samples},
    }
    path = ROOT / "datasets/fixtures/walk-sim/mujoco_hrp2.json"
    path.write_text(json.dumps(out))
    print(f"wrote {path} ({len(states)} states, mujoco {mujoco.__version__}, nv = {m.nv})")


if __name__ == "__main__":
    main()

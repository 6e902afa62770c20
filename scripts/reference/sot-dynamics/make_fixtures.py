#!/usr/bin/env python3
"""Writes Pinocchio reference fixtures for the sot-dynamics tests.

For each model: at least 20 random states (q, v, a, tau) and Pinocchio's mass matrix (with
armature), nonlinear effects, RNEA, ABA, centre of mass and its Jacobian, and for every frame
its placement; for a subset of frames the Jacobians in LOCAL, WORLD and LOCAL_WORLD_ALIGNED
and the spatial and classical drifts (a = 0) in LOCAL and LOCAL_WORLD_ALIGNED.

Run from the repository root: python scripts/reference/sot-dynamics/make_fixtures.py
(or `cargo xtask fixtures --only sot-dynamics`).
"""
import json
import pathlib
import tomllib

import numpy as np
import pinocchio as pin

ROOT = pathlib.Path(__file__).resolve().parents[3]
OUT = ROOT / "datasets" / "fixtures" / "sot-dynamics"
N_STATES = 20

CASES = [
    # name, urdf, free-flyer, frames with Jacobians and drifts
    ("hrp2", "models/hrp2/hrp2.urdf", True,
     ["BODY", "r_sole", "l_sole_c3", "RARM_LINK6", "left_camera_optical", "HEAD_LINK1"]),
    ("branchy_fixed", "models/test/branchy.urdf", False, ["tool", "wheel", "arm1_cover", "slider"]),
    ("branchy_free", "models/test/branchy.urdf", True, ["tool", "wheel", "arm1_cover", "base"]),
]


def armature_from_sidecar(model, urdf):
    path = urdf.with_name(urdf.stem + ".dynamics.toml")
    arm = np.zeros(model.nv)
    if not path.exists():
        # Exercise armature on models without a sidecar too: deterministic pseudo-values.
        for j in range(1, model.njoints):
            jm = model.joints[j]
            if jm.nv == 1:
                arm[jm.idx_v] = 0.05 * j
        return arm, False
    side = tomllib.loads(path.read_text())
    default = side.get("default", {}).get("armature", 0.0)
    for j in range(1, model.njoints):
        jm = model.joints[j]
        if jm.nv == 1:
            arm[jm.idx_v] = side.get("joints", {}).get(model.names[j], {}).get("armature", default)
    return arm, True


def se3(m):
    q = pin.Quaternion(m.rotation)
    return {"translation": m.translation.tolist(), "quaternion": [q.x, q.y, q.z, q.w]}


def main():
    OUT.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(20141104)
    for name, rel, free, jac_frames in CASES:
        urdf = ROOT / rel
        model = (pin.buildModelFromUrdf(str(urdf), pin.JointModelFreeFlyer()) if free
                 else pin.buildModelFromUrdf(str(urdf)))
        arm, from_sidecar = armature_from_sidecar(model, urdf)
        model.armature = arm
        data = model.createData()
        lo, hi = model.lowerPositionLimit.copy(), model.upperPositionLimit.copy()
        if free:
            lo[:3], hi[:3] = -1.0, 1.0
        frames = [f for f in model.frames if f.name != "universe"]
        states = []
        for _ in range(N_STATES):
            q = pin.randomConfiguration(model, lo, hi)
            v = rng.normal(size=model.nv)
            a = rng.normal(size=model.nv)
            tau = rng.normal(size=model.nv) * 5.0
            M = pin.crba(model, data, q)
            M = np.triu(M) + np.triu(M, 1).T
            nle = pin.nonLinearEffects(model, data, q, v).copy()
            tau_rnea = pin.rnea(model, data, q, v, a).copy()
            ddq = pin.aba(model, data, q, v, tau).copy()
            com = pin.centerOfMass(model, data, q, v)
            vcom = data.vcom[0].copy()
            Jcom = pin.jacobianCenterOfMass(model, data, q)
            pin.forwardKinematics(model, data, q)
            pin.updateFramePlacements(model, data)
            placements = {f.name + "@" + str(f.type).split(".")[-1]: se3(data.oMf[i])
                          for i, f in enumerate(model.frames) if f.name != "universe"}
            pin.computeJointJacobians(model, data, q)
            pin.forwardKinematics(model, data, q, v, np.zeros(model.nv))
            pin.updateFramePlacements(model, data)
            jac = {}
            for fname in jac_frames:
                fid = model.getFrameId(fname)
                entry = {}
                for rf_name, rf in (("local", pin.LOCAL), ("world", pin.WORLD),
                                    ("local_world_aligned", pin.LOCAL_WORLD_ALIGNED)):
                    entry["jacobian_" + rf_name] = pin.getFrameJacobian(model, data, fid, rf).tolist()
                for rf_name, rf in (("local", pin.LOCAL), ("local_world_aligned", pin.LOCAL_WORLD_ALIGNED)):
                    entry["drift_spatial_" + rf_name] = pin.getFrameAcceleration(model, data, fid, rf).vector.tolist()
                    entry["drift_classical_" + rf_name] = pin.getFrameClassicalAcceleration(model, data, fid, rf).vector.tolist()
                jac[fname] = entry
            states.append({
                "q": q.tolist(), "v": v.tolist(), "a": a.tolist(), "tau": tau.tolist(),
                "mass_matrix": M.tolist(), "nle": nle.tolist(), "rnea": tau_rnea.tolist(),
                "aba": ddq.tolist(), "com": com.tolist(), "vcom": vcom.tolist(),
                "com_jacobian": Jcom.tolist(), "placements": placements, "frames": jac,
            })
        out = {
            "generator": "scripts/reference/sot-dynamics/make_fixtures.py",
            "pinocchio_version": pin.__version__,
            "urdf": rel, "free_flyer": free, "armature_from_sidecar": from_sidecar,
            "nq": model.nq, "nv": model.nv, "mass": pin.computeTotalMass(model),
            "joint_names": list(model.names), "armature": arm.tolist(), "states": states,
        }
        path = OUT / f"{name}.json"
        path.write_text(json.dumps(out, separators=(",", ":")))
        print(f"wrote {path.relative_to(ROOT)} ({path.stat().st_size // 1024} KiB)")


if __name__ == "__main__":
    main()

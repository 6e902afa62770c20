"""Loading models/hrp2/hrp2.urdf into MuJoCo with the conventions walk-sim uses.

MuJoCo's URDF import welds the root to the world unless a free joint is added; its quaternion
is (w, x, y, z); its free-joint linear velocity is in the world frame (angular in the body
frame); `fusestatic` and `inertiafromgeom` are set explicitly here; armature comes from the
same sidecar file (hrp2.dynamics.toml) the Rust model reads.
"""
import pathlib
import tomllib

import mujoco
import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[3]
URDF = ROOT / "models/hrp2/hrp2.urdf"
SIDECAR = ROOT / "models/hrp2/hrp2.dynamics.toml"


def sidecar():
    data = tomllib.loads(SIDECAR.read_text())
    default = data.get("default", {})
    joints = data.get("joints", {})
    return default, joints


def load_spec(free=True):
    spec = mujoco.MjSpec.from_file(str(URDF))
    spec.compiler.fusestatic = False
    spec.compiler.inertiafromgeom = mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_FALSE
    spec.compiler.discardvisual = True
    spec.compiler.balanceinertia = False
    if free:
        spec.worldbody.first_body().add_freejoint()
    return spec


def joint_names(m):
    """Hinge joint names in MuJoCo's dof order (the free joint excluded)."""
    names = []
    for j in range(m.njnt):
        if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE:
            names.append(mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j))
    return names


def set_armature_damping(m, damping=True):
    default, joints = sidecar()
    for j in range(m.njnt):
        if m.jnt_type[j] != mujoco.mjtJoint.mjJNT_HINGE:
            continue
        name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j)
        over = joints.get(name, {})
        dof = m.jnt_dofadr[j]
        m.dof_armature[dof] = over.get("armature", default.get("armature", 0.0))
        m.dof_damping[dof] = over.get("damping", default.get("damping", 0.0)) if damping else 0.0


def quat_wxyz_to_matrix(qw):
    r = np.zeros(9)
    mujoco.mju_quat2Mat(r, qw)
    return r.reshape(3, 3)


def to_pinocchio(m, d):
    """(q, v) of MuJoCo's state in Pinocchio's conventions (free-flyer first, quaternion xyzw,
    base velocity in the base frame), joints in MuJoCo order."""
    pos = d.qpos[0:3].copy()
    w, x, y, z = d.qpos[3:7]
    r = quat_wxyz_to_matrix(d.qpos[3:7])
    v_lin = r.T @ d.qvel[0:3]
    q = np.concatenate([pos, [x, y, z, w], d.qpos[7:]])
    v = np.concatenate([v_lin, d.qvel[3:6], d.qvel[6:]])
    return q, v


def from_pinocchio(m, d, q, v):
    d.qpos[0:3] = q[0:3]
    x, y, z, w = q[3:7]
    d.qpos[3:7] = [w, x, y, z]
    d.qpos[7:] = q[7:]
    r = quat_wxyz_to_matrix(d.qpos[3:7])
    d.qvel[0:3] = r @ v[0:3]
    d.qvel[3:6] = v[3:6]
    d.qvel[6:] = v[6:]


def acc_to_pinocchio(m, d):
    """MuJoCo qacc (world linear, local angular) as Pinocchio's v̇ (base-frame linear)."""
    r = quat_wxyz_to_matrix(d.qpos[3:7])
    v_lin = r.T @ d.qvel[0:3]
    w = d.qvel[3:6]
    a_lin = r.T @ d.qacc[0:3] - np.cross(w, v_lin)
    return np.concatenate([a_lin, d.qacc[3:6], d.qacc[6:]])


def mass_matrix_pinocchio(m, d):
    """M in Pinocchio's velocity coordinates: v_mj = T v_pin, T = diag(R, I, I...), M_pin = Tᵀ M T."""
    full = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, full)
    t = np.eye(m.nv)
    t[0:3, 0:3] = quat_wxyz_to_matrix(d.qpos[3:7])
    return t.T @ full @ t

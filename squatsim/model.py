"""MJCF of a body, built with MjSpec from a :class:`~squatsim.body.BodyModel` (never hand-edited).

One model may hold several independent copies of the body (``n_copies``): the batched simulator
steps them all with a single ``mj_step``. Copies never touch (contacts are disabled), so each
evolves exactly as a model with one copy would.
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np

from squatsim.body import JOINT_NAMES, REFERENCE_BODY, BodyModel

TIMESTEP = 0.002
MODEL_FILE = "squat_to_stand.xml"
_JOINT_AXES = {"mtp": (0, 1, 0), "knee": (0, -1, 0), "hip": (0, 1, 0)}
_COLOURS = ((0.35, 0.55, 0.85, 1), (0.3, 0.7, 0.45, 1), (0.85, 0.55, 0.3, 1))


def build_spec(
    body: BodyModel = REFERENCE_BODY,
    n_copies: int = 1,
    *,
    timestep: float = TIMESTEP,
    joint_damping: float = 0.0,
    spacing: float = 2.0,
) -> mujoco.MjSpec:
    """MjSpec of ``n_copies`` bodies side by side (along y), each pinned at its own MTP joint."""
    if n_copies < 1:
        raise ValueError(f"n_copies must be >= 1, got {n_copies}")
    spec = mujoco.MjSpec()
    spec.modelname = "squat_to_stand"
    spec.option.timestep = timestep
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_EULER
    spec.option.disableflags = int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    spec.option.enableflags = int(mujoco.mjtEnableBit.mjENBL_ENERGY)
    spec.visual.global_.offwidth = 1280
    spec.visual.global_.offheight = 960
    spec.stat.center = [0.0, 0.0, body.height / 2]
    spec.stat.extent = body.height

    world = spec.worldbody
    world.add_geom(
        name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[2, 2 * n_copies, 0.05],
        rgba=[0.85, 0.85, 0.8, 1], contype=0, conaffinity=0,
    )
    world.add_light(
        name="sun", pos=[0, -3, 4], dir=[0, 0.6, -0.8],
        type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL,
    )
    world.add_camera(
        name="side", pos=[0.0, -3.2, 0.95 * body.height / 1.75], xyaxes=[1, 0, 0, 0, 0, 1],
    )
    marker = world.add_body(name="com_marker", mocap=True, pos=[0, -0.15, 1.0])
    marker.add_geom(
        type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.035, 0, 0], rgba=[0.9, 0.1, 0.1, 1],
        contype=0, conaffinity=0, group=1,
    )
    for i in range(n_copies):
        _add_body_copy(spec, body, prefix="" if n_copies == 1 else f"b{i}_",
                       origin=(0.0, i * spacing, 0.0), damping=joint_damping)
    return spec


def _add_body_copy(
    spec: mujoco.MjSpec, body: BodyModel, prefix: str, origin: tuple, damping: float
) -> None:
    parent = spec.worldbody
    pos = np.array(origin, dtype=float)
    for k, (seg, joint) in enumerate(zip(body.segments, JOINT_NAMES)):
        b = parent.add_body(name=f"{prefix}{seg.name}", pos=pos.tolist())
        b.explicitinertial = True
        b.mass = seg.mass
        b.ipos = [seg.com[0], 0.0, seg.com[1]]
        b.inertia = [seg.inertia, seg.inertia, seg.inertia]
        b.add_joint(
            name=f"{prefix}{joint}", type=mujoco.mjtJoint.mjJNT_HINGE,
            axis=list(_JOINT_AXES[joint]),
            damping=damping, limited=mujoco.mjtLimited.mjLIMITED_FALSE,
        )
        radius = 0.06 if k < 2 else 0.09
        b.add_geom(
            type=mujoco.mjtGeom.mjGEOM_CAPSULE, size=[radius, 0, 0], rgba=list(_COLOURS[k]),
            fromto=[0.0, 0.0, 0.0, seg.end[0], 0.0, seg.end[1]], contype=0, conaffinity=0,
            mass=0,
        )
        if k == 0:  # the foot, from heel to MTP, drawn on segment 1
            heel = -body.foot_length * 0.73
            b.add_geom(
                type=mujoco.mjtGeom.mjGEOM_CAPSULE, size=[0.03, 0, 0], rgba=list(_COLOURS[0]),
                fromto=[heel, 0, 0.03, 0.0, 0, 0.03], contype=0, conaffinity=0, mass=0,
            )
        if k == 2:
            b.add_site(name=f"{prefix}head_top", pos=[seg.end[0], 0.0, seg.end[1]],
                       size=[0.02, 0, 0])
        parent = b
        pos = np.array([seg.end[0], 0.0, seg.end[1]])
    spec_joint_names = [f"{prefix}{j}" for j in JOINT_NAMES]
    for joint, limit in zip(spec_joint_names, body.torque_limits):
        spec.add_actuator(
            name=joint, target=joint, trntype=mujoco.mjtTrn.mjTRN_JOINT,
            gear=[limit, 0, 0, 0, 0, 0],
            ctrllimited=mujoco.mjtLimited.mjLIMITED_TRUE, ctrlrange=[-1.0, 1.0],
        )


def build_model(body: BodyModel = REFERENCE_BODY, n_copies: int = 1, **kwargs) -> mujoco.MjModel:
    """Compiled model of ``n_copies`` bodies (see :func:`build_spec`)."""
    return build_spec(body, n_copies, **kwargs).compile()


def reference_xml_path() -> Path:
    """Path of the shipped MJCF of the reference body (``models/squat_to_stand.xml``)."""
    return Path(__file__).resolve().parent.parent / "models" / MODEL_FILE


def reference_xml() -> str:
    """The MJCF text the builder produces for the reference body (what ``models/`` ships)."""
    spec = build_spec(REFERENCE_BODY)
    spec.compile()
    return spec.to_xml()


# -- planar kinematics of one body (no MuJoCo needed; used for poses and checks) --------------

def segment_frames(body: BodyModel, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World (x, z) origins and absolute tilt angles of the 3 segments for joint angles ``q``.

    ``q`` may have a leading batch shape ``(..., 3)``. Tilt is positive forward (towards +x).
    """
    q = np.asarray(q, dtype=float)
    signs = np.array([1.0, -1.0, 1.0])  # knee axis is -y: flexion tilts the thigh backward
    tilt = np.cumsum(q * signs, axis=-1)
    origins = np.zeros(q.shape[:-1] + (3, 2))
    for k in range(1, 3):
        ex, ez = body.segments[k - 1].end
        c, s = np.cos(tilt[..., k - 1]), np.sin(tilt[..., k - 1])
        origins[..., k, 0] = origins[..., k - 1, 0] + c * ex + s * ez
        origins[..., k, 1] = origins[..., k - 1, 1] - s * ex + c * ez
    return origins, tilt


def _local_to_world(origin: np.ndarray, tilt: np.ndarray, p: tuple[float, float]) -> np.ndarray:
    c, s = np.cos(tilt), np.sin(tilt)
    x = origin[..., 0] + c * p[0] + s * p[1]
    z = origin[..., 1] - s * p[0] + c * p[1]
    return np.stack([x, z], -1)


def com_position(body: BodyModel, q: np.ndarray) -> np.ndarray:
    """Whole-body COM (x forward, z up) in metres relative to the MTP joint, for angles ``q``."""
    origins, tilt = segment_frames(body, q)
    total = np.zeros(np.shape(q)[:-1] + (2,))
    for k, seg in enumerate(body.segments):
        total = total + seg.mass * _local_to_world(origins[..., k, :], tilt[..., k], seg.com)
    return total / body.mass


def head_height(body: BodyModel, q: np.ndarray) -> np.ndarray:
    """Height of the vertex (top of segment 3) for angles ``q``."""
    origins, tilt = segment_frames(body, q)
    return _local_to_world(origins[..., 2, :], tilt[..., 2], body.segments[2].end)[..., 1]


def standing_com_height(body: BodyModel) -> float:
    """Whole-body COM height of the upright standing pose (all angles zero)."""
    return float(com_position(body, np.zeros(3))[1])


def squat_pose(body: BodyModel, knee: float, hip: float) -> np.ndarray:
    """Joint angles with the given knee and hip flexion and the MTP angle that puts the COM over
    the MTP joint (COM_x = 0), found by bisection on the MTP angle."""
    lo, hi = -np.pi / 2, np.pi / 2

    def com_x(mtp: float) -> float:
        return float(com_position(body, np.array([mtp, knee, hip]))[0])

    if com_x(lo) * com_x(hi) > 0:
        raise ValueError(f"no MTP angle puts the COM over the MTP for knee={knee}, hip={hip}")
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        if com_x(lo) * com_x(mid) <= 0:
            hi = mid
        else:
            lo = mid
    return np.array([0.5 * (lo + hi), knee, hip])

"""MJCF of a body, built with MjSpec from a :class:`~squatsim.physics.body.BodyModel` (never
hand-edited).

One model may hold several independent copies of the body (``n_copies``): the batched simulator
steps them all with a single ``mj_step``. Copies never touch (contacts are disabled), so each
evolves exactly as a model with one copy would.

Everything drawn (shoe, shank, thigh, trunk, arm, head; toes, foot-support strip, floor grid,
sky) is a visual geom: no contact (contype = conaffinity = 0) and no mass, on bodies whose
inertia is explicit, so the physics does not depend on how the body looks. The look is built
from procedural textures and materials only (no asset files), cheap for MuJoCo's renderer.
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np

from squatsim.physics.body import (
    ANKLE_HEIGHT_PER_STATURE,
    DE_LEVA,
    JOINT_NAMES,
    MTP_FROM_HEEL,
    REFERENCE_BODY,
    BodyModel,
)

TIMESTEP = 0.002
MODEL_FILE = "squat_to_stand.xml"
_JOINT_AXES = {"mtp": (0, 1, 0), "knee": (0, -1, 0), "hip": (0, 1, 0)}
# materials of the drawing: name -> (rgba, specular)
_MATERIALS = {
    "skin": ((0.93, 0.74, 0.6, 1), 0.2),
    "shirt": ((0.22, 0.42, 0.72, 1), 0.1),
    "trousers": ((0.25, 0.27, 0.35, 1), 0.1),
    "shoe": ((0.15, 0.15, 0.17, 1), 0.3),
    "eye": ((0.1, 0.1, 0.12, 1), 0.5),
    "support": ((0.3, 0.75, 0.4, 1), 0.0),
}
_GRID_CELL = 0.25  # m: the floor grid's spacing, for scale
# m: the quads MuJoCo draws the floor plane with (its third size); the grid is the texture, so
# coarse quads look the same and halve the cost of a frame under software GL
_FLOOR_QUAD = 1.0


def build_spec(
    body: BodyModel = REFERENCE_BODY,
    n_copies: int = 1,
    *,
    timestep: float = TIMESTEP,
    joint_damping: float = 0.0,
    spacing: float = 2.0,
    visual: bool = True,
) -> mujoco.MjSpec:
    """MjSpec of ``n_copies`` bodies side by side (along y), each pinned at its own MTP joint;
    ``visual=False`` leaves out every geom (see :func:`build_model`)."""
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

    _add_looks(spec)
    world = spec.worldbody
    if visual:
        world.add_geom(
            name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE,
            size=[8, 2 * n_copies + 8, _FLOOR_QUAD], material="floor", contype=0, conaffinity=0,
        )
    world.add_light(
        name="sun", pos=[0, -3, 4], dir=[0, 0.6, -0.8],
        type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL,
    )
    world.add_camera(
        name="side", pos=[0.0, -3.2, 0.95 * body.height / 1.75], xyaxes=[1, 0, 0, 0, 0, 1],
    )
    marker = world.add_body(name="com_marker", mocap=True, pos=[0, -0.15, 1.0])
    if visual:
        marker.add_geom(
            type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.035, 0, 0], rgba=[0.9, 0.1, 0.1, 1],
            contype=0, conaffinity=0, group=1,
        )
    for i in range(n_copies):
        prefix = "" if n_copies == 1 else f"b{i}_"
        origin = (0.0, i * spacing, 0.0)
        if visual:
            _add_floor_marks(world, body, prefix, origin)
        _add_body_copy(spec, body, prefix=prefix, origin=origin, damping=joint_damping,
                       visual=visual)
    return spec


def _add_looks(spec: mujoco.MjSpec) -> None:
    """Sky, floor grid and the materials of the drawing (procedural textures, no files)."""
    # MuJoCo's 4096-pixel shadow map dominates the cost of a frame under software GL
    # (llvmpipe): 1024 keeps soft enough shadows at 480-960 px frames for under half the cost
    spec.visual.quality.shadowsize = 1024
    spec.visual.headlight.ambient = [0.35, 0.35, 0.35]
    spec.visual.headlight.diffuse = [0.45, 0.45, 0.45]
    spec.visual.rgba.haze = [0.93, 0.95, 0.98, 1]
    spec.add_texture(
        name="sky", type=mujoco.mjtTexture.mjTEXTURE_SKYBOX,
        builtin=mujoco.mjtBuiltin.mjBUILTIN_GRADIENT, rgb1=[0.62, 0.78, 0.95],
        rgb2=[0.97, 0.98, 1.0], width=64, height=64,
    )
    spec.add_texture(
        name="grid", type=mujoco.mjtTexture.mjTEXTURE_2D,
        builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER, rgb1=[0.9, 0.89, 0.86],
        rgb2=[0.9, 0.89, 0.86], mark=mujoco.mjtMark.mjMARK_EDGE, markrgb=[0.5, 0.5, 0.5],
        width=256, height=256,
    )
    floor = spec.add_material(name="floor", texrepeat=[2 / _GRID_CELL, 2 / _GRID_CELL],
                              texuniform=True, reflectance=0.0)
    floor.textures[int(mujoco.mjtTextureRole.mjTEXROLE_RGB)] = "grid"
    for name, (rgba, specular) in _MATERIALS.items():
        spec.add_material(name=name, rgba=list(rgba), specular=specular)


def _visual(geom_parent, name: str, material: str, **kwargs) -> None:
    """A geom that is only drawn: no contact, no mass."""
    geom_parent.add_geom(name=name, material=material, contype=0, conaffinity=0, mass=0,
                         **kwargs)


def foot_extent(body: BodyModel) -> tuple[float, float]:
    """(heel, toe tip) x of the foot relative to the MTP joint (m, forward positive)."""
    return -MTP_FROM_HEEL * body.foot_length, (1.0 - MTP_FROM_HEEL) * body.foot_length


def _add_floor_marks(world, body: BodyModel, prefix: str, origin: tuple) -> None:
    """The toes, flat on the floor in front of the MTP joint (they never move), and the
    foot's support region, heel to toe tip, as a thin strip on the floor."""
    heel, toe = foot_extent(body)
    x0, y0, _ = origin
    r = 0.022 * body.height / 1.75
    _visual(world, f"{prefix}toes", "shoe", type=mujoco.mjtGeom.mjGEOM_CAPSULE, size=[r, 0, 0],
            fromto=[x0, y0, r, x0 + toe - r, y0, r])
    _visual(world, f"{prefix}support", "support", type=mujoco.mjtGeom.mjGEOM_BOX,
            pos=[x0 + 0.5 * (heel + toe), y0, 0.001], size=[0.5 * (toe - heel), 0.27, 0.001])


def _add_body_copy(
    spec: mujoco.MjSpec, body: BodyModel, prefix: str, origin: tuple, damping: float,
    visual: bool = True,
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
        if visual:
            _DRAW[k](b, body, prefix)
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


def _length(body: BodyModel, part: str) -> float:
    """Length (m) of a de Leva part of this body."""
    return DE_LEVA[body.sex][part][3] * body.height


_CAPSULE, _SPHERE = mujoco.mjtGeom.mjGEOM_CAPSULE, mujoco.mjtGeom.mjGEOM_SPHERE


def _draw_shank_foot(b, body: BodyModel, prefix: str) -> None:
    """Segment 1: shoe from heel to MTP (it tilts with the shank: the heel rises), ankle, shank."""
    s = body.height / 1.75
    heel, _ = foot_extent(body)
    knee_x, knee_z = body.segments[0].end
    ankle_z = ANKLE_HEIGHT_PER_STATURE * body.height
    r = 0.03 * s
    _visual(b, f"{prefix}shoe", "shoe", type=_CAPSULE, size=[r, 0, 0],
            fromto=[heel + r, 0, r, -0.01 * s, 0, r])
    _visual(b, f"{prefix}ankle", "shoe", type=_CAPSULE, size=[0.038 * s, 0, 0],
            fromto=[knee_x, 0, ankle_z, 0.55 * heel, 0, r])
    _visual(b, f"{prefix}shank", "trousers", type=_CAPSULE, size=[0.05 * s, 0, 0],
            fromto=[knee_x, 0, ankle_z, knee_x, 0, knee_z])


def _draw_thigh(b, body: BodyModel, prefix: str) -> None:
    """Segment 2: the thigh, knee to hip."""
    s = body.height / 1.75
    ex, ez = body.segments[1].end
    _visual(b, f"{prefix}thigh_geom", "trousers", type=_CAPSULE, size=[0.068 * s, 0, 0],
            fromto=[0, 0, 0, ex, 0, ez])


def _draw_hat(b, body: BodyModel, prefix: str) -> None:
    """Segment 3: pelvis, trunk, neck and head (eye and nose face forward), and the arm
    hanging along the trunk from the shoulder, as in the mass model."""
    s = body.height / 1.75
    top = body.segments[2].end[1]
    trunk, head = _length(body, "trunk"), _length(body, "head")
    _visual(b, f"{prefix}pelvis", "trousers", type=_CAPSULE, size=[0.105 * s, 0, 0],
            fromto=[0, 0, 0.02 * s, 0, 0, 0.12 * s])
    _visual(b, f"{prefix}trunk", "shirt", type=_CAPSULE, size=[0.11 * s, 0, 0],
            fromto=[0, 0, 0.16 * s, 0, 0, trunk - 0.07 * s])
    centre = top - 0.56 * head
    _visual(b, f"{prefix}neck", "skin", type=_CAPSULE, size=[0.042 * s, 0, 0],
            fromto=[0, 0, trunk - 0.05 * s, 0.01 * s, 0, centre])
    _visual(b, f"{prefix}head", "skin", type=mujoco.mjtGeom.mjGEOM_ELLIPSOID,
            size=[0.5 * head, 0.42 * head, 0.56 * head], pos=[0.01 * s, 0, centre])
    _visual(b, f"{prefix}nose", "skin", type=_SPHERE, size=[0.018 * s, 0, 0],
            pos=[0.01 * s + 0.5 * head, 0, centre - 0.05 * s])
    _visual(b, f"{prefix}eye", "eye", type=_SPHERE, size=[0.011 * s, 0, 0],
            pos=[0.01 * s + 0.37 * head, -0.25 * head, centre + 0.015 * s])
    shoulder = trunk - 0.05 * s
    elbow = shoulder - _length(body, "upper_arm")
    wrist = elbow - _length(body, "forearm")
    y = -0.13 * s  # the near arm (the camera looks from -y)
    _visual(b, f"{prefix}upper_arm", "shirt", type=_CAPSULE, size=[0.042 * s, 0, 0],
            fromto=[0, y, shoulder, 0, y, elbow])
    _visual(b, f"{prefix}forearm", "skin", type=_CAPSULE, size=[0.033 * s, 0, 0],
            fromto=[0, y, elbow, 0, y, wrist])
    _visual(b, f"{prefix}hand", "skin", type=_SPHERE, size=[0.04 * s, 0, 0],
            pos=[0, y, wrist - 0.03 * s])


_DRAW = (_draw_shank_foot, _draw_thigh, _draw_hat)


def build_model(body: BodyModel = REFERENCE_BODY, n_copies: int = 1, visual: bool = True,
                **kwargs) -> mujoco.MjModel:
    """Compiled model of ``n_copies`` bodies (see :func:`build_spec`). ``visual=False`` leaves
    out every geom: they have no mass and no contact, so the dynamics are the same, and MuJoCo's
    kinematics no longer places them every step (for simulators that never render)."""
    return build_spec(body, n_copies, visual=visual, **kwargs).compile()


def reference_xml_path() -> Path:
    """Path of the shipped MJCF of the reference body (``models/squat_to_stand.xml``)."""
    from squatsim.resources import model_path

    return model_path(MODEL_FILE)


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

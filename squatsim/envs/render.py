"""Pictures of a rollout that read at a glance: the body, the push, the COM path and the numbers.

A frame is MuJoCo's own render of the model's visual geoms (see :mod:`squatsim.physics.model`) plus
decorations added to the ``mjvScene`` after ``update_scene``:

- the push as an arrow at the COM, ``push_scale`` metres per newton, pointing the way it pushes
  (backward while the body rises), so it visibly grows with the rise speed;
- the COM as a ball with a drop line to its floor point on the foot-support strip (heel to toe
  tip, in the model), its path so far as a trail, and, where the simulator reports one
  (``sim.cop``), the centre of pressure as a dark bar across the strip;

and an overlay drawn with numpy onto the pixels (text glyphs rasterised once with matplotlib's
FreeType): label and omega, time, COM height and speed, the push, the joint torques as bars
against their limits, and the outcome at the end. :func:`side_by_side` puts the frames of several
rollouts in one picture. Everything is cheap: no extra render pass, no matplotlib figure.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import mujoco
import numpy as np

from squatsim.physics.body import JOINT_NAMES
from squatsim.physics.sim import BatchedSquatSim

PUSH_SCALE = 4e-4  # m of arrow per N of push: 2500 N (rising at ~1.1 m/s, 75 kg) -> 1 m
PUSH_RGBA = (0.95, 0.35, 0.0, 1.0)
COM_RGBA = (0.85, 0.05, 0.45, 1.0)
COP_RGBA = (0.05, 0.3, 0.1, 1.0)
DECOR_DEPTH = 0.25  # m towards the camera (-y) from the body's plane: decorations in front
_OUTCOME_TEXT = {
    "success": "stood up", "time_limit": "failed: time limit", "head_low": "failed: fell",
    "joint_limit": "failed: joint limit", "nonfinite": "failed: diverged",
    "lost_footing": "failed: lost footing",
}


@dataclass(frozen=True)
class FrameState:
    """What the overlay of one frame shows (SI units; ``outcome`` only on the last frames)."""

    time: float
    omega: float
    com: tuple[float, float]
    com_speed: float
    push: float
    torque: tuple[float, ...]
    torque_limits: tuple[float, ...]
    label: str = ""
    outcome: str | None = None


def outcome_text(reason: str) -> str:
    """Words for a termination reason (``squatsim.physics.task.TERMINATION_REASONS``)."""
    return _OUTCOME_TEXT.get(reason, f"ended: {reason}")


class RolloutRenderer:
    """Frames of body ``index`` of a :class:`~squatsim.physics.sim.BatchedSquatSim`, decorated.

    Call :meth:`frame` after each step (it appends the COM to the trail) and :meth:`reset` at
    the start of an episode. ``overlay=False`` leaves the pixels as MuJoCo drew them.
    """

    def __init__(
        self,
        sim: BatchedSquatSim,
        index: int = 0,
        width: int = 480,
        height: int = 480,
        *,
        push_scale: float = PUSH_SCALE,
        trail: bool = True,
        overlay: bool = True,
        max_trail: int = 600,
    ) -> None:
        if not 0 <= index < sim.n:
            raise ValueError(f"index must be in [0, {sim.n}), got {index}")
        if not getattr(sim, "visual", True):
            raise ValueError("this simulator was built without its drawing (visual=False): "
                             "make it with BatchedSquatSim(..., visual=True) to render it")
        if width < 16 or height < 16:
            raise ValueError(f"frame size must be at least 16x16, got {width}x{height}")
        self.sim, self.index = sim, index
        self.width, self.height = width, height
        self.push_scale, self.trail, self.overlay = push_scale, trail, overlay
        self.max_trail = max_trail
        self._renderer = mujoco.Renderer(sim.model, height=height, width=width)
        self._origin = np.array(sim.model.body_pos[sim.roots[index]], dtype=float)
        self._camera = side_camera(sim.body.height, self._origin)
        self._option = mujoco.MjvOption()
        self._option.geomgroup[1] = 0  # the model's own COM marker (the env's plain render)
        self._option.sitegroup[:] = 0
        self._path: list[tuple[float, float]] = []

    def reset(self) -> None:
        """Forget the COM trail (a new episode)."""
        self._path.clear()

    def state(self, time: float, omega: float, label: str = "",
              outcome: str | None = None) -> FrameState:
        """The overlay's numbers for the simulator's current state."""
        sim, i = self.sim, self.index
        com = sim.com[i]
        return FrameState(
            time=float(time), omega=float(omega), com=(float(com[0]), float(com[1])),
            com_speed=float(np.linalg.norm(sim.com_velocity[i])), push=float(sim.perturbation[i]),
            torque=tuple(float(t) for t in sim.torque[i]),
            torque_limits=tuple(float(t) for t in sim.body.torque_limits),
            label=label, outcome=outcome,
        )

    def frame(self, time: float, omega: float, label: str = "",
              outcome: str | None = None) -> np.ndarray:
        """RGB frame (height, width, 3) of the current state; the COM joins the trail."""
        state = self.state(time, omega, label, outcome)
        self._path.append(state.com)
        mujoco.mj_kinematics(self.sim.model, self.sim.data)
        self._renderer.update_scene(self.sim.data, camera=self._camera,
                                    scene_option=self._option)
        self._decorate(self._renderer.scene, state)
        pixels = self._renderer.render()  # a fresh array each call
        if self.overlay:
            draw_overlay(pixels, state)
        return pixels

    def _decorate(self, scene: mujoco.MjvScene, state: FrameState) -> None:
        x0, y, _ = self._origin
        y -= DECOR_DEPTH
        cx, cz = state.com[0] + x0, state.com[1]
        com = np.array([cx, y, cz])
        s = self.sim.body.height / 1.75
        if self.trail and len(self._path) > 1:
            path = np.asarray(self._path)
            step = int(np.ceil((len(path) - 1) / self.max_trail))
            path = np.vstack([path[::-1][::step][::-1], path[-1:]]) if step > 1 else path
            px = max(2.0, self.height / 120)  # lines: a few pixels wide, no triangles to fill
            for a, b in zip(path[:-1], path[1:]):
                if a[0] == b[0] and a[1] == b[1]:
                    continue
                _connector(scene, mujoco.mjtGeom.mjGEOM_LINE, px,
                           [a[0] + x0, y, a[1]], [b[0] + x0, y, b[1]], COM_RGBA, 1.0)
        _connector(scene, mujoco.mjtGeom.mjGEOM_LINE, max(1.0, self.height / 320), com,
                   [cx, y, 0.003], (0.35, 0.35, 0.4, 1.0), 0.0)
        _add_geom(scene, mujoco.mjtGeom.mjGEOM_CYLINDER, [0.03 * s, 0.002, 0],
                  [cx, y, 0.002], COM_RGBA, 0.3)
        _add_geom(scene, mujoco.mjtGeom.mjGEOM_SPHERE, [0.032 * s, 0, 0], com, COM_RGBA, 0.3)
        cop = getattr(self.sim, "cop", None)  # centre of pressure of the foot-support model
        if cop is not None and np.isfinite(cop[self.index]):
            _add_geom(scene, mujoco.mjtGeom.mjGEOM_BOX, [0.006 * s, DECOR_DEPTH, 0.002],
                      [x0 + float(cop[self.index]), self._origin[1], 0.002], COP_RGBA, 0.2)
        length = self.push_scale * state.push
        if abs(length) > 1e-3:
            _connector(scene, mujoco.mjtGeom.mjGEOM_ARROW, 0.028 * s, com,
                       [cx + length, y, cz], PUSH_RGBA, 0.35)

    def close(self) -> None:
        """Free the GL context."""
        self._renderer.close()

    def __enter__(self) -> RolloutRenderer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def side_camera(stature: float, origin: np.ndarray | tuple = (0.0, 0.0, 0.0)) -> mujoco.MjvCamera:
    """A free camera looking at the body from its left side (-y), slightly from above, so the
    floor grid and the support strip show; the whole standing body fits with room above."""
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.lookat[:] = [origin[0], origin[1], 0.49 * stature]
    cam.distance = 1.95 * stature
    cam.azimuth, cam.elevation = 90.0, -8.0
    return cam


def _add_geom(scene: mujoco.MjvScene, kind: int, size, pos, rgba, emission: float) -> None:
    if scene.ngeom >= scene.maxgeom:
        return
    g = scene.geoms[scene.ngeom]
    mujoco.mjv_initGeom(g, kind, np.asarray(size, float), np.asarray(pos, float),
                        np.eye(3).ravel(), np.asarray(rgba, np.float32))
    g.emission = emission
    scene.ngeom += 1


def _connector(scene: mujoco.MjvScene, kind: int, width: float, a, b, rgba,
               emission: float) -> None:
    if scene.ngeom >= scene.maxgeom:
        return
    g = scene.geoms[scene.ngeom]
    mujoco.mjv_initGeom(g, kind, np.zeros(3), np.zeros(3), np.eye(3).ravel(),
                        np.asarray(rgba, np.float32))
    mujoco.mjv_connector(g, kind, width, np.asarray(a, float), np.asarray(b, float))
    g.emission = emission
    scene.ngeom += 1


# -- overlay ------------------------------------------------------------------------------------

class _Font:
    """A monospace glyph atlas (DejaVu Sans Mono, rasterised once by matplotlib's FreeType):
    drawing a string is a few numpy blends, fast enough for every frame."""

    CHARS = "".join(chr(c) for c in range(32, 127)) + "ωτ±·"

    def __init__(self, px: int) -> None:
        from matplotlib import font_manager, ft2font

        font = ft2font.FT2Font(font_manager.findfont(
            font_manager.FontProperties(family="DejaVu Sans Mono")))
        font.set_size(px, 72)
        self.ascent = int(np.ceil(font.ascender / font.units_per_EM * px))
        self.height = self.ascent + int(np.ceil(-font.descender / font.units_per_EM * px))
        self.advance = int(round(font.load_char(ord("M")).horiAdvance / 64))
        self.glyphs: dict[str, np.ndarray] = {}
        for ch in self.CHARS:
            cell = np.zeros((self.height, self.advance), np.float32)
            font.set_text(ch, 0.0)
            font.draw_glyphs_to_bitmap(antialiased=True)
            img = np.asarray(font.get_image(), np.float32) / 255.0
            h, w = img.shape
            top = self.ascent - (h - int(round(font.get_descent() / 64)))
            left = int(font.get_bitmap_offset()[0] // 64)
            r0, c0 = max(top, 0), max(left, 0)
            r1, c1 = min(top + h, self.height), min(left + w, self.advance)
            if r1 > r0 and c1 > c0:
                cell[r0:r1, c0:c1] = img[r0 - top:r1 - top, c0 - left:c1 - left]
            self.glyphs[ch] = cell

    def width(self, text: str) -> int:
        return self.advance * len(text)

    def draw(self, frame: np.ndarray, x: int, y: int, text: str, rgb) -> None:
        """Blend ``text`` with its top-left corner at pixel (x, y); clipped to the frame."""
        if not text:
            return
        blank = self.glyphs[" "]
        alpha = np.hstack([self.glyphs.get(ch, blank) for ch in text])
        _blend(frame, x, y, alpha, rgb)


@lru_cache(maxsize=8)
def _font(px: int) -> _Font:
    return _Font(px)


def _blend(frame: np.ndarray, x: int, y: int, alpha: np.ndarray, rgb) -> None:
    """frame = (1 - alpha) frame + alpha rgb over the block at (x, y), clipped to the frame."""
    h, w = alpha.shape
    r0, c0 = max(y, 0), max(x, 0)
    r1, c1 = min(y + h, frame.shape[0]), min(x + w, frame.shape[1])
    if r1 <= r0 or c1 <= c0:
        return
    a = alpha[r0 - y:r1 - y, c0 - x:c1 - x, None]
    block = frame[r0:r1, c0:c1].astype(np.float32)
    frame[r0:r1, c0:c1] = (block + a * (np.asarray(rgb, np.float32) - block)).astype(np.uint8)


def _box(frame: np.ndarray, x0: int, y0: int, x1: int, y1: int, rgb, alpha: float = 1.0) -> None:
    """A filled rectangle [x0, x1) x [y0, y1), blended with ``alpha``."""
    if x1 > x0 and y1 > y0:
        _blend(frame, x0, y0, np.full((y1 - y0, x1 - x0), alpha, np.float32), rgb)


_INK = (25, 25, 35)
_PUSH_INK = tuple(int(255 * c * 0.85) for c in PUSH_RGBA[:3])


def draw_overlay(frame: np.ndarray, state: FrameState) -> None:
    """Draw the numbers of ``state`` onto ``frame`` in place: a text panel at the top left, the
    torque bars (fraction of each joint's limit, red at the limit) at the top right, and the
    outcome as a banner at the bottom when ``state.outcome`` is set."""
    h, w = frame.shape[:2]
    font = _font(max(7, int(round(min(h, 1.1 * w) / 34))))
    pad, line = max(2, font.height // 4), font.height + 1
    label = f"{state.label}  " if state.label else ""
    lines = [
        (f"{label}ω = {state.omega:.2f}", _INK),
        (f"t {state.time:5.2f} s", _INK),
        (f"COM h {state.com[1]:.2f} m  |v| {state.com_speed:.2f} m/s", _INK),
        (f"push {state.push:+6.0f} N", _PUSH_INK),
    ]
    text_w = max(font.width(t) for t, _ in lines)
    _box(frame, 0, 0, text_w + 2 * pad, len(lines) * line + 2 * pad, (255, 255, 255), 0.72)
    for k, (text, ink) in enumerate(lines):
        font.draw(frame, pad, pad + k * line, text, ink)

    # torque bars: a track per joint, filled from the centre by torque / limit
    names = [n.upper() if n == "mtp" else n for n in JOINT_NAMES]
    name_w = font.width("knee ")
    bar_w = max(20, min(w // 4, w - text_w - name_w - 6 * pad))
    x_box = w - (name_w + bar_w + 3 * pad)
    n = len(state.torque)
    _box(frame, x_box, 0, w, (n + 1) * line + 2 * pad, (255, 255, 255), 0.72)
    font.draw(frame, x_box + pad, pad, "torque/limit", _INK)
    for k, (name, tau, limit) in enumerate(zip(names, state.torque, state.torque_limits)):
        top = pad + (k + 1) * line
        font.draw(frame, x_box + pad, top, name, _INK)
        x0 = x_box + pad + name_w
        y0, y1 = top + line // 5, top + line - line // 5
        mid = x0 + bar_w // 2
        _box(frame, x0, y0, x0 + bar_w, y1, (200, 200, 205))
        frac = float(np.clip(tau / limit, -1.0, 1.0)) if limit > 0 else 0.0
        end = mid + int(round(frac * (bar_w // 2)))
        colour = (210, 40, 40) if abs(frac) >= 0.98 else (45, 95, 185)
        _box(frame, min(mid, end), y0, max(mid, end), y1, colour)
        _box(frame, mid, y0 - 1, mid + 1, y1 + 1, _INK)

    if state.outcome:
        good = state.outcome == outcome_text("success")
        text = f"{state.outcome} at {state.time:.2f} s"
        tw = font.width(text)
        x = max(0, (w - tw) // 2)
        y = h - line - 3 * pad
        _box(frame, x - 2 * pad, y - pad, x + tw + 2 * pad, y + line + pad,
             (40, 150, 70) if good else (190, 45, 45), 0.9)
        font.draw(frame, x, y, text, (255, 255, 255))


def side_by_side(frames: list[np.ndarray], gap: int = 4) -> np.ndarray:
    """Frames of equal height next to each other, separated by ``gap`` white columns."""
    if not frames:
        raise ValueError("side_by_side needs at least one frame")
    h = frames[0].shape[0]
    if any(f.shape[0] != h for f in frames):
        raise ValueError(f"frames differ in height: {[f.shape[0] for f in frames]}")
    if len(frames) == 1:
        return frames[0]
    sep = np.full((h, gap, 3), 255, np.uint8)
    parts = [frames[0]]
    for f in frames[1:]:
        parts += [sep, f]
    return np.hstack(parts)

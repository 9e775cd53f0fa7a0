"""The rollout renderer: a body that reads as a person, the push arrow, the COM trail, the overlay
and side-by-side composition; the drawing leaves the physics alone (MUJOCO_GL=egl in CI)."""

import mujoco
import numpy as np
import pytest

from squatsim.envs.render import (
    PUSH_RGBA,
    FrameState,
    RolloutRenderer,
    draw_overlay,
    outcome_text,
    side_by_side,
)
from squatsim.physics.body import MTP_FROM_HEEL, REFERENCE_BODY, BodyModel
from squatsim.physics.model import build_model, squat_pose
from squatsim.physics.sim import BatchedSquatSim


def _geom(model: mujoco.MjModel, name: str) -> int:
    i = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, name)
    assert i >= 0, f"no geom {name}"
    return i


@pytest.mark.parametrize("n_copies", [1, 3])
def test_visual_geoms_have_no_contact_and_no_mass(n_copies):
    body = BodyModel.from_anthropometry(1.6, 60, "female")
    model = build_model(body, n_copies)
    assert (model.geom_contype == 0).all() and (model.geom_conaffinity == 0).all()
    # masses and inertias are the body model's, whatever is drawn
    sim_bodies = [b for b in range(1, model.nbody) if model.body_mocapid[b] < 0]
    assert np.allclose(model.body_mass[sim_bodies], np.tile(body.segment_masses, n_copies))
    inertia = np.tile([s.inertia for s in body.segments], n_copies)
    assert np.allclose(model.body_inertia[sim_bodies], inertia[:, None])
    assert model.nq == 3 * n_copies and model.nu == 3 * n_copies
    for i in range(n_copies):
        p = "" if n_copies == 1 else f"b{i}_"
        for part in ("head", "trunk", "shoe", "toes", "support"):
            _geom(model, p + part)
        # the support strip lies on the floor from the heel to the toe tip of this copy
        g = _geom(model, p + "support")
        heel, toe = -MTP_FROM_HEEL * body.foot_length, (1 - MTP_FROM_HEEL) * body.foot_length
        assert model.geom_pos[g][0] - model.geom_size[g][0] == pytest.approx(heel)
        assert model.geom_pos[g][0] + model.geom_size[g][0] == pytest.approx(toe)
        assert model.geom_pos[g][1] == pytest.approx(2.0 * i)
        assert 0 < model.geom_pos[g][2] + model.geom_size[g][2] < 0.005


def test_a_standing_foot_rests_on_the_floor():
    sim = BatchedSquatSim(1)
    sim.qpos[0] = 0.0
    sim.forward()
    d, m = sim.data, sim.model
    for name in ("shoe", "toes"):
        g = _geom(m, name)
        # a capsule: its lowest point is its axis's lowest end minus the radius
        half = m.geom_size[g][1] * np.abs(d.geom_xmat[g].reshape(3, 3)[2, 2])
        assert d.geom_xpos[g][2] - half - m.geom_size[g][0] == pytest.approx(0.0, abs=2e-3)


def _arrow_pixels(frame: np.ndarray) -> np.ndarray:
    """Orange: the push arrow's colour under the scene's lighting."""
    f = frame.astype(int)
    r, g, b = f[..., 0], f[..., 1], f[..., 2]
    return (r > 200) & (g > 50) & (g < 215) & (b < 90)


@pytest.fixture(scope="module")
def squat_sim():
    sim = BatchedSquatSim(1)
    sim.qpos[0] = squat_pose(REFERENCE_BODY, 1.2, 1.1)
    sim.forward()
    return sim


def test_push_arrow_pixel_length_grows_with_the_push(squat_sim):
    sim = squat_sim
    spans = {}
    with RolloutRenderer(sim, width=320, height=320, overlay=False, trail=False) as r:
        for push in (0.0, -400.0, -800.0, -1600.0, 800.0):
            sim.perturbation[0] = push
            cols = np.flatnonzero(_arrow_pixels(r.frame(0.0, 0.5)).any(0))
            spans[push] = (cols.min(), cols.max()) if len(cols) else None
        sim.perturbation[0] = 0.0
    assert spans[0.0] is None  # no push, no arrow
    lengths = [spans[p][1] - spans[p][0] for p in (-400.0, -800.0, -1600.0)]
    assert 5 < lengths[0] < lengths[1] < lengths[2]
    # the tip moves linearly with the force: the arrow's length is proportional to the push
    tips = [spans[p][0] for p in (-400.0, -800.0, -1600.0)]
    assert tips[1] - tips[2] == pytest.approx(2 * (tips[0] - tips[1]), rel=0.25)
    # a backward push points backward (left in the side view), a forward one forward
    assert spans[800.0][1] > spans[-400.0][1] and spans[800.0][0] > tips[0]


def test_frame_shows_a_person_not_a_blank_and_the_trail_grows(squat_sim):
    sim = squat_sim
    q0 = sim.qpos[0].copy()

    def trail_pixels(r):
        """Pixels the trail changes in the current frame."""
        r.trail = False
        plain = r.frame(0.0, 0.5).astype(int)
        r._path.pop()
        r.trail = True
        drawn = r.frame(0.0, 0.5).astype(int)
        r._path.pop()
        return int((np.abs(drawn - plain).max(-1) > 30).sum())

    with RolloutRenderer(sim, width=240, height=240, overlay=False) as r:
        first = r.frame(0.0, 0.5)
        counts = []
        for k in range(1, 7):
            sim.qpos[0] = q0 * (1 - k / 6)
            sim.forward()
            r.frame(0.02 * k, 0.5)
            counts.append(trail_pixels(r))
        r.reset()
        r.frame(0.0, 0.5)
        after_reset = trail_pixels(r)
        sim.qpos[0] = q0
        sim.forward()
    assert first.shape == (240, 240, 3) and first.std() > 20
    sky, floor = first[5, 120].astype(int), first[-5, 120].astype(int)
    assert sky.min() > 150 and floor.min() > 150  # a light background and a light floor
    assert counts[0] > 0 and counts[-1] > 2 * counts[0]  # the COM's path so far
    assert after_reset == 0


def _state(**kw) -> FrameState:
    base = dict(time=1.234, omega=0.3, com=(0.05, 0.9), com_speed=0.42, push=-540.0,
                torque=(100.0, -250.0, 0.0), torque_limits=(400.0, 500.0, 500.0))
    return FrameState(**{**base, **kw})


def _bar_fill(frame: np.ndarray, colour) -> int:
    return int((np.abs(frame.astype(int) - np.array(colour)).max(-1) < 10).sum())


def test_overlay_draws_numbers_bars_against_limits_and_the_outcome():
    blank = np.full((480, 480, 3), 128, np.uint8)
    a = blank.copy()
    draw_overlay(a, _state())
    changed = np.abs(a.astype(int) - 128).max(-1) > 0
    assert changed[:60, :150].mean() > 0.5 and changed[:60, -150:].mean() > 0.5  # both panels
    assert not changed[200:].any()  # the body's part of the frame is left alone
    blue, red = (45, 95, 185), (210, 40, 40)
    fills = {}
    for tau in (100.0, 200.0, 400.0):
        f = blank.copy()
        draw_overlay(f, _state(torque=(tau, 0.0, 0.0)))
        fills[tau] = (_bar_fill(f, blue), _bar_fill(f, red))
    # the MTP bar: twice the torque, twice the fill; at its limit it turns red
    assert fills[100.0][0] > 10 and fills[200.0][0] == pytest.approx(2 * fills[100.0][0], rel=0.2)
    assert fills[200.0][1] == 0 and fills[400.0][1] > 1.5 * fills[200.0][0]
    c = blank.copy()
    draw_overlay(c, _state(outcome=outcome_text("success")))
    banner = np.abs(c[400:].astype(int) - (40, 150, 70)).max(-1) < 40
    assert banner.sum() > 500  # a green banner at the bottom
    d = blank.copy()
    draw_overlay(d, _state(outcome=outcome_text("head_low")))
    assert (np.abs(d[400:].astype(int) - (190, 45, 45)).max(-1) < 40).sum() > 500
    # numbers change the text: time
    e = blank.copy()
    draw_overlay(e, _state(time=7.5))
    assert np.abs(e[:60, :150].astype(int) - a[:60, :150]).sum() > 0


def test_side_by_side_composes_panels_with_a_gap():
    a, b = np.zeros((10, 6, 3), np.uint8), np.full((10, 8, 3), 7, np.uint8)
    c = side_by_side([a, b], gap=2)
    assert c.shape == (10, 16, 3) and (c[:, 6:8] == 255).all() and (c[:, 8:] == 7).all()
    assert side_by_side([a]) is a
    with pytest.raises(ValueError, match="differ in height"):
        side_by_side([a, np.zeros((9, 6, 3), np.uint8)])


def test_a_batched_sim_renders_any_of_its_bodies():
    with pytest.raises(ValueError, match="without its drawing"):  # by default it has no geoms
        RolloutRenderer(BatchedSquatSim(3))
    sim = BatchedSquatSim(3, visual=True)
    sim.qpos[:] = squat_pose(REFERENCE_BODY, 1.2, 1.1)
    sim.qpos[2] = 0.0  # body 2 stands
    sim.forward()
    with RolloutRenderer(sim, index=0, width=160, height=160, overlay=False) as r0, \
            RolloutRenderer(sim, index=2, width=160, height=160, overlay=False) as r2:
        f0, f2 = r0.frame(0, 0.5), r2.frame(0, 0.5)
    assert f0.std() > 20 and f2.std() > 20
    assert np.abs(f0.astype(int) - f2.astype(int)).mean() > 2  # a different body, a different pose
    with pytest.raises(ValueError, match="index"):
        RolloutRenderer(sim, index=3)


def test_arrow_colour_is_distinct_from_the_body():
    """The arrow test relies on no other scene pixel looking like the arrow."""
    sim = BatchedSquatSim(1)
    sim.forward()
    with RolloutRenderer(sim, width=240, height=240, overlay=False) as r:
        assert not _arrow_pixels(r.frame(0.0, 0.5)).any()
    assert PUSH_RGBA[0] > 0.8 and PUSH_RGBA[2] < 0.2


def test_centre_of_pressure_is_marked_on_the_support_strip():
    """Where the simulator reports a centre of pressure (the foot-support model), a dark bar
    crosses the support strip there; none without one."""
    sim = BatchedSquatSim(1)
    sim.qpos[0] = squat_pose(REFERENCE_BODY, 1.2, 1.1)
    sim.forward()

    with RolloutRenderer(sim, width=320, height=320, overlay=False, trail=False) as r:
        saved = getattr(sim, "cop", None)
        sim.cop = np.array([np.nan])
        none = r.frame(0.0, 0.5).astype(int)
        marked = {}
        for x in (-0.15, 0.05):
            sim.cop = np.array([x])
            changed = np.abs(r.frame(0.0, 0.5).astype(int) - none).max(-1) > 40
            marked[x] = (np.flatnonzero(changed.any(1)), np.flatnonzero(changed.any(0)))
        sim.cop = saved
    for rows, cols in marked.values():
        assert len(cols) > 0 and rows.min() > 320 * 0.6  # on the floor, low in the frame
    assert marked[-0.15][1].mean() < marked[0.05][1].mean()  # heel side is left in the view

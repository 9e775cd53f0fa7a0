"""A peer from the field: our squat-to-stand optimum against OpenSim Moco's (issue 29, sec. 6).

Moco's ``exampleSquatToStand`` (opensim-core) solves a torque-driven rise of a 3-DoF sagittal
leg: foot welded to the ground, one ``CoordinateActuator`` per joint with controls in [-1, 1],
start in a squat at rest, end upright at rest, the integral of the squared controls as the goal,
25 mesh intervals of direct collocation (CasADi + IPOPT inside Moco). Here the same problem is
posed on OUR body (:class:`~squatsim.physics.body.BodyModel`): its three segments' masses,
lengths, centres of mass and inertias, its joint ranges as the coordinates' bounds, its torque
limits as the actuators' optimal forces, and our solver's start (:func:`start_state`, the full
squat at rest) as the initial state, with our angles' signs (positive: shank forward, knee
flexion, hip flexion). The foot is the ground: the MTP joint is pinned to it; the weld of Moco's
model takes any reaction, which the foot's support limits of our well-posed task do not allow
(:func:`solve_ours` "pinned" lifts them).

opensim cannot live in the project's venv, so this module is split in two:

- the Moco side (:func:`body_spec`, :func:`build_model`, :func:`solve_moco`, :func:`worker`)
  needs only numpy and opensim, and this file runs as a script in a venv that has them
  (``python squatsim/studies/moco.py SPEC.json OUT.json``): it imports nothing of squatsim;
- our side (:func:`solve_ours`) and the metrics of both (:func:`trajectory_metrics`,
  :func:`final_state`) run in the project's venv; ``squatsim optimal moco`` runs both.

``import opensim`` happens inside the functions that need it; without it they raise
:class:`MocoMissing`, one line naming ``pip install opensim``.
"""

from __future__ import annotations

import json
import math
import sys
import time
from pathlib import Path

import numpy as np

JOINTS = ("mtp", "knee", "hip")
#: each of our joints' positive rotation about OpenSim's z axis (x forward, y up, z to the
#: right): OpenSim's +z tilts a segment backward, our MTP and hip angles tilt it forward
Z_SIGNS = (-1.0, 1.0, -1.0)
MESH_INTERVALS = 25  # Moco's example
TOLERANCE = 1e-4  # the example's convergence and constraint tolerances
#: Moco's example fixes the final time at 1 s; the free-final-time problem bounds it here (s)
EXAMPLE_FINAL_TIME = 1.0
FINAL_TIME_BOUNDS = (0.2, 2.0)
INSTALL_HINT = "pip install opensim (squatsim[moco]; a venv of its own)"


class MocoMissing(RuntimeError):
    """opensim is not importable; the message is one line naming ``pip install opensim``."""


def _opensim():
    try:
        import opensim
    except ImportError as err:
        raise MocoMissing(f"opensim is not importable ({err}): {INSTALL_HINT}") from None
    return opensim


# -- the body as plain data (shared by both venvs) ------------------------------------------

def body_spec(body, gravity: float | None = None) -> dict:
    """A :class:`~squatsim.physics.body.BodyModel` as JSON-able data: per segment its mass (kg),
    COM and distal end ((x, z) m in the segment frame) and inertia about the COM (kg m²); the
    torque limits (N m), joint ranges (rad) and gravity (m/s², default the simulator's)."""
    if gravity is None:
        from squatsim.physics.dynamics import GRAVITY

        gravity = GRAVITY
    return {
        "mass": float(body.mass), "height": float(body.height), "gravity": float(gravity),
        "segments": [{"name": s.name, "mass": float(s.mass), "com": [float(v) for v in s.com],
                      "inertia": float(s.inertia), "end": [float(v) for v in s.end]}
                     for s in body.segments],
        "torque_limits": [float(t) for t in body.torque_limits],
        "joint_ranges": [[float(lo), float(hi)] for lo, hi in body.joint_ranges],
    }


# -- the Moco side (numpy + opensim only) -----------------------------------------------------

def build_model(spec: dict):
    """The torque-driven sagittal 3-DoF OpenSim model of ``spec`` (:func:`body_spec`).

    Ground -> MTP pin -> shank+foot -> knee pin -> thigh -> hip pin -> head, arms and trunk;
    each pin's frames are turned half a turn about y where our positive angle is OpenSim's
    negative z rotation, so the coordinates are our angles, zero upright. One CoordinateActuator
    per joint, named ``tau_JOINT``: optimal force = the torque limit, controls in [-1, 1].
    """
    osim = _opensim()
    model = osim.Model()
    model.setName("squatsim_sagittal_3dof")
    model.setGravity(osim.Vec3(0.0, -spec["gravity"], 0.0))
    parent, at = model.getGround(), osim.Vec3(0.0, 0.0, 0.0)
    for seg, joint, sign, (lo, hi), limit in zip(spec["segments"], JOINTS, Z_SIGNS,
                                                 spec["joint_ranges"], spec["torque_limits"]):
        inertia = seg["inertia"]  # planar: only the z moment acts; the others made equal
        body = osim.Body(seg["name"], seg["mass"], osim.Vec3(seg["com"][0], seg["com"][1], 0.0),
                         osim.Inertia(inertia, inertia, inertia))
        model.addBody(body)
        turn = osim.Vec3(0.0, 0.0 if sign > 0 else math.pi, 0.0)
        pin = osim.PinJoint(joint, parent, at, turn, body, osim.Vec3(0.0, 0.0, 0.0), turn)
        coord = pin.updCoordinate()
        coord.setName(joint)
        coord.setRangeMin(lo)
        coord.setRangeMax(hi)
        coord.setDefaultValue(0.0)
        model.addJoint(pin)
        actuator = osim.CoordinateActuator(joint)
        actuator.setName(f"tau_{joint}")
        actuator.setOptimalForce(limit)
        actuator.setMinControl(-1.0)
        actuator.setMaxControl(1.0)
        model.addForce(actuator)
        parent, at = body, osim.Vec3(seg["end"][0], seg["end"][1], 0.0)
    model.finalizeConnections()
    model.initSystem()
    return model


def model_check(model, poses) -> dict:
    """The model's total mass and its whole-body COM ((x, z) m, x forward) at each pose, and
    its actuators' optimal forces: to compare with our body."""
    osim = _opensim()
    state = model.initSystem()
    coms = []
    for q in poses:
        for name, value in zip(JOINTS, q):
            model.getCoordinateSet().get(name).setValue(state, float(value))
        model.realizePosition(state)
        com = model.calcMassCenterPosition(state)
        coms.append([com.get(0), com.get(1)])
    forces = [osim.CoordinateActuator.safeDownCast(model.getForceSet().get(f"tau_{j}"))
              .getOptimalForce() for j in JOINTS]
    return {"total_mass": model.getTotalMass(state), "com": coms, "optimal_forces": forces}


def solve_moco(spec: dict, start_q, final_time: float | None = None,
               intervals: int = MESH_INTERVALS) -> dict:
    """Moco's squat-to-stand on ``spec``'s body: from ``start_q`` at rest to upright at rest,
    minimising the integral of the squared controls, final time fixed at ``final_time`` s or
    (None) free in :data:`FINAL_TIME_BOUNDS`; ``intervals`` mesh intervals (Hermite-Simpson,
    Moco's default), the example's tolerances, one thread. The trajectory on Moco's grid, its
    status and its CPU seconds (``time.process_time``, this process's threads together)."""
    osim = _opensim()
    model = build_model(spec)
    study = osim.MocoStudy()
    study.setName("squatsim_squat_to_stand")
    problem = study.updProblem()
    problem.setModelAsCopy(model)
    if final_time is None:
        problem.setTimeBounds(osim.MocoInitialBounds(0.0), osim.MocoFinalBounds(*FINAL_TIME_BOUNDS))
    else:
        problem.setTimeBounds(0.0, float(final_time))
    for joint, (lo, hi), q0 in zip(JOINTS, spec["joint_ranges"], start_q):
        problem.setStateInfo(f"/jointset/{joint}/{joint}/value", [lo, hi], float(q0), 0.0)
    problem.setStateInfoPattern("/jointset/.*/speed", [], 0.0, 0.0)
    problem.addGoal(osim.MocoControlGoal("effort"))
    solver = study.initCasADiSolver()
    solver.set_num_mesh_intervals(int(intervals))
    solver.set_optim_convergence_tolerance(TOLERANCE)
    solver.set_optim_constraint_tolerance(TOLERANCE)
    solver.set_parallel(0)
    solver.set_verbosity(0)
    solver.set_optim_solver("ipopt")
    cpu, wall = time.process_time(), time.perf_counter()
    solution = study.solve()
    cpu, wall = time.process_time() - cpu, time.perf_counter() - wall
    success = bool(solution.success())
    status = str(solution.getStatus())
    if not success:
        solution.unseal()
    t = np.asarray(solution.getTimeMat()).ravel()
    q = np.column_stack([np.asarray(solution.getStateMat(f"/jointset/{j}/{j}/value")).ravel()
                         for j in JOINTS])
    qd = np.column_stack([np.asarray(solution.getStateMat(f"/jointset/{j}/{j}/speed")).ravel()
                          for j in JOINTS])
    u = np.column_stack([np.asarray(solution.getControlMat(f"/forceset/tau_{j}")).ravel()
                         for j in JOINTS])
    return {"success": success, "status": status, "objective": float(solution.getObjective()),
            "iterations": int(solution.getNumIterations()), "cpu_seconds": cpu,
            "wall_seconds": wall, "final_time": None if final_time is None else final_time,
            "final_time_bounds": list(FINAL_TIME_BOUNDS) if final_time is None else None,
            "mesh_intervals": int(intervals), "transcription": "hermite-simpson",
            "time": t.tolist(), "q": q.tolist(), "qd": qd.tolist(), "u": u.tolist()}


def worker(argv: list[str] | None = None) -> int:
    """``python moco.py SPEC.json OUT.json`` in a venv with opensim: SPEC holds ``body``
    (:func:`body_spec`), ``start_q``, ``poses`` (for :func:`model_check`) and ``cases``
    (``{"name", "final_time"}``); OUT gets the model check, each case's :func:`solve_moco` and
    the versions. Exit 2 with one line if opensim is missing."""
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 2:
        print("usage: moco.py SPEC.json OUT.json", file=sys.stderr)
        return 2
    spec = json.loads(Path(argv[0]).read_text())
    try:
        osim = _opensim()
        model = build_model(spec["body"])
        out = {"check": model_check(model, spec["poses"]), "cases": {},
               "versions": {"opensim": str(osim.__version__),
                            "opensim_build": str(osim.GetVersionAndDate()),
                            "numpy": np.__version__, "python": sys.version.split()[0]}}
        for case in spec["cases"]:
            out["cases"][case["name"]] = solve_moco(spec["body"], spec["start_q"],
                                                     case.get("final_time"),
                                                     case.get("intervals", MESH_INTERVALS))
    except MocoMissing as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    Path(argv[1]).write_text(json.dumps(out))
    return 0


# -- metrics of either side ----------------------------------------------------------------

def trajectory_metrics(time_s, qd, u, limits, mass: float) -> dict:
    """Duration, peak |torque| per joint (N m, N m/kg, fraction of its limit), peak |joint
    speed| (rad/s) and the integral of the squared normalised torques (s; summed over joints).

    ``time_s`` (N,), ``qd`` (N, 3) rad/s, ``u`` normalised torques: (N, 3) samples at the times
    (integrated by the trapezoid rule: Moco's grid) or (N-1, 3) held over each interval
    (integrated exactly: our solver's torque held for each step).
    """
    t = np.asarray(time_s, dtype=float)
    qd, u = np.asarray(qd, dtype=float), np.asarray(u, dtype=float)
    limits = np.asarray(limits, dtype=float)
    if qd.shape != (len(t), 3) or u.shape not in ((len(t), 3), (len(t) - 1, 3)):
        raise ValueError(f"metrics: want time (N,), qd (N, 3), u (N or N-1, 3); got "
                         f"{t.shape}, {qd.shape}, {u.shape}")
    sq = (u ** 2).sum(axis=1)
    dt = np.diff(t)
    effort = float((sq * dt).sum() if len(u) == len(t) - 1
                   else (0.5 * (sq[1:] + sq[:-1]) * dt).sum())
    peak_u = np.abs(u).max(axis=0)
    peak_torque = peak_u * limits
    return {
        "duration": float(t[-1] - t[0]),
        "effort_integral": effort,
        "joints": {j: {"peak_torque_nm": float(peak_torque[i]),
                       "peak_torque_nm_per_kg": float(peak_torque[i] / mass),
                       "peak_fraction_of_limit": float(peak_u[i]),
                       "peak_speed_rad_s": float(np.abs(qd[:, i]).max())}
                   for i, j in enumerate(JOINTS)},
    }


def final_state(body, q_end, qd_end) -> dict:
    """The end of a rise in our body's terms: joint angles and speeds, the COM height as a
    fraction of standing and the COM speed (m/s, the success test's)."""
    from squatsim.physics.model import com_position, standing_com_height

    q_end, qd_end = np.asarray(q_end, dtype=float), np.asarray(qd_end, dtype=float)
    h = 1e-6
    jac = np.column_stack([(com_position(body, q_end + h * e) - com_position(body, q_end - h * e))
                           / (2 * h) for e in np.eye(3)])
    return {"q": q_end.tolist(), "qd": qd_end.tolist(),
            "com_height_fraction": float(com_position(body, q_end)[1] / standing_com_height(body)),
            "com_speed": float(np.linalg.norm(jac @ qd_end))}


def implied_torques(body, time_s, q, qd) -> np.ndarray:
    """The normalised torques our equations of motion (:func:`~squatsim.physics.dynamics.
    chain_terms`, no push) need for a trajectory, its accelerations by finite differences of
    ``qd``: a check that Moco's model moves as ours does (N, 3)."""
    from squatsim.physics.dynamics import chain_terms

    t, q, qd = (np.asarray(a, dtype=float) for a in (time_s, q, qd))
    qdd = np.gradient(qd, t, axis=0)
    terms = chain_terms(body, list(q.T), list(qd.T), 0.0)
    mass = np.array([[np.broadcast_to(m, len(t)) for m in row] for row in terms.mass_matrix])
    bias = np.array([np.broadcast_to(b, len(t)) for b in terms.bias])
    tau = np.einsum("ijn,nj->ni", mass, qdd) - bias.T
    return tau / np.asarray(body.torque_limits)


# -- our side (the project's venv) ---------------------------------------------------------

#: how many foot lengths the "pinned" foot of :func:`solve_ours` has: the centre of pressure
#: never nears its edges, so the foot takes any moment, as Moco's weld does
PINNED_FOOT = 100.0


def solve_ours(body=None, *, omega: float = 1.0, push_gain: float = 0.0,
               support: str = "foot", initial_steps: int = 90, task_changes: dict | None = None):
    """Our reference solver's optimum at ``omega`` with the push's gain ``push_gain``
    (well-posed task; ``task_changes`` replaces :class:`~squatsim.physics.task.TaskConfig`
    fields), searched from ``initial_steps``: ``(solution, cpu seconds)``
    (``time.process_time``).

    ``support`` "foot" is the well-posed task's foot on the floor (the centre of pressure
    inside the foot with the solver's margin, a minimum load); "pinned" is the foot of Moco's
    weld: the same solver on a foot :data:`PINNED_FOOT` times as long, no margin, no minimum
    load (the segments, masses and inertias unchanged; at omega 1 the foot length enters no
    cost): the same solver and support code as the "foot" case, only with limits that never
    bind.
    """
    from dataclasses import replace

    from squatsim.optimal.nlp import OptimalSolver
    from squatsim.optimal.options import task_and_config
    from squatsim.physics.body import REFERENCE_BODY
    from squatsim.physics.task import TaskConfig

    if support not in ("foot", "pinned"):
        raise ValueError(f"support must be 'foot' or 'pinned', got {support!r}")
    body = REFERENCE_BODY if body is None else body
    task_kwargs, config = task_and_config("well-posed", body=body)
    config = replace(config, perturbation_gain=push_gain, initial_steps=initial_steps)
    if support == "pinned":
        body = replace(body, foot_length=PINNED_FOOT * body.foot_length)
        config = replace(config, support_margin=0.0, min_load=0.0, friction=None)
    task = TaskConfig(omega=omega, **{**task_kwargs, **(task_changes or {})})
    cpu = time.process_time()
    sol = OptimalSolver(body, task, config).solve(omega)
    return sol, time.process_time() - cpu


def ours_trajectory(sol) -> dict:
    """Our solution at the simulator's 2 ms substeps: time, q, qd (semi-implicit Euler's
    differences) and the torque held over each substep; for a solution read from a file
    (which keeps no substeps) at its 20 ms control steps instead (``"resolution"`` says which:
    peaks between control steps are missed)."""
    from squatsim.optimal.nlp import CONTROL_DT, FRAME_SKIP
    from squatsim.physics.model import TIMESTEP

    if len(sol.raw) == 0:
        return {"time": np.arange(sol.steps + 1) * CONTROL_DT, "q": np.asarray(sol.q),
                "qd": np.asarray(sol.qd), "u": np.asarray(sol.action),
                "resolution": "control steps"}
    n_sub = sol.steps * FRAME_SKIP
    qs = sol.raw[:3 * (n_sub + 1)].reshape(n_sub + 1, 3)
    qds = np.vstack([sol.qd[:1], np.diff(qs, axis=0) / TIMESTEP])
    return {"time": np.arange(n_sub + 1) * TIMESTEP, "q": qs, "qd": qds,
            "u": np.repeat(sol.action, FRAME_SKIP, axis=0), "resolution": "substeps"}


if __name__ == "__main__":
    raise SystemExit(worker())

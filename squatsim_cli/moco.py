"""``squatsim optimal moco``: our squat-to-stand optimum against OpenSim Moco's on the same body
(issue 29, section 6). The two sides live in :mod:`squatsim.studies.moco`; opensim runs in a
Python of its own (``--moco-python``), never in the project's venv."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
from collections.abc import Sequence
from pathlib import Path

from squatsim_cli import options

MOCO = """\
Our optimum against OpenSim Moco's squat-to-stand on the same body (issue 29).

Moco's exampleSquatToStand (run by --moco-python, a Python with opensim: pip install opensim) is
solved on our body: foot welded (the MTP pinned), torque limits as the actuators' optimal
forces, from our squat at rest to upright at rest, the integral of squared controls, 25 mesh
intervals; once with the final time free and once fixed at the example's 1 s. Our solver solves
the well-posed task at --omega with the push's gain --perturbation-gain, cold from
--initial-steps and again from the step count it found, then each --variants what-if from
there: pinned (a foot 100 times as long, no margin, no minimum load: the foot-support limits
never bind, as with a weld),
charge-last (the last step pays its effort), success-N (the success test must pass N steps in a
row), no-height (no height term), moco-like (all four). Writes OUT/comparison.json (both sides'
metrics, settings, CPU times, versions) and prints a table. Takes about ten minutes on one core.
With --noisy-reference DIR (squatsim optimal stochastic's OUT at the same push gain), the noisy
body's reference at --omega is a row too: its nominal rise, as solved there.
Example: squatsim optimal moco --moco-python /work/moco-venv/bin/python --out
         results/moco-comparison
"""

VARIANTS = ("pinned", "charge-last", "success", "no-height", "moco-like")


def _variants(text: str) -> tuple[str, ...]:
    import argparse

    if text == "none":
        return ()
    if text == "all":
        return VARIANTS
    names = tuple(v.strip() for v in text.split(","))
    bad = [v for v in names if v not in VARIANTS]
    if bad:
        raise argparse.ArgumentTypeError(f"unknown variant {bad[0]!r}; choose from "
                                         f"{', '.join(VARIANTS)}, all or none")
    return names


def _opensim_version(python: str) -> str | None:
    """opensim's version as ``python`` imports it, or None if it cannot."""
    try:
        p = subprocess.run([python, "-I", "-c", "import opensim; print(opensim.__version__)"],
                           capture_output=True, text=True, timeout=300)
    except (OSError, subprocess.TimeoutExpired):
        return None
    return p.stdout.strip() if p.returncode == 0 else None


def moco(argv: Sequence[str] | None = None, prog: str | None = None) -> int:
    """``squatsim optimal moco`` (``scripts/optimal_moco.py``)."""
    parser = options.parser(prog, MOCO)
    parser.add_argument("--moco-python", default=os.environ.get("SQUATSIM_MOCO_PYTHON",
                                                                sys.executable),
                        help="a Python that imports opensim (default $SQUATSIM_MOCO_PYTHON, "
                             "else this one)")
    parser.add_argument("--omega", type=float, default=1.0, help="our task's omega (default 1)")
    parser.add_argument("--perturbation-gain", type=float, default=0.0,
                        help="our push's gain (default 0: no push, as Moco's)")
    parser.add_argument("--initial-steps", type=int, default=90,
                        help="our cold solve's first step count (default 90, OptimalConfig's)")
    parser.add_argument("--variants", type=_variants, default=VARIANTS,
                        help="comma list of our what-ifs, all (default) or none: "
                             + ", ".join(VARIANTS))
    parser.add_argument("--success-steps", type=int, default=5,
                        help="steps in a row of the success what-if (default 5: 0.1 s)")
    parser.add_argument("--noisy-reference", type=Path, default=None, metavar="DIR",
                        help="a noisy reference set (squatsim optimal stochastic's OUT, solved "
                             "at the same --perturbation-gain): its nominal rise at --omega as "
                             "a row too")
    options.add_out(parser, required=True)
    args = parser.parse_args(argv)
    if not 0.0 <= args.omega <= 1.0:
        parser.error(f"--omega: must be in [0, 1], got {args.omega}")
    if not 2 <= args.success_steps <= 100:
        parser.error(f"--success-steps: must be in [2, 100], got {args.success_steps}")
    if not 10 <= args.initial_steps <= 399:
        parser.error(f"--initial-steps: must be in [10, 399], got {args.initial_steps}")
    if args.noisy_reference is not None:
        from comtraj import omega_folder

        manifest = args.noisy_reference / "manifest.json"
        noisy = args.noisy_reference / omega_folder(args.omega)
        if not manifest.is_file() or not (noisy / "record.json").is_file():
            print(f"{parser.prog}: error: {noisy / 'record.json'}: no noisy reference at omega "
                  f"{args.omega:g} here", file=sys.stderr)
            return 2
        gain = json.loads(manifest.read_text())["optimal"]["perturbation_gain"]
        if gain != args.perturbation_gain:
            print(f"{parser.prog}: error: {manifest}: field 'optimal.perturbation_gain' is "
                  f"{gain}, not --perturbation-gain {args.perturbation_gain}", file=sys.stderr)
            return 2
    version = _opensim_version(args.moco_python)
    if version is None:
        print(f"{parser.prog}: error: opensim is not importable by {args.moco_python}: pip "
              f"install opensim in a venv of its own and pass its python as --moco-python",
              file=sys.stderr)
        return 2

    import numpy as np

    from plumbing.files import atomic_file
    from squatsim.optimal.nlp import CONTROL_DT, start_state
    from squatsim.physics.body import REFERENCE_BODY as body
    from squatsim.studies import moco as study

    x0 = start_state(body)
    args.out.mkdir(parents=True, exist_ok=True)
    # -- Moco, in its own Python
    spec = {"body": study.body_spec(body), "start_q": x0[:3].tolist(),
            "poses": [x0[:3].tolist(), [0.3, 0.5, -0.2]],
            "cases": [{"name": "moco free time", "final_time": None},
                      {"name": "moco 1 s (example)", "final_time": study.EXAMPLE_FINAL_TIME}]}
    with tempfile.TemporaryDirectory() as tmp:
        spec_file, out_file = Path(tmp) / "spec.json", Path(tmp) / "moco.json"
        spec_file.write_text(json.dumps(spec))
        print(f"Moco (opensim {version}) in {args.moco_python} ...", flush=True)
        with open(args.out / "moco-log.txt", "w") as log:
            p = subprocess.run([args.moco_python, "-I", study.__file__, str(spec_file),
                                str(out_file)], stdout=log, stderr=subprocess.STDOUT,
                               env={**os.environ, "OMP_NUM_THREADS": "1"}, cwd=tmp)
        if p.returncode != 0:
            print(f"{parser.prog}: error: the Moco side failed (exit {p.returncode}); see "
                  f"{args.out / 'moco-log.txt'}", file=sys.stderr)
            return 1
        moco_out = json.loads(out_file.read_text())

    mass, limits = body.mass, body.torque_limits
    rows = {}
    for name, case in moco_out["cases"].items():
        t, q, qd, u = (np.array(case[k]) for k in ("time", "q", "qd", "u"))
        implied = study.implied_torques(body, t, q, qd)
        rows[name] = {
            "solver": "moco", **study.trajectory_metrics(t, qd, u, limits, mass),
            "final": study.final_state(body, q[-1], qd[-1]),
            "cpu_seconds": case["cpu_seconds"], "wall_seconds": case["wall_seconds"],
            "iterations": case["iterations"], "status": case["status"],
            "success": case["success"], "objective": case["objective"],
            "settings": {k: case[k] for k in ("final_time", "final_time_bounds",
                                              "mesh_intervals", "transcription")},
            # our equations of motion on Moco's trajectory: the torque they need, against
            # Moco's (inner points: the finite differences are one-sided at the ends)
            "dynamics_check_rms": float(np.sqrt(np.mean((implied - u)[1:-1] ** 2))),
            "trajectory": {k: case[k] for k in ("time", "q", "qd", "u")}}

    # -- ours, in this Python
    def our_row(sol, cpu: float, settings: dict, **extra) -> dict:
        """The metrics, end state and record of one of our solutions."""
        traj = study.ours_trajectory(sol)
        return {
            "solver": "ours", **study.trajectory_metrics(traj["time"], traj["qd"], traj["u"],
                                                         limits, mass),
            "final": study.final_state(body, sol.q[-1], sol.qd[-1]),
            "cpu_seconds": cpu, "steps": sol.steps, **extra,
            "status": sol.status, "success": bool(sol.converged),
            "objective": -sol.predicted_return,
            "settings": {"omega": args.omega, "push_gain": args.perturbation_gain, **settings,
                         "resolution": traj["resolution"]},
            "trajectory": {"time": sol.time.tolist(), "q": sol.q.tolist(),
                           "qd": sol.qd.tolist(), "u": sol.action.tolist()}}

    def ours(name: str, initial_steps: int, support: str = "foot",
             changes: dict | None = None) -> int:
        print(f"ours: {name} ...", flush=True)
        sol, cpu = study.solve_ours(body, omega=args.omega, push_gain=args.perturbation_gain,
                                    support=support, initial_steps=initial_steps,
                                    task_changes=changes)
        rows[name] = our_row(
            sol, cpu, {"support": support,
                       "foot_length_factor": study.PINNED_FOOT if support == "pinned" else 1.0,
                       "task_changes": changes or {}},
            initial_steps=initial_steps,
            # the last step's effort, which the thesis's task leaves free
            last_step_effort=float((sol.action[-1] ** 2).sum() * CONTROL_DT))
        return sol.steps

    if args.noisy_reference is not None:
        from squatsim.optimal.nlp import load_solution

        rows["ours noisy reference"] = our_row(
            load_solution(noisy / "nominal.npz"),
            json.loads((noisy / "record.json").read_text())["solve_cpu_seconds"],
            {"noisy_reference": str(args.noisy_reference)})
    found = ours("ours cold", args.initial_steps)
    ours("ours warm", found)
    success_name = f"success-{args.success_steps}"
    what_ifs = {
        "pinned": ("pinned", None),
        "charge-last": ("foot", {"charge_last_step": True}),
        "success": ("foot", {"success_steps": args.success_steps}),
        "no-height": ("foot", {"height_weight": 0.0}),
        "moco-like": ("pinned", {"charge_last_step": True, "success_steps": args.success_steps,
                                 "height_weight": 0.0}),
    }
    for variant in args.variants:
        support, changes = what_ifs[variant]
        ours(f"ours {success_name if variant == 'success' else variant}", found, support,
             changes)

    import casadi

    record = {
        "body": {"height": body.height, "mass": mass, "torque_limits": list(limits),
                 "joint_ranges": [list(r) for r in body.joint_ranges]},
        "start_q": x0[:3].tolist(),
        "model_check": moco_out["check"],
        "versions": {**moco_out["versions"], "casadi": casadi.__version__,
                     "our_numpy": np.__version__},
        "rows": rows,
    }
    with atomic_file(args.out / "comparison.json") as fh:
        json.dump(record, fh, indent=1)
    print(table(rows))
    print(f"wrote {args.out / 'comparison.json'}")
    return 0


def table(rows: dict) -> str:
    """One line per case: duration, peak torque (N m/kg and % of its limit) and speed per
    joint, the integral of squared normalised torque, CPU seconds."""
    head = (f"{'case':<24}{'T s':>6}  {'peak torque N m/kg (% limit) mtp/knee/hip':<44}"
            f"{'peak speed rad/s':<18}{'int u^2':>8}{'end knee':>9}{'end COM':>8}{'CPU s':>8}")
    lines = [head]
    for name, r in rows.items():
        j = r["joints"]
        torque = " ".join(f"{j[n]['peak_torque_nm_per_kg']:.1f}"
                          f"({100 * j[n]['peak_fraction_of_limit']:3.0f})"
                          for n in ("mtp", "knee", "hip"))
        speed = "/".join(f"{j[n]['peak_speed_rad_s']:.1f}" for n in ("mtp", "knee", "hip"))
        lines.append(f"{name:<24}{r['duration']:>6.2f}  {torque:<44}{speed:<18}"
                     f"{r['effort_integral']:>8.3f}{abs(r['final']['qd'][1]):>9.1f}"
                     f"{r['final']['com_speed']:>8.3f}{r['cpu_seconds']:>8.1f}")
    return "\n".join(lines)

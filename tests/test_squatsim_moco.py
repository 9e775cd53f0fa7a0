"""The Moco comparison (issue 29, section 6): its metrics on trajectories whose peaks are known,
our dynamics on known poses, the worker file's imports, the one-line error without opensim,
and (only where opensim is importable) the OpenSim model of our body."""

from __future__ import annotations

import ast
import importlib.util
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from squatsim.optimal.nlp import start_state
from squatsim.physics.body import REFERENCE_BODY
from squatsim.physics.model import com_position
from squatsim.studies import moco
from squatsim_cli import main

HAS_OPENSIM = importlib.util.find_spec("opensim") is not None


def test_metrics_of_a_known_trajectory():
    t = np.linspace(0.0, 2.0, 2001)
    qd = np.column_stack([np.sin(np.pi * t), -3.0 * np.sin(np.pi * t / 2), 0.5 * t])
    u = np.column_stack([np.full_like(t, 0.5), -0.25 * np.ones_like(t), np.zeros_like(t)])
    u[1000, 2] = 0.8  # a one-sample peak on the hip
    m = moco.trajectory_metrics(t, qd, u, (400.0, 500.0, 500.0), 80.0)
    assert m["duration"] == pytest.approx(2.0)
    j = m["joints"]
    assert j["mtp"]["peak_torque_nm"] == pytest.approx(200.0)
    assert j["mtp"]["peak_torque_nm_per_kg"] == pytest.approx(2.5)
    assert j["knee"]["peak_fraction_of_limit"] == pytest.approx(0.25)
    assert j["hip"]["peak_torque_nm"] == pytest.approx(400.0)
    assert [j[n]["peak_speed_rad_s"] for n in moco.JOINTS] == pytest.approx([1.0, 3.0, 1.0],
                                                                            abs=1e-5)
    # trapezoid: (0.25 + 0.0625) * 2 s, plus the hip's one-sample triangle 0.64 * 1 ms
    assert m["effort_integral"] == pytest.approx(0.625 + 0.64e-3)


def test_metrics_of_torques_held_over_each_interval():
    t = np.array([0.0, 0.1, 0.3])
    u = np.array([[1.0, 0.0, 0.0], [0.0, 0.5, -0.5]])  # held over 0.1 s, then 0.2 s
    m = moco.trajectory_metrics(t, np.zeros((3, 3)), u, (1.0, 2.0, 4.0), 1.0)
    assert m["effort_integral"] == pytest.approx(0.1 + 0.2 * 0.5)
    assert m["joints"]["hip"]["peak_torque_nm"] == pytest.approx(2.0)
    with pytest.raises(ValueError, match="metrics: want"):
        moco.trajectory_metrics(t, np.zeros((3, 3)), np.zeros((1, 3)), (1, 1, 1), 1.0)


def test_our_dynamics_on_known_poses():
    x0 = start_state(REFERENCE_BODY)
    q = np.tile(x0[:3], (5, 1))
    tau = moco.implied_torques(REFERENCE_BODY, np.linspace(0, 0.4, 5), q, np.zeros((5, 3)))
    # the start has the COM over the MTP: at rest the MTP needs no torque, knee and hip do
    assert np.abs(tau[:, 0]).max() < 1e-9 and (np.abs(tau[:, 1:]) > 0.05).all()
    upright = moco.final_state(REFERENCE_BODY, np.zeros(3), np.zeros(3))
    assert upright["com_height_fraction"] == pytest.approx(1.0)
    assert upright["com_speed"] == pytest.approx(0.0)
    moving = moco.final_state(REFERENCE_BODY, x0[:3], [1.0, 0.0, 0.0])  # about the MTP only
    com = com_position(REFERENCE_BODY, x0[:3])
    assert moving["com_speed"] == pytest.approx(np.hypot(*com), rel=1e-5)  # |omega x r|


def test_body_spec_is_plain_data_of_our_body():
    spec = json.loads(json.dumps(moco.body_spec(REFERENCE_BODY)))
    assert sum(s["mass"] for s in spec["segments"]) == pytest.approx(REFERENCE_BODY.mass,
                                                                     rel=1e-3)
    assert spec["torque_limits"] == list(REFERENCE_BODY.torque_limits)
    assert spec["gravity"] == pytest.approx(9.81)


def test_the_worker_file_imports_nothing_of_the_project_at_its_top():
    """opensim's venv runs the file as a script, without squatsim's dependencies."""
    tree = ast.parse(Path(moco.__file__).read_text())
    top = set()
    for node in tree.body:
        if isinstance(node, ast.Import):
            top |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            top.add((node.module or "").split(".")[0])
    assert top <= {"__future__", "json", "math", "sys", "time", "pathlib", "numpy"}, top


@pytest.mark.skipif(HAS_OPENSIM, reason="opensim is importable here")
def test_the_worker_without_opensim_is_one_line_and_exit_2(tmp_path):
    spec = tmp_path / "spec.json"
    spec.write_text(json.dumps({"body": moco.body_spec(REFERENCE_BODY), "start_q": [0, 0, 0],
                                "poses": [], "cases": []}))
    p = subprocess.run([sys.executable, "-I", moco.__file__, str(spec), str(tmp_path / "o")],
                       capture_output=True, text=True, timeout=60)
    lines = p.stderr.strip().splitlines()
    assert p.returncode == 2 and len(lines) == 1 and "pip install opensim" in lines[0], p.stderr
    with pytest.raises(moco.MocoMissing, match="pip install opensim"):
        moco.build_model(moco.body_spec(REFERENCE_BODY))


def test_the_command_without_opensim_is_one_line_and_exit_2(tmp_path, capsys):
    fake = tmp_path / "python-without-opensim"
    fake.write_text("#!/bin/sh\nexit 1\n")
    fake.chmod(0o755)
    for python in (str(fake), str(tmp_path / "no-such-python")):
        out = tmp_path / "out"
        assert main(["optimal", "moco", "--moco-python", python, "--out", str(out)]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("squatsim optimal moco: error: opensim is "
                                                   "not importable"), err
        assert "pip install opensim" in err[0] and not out.exists()


def test_bad_variants_are_named(tmp_path, capsys):
    with pytest.raises(SystemExit) as exit_:
        main(["optimal", "moco", "--variants", "pinned,fast", "--out", str(tmp_path / "o")])
    assert exit_.value.code == 2
    assert "unknown variant 'fast'" in capsys.readouterr().err


def test_the_opensim_model_is_our_body():
    pytest.importorskip("opensim")
    spec = moco.body_spec(REFERENCE_BODY)
    model = moco.build_model(spec)
    x0 = start_state(REFERENCE_BODY)
    check = moco.model_check(model, [x0[:3], [0.3, 0.5, -0.2]])
    assert check["total_mass"] == pytest.approx(sum(s.mass for s in REFERENCE_BODY.segments))
    assert check["optimal_forces"] == pytest.approx(list(REFERENCE_BODY.torque_limits))
    for q, com in zip([x0[:3], [0.3, 0.5, -0.2]], check["com"]):
        assert com == pytest.approx(com_position(REFERENCE_BODY, np.array(q)), abs=1e-9)


def test_a_noisy_reference_of_another_push_gain_is_refused_before_moco_runs(tmp_path, capsys):
    """--noisy-reference: the folder must hold the omega, at the same push gain (the default
    grid is at 30, the comparison at 0), or one line names the file and field."""
    grid = Path(__file__).resolve().parents[1] / "results" / "optimal-stochastic-grid"
    out = tmp_path / "out"
    assert main(["optimal", "moco", "--noisy-reference", str(grid), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "field 'optimal.perturbation_gain' is 30.0" in err[0]
    assert main(["optimal", "moco", "--noisy-reference", str(tmp_path), "--out", str(out)]) == 2
    assert "no noisy reference at omega 1" in capsys.readouterr().err
    assert not out.exists()


def test_a_solution_read_from_a_file_is_measured_at_its_control_steps():
    from squatsim.optimal.nlp import load_solution

    sol = load_solution(Path(__file__).resolve().parents[1] / "data" / "templates-optimal-v1"
                        / "solutions" / "omega_1.00_trial_001.npz")
    traj = moco.ours_trajectory(sol)  # the file keeps no substeps
    assert traj["resolution"] == "control steps"
    assert len(traj["time"]) == sol.steps + 1 and traj["u"].shape == (sol.steps, 3)
    m = moco.trajectory_metrics(traj["time"], traj["qd"], traj["u"],
                                REFERENCE_BODY.torque_limits, REFERENCE_BODY.mass)
    assert m["duration"] == pytest.approx(sol.duration)
    assert m["joints"]["knee"]["peak_speed_rad_s"] == pytest.approx(np.abs(sol.qd[:, 1]).max())

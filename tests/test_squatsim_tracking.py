"""The time-varying LQR that tracks an optimal rise: it repeats the optimum on its own path, its
feedback is what stands up from noisy starts, and torque noise is what it measures."""

import json
from pathlib import Path

import numpy as np
import pytest

from squatsim.optimal.nlp import OptimalConfig, load_solution
from squatsim.optimal.tracking import (
    TrackingController,
    noisy_rises,
    tracking_controller,
)
from squatsim.physics.task import recorded_task
from squatsim_cli.optimal import robustness as robustness_cli

TEMPLATES = Path(__file__).resolve().parents[1] / "data" / "templates-optimal-v1"


@pytest.fixture(scope="module")
def rise():
    """The committed optimum at omega 0.5 (trial 1: the noise-free squat) and its settings."""
    config = json.loads((TEMPLATES / "manifest.json").read_text())["config"]
    solution = load_solution(TEMPLATES / "solutions" / "omega_0.50_trial_001.npz")
    task = recorded_task({**config["task"], "omega": 0.5})
    return solution, task, OptimalConfig(**config["optimal"])


@pytest.fixture(scope="module")
def controller(rise):
    solution, task, solver = rise
    return tracking_controller(solution, task=task, config=solver)


def test_on_the_optimal_path_the_tracker_earns_the_optimum(rise, controller):
    solution, task, solver = rise
    row = noisy_rises(controller, 0.5, 0.0, 0.0, 2, seed=0, task=task, config=solver)
    assert row["success_rate"] == 1.0
    assert row["mean_return_of_successes"] == pytest.approx(solution.predicted_return, abs=0.02)


def test_its_feedback_is_what_stands_up_from_noisy_starts(rise, controller):
    """The same torques without feedback (zero gains) fall from the env's start noise."""
    solution, task, solver = rise
    tracked = noisy_rises(controller, 0.5, 0.0, 0.01, 16, seed=3, task=task, config=solver)
    open_loop = TrackingController(controller.reference, controller.action,
                                   np.zeros_like(controller.gains))
    untracked = noisy_rises(open_loop, 0.5, 0.0, 0.01, 16, seed=3, task=task, config=solver)
    assert tracked["success_rate"] >= 0.9
    assert untracked["success_rate"] <= 0.25


def test_torque_noise_of_a_tenth_of_the_limits_fells_every_rise(rise, controller):
    _, task, solver = rise
    row = noisy_rises(controller, 0.5, 0.1, 0.01, 8, seed=0, task=task, config=solver)
    assert row["success_rate"] == 0.0
    assert row["failures_at_the_end"] + row["failures_before"] == 8
    assert sum(row["reasons"].values()) == 8


def test_a_controller_of_mismatched_shapes_is_refused(controller):
    with pytest.raises(ValueError, match="do not describe one rise"):
        TrackingController(controller.reference[:-2], controller.action, controller.gains)


def test_the_command_writes_a_row_per_omega_and_noise(tmp_path, capsys):
    out = tmp_path / "robustness.json"
    code = robustness_cli(["--templates", str(TEMPLATES), "--omegas", "1.0",
                           "--torque-noise", "0,0.1", "--episodes", "3", "--out", str(out)])
    assert code == 0
    rows = json.loads(out.read_text())["rows"]
    assert [(r["omega"], r["torque_noise"]) for r in rows] == [(1.0, 0.0), (1.0, 0.1)]
    assert rows[0]["success_rate"] == 1.0 and rows[1]["success_rate"] == 0.0
    assert "| 1.0 |" in capsys.readouterr().out


def test_the_command_names_a_folder_that_is_not_a_template_set(tmp_path, capsys):
    code = robustness_cli(["--templates", str(tmp_path), "--out", str(tmp_path / "r.json")])
    assert code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "manifest.json" in err

"""Templates and demo subjects in the noisy task: noisy executions of the reference grid's
controllers, stored only where they stand up, seeded so that a re-run repeats them; and the
shipped set is big enough for the misspecification test to flag at 0.01."""

import csv
import json
import shutil
from pathlib import Path

import numpy as np
import pytest

import squatsim.optimal.stochastic as stochastic_module
import squatsim.studies.subjects as subjects
from comtraj import SimulationBank, load_dataset, read_csv
from irl.misspecification import MisspecificationTest
from squatsim.optimal.noisy_reference import ReferenceGrid
from squatsim.optimal.noisy_templates import write_noisy_templates
from squatsim.optimal.stochastic import StochasticConfig, StochasticSolution
from squatsim.optimal.tracking import closed_loop_rollouts
from squatsim.physics.body import REFERENCE_BODY
from squatsim.physics.task import TaskConfig
from squatsim.seeds import derived_seed

ROOT = Path(__file__).resolve().parents[1]
GRID = ROOT / "results" / "optimal-stochastic-grid"
SHIPPED = ROOT / "data" / "templates-optimal"


@pytest.fixture
def grid(tmp_path) -> Path:
    """The committed reference grid cut to omegas 0.5 and 1."""
    out = tmp_path / "grid"
    out.mkdir()
    shutil.copy(GRID / "manifest.json", out)
    for name in ("omega_0.50", "omega_1.00"):
        shutil.copytree(GRID / name, out / name)
    return out


def test_stochastic_config_survives_its_record():
    config = StochasticConfig(kappa=2.0, iterations=1, limits=("support", "finish"))
    assert StochasticConfig.from_record(config.record()) == config
    old = {k: v for k, v in config.record().items() if k != "limits"}  # made before limits
    assert StochasticConfig.from_record(old).limits == stochastic_module.LIMITS


def test_a_grid_opens_with_the_settings_it_was_solved_for(grid):
    opened = ReferenceGrid.open(grid)
    manifest = json.loads((grid / "manifest.json").read_text())
    assert opened.omegas == [0.5, 1.0]
    assert opened.stochastic.record() == {**manifest["stochastic"],
                                          "limits": list(stochastic_module.LIMITS)}
    assert opened.body.segments == REFERENCE_BODY.segments
    assert opened.task == manifest["task"]


def test_templates_are_the_grid_controllers_noisy_rises_that_stood(grid, tmp_path):
    out = tmp_path / "templates"
    lines: list[str] = []
    write_noisy_templates(out, grid, trials=3, log=lines.append)
    ds = load_dataset(out)
    assert sorted({u.omega for u in ds.units}) == [0.5, 1.0] and len(ds.units) == 6
    opened = ReferenceGrid.open(grid)
    s = opened.stochastic
    for index, omega in enumerate(opened.omegas):  # the same draws, replayed here
        first = derived_seed("noisy_template", 0, omega=omega)
        runs = closed_loop_rollouts(opened.controller(index), omega, s.start_noise, 9, first,
                                    body=opened.body,
                                    task=TaskConfig(**{**opened.task, "omega": omega}),
                                    config=opened.config, motor_noise=s.motor_noise)
        stood = np.flatnonzero(runs.success)[:3]
        units = sorted((u for u in ds.units if u.omega == omega), key=lambda u: u.trial)
        for unit, i in zip(units, stood, strict=True):
            episode = unit.episodes()[0]
            assert episode.success and episode.seed == first + i
            np.testing.assert_allclose(episode.com_x, runs.com[i, :runs.end_step[i] + 1, 0])
        paths = [u.episodes()[0].com_x for u in units]
        assert len({round(float(p.max()), 9) for p in paths}) == 3  # each its own noise draw
    config = ds.manifest["config"]
    assert config["solver"]["env_kwargs"]["motor_noise_signal"] == s.motor_noise.signal
    assert config["stochastic"] == s.record()
    assert lines == [f"omega {w:.2f}: 3 rises stood up of 3 drawn" for w in (0.5, 1.0)]
    before = (out / "manifest.json").read_text()
    lines.clear()
    write_noisy_templates(out, grid, trials=3, log=lines.append)  # resumes: nothing to do
    assert lines == [] and (out / "manifest.json").read_text() == before
    with pytest.raises(ValueError, match="manifest.json.*trials"):
        write_noisy_templates(out, grid, trials=4)


def test_a_reference_that_cannot_stand_is_refused_by_name(grid, tmp_path):
    manifest = json.loads((grid / "manifest.json").read_text())
    manifest["stochastic"]["motor_noise"] = {"signal": 0.5, "floor": 0.2, "lowpass": 0.04}
    (grid / "manifest.json").write_text(json.dumps(manifest))
    with pytest.raises(ValueError, match=r"omega 0.5: only \d+ of 6 noisy rises stood up"):
        write_noisy_templates(tmp_path / "t", grid, trials=2)


def test_the_shipped_templates_can_flag_at_the_alpha_they_state():
    ds = load_dataset(SHIPPED)
    assert ds.manifest["config"]["solver_kind"] == "noisy-reference"
    assert len(ds.units) == 220 and all(u.episodes()[0].success for u in ds.units)
    bank = SimulationBank.from_dataset(ds, level="trial")
    test = MisspecificationTest().fit(bank)
    assert test.min_p < 0.01
    # a straight vertical rise, no lean at all, is unlike every template: flagged
    assert test.test(np.zeros((1, bank.n_points))).flagged.all()
    # a template's own rise is not
    assert not test.test(bank.X[:1]).flagged.any()


def test_noisy_subjects_are_noisy_executions_of_their_own_reference(grid, tmp_path,
                                                                     monkeypatch):
    opened = ReferenceGrid.open(grid)
    solved = []

    def solve(omega, *, body, task, config, stochastic):  # the grid's omega 0.5, not re-solved
        solved.append((omega, body.height, body.mass, stochastic))
        return StochasticSolution(opened.nominals[0], opened.controller(0),
                                  opened.backoffs[0])

    monkeypatch.setattr(stochastic_module, "solve_stochastic", solve)
    who = (subjects.DemoSubject("subject09", 0.5, 1.75, 75.0, "male"),)
    out = tmp_path / "subjects"
    summary = subjects.simulate_noisy_subjects(out, grid, who, trials=2, max_attempts=4,
                                               noise_mm=0.0, log=None)
    assert solved == [(0.5, 1.75, 75.0, opened.stochastic)]
    assert summary[0]["trials"] == 2
    s = opened.stochastic
    runs = closed_loop_rollouts(opened.controller(0), 0.5, s.start_noise, 4,
                                derived_seed("subject", 0, 0, 0), body=opened.body,
                                task=TaskConfig(**{**opened.task, "omega": 0.5}),
                                config=opened.config, motor_noise=s.motor_noise)
    stood = np.flatnonzero(runs.success)[:2]
    recorded = read_csv(out / "subject09.csv")
    for trial, i in zip(recorded, stood, strict=True):  # at 100 Hz: every other sample is
        steps = int(runs.end_step[i])                    # the rollout's, at its 50 Hz steps
        np.testing.assert_allclose(trial.time[::2], np.arange(steps + 1) * 0.02, atol=1e-9)
        np.testing.assert_allclose(trial.com_x[::2], runs.com[i, :steps + 1, 0], atol=1e-9)
    config = json.loads((out / "config.json").read_text())
    assert config["player"]["solver"] == "noisy reference"
    assert config["player"]["stochastic"] == s.record()
    with open(out / "truth.csv") as f:
        assert next(csv.DictReader(f))["omega"] == "0.5"


def test_the_commands_make_the_noisy_sets_and_refuse_what_does_not_apply(grid, tmp_path,
                                                                         capsys):
    from squatsim_cli import main

    out = tmp_path / "t"
    assert main(["optimal", "templates", "--noisy", str(grid), "--trials", "1",
                 "--out", str(out)]) == 0
    assert len(load_dataset(out).units) == 2
    with pytest.raises(SystemExit) as exit_:
        main(["optimal", "templates", "--noisy", str(grid), "--mass", "60", "--out",
              str(tmp_path / "u")])
    assert exit_.value.code == 2
    assert "--noisy: the omegas, body, task and solver are the reference's; drop --mass" in (
        capsys.readouterr().err)
    assert main(["optimal", "templates", "--noisy", str(tmp_path / "none"), "--out",
                 str(tmp_path / "v")]) == 2
    assert "none/manifest.json: no noisy reference here" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exit_:
        main(["sim", "subjects", "--noisy", str(grid), "--templates", str(out), "--out",
              str(tmp_path / "s")])
    assert exit_.value.code == 2 and not (tmp_path / "s").exists()

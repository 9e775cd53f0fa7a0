"""Template generation: presets, option errors, atomic resumable units, Ray backend, analysis."""

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from comtraj import load_dataset, unit_exists, write_manifest, write_unit
from squatsim.ppo.templates import OptionError, generate_templates, plan_units
from squatsim.studies.analysis import analyse

ROOT = Path(__file__).resolve().parent.parent
SCRIPT = ROOT / "scripts" / "generate_templates.py"


@pytest.mark.parametrize("args, message", [
    (["--omegas", "0.0,1.5"], "--omegas: 1.5 is outside [0, 1]"),
    (["--preset", "huge"], "--preset: unknown preset 'huge'"),
    (["--workers", "0"], "--workers: must be >= 1"),
    (["--trials", "0"], "--trials: must be >= 1"),
    (["--steps", "0"], "--steps: must be >= 1"),
    (["--backend", "slurm"], "--backend: must be 'local' or 'ray'"),
    (["--solver", "joint"], "--solver: must be one of per-omega, conditioned"),
])
def test_bad_options_fail_fast_with_one_line(tmp_path, args, message, run_script):
    code, _, err = run_script(SCRIPT.name, "--out", str(tmp_path / "t"), *args)  # in process
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and message in lines[0]
    assert not (tmp_path / "t" / "units").exists()  # no work started


def test_unwritable_out_is_an_option_error(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(OptionError, match="--out: .* is not writable"):
        generate_templates(blocker / "sub", preset="smoke", show_progress=False)


@pytest.mark.slow
@pytest.mark.xdist_group("smoke-pooled")
def test_smoke_run_writes_units_and_a_rerun_resumes(tmp_path, pooled_smoke_templates):
    # the script's run (conftest: --preset smoke --omegas 0,0.1 --workers 2), copied: the
    # re-runs below write to its log
    made, result = pooled_smoke_templates
    assert result.returncode == 0, result.stderr
    out = tmp_path / "templates"
    shutil.copytree(made, out)
    ds = load_dataset(out)
    assert sorted(u.omega for u in ds.units) == [0.0, 0.1]
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["config"]["solver"]["total_steps"] == 8192
    assert {"torch", "stable_baselines3", "mujoco"} <= set(manifest["library_versions"])
    for u in ds.units:
        assert (out / u.metadata["policy"]).exists()
        assert (out / u.metadata["learning_curve"]).read_text().startswith("steps,")
        assert len(u.episodes()) == 4
    assert "done" in (out / "generate.log").read_text()
    # a re-run skips the finished units
    summary = generate_templates(out, preset="smoke", omegas=[0.0, 0.1], show_progress=False)
    assert summary["skipped"] == 2 and summary["finished"] == []
    # a different configuration in the same folder is refused
    with pytest.raises(OptionError, match="another configuration"):
        generate_templates(out, preset="smoke", omegas=[0.0, 0.1], steps=4096,
                           show_progress=False)


@pytest.mark.slow
@pytest.mark.xdist_group("ray")
def test_ray_backend_runs_the_same_units(tmp_path, ray_local):
    out = tmp_path / "templates"  # on the shared Ray (conftest.ray_local)
    # pool radius 0: the unit is one job (with the pool, a training and then a selection job,
    # one after the other, on the same backend)
    summary = generate_templates(out, preset="smoke", omegas=[0.5], backend="ray",
                                 workers=1, pool_radius=0, show_progress=False)
    assert len(summary["finished"]) == 1 and not summary["failed"]
    assert unit_exists(out, 0.5, 1)


def test_unit_seeds_are_distinct_and_reproducible():
    a, b = plan_units([0.0, 0.1, 1.0], 3, 0), plan_units([0.0, 0.1, 1.0], 3, 0)
    assert a == b and len({u.seed for u in a}) == 9


def _synthetic_dataset(root: Path, trend: float, trend_episodes) -> None:
    """Labelled synthetic units (not simulator output): lean and torque fall with omega when
    trend > 0, rise when trend < 0."""
    write_manifest(root, {"source": "synthetic test data"})
    rng = np.random.default_rng(0)
    for w in np.round(np.linspace(0, 1, 6), 1):
        for trial in (1, 2):
            eps = trend_episodes(w, rng, n=12, lean_trend=trend, lean_noise=0.005,
                                 torque_slope=trend * 200, torque_noise=5)
            write_unit(root, float(w), trial, eps, top_k=10)


@pytest.mark.parametrize("trend, passes", [(1.0, True), (-1.0, False)])
def test_analysis_figures_csv_and_spearman_validation(tmp_path, trend, passes, trend_episodes):
    _synthetic_dataset(tmp_path / "t", trend, trend_episodes)
    result = analyse(tmp_path / "t", tmp_path / "a")
    assert result["passes"] is passes
    rho = result["spearman"]
    assert (rho["area"] < -0.8) is passes and (rho["total_torque"] < -0.8) is passes
    for name in ("fig12_mean_trajectories.png", "fig13_area_torque.png",
                 "fig13_area_torque.csv", "fig12_mean_trajectories.csv", "unit_metrics.csv"):
        assert (tmp_path / "a" / name).stat().st_size > 0
    s0 = result["summary"][0]
    assert s0.n_trials == 2 and s0.area_sem >= 0
    assert s0.torque_mean == pytest.approx(3 * abs(100 + trend * 200) * 49 * 0.02, rel=0.1)
    # the rise is timed as recorded data are: the height's 5-95 % of a linear 0.98 s rise, the
    # onset a little earlier where the lean moves the COM first
    assert all(0.5 < s.duration_mean < 0.95 for s in result["summary"])
    assert "duration" in rho


def test_close_omegas_get_their_own_policy_folder_and_seed():
    """0.121 and 0.124 once shared a policy folder and a seed (both rounded to 0.12)."""
    from comtraj import unit_dir
    from squatsim.ppo.templates import plan_units, policy_dir

    a, b = plan_units([0.121, 0.124], 1, base_seed=0)
    assert a.seed != b.seed
    assert policy_dir(Path("r"), a) != policy_dir(Path("r"), b)
    assert policy_dir(Path("r"), a).parent.name == unit_dir("r", 0.121, 1).parent.name
    grid = plan_units([0.0, 0.3], 2, base_seed=7, seeding="legacy")
    assert [u.seed for u in grid] == [8, 9, 30_008, 30_009]  # legacy datasets keep their seeds
    assert policy_dir(Path("r"), grid[2]).parent.name == "omega_0.30"
    a, b = plan_units([0.121, 0.124], 1, base_seed=0, seeding="legacy")
    assert a.seed != b.seed


def _planned_units(root, monkeypatch, **kw):
    """The units generate_templates hands its runner (none trained: the runner is faked)."""
    import squatsim.ppo.templates as templates

    seen = []

    def fake_run_units(root_, units, solver, workers, bar, backend):
        for u in units:
            seen.append(u)
            yield u, {"success_rate": 1.0, "wall_time_s": 0.0}

    monkeypatch.setattr(templates, "run_units", fake_run_units)
    generate_templates(root, preset="smoke", show_progress=False, pool_radius=0, **kw)
    return seen


def test_a_manifest_records_the_seeding_and_a_legacy_one_resumes_with_its_seeds(
        tmp_path, monkeypatch):
    from plumbing.seeding import child_seed, omega_key
    from squatsim.ppo.units import evaluation_seed, selection_seed
    from squatsim.seeds import PURPOSES

    new = tmp_path / "new"
    units = _planned_units(new, monkeypatch, seed=7, trials=2)
    assert json.loads((new / "manifest.json").read_text())["config"]["seeding"] == "seedsequence"
    u = units[1]
    assert (u.omega, u.trial, u.seeding) == (0.0, 2, "seedsequence")
    assert u.seed == child_seed(7, PURPOSES["unit"], 2, omega_key(0.0))
    assert evaluation_seed(u, u.omega) == child_seed(u.seed, PURPOSES["evaluation"])
    assert selection_seed(u) == child_seed(u.seed, PURPOSES["selection"])
    assert len({v.seed for v in units}) == len(units)
    # a manifest without the field was made by the old derivations: a resumed run keeps them
    legacy = tmp_path / "legacy"
    _planned_units(legacy, monkeypatch, seed=7)
    manifest = json.loads((legacy / "manifest.json").read_text())
    del manifest["config"]["seeding"]
    (legacy / "manifest.json").write_text(json.dumps(manifest))
    units = _planned_units(legacy, monkeypatch, seed=7, trials=3)  # (no unit was written)
    assert [(u.omega, u.trial, u.seed) for u in units] == [
        (0.0, 1, 8), (0.0, 2, 9), (0.0, 3, 10), (1.0, 1, 100_008), (1.0, 2, 100_009),
        (1.0, 3, 100_010)]
    assert evaluation_seed(units[0], 0.0) == 10_008 and selection_seed(units[0]) == 5_000_008
    config = json.loads((legacy / "manifest.json").read_text())["config"]
    assert config["seeding"] == "legacy" and config["trials"] == 3
    config["seeding"] = "random"
    (legacy / "manifest.json").write_text(json.dumps({**manifest, "config": config}))
    with pytest.raises(OptionError, match="manifest.json: field 'seeding' is 'random'"):
        generate_templates(legacy, preset="smoke", show_progress=False, pool_radius=0, seed=7)


def test_conditioned_units_evaluate_each_omega_from_its_own_seed():
    from squatsim.ppo.units import evaluation_seed

    (new,) = plan_units([0.121, 0.124], 1, 0, "conditioned")
    assert evaluation_seed(new, 0.121) != evaluation_seed(new, 0.124)
    (old,) = plan_units([0.0, 0.3], 1, 7, "conditioned", seeding="legacy")
    assert old.seed == 500_008  # base + 500_000 + trial
    assert [evaluation_seed(old, w) for w in (0.0, 0.3)] == [510_008, 510_308]


def test_replayed_top_episodes_repeat_their_return_in_their_own_task_only(tmp_path):
    """Recorded torques replayed from the recorded seed earn the recorded return in the task
    they were played in, and something else in another task."""
    from dataclasses import replace

    from squatsim.envs.rollout import simulate
    from squatsim.physics.task import TASKS
    from squatsim.studies.analysis import replay_top_episodes

    # a PD push towards standing, stopped by a short time limit while the COM still rises
    thesis = {**TASKS["thesis"], "time_limit": 0.3}
    records = simulate(4, lambda o: np.clip(-2 * o[:3] - 0.3 * o[3:6], -1, 1),
                       {"omega": 0.4, **thesis}, seed=11)
    # marked successful so that the unit has top-k episodes; the replay reads only torque, seed
    write_manifest(tmp_path, {"source": "test"})
    write_unit(tmp_path, 0.4, 1, [replace(r, success=True) for r in records], top_k=3)
    ds = load_dataset(tmp_path)
    same = replay_top_episodes(ds, thesis)[0]
    assert same["replayed_return"] == pytest.approx(same["recorded_return"], abs=1e-9)
    assert same["replayed_steps"] == same["recorded_steps"]
    other = replay_top_episodes(ds, {**TASKS["well-posed"], "time_limit": 0.3})[0]
    assert abs(other["replayed_return"] - other["recorded_return"]) > 1.0

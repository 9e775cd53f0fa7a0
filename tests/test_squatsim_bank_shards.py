"""squatsim.optimal.shards.solve_sharded: a bank's shards run in parallel processes through the
project's one runner, every draw is solved once, a re-run resumes, and a failed shard is
reported by number after the others have finished."""

import json
import os
from pathlib import Path

import pytest

from squatsim.optimal.shards import solve_sharded


def fake_bank(out, n, *, shard=0, shards=1, fail_shard=None, log=print, **kwargs):
    """A bank solver's contract (module level, so spawned workers can unpickle it): one file
    per draw of this shard, finished draws skipped; shard ``fail_shard`` raises halfway."""
    folder = Path(out) / "solutions"
    folder.mkdir(parents=True, exist_ok=True)
    for i in range(shard, n, shards):
        path = folder / f"{i:05d}.json"
        if path.exists():
            continue
        if shard == fail_shard and i >= n // 2:
            raise ValueError(f"draw {i} would not solve")
        path.write_text(json.dumps({"index": i, "pid": os.getpid(), **kwargs}))
    return Path(out)


def records(out: Path) -> dict[int, dict]:
    return {int(p.stem): json.loads(p.read_text()) for p in (out / "solutions").glob("*.json")}


def test_one_worker_solves_here_with_the_caller_s_arguments(tmp_path):
    solve_sharded(fake_bank, tmp_path, 5, workers=1, log=None, seed=7)
    got = records(tmp_path)
    assert sorted(got) == [0, 1, 2, 3, 4]
    assert {r["pid"] for r in got.values()} == {os.getpid()}
    assert all(r["seed"] == 7 for r in got.values())


def test_bad_workers_and_backend_are_refused(tmp_path):
    with pytest.raises(ValueError, match="--workers"):
        solve_sharded(fake_bank, tmp_path, 2, workers=0)
    with pytest.raises(ValueError, match="--backend"):
        solve_sharded(fake_bank, tmp_path, 2, backend="slurm")


@pytest.mark.slow
def test_two_workers_split_the_draws_and_a_rerun_resumes(tmp_path):
    logged = []
    solve_sharded(fake_bank, tmp_path, 9, workers=2, log=logged.append, seed=3)
    got = records(tmp_path)
    assert sorted(got) == list(range(9))
    by_shard = {s: {got[i]["pid"] for i in range(s, 9, 2)} for s in (0, 1)}
    assert all(len(p) == 1 for p in by_shard.values())  # each shard in one process
    # worker processes, not the caller's; a pool may hand both shards to one worker when the first
    # finishes before the second starts (seen in CI), so the two need not differ
    assert os.getpid() not in by_shard[0] | by_shard[1]
    assert sorted(logged) == ["shard 0/2 finished", "shard 1/2 finished"]
    before = {i: (tmp_path / "solutions" / f"{i:05d}.json").stat().st_mtime_ns for i in got}
    solve_sharded(fake_bank, tmp_path, 9, workers=2, log=None, seed=3)
    assert {i: (tmp_path / "solutions" / f"{i:05d}.json").stat().st_mtime_ns
            for i in got} == before  # nothing solved again


@pytest.mark.slow
def test_a_failed_shard_is_named_after_the_other_finishes(tmp_path):
    with pytest.raises(RuntimeError, match=r"shard 1/2: ValueError: draw 5 would not solve"):
        solve_sharded(fake_bank, tmp_path, 8, workers=2, log=None, fail_shard=1)
    assert sorted(records(tmp_path)) == [0, 1, 2, 3, 4, 6]  # shard 0 all, shard 1 up to 5


@pytest.mark.parametrize("extra, message", [
    (["--workers", "0"], "--workers must be >= 1"),
    (["--backend", "slurm"], "--backend must be local or ray"),
    (["--shard", "0/2", "--workers", "2"], "give either --shard or --workers/--backend"),
    (["--reference", "x"], "--reference applies only with --noisy"),
    (["--at", "0,1"], "--at applies only with --noisy"),
    (["--noisy", "--at", "0,2"], "--at: values must lie in [0, 1]"),
])
def test_the_bank_command_refuses_bad_runner_options_in_one_line(tmp_path, capsys, extra,
                                                                  message):
    from squatsim_cli.optimal import bank

    with pytest.raises(SystemExit) as exit_:
        bank(["--n", "2", "--out", str(tmp_path), *extra])
    assert exit_.value.code == 2
    assert message in capsys.readouterr().err


def test_a_bank_from_a_folder_that_is_no_noisy_reference_is_one_error(tmp_path, capsys):
    from squatsim_cli.optimal import bank

    assert bank(["--noisy", "--reference", str(tmp_path / "nothing"), "--n", "2", "--out",
                 str(tmp_path / "b")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "manifest.json: no noisy reference here" in err[0]


def test_a_noisy_bank_takes_the_task_solver_and_noise_of_its_reference_grid(tmp_path,
                                                                          monkeypatch):
    """A bank at a sensitivity setting (push gain 10) is made in that grid's settings, not in
    the defaults the grid would then be refused for."""
    import json
    import shutil
    from pathlib import Path

    import squatsim.optimal.shards as shards
    from squatsim_cli.optimal import bank

    source = Path(__file__).resolve().parents[1] / "results" / "optimal-stochastic-gain10"
    grid = tmp_path / "grid"
    grid.mkdir()
    shutil.copy(source / "manifest.json", grid)
    shutil.copytree(source / "omega_0.50", grid / "omega_0.50")
    seen = {}

    def fake(solve, out, n, **kwargs):
        seen.update(kwargs)
        raise ValueError("stopped here")

    monkeypatch.setattr(shards, "solve_sharded", fake)
    assert bank(["--noisy", "--reference", str(grid), "--n", "2", "--out",
                 str(tmp_path / "b")]) == 2
    manifest = json.loads((grid / "manifest.json").read_text())
    assert seen["config"].perturbation_gain == 10.0 == manifest["optimal"]["perturbation_gain"]
    assert seen["stochastic"].motor_noise.record() == manifest["stochastic"]["motor_noise"]
    assert seen["stochastic"].iterations == 1 and seen["task"] == manifest["task"]
    with pytest.raises(SystemExit):
        bank(["--noisy", "--reference", str(grid), "--safe-com-x", "1", "--n", "2", "--out",
              str(tmp_path / "c")])

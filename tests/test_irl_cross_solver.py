"""``squatsim irl cross-solver``: estimators fitted on one solver's bank, tested on another's."""

import json
from dataclasses import replace

import numpy as np

from irl.evaluate import CROSS_SOLVER_MAE, evaluate_cross_solver
from irl.synthetic import synthetic_bank
from squatsim_cli.irl import cross_solver as cross_solver_main


def _banks(tmp_path, name: str, seed: int, flipped: bool = False):
    """A solver's training and test banks; ``flipped``: its paths run the other way in omega
    (the path of omega w is labelled 1 - w), a solver whose rises mean something else."""
    paths = []
    for part, omegas in (("train", np.random.default_rng(seed).random(300)),
                         ("test", np.linspace(0.05, 0.95, 40))):
        bank = synthetic_bank(omegas, seed=seed + (part == "test"))
        if flipped:
            bank = replace(bank, omega=1.0 - bank.omega)
        paths.append(bank.save(tmp_path / f"{name}-{part}.npz"))
    return paths


def test_cross_solver_flags_a_solver_whose_omega_means_something_else(tmp_path, capsys):
    a_train, a_test = _banks(tmp_path, "a", 1)
    same_train, same_test = _banks(tmp_path, "same", 11)
    flip_train, flip_test = _banks(tmp_path, "flip", 21, flipped=True)
    out = tmp_path / "cross"
    solvers = [("a", a_train, a_test), ("same", same_train, same_test),
               ("flip", flip_train, flip_test)]
    assert evaluate_cross_solver(out, solvers, preset_name="smoke", methods=["tm"]) == 0
    table = json.loads((out / "cross_solver.json").read_text())
    assert table["mae_bar"] == CROSS_SOLVER_MAE
    mae = {(r["fit"], r["test"]): r["mae"] for r in table["rows"]}
    assert len(mae) == 9 and (out / "cross_solver.csv").is_file()
    # the same generator recovers across "solvers" as well as within one
    assert mae["a", "same"] < 0.15 and mae["same", "a"] < 0.15 and mae["a", "a"] < 0.15
    # a solver whose omega runs the other way: fitted on either, the other's omega is missed
    assert mae["a", "flip"] > 0.3 and mae["flip", "a"] > 0.3 and mae["flip", "flip"] < 0.15
    assert "misses" in capsys.readouterr().out
    # a re-run reuses every pair
    record = out / "fit-a_test-flip" / "recovery.json"
    before = record.stat().st_mtime_ns
    assert evaluate_cross_solver(out, solvers, preset_name="smoke", methods=["tm"]) == 0
    assert record.stat().st_mtime_ns == before


def test_cross_solver_usage_errors(tmp_path, capsys):
    a_train, a_test = _banks(tmp_path, "a", 1)
    for argv, message in (
            (["--solver", "a", str(a_train), str(a_test)], "two or more"),
            (["--solver", "a", str(a_train), str(a_test), "--solver", "a", str(a_train),
              str(a_test)], "different names"),
            (["--solver", "a", str(a_train), str(a_test), "--solver", "b",
              str(tmp_path / "no.npz"), str(a_test)], "no.npz: no such bank file")):
        try:
            cross_solver_main([*argv, "--out", str(tmp_path / "x")])
        except SystemExit as exc:
            assert exc.code == 2
        else:
            raise AssertionError(argv)
        assert message in capsys.readouterr().err

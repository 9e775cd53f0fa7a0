"""The ``squatsim`` command: the list of subcommands, each one's --help, the scripts as shims of
the same functions, and two cheap commands giving what their scripts give."""

import importlib.util
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from squatsim_cli import COMMANDS, main
from squatsim_cli.commands import BY_NAME, GROUPS, RENAMED

REPO = Path(__file__).resolve().parents[1]
NAMES = [c.name for c in COMMANDS]


def _command() -> list[str]:
    """The installed console script, else ``python -m squatsim_cli``."""
    exe = shutil.which("squatsim", path=str(Path(sys.executable).parent))  # this venv's
    return [exe] if exe else [sys.executable, "-m", "squatsim_cli"]


def _load_script(name: str):
    spec = importlib.util.spec_from_file_location(Path(name).stem, REPO / "scripts" / name)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_help_lists_every_subcommand_with_its_summary():
    p = subprocess.run([*_command(), "--help"], capture_output=True, text=True, timeout=60)
    assert p.returncode == 0, p.stderr
    listed = {line[2:].split("  ")[0]: line for line in p.stdout.splitlines()
              if line.startswith("  ")}
    for c in COMMANDS:
        assert c.name in listed, c.name
        assert listed[c.name].rstrip().endswith(c.summary)
    assert "squatsim COMMAND --help" in p.stdout


def test_help_needs_no_heavy_imports():
    code = ("import sys; from squatsim_cli import main; main(['--help']); main(['bench', '--help'])"
            "; print(sorted(m for m in ('torch', 'mujoco', 'numpy', 'squatsim', 'irl', 'pong', "
            "'comtraj') if m in sys.modules), file=sys.stderr)")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert p.returncode == 0 and p.stderr.strip() == "[]", p.stderr


def test_every_script_is_a_shim_of_one_command():
    scripts = sorted(p.name for p in (REPO / "scripts").glob("*.py"))
    assert sorted(c.script for c in COMMANDS) == scripts
    for c in COMMANDS:
        module = _load_script(c.script)
        function = c.load()
        assert function in vars(module).values(), c.script  # the same function, not a copy
        assert f"``squatsim {c.name}``" in module.__doc__


@pytest.mark.parametrize("name", NAMES)
def test_each_subcommand_help_has_a_summary_line_and_an_example(name, capsys):
    with pytest.raises(SystemExit) as exit_:
        main([*name.split(), "--help"])
    assert exit_.value.code == 0
    text = capsys.readouterr().out
    assert text.startswith(f"usage: squatsim {name} ")
    paragraphs = text.split("\n\n")
    summary = paragraphs[1]
    assert "\n" not in summary and summary == next(c.summary for c in COMMANDS
                                                    if c.name == name)
    lines = text.splitlines()
    first = next((k for k, line in enumerate(lines)
                  if line.lstrip().lower().startswith("example")), None)
    assert first is not None, text
    assert f"squatsim {name} " in "\n".join(lines[first:]), text


@pytest.mark.parametrize("group", sorted(GROUPS))
def test_group_help_lists_its_members(group, capsys):
    assert main([group, "--help"]) == 0
    text = capsys.readouterr().out
    members = [n for n in NAMES if n.startswith(group + " ")]
    assert members and all(f"  {n}  " in text for n in members)
    assert main([group]) == 2  # a group alone is not a command


@pytest.mark.parametrize("argv, message", [
    (["nosuch"], "unknown command 'nosuch'"),
    (["sim", "rn"], "did you mean 'sim run'?"),
    (["bench", "nosuch"], "unknown command 'bench nosuch'"),
])
def test_unknown_command_is_one_line_and_exit_2(argv, message, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0] and err[0].startswith("squatsim: error:")


def test_no_command_prints_the_list_and_exits_2(capsys):
    assert main([]) == 2
    assert "commands:" in capsys.readouterr().err


def test_bad_options_are_reported_under_the_command_name(tmp_path, capsys):
    with pytest.raises(SystemExit) as exit_:
        main(["optimal", "bank", "--n", "0", "--out", str(tmp_path / "b")])
    assert exit_.value.code == 2
    err = capsys.readouterr().err
    assert "squatsim optimal bank: error: --n must be >= 1" in err
    assert list(tmp_path.iterdir()) == []


def test_demo_calls_the_library_with_what_the_irl_commands_would_parse(tmp_path, monkeypatch,
                                                                       capsys):
    """The demo used to build argv for ``squatsim irl study`` and ``squatsim irl human``; the
    library calls it makes now are the ones those argv parse to."""
    import inspect

    import irl.evaluate
    from squatsim_cli.demo import CACHED_BANKS, CACHED_SUBJECTS, CACHED_TEMPLATES, run_demo
    from squatsim_cli.human import human
    from squatsim_cli.irl import study

    real = {"irl": irl.evaluate.evaluate_irl, "human": irl.evaluate.evaluate_human}
    calls = []

    def recorder(kind):
        def record(*args, **kwargs):
            bound = inspect.signature(real[kind]).bind(*args, **kwargs)
            bound.apply_defaults()
            calls.append((kind, {k: list(v) if k in ("files", "methods") else v
                                 for k, v in bound.arguments.items()}))
            return 0
        return record

    monkeypatch.setattr(irl.evaluate, "evaluate_irl", recorder("irl"))
    monkeypatch.setattr(irl.evaluate, "evaluate_human", recorder("human"))
    out = tmp_path / "demo"
    assert run_demo(out, workers=2, seed=0) == 0
    text = capsys.readouterr().out
    assert f"== IRL-TM and IRL-DANN on {CACHED_TEMPLATES}" in text
    assert f"== omega of the demo subjects in {CACHED_SUBJECTS}" in text
    demo_calls = list(calls)
    calls.clear()
    # the argv the demo built before it called the library
    assert study(["--templates", str(CACHED_TEMPLATES), "--out", str(out / "irl"), "--preset",
                  "quick", "--workers", "2", "--seed", "0"]) == 0
    csvs = [str(p) for p in CACHED_SUBJECTS.glob("subject0[1-4].csv")]
    csvs.sort()
    assert len(csvs) == 4
    assert (CACHED_SUBJECTS / "truth.csv").is_file()
    banks = [arg for b in CACHED_BANKS for arg in ("--bank", str(b))]
    assert human([*csvs, "--templates", str(CACHED_TEMPLATES), "--out", str(out / "subjects"),
                  "--model", str(out / "irl" / "irl_dann.pt"), "--truth",
                  str(CACHED_SUBJECTS / "truth.csv"), *banks]) == 0
    assert [kind for kind, _ in demo_calls] == ["irl", "human"]
    assert demo_calls == calls


@pytest.mark.parametrize("option, value, message", [
    ("--support-margin", "1.5", "--support-margin: must be in [0, 1), got 1.5"),
    ("--min-load", "-0.1", "--min-load: must be in [0, 1), got -0.1"),
    ("--success-steps", "0", "--success-steps: must be in [1, 100], got 0"),
])
def test_bad_what_if_options_of_optimal_templates_stop_before_any_solve(tmp_path, capsys, option,
                                                                        value, message):
    with pytest.raises(SystemExit) as exit_:
        main(["optimal", "templates", option, value, "--out", str(tmp_path / "t")])
    assert exit_.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"squatsim optimal templates: error: {message}"]
    assert list(tmp_path.iterdir()) == []


def test_bad_torque_noise_is_named(tmp_path, capsys):
    with pytest.raises(SystemExit):
        main(["optimal", "robustness", "--templates", "x", "--torque-noise", "0,2",
              "--out", str(tmp_path / "r.json")])
    assert "--torque-noise: values must lie in [0, 1], got '0,2'" in capsys.readouterr().err


def _run_both(tmp_path, command: list[str], script: str, args: list[str]):
    """Run ``squatsim COMMAND ARGS`` and ``scripts/SCRIPT ARGS`` in folders of their own."""
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    results = []
    for kind in ("command", "script"):
        cwd = tmp_path / kind
        cwd.mkdir()
        argv = ([*_command(), *command] if kind == "command"
                else [sys.executable, str(REPO / "scripts" / script)])
        p = subprocess.run([*argv, *args], cwd=cwd, capture_output=True, text=True, timeout=300,
                           env=env)
        assert p.returncode == 0, p.stderr
        results.append((cwd, p.stdout))
    return results


@pytest.mark.slow
def test_simulate_command_gives_what_the_script_gives(tmp_path):
    args = ["--episodes", "2", "--policy", "random", "--seed", "3", "--out", "sim.csv"]
    (a, out_a), (b, out_b) = _run_both(tmp_path, ["sim", "run"], "simulate.py", args)
    assert out_a == out_b and "wrote sim.csv" in out_a and out_a.count("trial ") == 2
    assert (a / "sim.csv").read_bytes() == (b / "sim.csv").read_bytes()


@pytest.mark.slow
def test_export_model_command_gives_what_the_script_gives(tmp_path):
    args = ["--height", "1.62", "--mass", "58", "--sex", "female", "--out", "body.xml"]
    (a, out_a), (b, out_b) = _run_both(tmp_path, ["sim", "export-model"], "export_model.py", args)
    assert out_a == out_b == "wrote body.xml\n"
    assert (a / "body.xml").read_text() == (b / "body.xml").read_text()


@pytest.mark.parametrize("old", sorted(RENAMED))
def test_old_command_names_answer_with_the_new_one_on_one_line(old, capsys):
    new = RENAMED[old]
    assert new in BY_NAME
    # 'irl' is a group now: 'squatsim irl --help' lists its commands
    for argv in ([old, "--out", "x"], *([] if old in GROUPS else [[old, "--help"]])):
        assert main(argv) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert err == [f"squatsim: error: '{old}' is now 'squatsim {new}'"]


@pytest.mark.parametrize("name", NAMES)
def test_every_command_parser_gives_one_line_errors(name, capsys, tmp_path, monkeypatch):
    """Every command's parser comes from options.parser: an unknown option is one line."""
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as exit_:
        main([*name.split(), "--no-such-option"])
    assert exit_.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"squatsim {name}: error: "), err
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("argv, message", [
    (["ppo", "templates", "--workers", "x"], "argument --workers: invalid int value: 'x'"),
    (["irl", "study", "--templates", "t", "--out", "o", "--workers", "x"],
     "argument --workers: invalid int value: 'x'"),
    (["irl", "study", "--templates", "t", "--out", "o", "--preset", "fast"],
     "argument --preset: 'fast' is now 'quick'"),
    (["irl", "recovery", "--synthetic", "--out", "o", "--preset", "huge"],
     "argument --preset: unknown preset 'huge'; choose from smoke, quick, plain"),
    (["ppo", "compare", "--per-omega", "a", "--conditioned", "b", "--preset", "fast"],
     "argument --preset: 'fast' is now 'quick'"),
    (["sim", "run", "--episodes", "many"], "argument --episodes: invalid int value: 'many'"),
    (["sim", "export-model", "--sex", "other"], "argument --sex: invalid choice: 'other'"),
    (["optimal", "bank", "--noise-mm", "loud", "--out", "b"],
     "argument --noise-mm: invalid float value: 'loud'"),
    (["optimal", "templates", "--height", "tall", "--out", "t"],
     "argument --height: invalid float value: 'tall'"),
    (["pong", "render", "--seed", "s"], "argument --seed: invalid int value: 's'"),
    # the old spellings (--noise is no abbreviation of --noise-mm)
    (["optimal", "bank", "--noise", "0.002", "--out", "b"], "unrecognized arguments: --noise"),
    (["optimal", "bank", "--body-height", "1.7", "--out", "b"],
     "unrecognized arguments: --body-height"),
    (["ppo", "bank", "--templates", "t", "--prior", "2", "--deterministic", "--out", "b.npz"],
     "unrecognized arguments: --deterministic"),
    (["sim", "render", "--width", "100"], "unrecognized arguments: --width"),
])
def test_a_bad_option_is_one_line_naming_it(argv, message, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as exit_:
        main(argv)
    assert exit_.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"squatsim {argv[0]} {argv[1]}: error: {message}")
    assert list(tmp_path.iterdir()) == []


class _Bank:
    """What the bank commands save and print, without simulating."""

    def __init__(self, **kwargs):
        self.kwargs = kwargs
        self.meta = {"counts": {"success": 2, "episodes": 2, "usable": 2, "solutions": 2}}

    def __len__(self):
        return 2

    def save(self, path):
        return path


def test_ppo_bank_is_deterministic_unless_stochastic(tmp_path, monkeypatch):
    import squatsim.ppo.bank as ppo_bank

    seen = []
    monkeypatch.setattr(ppo_bank, "simulate_bank",
                        lambda root, omegas, **kw: seen.append(kw) or _Bank(**kw))
    args = ["ppo", "bank", "--templates", str(tmp_path), "--prior", "2", "--out",
            str(tmp_path / "b.npz")]
    assert main(args) == 0 and main([*args, "--stochastic"]) == 0
    assert [kw["deterministic"] for kw in seen] == [True, False]


def test_optimal_bank_noise_is_given_in_mm(tmp_path, monkeypatch):
    import squatsim.optimal.reference as reference

    seen = []
    monkeypatch.setattr(reference, "solve_bank", lambda out, n, **kw: None)
    monkeypatch.setattr(reference, "solution_files", lambda out, n: list(range(n)))
    monkeypatch.setattr(reference, "bank_from_solutions",
                        lambda out, **kw: seen.append(kw) or _Bank(**kw))
    args = ["optimal", "bank", "--n", "2", "--out", str(tmp_path / "b")]
    assert main(args) == 0 and main([*args, "--noise-mm", "1.5"]) == 0
    assert [kw["noise"] for kw in seen] == [0.002, 0.0015]  # metres, as before


def test_no_package_imports_the_command():
    """squatsim_cli composes the packages; none of them may depend on it."""
    for package in ("squatsim", "irl", "pong", "comtraj"):
        for path in (REPO / package).rglob("*.py"):
            text = path.read_text()
            assert "import squatsim_cli" not in text and "from squatsim_cli" not in text, path


@pytest.mark.parametrize("study, message", [
    ({}, "field 'rows' has no time limit '8'"),
    ({"rows": {"8": []}, "task": {"reward": "thesis"}}, "field 'task' is"),
    # a study of the well-posed task from before its safety target was written out: 1 foot
    ({"rows": {"8": []}, "task": {"reward": "cost", "effort_power": 2.0, "height_weight": 0.1}},
     "field 'task' is"),
    ({"rows": {"8": [{"omega": 0.5}]}, "task": {"reward": "cost", "effort_power": 2.0,
                                                "height_weight": 0.1, "safe_com_x_feet": 1.5}},
     "lacks a numeric omega or env_return"),
])
def test_optimal_gap_names_the_study_file_and_field(tmp_path, capsys, study, message):
    import json

    from squatsim_cli.optimal import gap

    path = tmp_path / "study.json"
    path.write_text(json.dumps(study))
    templates = REPO / "data" / "templates-thesis-quick"
    assert gap(["--templates", str(templates), "--study", str(path), "--out",
                str(tmp_path / "gap.json")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"error: {path}:") and message in err and "\n" not in err
    assert not (tmp_path / "gap.json").exists()


def test_irl_human_defaults_to_the_shipped_templates(tmp_path, monkeypatch):
    import irl.evaluate
    from squatsim.resources import data_path, default_banks
    from squatsim_cli.human import human

    seen = {}
    monkeypatch.setattr(irl.evaluate, "evaluate_human", lambda **kw: seen.update(kw) or 0)
    assert human(["trial.csv", "--out", str(tmp_path)]) == 0
    assert seen["templates"] == data_path("templates-optimal")
    assert (seen["templates"] / "manifest.json").is_file()
    assert seen["bank"] == default_banks()  # the shipped templates come with their banks
    assert human(["trial.csv", "--templates", str(seen["templates"]), "--out",
                  str(tmp_path)]) == 0
    assert seen["bank"] is None  # templates of one's own: their rises stand in for a bank


def _fake_demo_estimates(tmp_path, monkeypatch):
    """The demo's estimation steps faked (what ``evaluate_human`` is given lands in ``seen``),
    and the subject file the faked simulation would have written: ``(out, seen)``."""
    import irl.evaluate

    seen = {}
    monkeypatch.setattr(irl.evaluate, "evaluate_irl", lambda templates, *a, **kw: 0)
    monkeypatch.setattr(irl.evaluate, "evaluate_human",
                        lambda csvs, templates, out, **kw: seen.update(kw, templates=templates)
                        or 0)
    out = tmp_path / "demo"
    (out / "subjects").mkdir(parents=True)
    (out / "subjects" / "subject01.csv").write_text("subject,trial,time,com_x,com_y\n")
    return out, seen


def test_a_fresh_demo_makes_the_reference_templates_subjects_and_banks_it_then_uses(
        tmp_path, monkeypatch):
    """``squatsim demo --fresh``: the grid reference, then templates, subjects and the two banks
    from it (as data/bank-noisy was made), and the estimates on those, not on the shipped data."""
    import squatsim.optimal.noisy_reference as noisy_reference
    import squatsim.optimal.noisy_templates as noisy_templates
    import squatsim.studies.subjects as subjects
    import squatsim_cli.optimal as optimal_cli
    from squatsim_cli.demo import run_demo

    made = []
    monkeypatch.setattr(noisy_reference, "write_noisy_reference",
                        lambda out, omegas, **kw: made.append(("reference", out, len(omegas))))
    monkeypatch.setattr(noisy_templates, "write_noisy_templates",
                        lambda out, ref, seed: made.append(("templates", out, ref)))
    monkeypatch.setattr(subjects, "simulate_noisy_subjects",
                        lambda out, ref, seed: made.append(("subjects", out, ref)))
    monkeypatch.setattr(optimal_cli, "bank", lambda argv: made.append(("bank", argv)) or 0)
    out, seen = _fake_demo_estimates(tmp_path, monkeypatch)
    assert run_demo(out, fresh=True, workers=2) == 0
    ref = out / "reference"
    assert made[:3] == [("reference", ref, 11), ("templates", out / "templates", ref),
                        ("subjects", out / "subjects", ref)]
    argvs = [argv for kind, argv, *_ in made[3:]]
    assert [a[a.index("--out") + 1] for a in argvs] == [
        str(out / "banks" / "uniform-200-obs10"), str(out / "banks" / "endpoints-40-obs10")]
    assert "--at" in argvs[1] and argvs[1][argvs[1].index("--at") + 1] == "0,1"
    assert all(a[a.index("--reference") + 1] == str(ref) for a in argvs)
    assert seen["templates"] == out / "templates"
    assert seen["bank"] == [out / "banks" / "uniform-200-obs10" / "uniform-200-obs10.npz",
                            out / "banks" / "endpoints-40-obs10" / "endpoints-40-obs10.npz"]


def test_a_fresh_ppo_demo_trains_the_noisy_recipe_and_uses_its_own_subjects_and_banks(
        tmp_path, monkeypatch):
    """``squatsim demo --fresh --ppo``: PPO templates by the noisy-body recipe, subjects played
    by their policies, and the two banks of their rises observed like the lab, in the estimates."""
    import squatsim.ppo.templates as templates_mod
    import squatsim.studies.subjects as subjects
    import squatsim_cli.datasets as datasets_cli
    from squatsim.ppo.presets import NOISY_RECIPE
    from squatsim_cli.demo import run_demo

    made = []
    monkeypatch.setattr(templates_mod, "generate_templates", lambda out, **kw: made.append(
        ("templates", out, kw)) or {"failed": [], "interrupted": False})
    monkeypatch.setattr(subjects, "simulate_subjects",
                        lambda templates, out, seed: made.append(("subjects", templates, out)))
    monkeypatch.setattr(datasets_cli, "bank", lambda argv: made.append(("bank", argv)) or 0)
    out, seen = _fake_demo_estimates(tmp_path, monkeypatch)
    assert run_demo(out, fresh=True, ppo=True, workers=2) == 0
    kind, root, kw = made[0]
    assert (kind, root) == ("templates", out / "templates")
    assert {k: kw[k] for k in NOISY_RECIPE} == NOISY_RECIPE and kw["task"] == "noisy"
    assert made[1] == ("subjects", out / "templates", out / "subjects")
    argvs = [argv for kind, argv in made[2:]]
    assert all(a[a.index("--templates") + 1] == str(out / "templates") and
               a[a.index("--observations") + 1] == "10" for a in argvs)
    assert argvs[0][argvs[0].index("--prior") + 1] == "200"
    assert argvs[1][argvs[1].index("--omegas") + 1] == "0,1"
    assert seen["templates"] == out / "templates"
    assert seen["bank"] == [out / "banks" / "uniform-200-obs10.npz",
                            out / "banks" / "endpoints-40-obs10.npz"]

"""``squatsim COMMAND [options]``: the one command in front of the package's entry points.

Commands are grouped by what they act on (``sim``, ``ppo``, ``optimal``, ``irl``, ``pong``,
``bench``; ``demo`` stands alone), one name per noun; the names from before the groups
(:data:`RENAMED`) answer with their new name on one line and exit 2. Every command is a function
``fn(argv, prog=None) -> int`` that parses its own options (with a parser from
:func:`squatsim_cli.options.parser`); this module only names them and imports each one when it
is called, so that ``squatsim --help`` needs the standard library alone (no torch, no MuJoCo).
``scripts/*.py`` call the same functions.
"""

from __future__ import annotations

import difflib
import importlib
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass

PROG = "squatsim"


@dataclass(frozen=True)
class Command:
    """One subcommand: its name (``"optimal bank"`` for a member of a group), the function that
    runs it (``"module:function"``), its one-line summary (the first line of its ``--help``) and
    the script in ``scripts/`` that calls the same function."""

    name: str
    target: str
    summary: str
    script: str

    def load(self) -> Callable[..., int]:
        module, _, function = self.target.partition(":")
        return getattr(importlib.import_module(module), function)


COMMANDS: tuple[Command, ...] = (
    Command("demo", "squatsim_cli.demo:main",
            "The main job on small defaults: the whole chain from templates to omega estimates.",
            "demo.py"),
    Command("sim run", "squatsim_cli.rollouts:simulate",
            "Run N headless squat-to-stand episodes and write their COM trajectories to CSV.",
            "simulate.py"),
    Command("sim render", "squatsim_cli.rollouts:render",
            "Write an MP4 of squat-to-stand episodes side by side from one start (headless).",
            "render_rollout.py"),
    Command("sim export-model", "squatsim_cli.rollouts:export_model",
            "Write the MJCF of the reference body (or of a body you describe).",
            "export_model.py"),
    Command("sim subjects", "squatsim_cli.datasets:demo_subjects",
            "Simulate demo subjects at known omegas into COM CSVs, plus truth.csv.",
            "make_demo_subjects.py"),
    Command("ppo templates", "squatsim_cli.datasets:templates",
            "Generate template COM trajectories (thesis Algorithm 4): PPO per (omega, trial).",
            "generate_templates.py"),
    Command("ppo analyse", "squatsim_cli.datasets:analyse",
            "Figures 12 and 13 of a template dataset, their CSVs and the Spearman validation.",
            "analyse_templates.py"),
    Command("ppo compare", "squatsim_cli.datasets:compare_solvers",
            "Per-omega solver vs one omega-conditioned solver: train what is missing, compare.",
            "compare_solvers.py"),
    Command("ppo judge", "squatsim_cli.datasets:judge",
            "PPO's policies against the noisy body's reference, on the same noise draws.",
            "judge_ppo.py"),
    Command("ppo bank", "squatsim_cli.datasets:bank",
            "Simulate a bank of (omega, trajectory) pairs from omega-conditioned policies.",
            "make_bank.py"),
    Command("optimal templates", "squatsim_cli.optimal:templates",
            "Template dataset from the reference optimal-control solver (comtraj format).",
            "optimal_templates.py"),
    Command("optimal bank", "squatsim_cli.optimal:bank",
            "A bank of optimal rises at omegas drawn from U(0, 1), for parameter recovery.",
            "optimal_bank.py"),
    Command("optimal merge", "squatsim_cli.optimal:merge",
            "The best solution of each draw over banks of the same draws (a multi-start bank).",
            "optimal_merge.py"),
    Command("optimal study", "squatsim_cli.optimal:study",
            "What omega does to the optimum of the task, and whether the time limit matters.",
            "optimal_study.py"),
    Command("optimal gap", "squatsim_cli.optimal:gap",
            "A template dataset's top-10 returns against the optimum of the task, per omega.",
            "ppo_gap.py"),
    Command("optimal robustness", "squatsim_cli.optimal:robustness",
            "How much torque noise the optimal rises of a template set tolerate.",
            "optimal_robustness.py"),
    Command("optimal stochastic", "squatsim_cli.optimal:stochastic",
            "The reference on the noisy body: a nominal rise and its feedback per omega.",
            "optimal_stochastic.py"),
    Command("optimal moco", "squatsim_cli.moco:moco",
            "Our optimum against OpenSim Moco's squat-to-stand on the same body (issue 29).",
            "optimal_moco.py"),
    Command("irl study", "squatsim_cli.irl:study",
            "IRL-TM + CNMP + IRL-DANN study and comparison on a template dataset.",
            "evaluate_irl.py"),
    Command("irl human", "squatsim_cli.human:human",
            "Estimate omega per trial and per subject from COM CSV files.",
            "evaluate_human.py"),
    Command("irl recovery", "squatsim_cli.irl:recovery",
            "Parameter recovery: every method on simulations at omegas off the training grid.",
            "recovery.py"),
    Command("irl cross-solver", "squatsim_cli.irl:cross_solver",
            "Recovery across solvers: fitted on one solver's bank, tested on another's.",
            "cross_solver.py"),
    Command("pong run", "squatsim_cli.epd:run",
            "Run the EPD Pong experiment (thesis section 4.7).",
            "run_epd.py"),
    Command("pong compare", "squatsim_cli.epd:compare",
            "Compare groups of EPD Pong runs from several experiments, from their run records.",
            "compare_epd.py"),
    Command("pong render", "squatsim_cli.epd:render",
            "Write an MP4 of one EPD Pong episode.",
            "render_pong.py"),
    Command("bench env", "squatsim_cli.bench:env",
            "Speed of the simulator (raw mj_step, single env, vector env) and of rendering.",
            "bench_env.py"),
    Command("bench training", "squatsim_cli.bench:training",
            "Training throughput: this project's PPO solver vs SB3's defaults, one run each.",
            "bench_training.py"),
    Command("bench optimal", "squatsim_cli.bench:optimal",
            "Speed of the reference optimal-control solver on one core, against its targets.",
            "bench_optimal.py"),
    Command("bench bank", "squatsim_cli.bench:bank",
            "Speed-up of a bank's rises on N workers against one (the project's one runner).",
            "bench_bank.py"),
    Command("bench irl", "squatsim_cli.bench:irl",
            "Wall times: IRL-TM on 10,000 trajectories, one IRL-DANN repetition, one CNMP.",
            "bench_irl.py"),
    Command("bench pong", "squatsim_cli.bench:pong",
            "Benchmark the EPD Pong: game steps/s, VecEnv and PPO training throughput.",
            "bench_pong.py"),
)

BY_NAME = {c.name: c for c in COMMANDS}
GROUPS = {
    "sim": "the simulator: episodes, videos, the body's MJCF and simulated subjects",
    "ppo": "PPO templates (thesis Algorithm 4): datasets, their analysis, banks of rollouts",
    "optimal": "the reference optimal-control solver: template datasets, banks, the study",
    "irl": "inverse RL of omega: the study, recorded subjects, parameter recovery",
    "pong": "the EPD Pong testbed (thesis section 4.7): runs, comparisons, videos",
    "bench": "speed measurements, each against its baseline or target",
}
# the commands' names before the groups (issue 28): each is answered with its new name
RENAMED = {
    "simulate": "sim run",
    "render": "sim render",
    "export-model": "sim export-model",
    "demo-subjects": "sim subjects",
    "templates": "ppo templates",
    "analyse": "ppo analyse",
    "compare-solvers": "ppo compare",
    "bank": "ppo bank",
    "irl": "irl study",
    "human": "irl human",
    "recovery": "irl recovery",
    "epd": "pong run",
    "compare-epd": "pong compare",
    "render-pong": "pong render",
}
EXAMPLES = (
    "squatsim demo --out runs/demo",
    "squatsim sim run --episodes 5 --policy random --out runs/sim.csv",
    "squatsim optimal bank --help",
)


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("squatsim")
    except PackageNotFoundError:
        return "unknown (not installed)"


def usage(group: str | None = None) -> str:
    """The command list: all commands, or the members of one group."""
    members = [c for c in COMMANDS if group is None or c.name.startswith(group + " ")]
    width = max(len(c.name) for c in members) + 2
    head = (f"usage: {PROG} {group} COMMAND [options]   ({PROG} {group} COMMAND --help)\n\n"
            f"{group}: {GROUPS[group]}.\n" if group else
            f"usage: {PROG} COMMAND [options]   ({PROG} COMMAND --help for its options)\n\n"
            "Squat-to-stand simulation, templates and IRL of omega; the Pong EPD testbed.\n")
    lines = [head, "commands:"]
    lines += [f"  {c.name:<{width}}{c.summary}" for c in members]
    examples = [e for e in EXAMPLES if group is None] or [f"{PROG} {members[0].name} --help"]
    lines += ["", "examples:", *(f"  {e}" for e in examples)]
    return "\n".join(lines) + "\n"


def resolve(argv: Sequence[str]) -> tuple[Command | None, list[str]]:
    """The command ``argv`` names (a group member takes two words) and the rest of ``argv``."""
    if len(argv) >= 2 and f"{argv[0]} {argv[1]}" in BY_NAME:
        return BY_NAME[f"{argv[0]} {argv[1]}"], list(argv[2:])
    if argv and argv[0] in BY_NAME:
        return BY_NAME[argv[0]], list(argv[1:])
    return None, list(argv)


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``squatsim ARGV``; the exit status is the command's."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ("-h", "--help"):
        (sys.stdout if argv else sys.stderr).write(usage())
        return 0 if argv else 2
    if argv[0] == "--version":
        print(f"{PROG} {_version()}")
        return 0
    command, rest = resolve(argv)
    if command is None:
        group = argv[0] if argv[0] in GROUPS else None
        if group and (len(argv) == 1 or argv[1] in ("-h", "--help")):
            (sys.stdout if len(argv) > 1 else sys.stderr).write(usage(group))
            return 0 if len(argv) > 1 else 2
        if argv[0] in RENAMED and (group is None or argv[1].startswith("-")):
            print(f"{PROG}: error: '{argv[0]}' is now '{PROG} {RENAMED[argv[0]]}'",
                  file=sys.stderr)
            return 2
        wrong = " ".join(argv[:2]) if group else argv[0]
        names = [c.name for c in COMMANDS] + list(GROUPS)
        close = difflib.get_close_matches(wrong, names, n=1)
        hint = f"; did you mean '{close[0]}'?" if close else ""
        print(f"{PROG}: error: unknown command '{wrong}'{hint} (see {PROG} --help)",
              file=sys.stderr)
        return 2
    return command.load()(rest, prog=f"{PROG} {command.name}")


if __name__ == "__main__":
    raise SystemExit(main())

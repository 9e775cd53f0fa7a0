"""Every seed formula used before :mod:`plumbing.seeding`, in one place.

Records without a ``"seeding"`` field were made by these offset formulas; they resume with
them (``seeding="legacy"``). New runs never use them. One function per package, each a table of
purposes, so that the formulas of squatsim, pong and irl are read side by side.
"""

from __future__ import annotations

import numpy as np


def squatsim_seed(purpose: str, seed: int, *keys: int, omega: float | None = None) -> int:
    """squatsim's derivations (``data/templates-thesis-quick``, ``data/demo-subjects-v1``).

    unit: ``base + 1000 * (100 omega) + trial`` on the two-decimal grid, else ``base + 10**6 +
    SeedSequence([base, trial, round(1e6 omega)])``; conditioned: ``base + 500_000 + trial``;
    evaluation: ``10_000 + unit seed`` (``+ round(1000 omega)`` for a conditioned policy);
    selection: ``5_000_000 + unit seed``; bank: ``base + 10**6 * policy + first``; subject:
    ``base + 1000 * subject + attempt``; starts: ``base + 1000 * subject``.
    """
    def unit(trial: int) -> int:
        hundredths = round(omega * 100)
        if abs(hundredths - omega * 100) < 1e-7:
            return seed + 1000 * hundredths + trial
        state = np.random.SeedSequence([seed, trial, round(omega * 1e6)]).generate_state(1)
        return seed + 1_000_000 + int(state[0])

    formulas = {
        "unit": unit,
        "conditioned": lambda trial: seed + 500_000 + trial,
        "evaluation": lambda: 10_000 + seed + (0 if omega is None else int(round(1000 * omega))),
        "selection": lambda: 5_000_000 + seed,
        "bank": lambda policy, first: seed + 1_000_000 * policy + first,
        "subject": lambda subject, attempt: seed + 1000 * subject + attempt,
        "starts": lambda subject: seed + 1000 * subject,
    }
    return _apply(formulas, purpose, *keys)


def pong_seed(purpose: str, seed: int, *keys: int, omega: float | None = None) -> int:
    """pong's derivations (results/epd-thesis, results/epd-stage-timing): run seed ``1000 *
    seed + rep``; a run's training noise ``seed + 1``, test env ``seed + 100_000``, test noise
    ``seed + 2``."""
    formulas = {
        "run": lambda rep: 1000 * seed + rep,
        "train_noise": lambda: seed + 1,
        "test_env": lambda: seed + 100_000,
        "test_noise": lambda: seed + 2,
    }
    return _apply(formulas, purpose, *keys)


def irl_seed(purpose: str, seed: int, *keys: int, omega: float | None = None) -> int:
    """irl's derivation: the CNMP seed of the final IRL-DANN's augmentation, ``seed + 7919``."""
    return _apply({"augment": lambda: seed + 7919}, purpose, *keys)


def _apply(formulas: dict, purpose: str, *keys: int) -> int:
    if purpose not in formulas:
        raise ValueError(f"seeding: unknown purpose {purpose!r}")
    return formulas[purpose](*keys)

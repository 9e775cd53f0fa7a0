"""The seeds squatsim derives from a base seed (:mod:`plumbing.seeding`): a template unit's
training seed and its evaluation and selection episodes' first seed, a bank's and the demo
subjects' episodes. Episode ``i`` of one batch is seeded ``first + i``, as the vector env seeds
env ``i``.

Records without ``"seeding"`` (``data/templates-thesis-quick``, ``data/demo-subjects-v1`` and all
made before the scheme) were made by :func:`plumbing.legacy_seeds.squatsim_seed`; a template
run resumed in such a folder keeps those seeds, and the bank and subject functions take
``seeding=LEGACY_SEEDING`` to repeat them.
"""

from __future__ import annotations

from plumbing import legacy_seeds
from plumbing.seeding import SEEDING
from plumbing.seeding import derived_seed as seeding_derived_seed

#: what each derived seed is for (its first key), and the keys that follow it
PURPOSES = {
    "unit": 0,  # training seed of a per-omega unit; keys (trial,), omega
    "conditioned": 1,  # training seed of a trial's omega-conditioned policy; keys (trial,)
    "evaluation": 2,  # of a unit seed; omega: for a conditioned policy, the omega it plays
    "selection": 3,  # of a unit seed: the policy pool's selection episodes
    "bank": 4,  # keys (policy index, first omega of the chunk)
    "subject": 5,  # a demo subject's attempt; keys (subject index, attempt)
    "starts": 6,  # a demo subject's perturbed starts (optimal solver); keys (subject index,)
    "noisy_template": 7,  # first episode of a noisy template omega's rollouts; omega
}


def derived_seed(purpose: str, seed: int, *keys: int, omega: float | None = None,
                 seeding: str = SEEDING) -> int:
    """``child_seed(seed, PURPOSES[purpose], *keys[, omega_key(omega)])``, or the legacy seed
    (:func:`plumbing.legacy_seeds.squatsim_seed`)."""
    return seeding_derived_seed(PURPOSES, legacy_seeds.squatsim_seed, purpose, seed, *keys,
                                omega=omega, seeding=seeding)

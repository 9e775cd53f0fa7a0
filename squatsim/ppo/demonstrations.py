"""Demonstrations for PPO, an option beside plain PPO (issue 30): the states of the noisy body's
reference rises, for reference-state initialisation (Peng et al. 2018, DeepMimic: a share of the
training episodes starts from a state along a demonstrated motion, so that the later phases of
the rise are met before the policy can reach them)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from squatsim.optimal.noisy_reference import ReferenceGrid


def reference_states(grid_path: str | Path, omega: float | None = None,
                     omega_range: tuple[float, float] = (0.0, 1.0)
                     ) -> tuple[np.ndarray, np.ndarray]:
    """The nominal states (q, qd) of a reference grid's rises, each but the last (standing) of
    a rise, with their rise's omega: ``(states (M, 6), omegas (M,))``. With ``omega``: the rise
    of the grid omega nearest to it; without: every rise with its omega in ``omega_range``."""
    grid = ReferenceGrid.open(grid_path)
    if omega is not None:
        chosen = [grid.nearest(float(omega))]
    else:
        low, high = omega_range
        chosen = [i for i, w in enumerate(grid.omegas) if low - 1e-9 <= w <= high + 1e-9]
        if not chosen:
            raise ValueError(f"{grid.path}: no reference rise with omega in [{low}, {high}]")
    states, omegas = [], []
    for i in chosen:
        rise = grid.controller(i).reference[:-1]
        states.append(rise)
        omegas.append(np.full(len(rise), float(grid.omegas[i])))
    return np.concatenate(states), np.concatenate(omegas)

"""Small torch helpers shared by the CNMP and the IRL-DANN."""

from __future__ import annotations

import numpy as np
import torch


def single_thread() -> None:
    """``torch.set_num_threads(1)``: the machines are shared; training processes use one thread."""
    torch.set_num_threads(1)


def seed_all(seed: int) -> torch.Generator:
    """Seed torch's global RNG (weight init) and return a dedicated generator for sampling."""
    torch.manual_seed(int(seed))
    g = torch.Generator()
    g.manual_seed(int(seed) + 1)
    return g


def to_tensor(a: np.ndarray) -> torch.Tensor:
    return torch.as_tensor(np.asarray(a, dtype=np.float32))

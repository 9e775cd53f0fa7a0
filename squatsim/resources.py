"""Files the package reads at run time, found through :mod:`importlib.resources` so that they
are there in a non-editable install as in a checkout: the MJCF (``models/``, package
``squatsim.models``) and the main command's cached data (``data/``, package ``squatsim.data``)."""

from __future__ import annotations

from importlib.resources import as_file, files
from pathlib import Path

MODEL_FILE = "squat_to_stand.xml"


def _folder(package: str) -> Path:
    """The folder of a package-data package on disk (installs are plain folders, not zips)."""
    with as_file(files(package)) as path:
        return Path(path)


def model_path(name: str = MODEL_FILE) -> Path:
    """Path of a shipped MJCF file (``models/NAME``)."""
    return _folder("squatsim.models") / name


def data_path(name: str) -> Path:
    """Path of a shipped data folder or file (``data/NAME``), e.g. ``templates-optimal``."""
    return _folder("squatsim.data") / name


#: the main command's simulation banks (``data/bank-noisy``): rises of the noisy body's
#: reference at omegas drawn from U(0, 1), and at the endpoints 0 and 1, observed like the lab
DEFAULT_BANKS = ("bank-noisy/uniform-200-obs10.npz", "bank-noisy/endpoints-40-obs10.npz")


def default_banks() -> list[Path]:
    """Paths of :data:`DEFAULT_BANKS`, pooled by ``squatsim irl human`` on the shipped
    templates."""
    return [data_path(name) for name in DEFAULT_BANKS]

"""The options every command shares, so that each name means one thing everywhere.

- ``--out``: where the command writes (a file or a folder, said per command);
- ``--workers N``: parallel worker processes;
- ``--backend local|ray`` and ``--ray-address ADDR``: where the units run (local processes, or
  Ray tasks at ADDR; without ``--ray-address`` the usual ``RAY_ADDRESS`` setting, and without
  that a local Ray instance);
- ``--seed S``: the base seed every random draw of the command derives from;
- ``--quiet`` (also ``--no-progress``): no progress bar.

Each helper only adds the option; defaults stay those each command always had. Standard library
only, so that ``squatsim --help`` stays fast.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

DESCRIPTION_FORMATTER = argparse.RawDescriptionHelpFormatter


def parser(prog: str | None, description: str | None) -> argparse.ArgumentParser:
    """An argument parser whose description keeps its line breaks (summary line, example)."""
    return argparse.ArgumentParser(prog=prog, description=description,
                                   formatter_class=DESCRIPTION_FORMATTER)


def add_out(p: argparse.ArgumentParser, default: Any = None, *, required: bool = False,
            what: str = "output folder", type: Any = Path) -> argparse.Action:
    """``--out``: where the command writes."""
    shown = f" (default {default})" if default is not None else ""
    return p.add_argument("--out", type=type, default=default, required=required,
                          help=what + shown)


def add_workers(p: argparse.ArgumentParser, default: Any = None, *, type: Any = int,
                note: str | None = None) -> argparse.Action:
    """``--workers N``: parallel worker processes."""
    shown = "all cores" if default is None else f"{default}"
    return p.add_argument("--workers", type=type, default=default,
                          help=f"parallel worker processes (default {shown}"
                               + (f"; {note})" if note else ")"))


def add_backend(p: argparse.ArgumentParser, *, ray_address: bool = True) -> None:
    """``--backend local|ray`` and ``--ray-address``."""
    p.add_argument("--backend", default="local",
                   help="local (processes, default) or ray (Ray tasks; install the extra "
                        "'cluster')")
    if ray_address:
        p.add_argument("--ray-address", default=None,
                       help="with --backend ray: the Ray cluster (default RAY_ADDRESS, else a "
                            "local Ray instance)")


def add_seed(p: argparse.ArgumentParser, default: int = 0, *,
             what: str | None = None) -> argparse.Action:
    """``--seed S``: the base seed of the command's random draws."""
    return p.add_argument("--seed", type=int, default=default,
                          help=f"base seed (default {default})" + (f": {what}" if what else ""))


def add_quiet(p: argparse.ArgumentParser) -> argparse.Action:
    """``--quiet``, also spelled ``--no-progress``: no progress bar (dest ``quiet``)."""
    return p.add_argument("--quiet", "--no-progress", dest="quiet", action="store_true",
                          help="no progress bar")

"""Where an EPD experiment keeps its records (``OUT/config.json``, ``OUT/runs/*.json``,
``OUT/run.log``) and how they are read back; shared by the experiment and its analysis."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from pong.agents import AGENTS

CONFIG_FILE = "config.json"
RUNS_DIR = "runs"
LOG_FILE = "run.log"


def load_runs(out: str | Path) -> list[dict[str, Any]]:
    """All finished runs in out/runs/, sorted by agent and repetition."""
    paths = sorted((Path(out) / RUNS_DIR).glob("*_rep*.json"))
    runs = [json.loads(p.read_text()) for p in paths]
    order = {a: i for i, a in enumerate(AGENTS)}
    return sorted(runs, key=lambda r: (order.get(r["agent"], 99), r["rep"]))

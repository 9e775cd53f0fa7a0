"""comtraj/API.md lists every public name of ``comtraj`` (``__all__``), so drift fails a test."""

import re
from pathlib import Path

import comtraj

API_MD = Path(comtraj.__file__).resolve().parent / "API.md"


def _code_spans(text: str) -> list[str]:
    """Inline code spans of a Markdown text (fenced code blocks left out; spans may wrap)."""
    text = re.sub(r"```.*?```", "", text, flags=re.DOTALL)
    return re.findall(r"`([^`]+)`", text)


def test_every_public_name_is_documented_in_backticks():
    spans = _code_spans(API_MD.read_text(encoding="utf-8"))
    # An entry is a code span that starts with the name: `name(...)`, `NAME = ...`, `Name`.
    entries = {m.group(0) for s in spans if (m := re.match(r"[A-Za-z_]\w*", s.strip()))}
    missing = sorted(set(comtraj.__all__) - entries)
    assert not missing, f"{API_MD}: names in comtraj.__all__ not documented in backticks: {missing}"


def test_every_documented_module_exists():
    text = API_MD.read_text(encoding="utf-8")
    root = API_MD.parent.parent
    modules = set(re.findall(r"`(comtraj/\w+\.py)`", text))
    assert modules, "API.md names no module files"
    assert not [m for m in sorted(modules) if not (root / m).is_file()]

"""Thin shim of ``squatsim human``: the same options and output (see ``--help``).

The implementation is ``irl.cli.evaluate_human_main``.
"""

from irl.cli import evaluate_human_main

if __name__ == "__main__":
    raise SystemExit(evaluate_human_main())

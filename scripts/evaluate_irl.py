"""Thin shim of ``squatsim irl``: the same options and output (see ``--help``).

The implementation is ``irl.cli.evaluate_irl_main``.
"""

from irl.cli import evaluate_irl_main

if __name__ == "__main__":
    raise SystemExit(evaluate_irl_main())

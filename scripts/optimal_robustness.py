"""Thin shim of ``squatsim optimal robustness``: the same options and output (see ``--help``).

The implementation is ``squatsim_cli.optimal.robustness``.
"""

from squatsim_cli.optimal import robustness as main

if __name__ == "__main__":
    raise SystemExit(main())

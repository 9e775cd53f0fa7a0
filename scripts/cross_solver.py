"""Thin shim of ``squatsim irl cross-solver``: the same options and output (see ``--help``).

The implementation is ``squatsim_cli.irl.cross_solver``.
"""

from squatsim_cli.irl import cross_solver as main

if __name__ == "__main__":
    raise SystemExit(main())

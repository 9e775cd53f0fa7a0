"""Thin shim of ``squatsim recovery``: the same options and output (see ``--help``).

The implementation is ``irl.cli.recovery_main``.
"""

from irl.cli import recovery_main

if __name__ == "__main__":
    raise SystemExit(recovery_main())

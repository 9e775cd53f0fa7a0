"""Thin shim of ``squatsim optimal gap``: the same options and output (see ``--help``).

The implementation is ``squatsim_cli.optimal.gap``.
"""

from squatsim_cli.optimal import gap as main

if __name__ == "__main__":
    raise SystemExit(main())

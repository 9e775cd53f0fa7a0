"""Thin shim of ``squatsim optimal study``: the same options and output (see ``--help``).

The implementation is ``squatsim_cli.optimal.study``.
"""

from squatsim_cli.optimal import study as main

if __name__ == "__main__":
    raise SystemExit(main())

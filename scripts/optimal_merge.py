"""Thin shim of ``squatsim optimal merge``: the same options and output (see ``--help``).

The implementation is ``squatsim_cli.optimal.merge``.
"""

from squatsim_cli.optimal import merge as main

if __name__ == "__main__":
    raise SystemExit(main())

"""Thin shim of ``squatsim optimal templates``: the same options and output (see ``--help``).

The implementation is ``squatsim_cli.optimal.templates``.
"""

from squatsim_cli.optimal import templates as main

if __name__ == "__main__":
    raise SystemExit(main())

"""Thin shim of ``squatsim optimal bank``: the same options and output (see ``--help``).

The implementation is ``squatsim_cli.optimal.bank``.
"""

from squatsim_cli.optimal import bank as main

if __name__ == "__main__":
    raise SystemExit(main())

"""Thin shim of ``squatsim bench bank``: the same options and output (see ``--help``).

The implementation is ``squatsim_cli.bench.bank``.
"""

from squatsim_cli.bench import bank as main

if __name__ == "__main__":
    raise SystemExit(main())

"""Thin shim of ``squatsim bench optimal``: the same options and output (see ``--help``).

The implementation is ``squatsim_cli.bench.optimal``.
"""

from squatsim_cli.bench import optimal as main

if __name__ == "__main__":
    raise SystemExit(main())

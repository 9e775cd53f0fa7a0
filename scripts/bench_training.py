"""Thin shim of ``squatsim bench training``: the same options and output (see ``--help``).

The implementation is ``squatsim_cli.bench.training``.
"""

from squatsim_cli.bench import training as main

if __name__ == "__main__":
    raise SystemExit(main())

"""Thin shim of ``squatsim bench pong``: the same options and output (see ``--help``).

The implementation is ``squatsim_cli.bench.pong``.
"""

from squatsim_cli.bench import pong as main

if __name__ == "__main__":
    raise SystemExit(main())

"""Thin shim of ``squatsim bench env``: the same options and output (see ``--help``).

The implementation is ``squatsim_cli.bench.env``.
"""

from squatsim_cli.bench import env as main

if __name__ == "__main__":
    raise SystemExit(main())

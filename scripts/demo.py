"""Thin shim of ``squatsim demo``: the same options and output (see ``--help``).

The implementation is ``squatsim_cli.demo.main``.
"""

from squatsim_cli.demo import main

if __name__ == "__main__":
    raise SystemExit(main())

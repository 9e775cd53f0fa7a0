"""Thin shim of ``squatsim ppo judge``: the same options and output (see ``--help``).

The implementation is ``squatsim_cli.datasets.judge``.
"""

from squatsim_cli.datasets import judge as main

if __name__ == "__main__":
    raise SystemExit(main())

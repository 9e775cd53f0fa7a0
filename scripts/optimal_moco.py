"""Thin shim of ``squatsim optimal moco``: the same options and output (see ``--help``).

The implementation is ``squatsim_cli.moco.moco``.
"""

from squatsim_cli.moco import moco as main

if __name__ == "__main__":
    raise SystemExit(main())

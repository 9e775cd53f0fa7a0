"""Thin shim of ``squatsim human``: the same options and output (see ``--help``).

The implementation is ``squatsim_cli.human.human``.
"""

from squatsim_cli.human import human

if __name__ == "__main__":
    raise SystemExit(human())

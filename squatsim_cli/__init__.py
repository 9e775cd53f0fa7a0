"""The ``squatsim`` command: one front door to the entry points of ``squatsim``, ``irl`` and
``pong``.

This package only composes: it may import every other package of the project (each command
lazily, when it runs), and none of them imports it. That keeps the import rules: ``irl`` never
imports MuJoCo or ``squatsim``, and ``squatsim`` and ``pong`` never import ``irl``.
"""

from squatsim_cli.commands import COMMANDS, main

__all__ = ["COMMANDS", "main"]

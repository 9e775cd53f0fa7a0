"""Thin shim of ``squatsim bench irl``: the same options and output (see ``--help``).

The implementation is ``irl.cli.bench_main``.
"""

from irl.cli import bench_main

if __name__ == "__main__":
    raise SystemExit(bench_main())

"""Thin wrapper: see `irl.cli.bench_main` (`python scripts/bench_irl.py --help`)."""


from irl.cli import bench_main

if __name__ == "__main__":
    raise SystemExit(bench_main())

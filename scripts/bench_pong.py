"""Benchmark the EPD Pong: python scripts/bench_pong.py [--quick]."""

from __future__ import annotations

import argparse
import sys

from pong.bench import run_benchmarks


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--quick", action="store_true", help="shorter measurements")
    run_benchmarks(quick=parser.parse_args(argv).quick)
    return 0


if __name__ == "__main__":
    sys.exit(main())

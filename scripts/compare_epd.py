"""Compare groups of EPD Pong runs from several experiments, from their run records alone.

python scripts/compare_epd.py --out DIR LABEL=EXPERIMENT:AGENT [...] [--pair LABEL1,LABEL2 ...]

Writes DIR/comparison.{csv,md} and DIR/welch.{csv,md} over all runs of each group, and the same
with _matched over the repetitions every group has (same seeds); prints both tables.
"""

from __future__ import annotations

import argparse
import sys

from pong.analysis import compare_experiments


def _source(text: str) -> tuple[str, tuple[str, str]]:
    label, sep, rest = text.partition("=")
    out, sep2, agent = rest.rpartition(":")
    if not (sep and sep2 and label and out and agent):
        raise argparse.ArgumentTypeError(f"expected LABEL=EXPERIMENT:AGENT, got {text!r}")
    return label, (out, agent)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", required=True, help="folder for the comparison tables")
    parser.add_argument("sources", nargs="+", type=_source, metavar="LABEL=EXPERIMENT:AGENT")
    parser.add_argument(
        "--pair",
        action="append",
        default=None,
        metavar="LABEL1,LABEL2",
        help="a pair of groups to Welch-test (repeatable; default every pair)",
    )
    args = parser.parse_args(argv)
    sources = dict(args.sources)
    pairs = [tuple(p.split(",", 1)) for p in args.pair] if args.pair else None
    try:
        for matched in (False, True):
            print(compare_experiments(sources, args.out, matched=matched, pairs=pairs))
    except (OSError, ValueError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())

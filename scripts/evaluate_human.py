"""Thin wrapper: see `irl.cli.evaluate_human_main` (`python scripts/evaluate_human.py --help`)."""


from irl.cli import evaluate_human_main

if __name__ == "__main__":
    raise SystemExit(evaluate_human_main())

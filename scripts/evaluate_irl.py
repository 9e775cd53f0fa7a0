"""Thin wrapper: see `irl.cli.evaluate_irl_main` (`python scripts/evaluate_irl.py --help`)."""


from irl.cli import evaluate_irl_main

if __name__ == "__main__":
    raise SystemExit(evaluate_irl_main())

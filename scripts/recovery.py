"""Thin wrapper: see `irl.cli.recovery_main` (`python scripts/recovery.py --help`)."""


from irl.cli import recovery_main

if __name__ == "__main__":
    raise SystemExit(recovery_main())

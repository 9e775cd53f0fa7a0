"""``python -m squatsim_cli ...`` = ``squatsim ...``."""

from squatsim_cli.commands import main

if __name__ == "__main__":
    raise SystemExit(main())

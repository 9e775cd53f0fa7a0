"""Write the MJCF of the reference body (or of a body you describe) from the body dataclass."""

from __future__ import annotations

import argparse
from pathlib import Path

from squatsim.body import BodyModel
from squatsim.model import build_spec, reference_xml, reference_xml_path


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--height", type=float, help="stature in m (default: reference body)")
    parser.add_argument("--mass", type=float, help="body mass in kg")
    parser.add_argument("--sex", choices=["male", "female"], default="male")
    parser.add_argument("--out", type=Path, default=None, help="output file (default models/)")
    args = parser.parse_args(argv)
    if args.height is None and args.mass is None:
        xml, out = reference_xml(), args.out or reference_xml_path()
    else:
        body = BodyModel.from_anthropometry(args.height or 1.75, args.mass or 75.0, args.sex)
        spec = build_spec(body)
        spec.compile()
        xml, out = spec.to_xml(), args.out or Path("squat_to_stand_custom.xml")
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(xml)
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

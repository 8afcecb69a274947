"""stitchmesh-measure: the textile measures of a yarn-model file (from yarn-gen or yarn-relax):
size, thickness, stitch and row spacing and gauge, loop length, Munden's k_c, k_w and R, edge
curl and the centre-line distance at crossings (definitions: stitchmesh.fabric). Reads only
the file. Exits 2, naming the file and why, for a file without yarns or a stitch mesh of
fewer than 5 rows or 5 columns.

examples:
  stitchmesh-measure build/swatch/yarn-relax.h5
  stitchmesh-measure build/swatch/yarn-gen.h5 --json
"""

from __future__ import annotations

import json
import math
import sys

from stitchmesh import cli

PROG = "stitchmesh-measure"


def table(measures) -> str:
    """The measures as aligned ``name  value unit`` lines, then the gauge line."""
    from stitchmesh.fabric import UNITS, gauge_line

    lines = []
    for name, value in measures.as_dict().items():
        text = str(value) if isinstance(value, int) else (
            "nan" if math.isnan(value) else f"{value:.4g}")
        lines.append(f"{name:<26} {text:>10} {UNITS[name]}".rstrip())
    lines.append(f"{'gauge':<26} {gauge_line(measures)}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = cli.make_parser(PROG, __doc__)
    parser.add_argument("file", help="a yarn-model file (.h5)")
    parser.add_argument("--json", action="store_true", help="print JSON instead of a table")
    args = parser.parse_args(argv)

    def body() -> int:
        from stitchmesh.fabric import measure_path

        m = measure_path(args.file)
        plain = {k: (None if isinstance(v, float) and math.isnan(v) else v)
                 for k, v in m.as_dict().items()}      # JSON has no NaN
        print(json.dumps(plain, indent=2) if args.json else table(m))
        return 0

    return cli.run(PROG, body)


if __name__ == "__main__":
    sys.exit(main())

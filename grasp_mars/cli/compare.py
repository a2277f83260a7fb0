"""``grasp-mars-compare`` -> :mod:`grasp_mars.evaluation.compare`."""

from __future__ import annotations

import argparse
import sys

from grasp_mars.evaluation.compare import compare


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="grasp-mars-compare", description="Compare grasp-mars-eval results (GSR, DR, MSR)."
    )
    ap.add_argument("eval_dirs", nargs="+", help="evaluation folders, each with eval_info.json")
    ap.add_argument(
        "--output_dir",
        default="outputs/compare",
        help="folder for comparison.md/.json/.png; must not exist or be empty "
        "(default: outputs/compare)",
    )
    try:
        args = ap.parse_args(argv)
    except SystemExit as e:  # --help, or argparse's own one-line error
        return int(e.code or 0)
    try:
        compare(args.eval_dirs, args.output_dir)
    except (ValueError, FileExistsError, KeyError) as e:
        print(f"grasp-mars-compare: error: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""``grasp-mars-analyze-mars`` -> :mod:`grasp_mars.analysis.mars_analysis`."""

from __future__ import annotations

from grasp_mars.analysis.mars_analysis import AnalyzeMarsConfig, analyze_mars
from grasp_mars.cli.common import run_cli


def main(argv: list[str] | None = None) -> int:
    return run_cli(AnalyzeMarsConfig, analyze_mars, "grasp-mars-analyze-mars", argv)


if __name__ == "__main__":
    raise SystemExit(main())

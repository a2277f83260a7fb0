"""``grasp-mars-report`` -> :func:`grasp_mars.experiments.report.rerender`."""

from __future__ import annotations

from grasp_mars.cli.common import run_cli
from grasp_mars.experiments.report import ReportConfig, rerender


def main(argv: list[str] | None = None) -> int:
    return run_cli(ReportConfig, rerender, "grasp-mars-report", argv)


if __name__ == "__main__":
    raise SystemExit(main())

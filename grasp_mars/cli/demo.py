"""``grasp-mars-demo`` -> :mod:`grasp_mars.experiments.demo`."""

from __future__ import annotations

from grasp_mars.cli.common import run_cli
from grasp_mars.experiments.demo import DemoConfig, demo


def main(argv: list[str] | None = None) -> int:
    return run_cli(DemoConfig, demo, "grasp-mars-demo", argv)


if __name__ == "__main__":
    raise SystemExit(main())

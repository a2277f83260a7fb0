"""``grasp-mars-reproduce`` -> :mod:`grasp_mars.experiments.reproduce`."""

from __future__ import annotations

from grasp_mars.cli.common import run_cli
from grasp_mars.experiments.reproduce import ReproduceConfig, reproduce


def main(argv: list[str] | None = None) -> int:
    return run_cli(ReproduceConfig, reproduce, "grasp-mars-reproduce", argv)


if __name__ == "__main__":
    raise SystemExit(main())

"""``grasp-mars-replay`` -> :mod:`grasp_mars.apps.replay`."""

from __future__ import annotations

from grasp_mars.apps.replay import ReplayConfig, replay
from grasp_mars.cli.common import run_cli


def main(argv: list[str] | None = None) -> int:
    return run_cli(ReplayConfig, replay, "grasp-mars-replay", argv)


if __name__ == "__main__":
    raise SystemExit(main())

"""``grasp-mars-train`` -> :mod:`grasp_mars.training.train`."""

from __future__ import annotations

from grasp_mars.cli.common import run_cli
from grasp_mars.policies.factory import register_configs
from grasp_mars.training.train import TrainConfig, train

register_configs()  # --policy.type=... must know every type before draccus parses


def main(argv: list[str] | None = None) -> int:
    return run_cli(TrainConfig, train, "grasp-mars-train", argv)


if __name__ == "__main__":
    raise SystemExit(main())

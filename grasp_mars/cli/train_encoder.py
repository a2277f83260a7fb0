"""``grasp-mars-train-encoder`` -> :mod:`grasp_mars.training.encoder`."""

from __future__ import annotations

from grasp_mars.cli.common import run_cli
from grasp_mars.training.encoder import TrainEncoderConfig, train_encoder


def main(argv: list[str] | None = None) -> int:
    return run_cli(TrainEncoderConfig, train_encoder, "grasp-mars-train-encoder", argv)


if __name__ == "__main__":
    raise SystemExit(main())

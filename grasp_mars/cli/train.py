"""``grasp-mars-train``: offline training of a grasp_mars model on an encoded dataset.

    grasp-mars-train --policy.type=mars --dataset.root=D2 --output_dir=outputs/mars

See :mod:`grasp_mars.training` for the output folder and ``--resume``.
"""

from __future__ import annotations

import grasp_mars.policies.mars  # noqa: F401  (registers --policy.type=mars)
import grasp_mars.policies.td3bc  # noqa: F401  (registers the TD3-BC family)
from grasp_mars.cli.common import run_cli
from grasp_mars.training import TrainConfig, train


def main(argv: list[str] | None = None) -> int:
    return run_cli(TrainConfig, train, "grasp-mars-train", argv)


if __name__ == "__main__":
    raise SystemExit(main())

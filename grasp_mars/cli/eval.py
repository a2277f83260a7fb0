"""``grasp-mars-eval`` -> :mod:`grasp_mars.apps.evaluate`."""

from __future__ import annotations

from grasp_mars.apps.evaluate import EvalConfig, PolicySpec, cell_config, evaluate
from grasp_mars.cli.common import run_cli

__all__ = ["main", "EvalConfig", "PolicySpec", "cell_config", "evaluate"]


def main(argv: list[str] | None = None) -> int:
    return run_cli(EvalConfig, evaluate, "grasp-mars-eval", argv)


if __name__ == "__main__":
    raise SystemExit(main())

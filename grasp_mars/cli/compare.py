"""``grasp-mars-compare`` -> :mod:`grasp_mars.apps.compare`."""

from __future__ import annotations

from grasp_mars.apps.compare import CompareConfig, compare
from grasp_mars.cli.common import run_cli


def _compare(cfg: CompareConfig) -> dict:
    return compare(cfg.eval_dirs, cfg.output_dir, cfg.labels)


def main(argv: list[str] | None = None) -> int:
    return run_cli(CompareConfig, _compare, "grasp-mars-compare", argv)


if __name__ == "__main__":
    raise SystemExit(main())

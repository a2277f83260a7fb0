"""``grasp-mars-generate`` -> :mod:`grasp_mars.apps.generate`."""

from __future__ import annotations

from grasp_mars.apps.generate import GenerateConfig, generate
from grasp_mars.cli.common import run_cli

__all__ = ["main"]


def main(argv: list[str] | None = None) -> int:
    return run_cli(GenerateConfig, generate, "grasp-mars-generate", argv)


if __name__ == "__main__":
    raise SystemExit(main())

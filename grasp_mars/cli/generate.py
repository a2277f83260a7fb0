"""``grasp-mars-generate`` -> :mod:`grasp_mars.data.generate`."""

from __future__ import annotations

from grasp_mars.cli.common import run_cli
from grasp_mars.data.generate import GenerateConfig, generate

__all__ = ["main"]


def main(argv: list[str] | None = None) -> int:
    return run_cli(GenerateConfig, generate, "grasp-mars-generate", argv)


if __name__ == "__main__":
    raise SystemExit(main())

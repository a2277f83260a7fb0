"""``grasp-mars-export-lerobot`` -> :mod:`grasp_mars.apps.export_lerobot`."""

from __future__ import annotations

from grasp_mars.apps.export_lerobot import ExportConfig, export
from grasp_mars.cli.common import run_cli


def main(argv: list[str] | None = None) -> int:
    return run_cli(ExportConfig, export, "grasp-mars-export-lerobot", argv)


if __name__ == "__main__":
    raise SystemExit(main())

"""``grasp-mars-encode`` -> :mod:`grasp_mars.apps.encode`."""

from __future__ import annotations

from grasp_mars.apps.encode import EncodeConfig, encode
from grasp_mars.cli.common import run_cli


def main(argv: list[str] | None = None) -> int:
    return run_cli(EncodeConfig, encode, "grasp-mars-encode", argv)


if __name__ == "__main__":
    raise SystemExit(main())

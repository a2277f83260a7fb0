"""``grasp-mars-encode`` -> :mod:`grasp_mars.data.encode`."""

from __future__ import annotations

from grasp_mars.cli.common import run_cli
from grasp_mars.data.encode import EncodeConfig, encode


def main(argv: list[str] | None = None) -> int:
    return run_cli(EncodeConfig, encode, "grasp-mars-encode", argv)


if __name__ == "__main__":
    raise SystemExit(main())

"""``grasp-mars-probe-encoder`` -> :mod:`grasp_mars.analysis.encoder_probe`."""

from __future__ import annotations

from grasp_mars.analysis.encoder_probe import ProbeEncoderConfig, probe_encoder
from grasp_mars.cli.common import run_cli


def main(argv: list[str] | None = None) -> int:
    return run_cli(ProbeEncoderConfig, probe_encoder, "grasp-mars-probe-encoder", argv)


if __name__ == "__main__":
    raise SystemExit(main())

"""Thin console-script entry points: each parses one config dataclass and calls one library
function. Nothing outside this package imports it (tests/test_structure.py).

Everything runs offline: the Hub is never contacted (datasets are local folders). Set here,
before any script imports ``huggingface_hub``, which reads the variable once at import."""

import os

os.environ.setdefault("HF_HUB_OFFLINE", "1")

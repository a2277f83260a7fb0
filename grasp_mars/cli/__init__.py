"""Thin console-script entry points: each parses one config dataclass and calls one library
function. Nothing outside this package imports it (tests/test_structure.py). Offline: see
``grasp_mars/__init__.py``."""

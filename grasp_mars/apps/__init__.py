"""The drivers: one function per command that does work (generate, encode, evaluate, replay,
compare, export for lerobot), each with its config dataclass; ``grasp_mars.cli`` parses flags
into them."""

"""grasp_mars."""

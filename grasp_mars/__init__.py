"""grasp_mars.

Everything runs offline: the Hub is never contacted (datasets are local folders). Set here,
before anything imports ``huggingface_hub``, which reads the variable once at import; a value
the user set is kept."""

import os

os.environ.setdefault("HF_HUB_OFFLINE", "1")

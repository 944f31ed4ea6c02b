"""Test-wide isolation: no network, no writes to the home cache.

Set before anything imports huggingface_hub or lerobot, so every test and every subprocess it
starts (they inherit os.environ) sees a private HF_HOME and offline mode.
"""

import os
import tempfile

_HF_HOME = tempfile.mkdtemp(prefix="hop-tests-hf-")
os.environ["HF_HOME"] = _HF_HOME
os.environ["HF_LEROBOT_HOME"] = os.path.join(_HF_HOME, "lerobot")
os.environ["HF_HUB_OFFLINE"] = "1"
os.environ["HF_DATASETS_OFFLINE"] = "1"
os.environ["WANDB_MODE"] = "disabled"
os.environ.setdefault("MUJOCO_GL", "egl")

import lerobot_hop  # noqa: E402, F401  (first: it orders triton before any OpenGL context)

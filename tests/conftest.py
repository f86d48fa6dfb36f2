"""Suite-wide test settings: offline Hub, one torch thread per process, offscreen MuJoCo."""

import os
import tempfile

os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("WANDB_MODE", "disabled")
if "HF_HOME" not in os.environ:
    os.environ["HF_HOME"] = tempfile.mkdtemp(prefix="lerobot_embodied_hf_home_")

try:
    import torch

    torch.set_num_threads(1)
except ImportError:  # the statistics tests run without torch
    pass

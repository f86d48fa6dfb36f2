"""Suite-wide test settings: offline Hub, one torch thread per process, offscreen MuJoCo."""

import os
import tempfile

import pytest

from lerobot_embodied.runenv import apply_run_env

apply_run_env()
if "HF_HOME" not in os.environ:
    os.environ["HF_HOME"] = tempfile.mkdtemp(prefix="lerobot_embodied_hf_home_")
if os.environ.get("PYTEST_XDIST_WORKER"):  # `make test` runs two workers: each gets its own Hub cache
    os.environ["HF_HOME"] = os.path.join(os.environ["HF_HOME"], os.environ["PYTEST_XDIST_WORKER"])
    os.makedirs(os.environ["HF_HOME"], exist_ok=True)

try:
    import torch

    torch.set_num_threads(1)
except ImportError:  # the statistics tests run without torch
    pass


@pytest.fixture
def load_bench():
    """``load_bench("dagger_imitation")``: import ``bench/<name>.py`` (not a package) as a fresh module."""
    import importlib.util
    from pathlib import Path

    def load(name: str):
        path = Path(__file__).resolve().parents[1] / "bench" / f"{name}.py"
        spec = importlib.util.spec_from_file_location(f"bench_{name}", path)
        mod = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(mod)
        return mod

    return load

"""Suite-wide test settings (offline Hub, one torch thread per process, offscreen MuJoCo) and the shared fixtures.

The tests mirror the source tree: ``tests/lerobot_embodied/`` (the front door, its ``dagger/`` and
``experiments/``), ``tests/policies/<type>/``, ``tests/envs/``, ``tests/eval/`` (pure statistics), ``tests/bench/``;
the suite-wide checks sit at the top. Helpers every folder shares (the tiny configs, synthetic datasets) are in
``tests/helpers/`` (on ``pythonpath``); the fixtures here record expert demos once per session and train tiny
checkpoints through the front door.
"""

import os
import tempfile
from pathlib import Path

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
    """``load_bench("dagger_imitation")``: import ``bench/<name>.py`` or ``studies/<name>.py`` (not packages) as a
    fresh module."""
    import importlib.util
    from pathlib import Path

    def load(name: str):
        repo = Path(__file__).resolve().parents[1]
        path = next(p for p in (repo / d / f"{name}.py" for d in ("bench", "studies")) if p.exists())
        spec = importlib.util.spec_from_file_location(f"bench_{name}", path)
        mod = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(mod)
        return mod

    return load


@pytest.fixture(scope="session")
def recorded_demos(tmp_path_factory):
    """``recorded_demos(task, episodes, seed, **env_options)`` -> :class:`Demos`: scripted-expert episodes recorded
    with ``lerobot record-demos``'s own writer, once per session for each distinct request.

    ``env_options`` are the fetch env's fields (``obs_type="pixels_agent_pos"``, ``observation_height=16``, ...);
    ``action_noise`` is the recorder's. The repo id is ``local/<task>_<episodes>_<seed>`` unless ``repo_id`` is
    given.
    """
    from tiny import Demos

    cache: dict[tuple, Demos] = {}

    def record(task: str, episodes: int, seed: int, *, action_noise: float = 0.0, repo_id: str | None = None,
               **env_options) -> Demos:  # fmt: skip
        key = (task, episodes, seed, action_noise, repo_id, tuple(sorted(env_options.items())))
        if key not in cache:
            from lerobot_env_embodied import FetchEnv

            from lerobot_embodied.record import RecordDemosConfig, record_demos

            rid = repo_id or f"local/{task.lower().replace('-', '_')}_{episodes}_{seed}"
            root = tmp_path_factory.mktemp("demos") / rid.split("/")[-1]
            cfg = RecordDemosConfig(env=FetchEnv(task=task, **env_options), episodes=episodes, repo_id=rid,
                                    root=str(root), seed=seed, action_noise=action_noise)  # fmt: skip
            out, summary = record_demos(cfg)
            cache[key] = Demos(repo_id=rid, root=Path(out), summary=summary)
        return cache[key]

    return record


@pytest.fixture(scope="session")
def tiny_dataset(tmp_path_factory) -> Path:
    """6 episodes x 40 frames of smooth 4-D actions (last dim a +-1 gripper): the tokenizer tests' data."""
    from chunk_datasets import write_dataset

    return write_dataset(tmp_path_factory.mktemp("tok") / "ds")


@pytest.fixture(scope="session")
def no_action_dataset(tmp_path_factory) -> Path:
    """One episode whose action column is called ``command``: what a dataset without ``action`` looks like."""
    from chunk_datasets import write_dataset

    return write_dataset(tmp_path_factory.mktemp("tok") / "noact", episodes=1, length=10, with_action=False)


@pytest.fixture(scope="session")
def tiny_checkpoint(tmp_path_factory):
    """``tiny_checkpoint(demos, tokens, steps)`` -> :class:`tiny.Trained`: ``lerobot train TOKENS`` on ``demos`` (a
    :class:`tiny.Demos`) for ``steps`` steps, run as a user runs it (a fresh ``lerobot`` process), once per session
    per request. The checkpoint of the last step is ``.pretrained``; the process's output is ``.log``."""
    import subprocess
    import sys

    from tiny import Trained

    cache: dict[tuple, Trained] = {}

    def train(demos, tokens: list[str], steps: int = 2) -> Trained:
        key = (str(demos.root), tuple(tokens), steps)
        if key not in cache:
            work = tmp_path_factory.mktemp("train")
            cmd = [str(Path(sys.executable).parent / "lerobot"), "train", *tokens, f"dataset.repo_id={demos.repo_id}",
                   f"dataset.root={demos.root}", f"steps={steps}", f"save_freq={steps}", f"output_dir={work / 'out'}"]  # fmt: skip
            env = {**os.environ, "OMP_NUM_THREADS": "1", "HF_HUB_OFFLINE": "1", "WANDB_MODE": "disabled"}
            proc = subprocess.run(cmd, cwd=work, env=env, capture_output=True, text=True, timeout=600)
            assert proc.returncode == 0, f"{cmd}\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}"
            cache[key] = Trained(out=work / "out", steps=steps, log=proc.stdout + proc.stderr)
        return cache[key]

    return train


@pytest.fixture(scope="session")
def reach_checkpoint(tmp_path_factory):
    """A tiny untrained rh_diffusion for FetchReach-v4 (a few ms per plan), saved as lerobot-train saves one."""
    from lerobot_env_embodied import FetchEnv
    from rollout_helpers import save_tiny_rh_diffusion

    out = tmp_path_factory.mktemp("rollouts_rh") / "pretrained_model"
    return save_tiny_rh_diffusion(out, FetchEnv(task="FetchReach-v4"))

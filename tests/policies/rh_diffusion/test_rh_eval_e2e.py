"""Slow end to end on the fetch task: record FetchPush demos -> lerobot-train rh_diffusion -> lerobot-eval.

Needs `lerobot_env_embodied` (env types fetch/obstacle) and `lerobot_embodied.record`; skipped without them.
"""

import os
import subprocess
import sys
from pathlib import Path

import pytest

BIN = Path(sys.executable).parent
pytestmark = pytest.mark.slow


def _run(cmd: list[str], cwd: Path) -> None:
    env = {**os.environ, "OMP_NUM_THREADS": "1", "HF_HUB_OFFLINE": "1", "WANDB_MODE": "disabled"}
    proc = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, (
        f"{' '.join(cmd)}\nSTDOUT\n{proc.stdout[-3000:]}\nSTDERR\n{proc.stderr[-3000:]}"
    )


@pytest.fixture(scope="module")
def fetch_checkpoint(tmp_path_factory, recorded_demos) -> Path:
    work = tmp_path_factory.mktemp("rh_fetch")
    root = recorded_demos("FetchPush-v4", 2, 3, repo_id="local/fetch_push").root
    _run(
        [
            str(BIN / "lerobot-train"),
            "--policy.type=rh_diffusion",
            "--policy.device=cpu",
            "--policy.push_to_hub=false",
            "--dataset.repo_id=local/fetch_push",
            f"--dataset.root={root}",
            "--steps=2",
            "--batch_size=4",
            "--save_freq=2",
            "--num_workers=0",
            "--wandb.enable=false",
            f"--output_dir={work / 'out'}",
        ],
        cwd=work,
    )
    return work / "out" / "checkpoints" / "000002" / "pretrained_model"


@pytest.mark.parametrize(
    "overrides",
    [[], ["--policy.execution_mode=inpainting", "--policy.inference_delay=2"]],
    ids=["receding_horizon", "inpainting_delay2"],
)
def test_lerobot_eval_on_fetch(fetch_checkpoint, tmp_path, overrides):
    out = tmp_path / "eval"
    _run(
        [
            str(BIN / "lerobot-eval"),
            f"--policy.path={fetch_checkpoint}",
            *overrides,
            "--env.type=fetch",
            "--env.task=FetchPush-v4",
            "--eval.n_episodes=2",
            "--eval.batch_size=2",
            "--eval.use_async_envs=false",
            "--seed=1008",
            f"--output_dir={out}",
        ],
        cwd=tmp_path,
    )
    # The outcomes are the env's (sparse reward agrees with success, full 50-step episodes), on the seeds asked:
    # FetchPush seed 1009 starts solved (the suite's floor), so episode 1 succeeds whatever an untrained policy
    # does, and 1008 does not start solved.
    from eval_checks import check_fetch_metrics, metrics
    from lerobot_env_embodied import FetchEnv, do_nothing_floor

    m = metrics(out)
    check_fetch_metrics(m, n=2)
    assert do_nothing_floor(FetchEnv(task="FetchPush-v4"), [1008, 1009]) == [False, True]
    assert m["successes"][1] is True

"""End to end: `lerobot-train --policy.type=tok_vla` -> load -> act; on FetchReach pixels -> rollout / lerobot-eval.

Default tier: a synthetic two-task pixel dataset through lerobot-train (2 steps), the checkpoint loads and acts;
recorded FetchReach pixel demos through lerobot-train, and LeRobot's own rollout loop (`eval_policy`) on fetch with
the env's instruction (`task_description`) reaching the prompt. Slow tier: the `lerobot-eval` command on two episodes.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from lerobot.policies.factory import make_pre_post_processors
from lerobot.utils.constants import ACTION, OBS_IMAGE, OBS_STATE
from lerobot_policy_tok_vla import TokVLAConfig
from lerobot_policy_tok_vla.modeling_tok_vla import TokVLAPolicy
from tok_vla_helpers import ACTION_DIM, TASKS, make_pixel_dataset, recorded_fetch

BIN = Path(sys.executable).parent
INSTRUCTION = "move the gripper to the red target"


def _run(cmd: list[str], cwd: Path) -> None:
    env = {**os.environ, "OMP_NUM_THREADS": "1", "HF_HUB_OFFLINE": "1", "WANDB_MODE": "disabled"}
    proc = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, (
        f"{' '.join(cmd)}\nSTDOUT\n{proc.stdout[-3000:]}\nSTDERR\n{proc.stderr[-3000:]}"
    )


def _train(root: Path, repo_id: str, work: Path) -> Path:
    _run(
        [
            str(BIN / "lerobot-train"),
            "--policy.type=tok_vla",
            "--policy.device=cpu",
            "--policy.push_to_hub=false",
            "--policy.chunk_size=8",
            "--policy.n_action_steps=4",
            f"--dataset.repo_id={repo_id}",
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


def test_lerobot_train_on_a_synthetic_pixel_dataset(tmp_path):
    root = make_pixel_dataset(tmp_path / "ds")
    ckpt = _train(root, "local/tok_px", tmp_path)
    policy = TokVLAPolicy.from_pretrained(ckpt)
    tokenizer = policy.processor.tokenizer
    for word in " ".join(TASKS).split():  # the tiny vocabulary was built from the dataset's task strings
        assert tokenizer.convert_tokens_to_ids(word) != tokenizer.unk_token_id, word
    pre, post = make_pre_post_processors(policy.config, pretrained_path=str(ckpt))
    policy.reset()
    g = torch.Generator().manual_seed(0)
    for _ in range(policy.config.n_action_steps + 1):  # crosses a re-plan
        raw = {
            OBS_IMAGE: torch.rand(3, 32, 32, generator=g),
            OBS_STATE: torch.rand(4, generator=g) * 2 - 1,
            "task": TASKS[1],
        }
        action = post(policy.select_action(pre(raw)))
        assert action.shape == (1, ACTION_DIM) and torch.isfinite(action).all()
    assert ACTION in policy.config.output_features


def test_lerobot_train_front_door_on_fetchpush_state_demos(tmp_path):
    """`lerobot train policy=tok_vla` on a state-only dataset (no camera): env state read, checkpoint acts."""
    import lerobot_env_embodied  # noqa: F401

    root = tmp_path / "push"
    _run(
        [str(BIN / "lerobot"), "record-demos", "env=fetch", "env.task=FetchPush-v4", "episodes=2",
         "repo_id=local/push_state", f"root={root}", "seed=0"],
        cwd=tmp_path,
    )  # fmt: skip
    _run(
        [str(BIN / "lerobot"), "train", "policy=tok_vla", "dataset.repo_id=local/push_state",
         f"dataset.root={root}", "steps=2", "save_freq=2", f"output_dir={tmp_path / 'out'}"],
        cwd=tmp_path,
    )  # fmt: skip
    ckpt = tmp_path / "out" / "checkpoints" / "000002" / "pretrained_model"
    policy = TokVLAPolicy.from_pretrained(ckpt)
    assert not policy.config.image_features
    assert policy.config.state_keys() == [OBS_STATE, "observation.environment_state"]
    assert (policy.config.state_mode, policy.config.decoding) == ("vector", "parallel")
    pre, post = make_pre_post_processors(policy.config, pretrained_path=str(ckpt))
    g = torch.Generator().manual_seed(0)
    raw = {
        OBS_STATE: torch.rand(10, generator=g),
        "observation.environment_state": torch.rand(15, generator=g),
    }
    action = post(policy.select_action(pre({**raw, "task": "push the block to the red target"})))
    assert action.shape == (1, 4) and torch.isfinite(action).all()


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory) -> Path:
    import lerobot_env_embodied  # noqa: F401  (a broken install fails, it does not skip)

    return _train(recorded_fetch(), "local/fetch_px", tmp_path_factory.mktemp("tok_vla_e2e"))


def test_lerobot_train_on_fetch_writes_a_loadable_checkpoint(checkpoint):
    names = {p.name for p in checkpoint.iterdir()}
    assert {
        "config.json",
        "model.safetensors",
        "policy_preprocessor.json",
        "action_tokenizer",
        "vlm",
    } <= names
    policy = TokVLAPolicy.from_pretrained(checkpoint)
    assert isinstance(policy.config, TokVLAConfig) and policy.config.chunk_size == 8
    tokenizer = policy.processor.tokenizer
    for word in INSTRUCTION.split():  # the tiny vocabulary was built from the dataset's task strings
        assert tokenizer.convert_tokens_to_ids(word) != tokenizer.unk_token_id, word
    # the default (quantile) tokenizer's range is the dataset's action min / max (its 0 and 1 quantiles)
    stats = json.loads((recorded_fetch() / "meta" / "stats.json").read_text())["action"]
    wide = [i for i, (lo, hi) in enumerate(zip(stats["min"], stats["max"], strict=True)) if hi - lo > 1e-3]
    assert wide  # (a constant dimension gets a minimal width instead)
    for i in wide:
        assert policy.action_tokenizer.low[i] == pytest.approx(stats["min"][i])
        assert policy.action_tokenizer.high[i] == pytest.approx(stats["max"][i])
    assert json.loads((checkpoint / "train_config.json").read_text())["policy"]["type"] == "tok_vla"


def test_instruction_reaches_the_prompt_in_lerobot_rollouts(checkpoint, monkeypatch):
    from lerobot.envs.configs import EnvConfig
    from lerobot.envs.factory import make_env, make_env_pre_post_processors
    from lerobot.scripts.lerobot_eval import eval_policy

    from lerobot_embodied.plugins import register_plugins

    register_plugins()
    policy = TokVLAPolicy.from_pretrained(checkpoint)
    pre, post = make_pre_post_processors(policy.config, pretrained_path=str(checkpoint))
    env_cfg = EnvConfig.get_choice_class("fetch")(
        task="FetchReach-v4", obs_type="pixels_agent_pos", observation_height=32, observation_width=32
    )
    envs = make_env(env_cfg, n_envs=1, use_async_envs=False)
    env = next(iter(next(iter(envs.values())).values()))
    env_pre, env_post = make_env_pre_post_processors(env_cfg=env_cfg, policy_cfg=policy.config)
    seen: list[str] = []
    real = policy._tasks

    def spy(batch, B):  # noqa: N803  (the instructions encode_prefix builds the prompt ids from)
        tasks = real(batch, B)
        seen.extend(policy.prompt_text(t) for t in tasks)
        return tasks

    monkeypatch.setattr(policy, "_tasks", spy)
    try:
        with torch.no_grad():
            info = eval_policy(env, policy, env_pre, env_post, pre, post, n_episodes=1, start_seed=0)
    finally:
        env.close()
    assert len(info["per_episode"]) == 1
    assert len(seen) >= 50 // policy.config.n_action_steps  # one prompt per re-plan
    assert all(
        t == f"What action should the robot take to {INSTRUCTION}?" for t in seen
    )  # state: vector tokens


@pytest.mark.slow  # ~30 s of lerobot-eval start-up; LeRobot's own rollout loop runs on fetch in the default tier above
def test_lerobot_eval_on_fetch(checkpoint, tmp_path):
    _run(
        [
            str(BIN / "lerobot-eval"),
            f"--policy.path={checkpoint}",
            "--env.type=fetch",
            "--env.task=FetchReach-v4",
            "--env.obs_type=pixels_agent_pos",
            "--env.observation_height=32",
            "--env.observation_width=32",
            "--eval.n_episodes=2",
            "--eval.batch_size=1",
            "--eval.use_async_envs=false",
            f"--output_dir={tmp_path / 'eval'}",
        ],
        cwd=tmp_path,
    )
    info = json.loads((tmp_path / "eval" / "eval_info.json").read_text())
    assert len(info["per_task"][0]["metrics"]["successes"]) == 2

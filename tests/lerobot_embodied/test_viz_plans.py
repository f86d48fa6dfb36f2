"""Rerun rollout overlays for the suite's own policies: the planned chunk (and tok_vla's tokens) in the ``.rrd``.

Each policy type is saved untrained (a tiny config, Fetch features, identity statistics) as a ``pretrained_model``
folder, rolled out for one seeded FetchReach-v4 episode by ``record_rollout``, and the recording is read back
with Rerun's own reader.
"""

import math

import pytest
import torch
from dagger_helpers import TINY_LEARNER_FIELDS
from lerobot.policies.factory import make_policy
from lerobot.utils.random_utils import set_seed
from lerobot_env_embodied import FetchEnv
from lerobot_policy_dagger import DaggerConfig
from lerobot_policy_mlp import MlpConfig
from lerobot_policy_rh_diffusion import RhDiffusionConfig
from lerobot_policy_tok_vla import TokVLAConfig
from rerun_readback import rrd_rows
from tiny import save_untrained

from lerobot_embodied.viz import planned_chunk, planned_tokens, record_rollout

TINY_RH = {**TINY_LEARNER_FIELDS, "device": "cpu", "push_to_hub": False}
IMAGE = 32


def _case(policy_type: str):
    """(policy config, env config, H, Ta) of one tiny case."""
    if policy_type == "rh_diffusion":
        return RhDiffusionConfig(**TINY_RH), FetchEnv(task="FetchReach-v4"), 8, 4
    if policy_type == "mlp":  # keeps only the Ta executed actions of a prediction: H = Ta here
        mlp = MlpConfig(horizon=4, n_action_steps=4, hidden_dims=(32,), device="cpu", push_to_hub=False)
        return mlp, FetchEnv(task="FetchReach-v4"), 4, 4
    if policy_type == "dagger":
        return (
            DaggerConfig(learner=RhDiffusionConfig(**TINY_RH), device="cpu"),
            FetchEnv(task="FetchReach-v4"),
            8,
            4,
        )
    env = FetchEnv(
        task="FetchReach-v4", obs_type="pixels_agent_pos", observation_height=IMAGE, observation_width=IMAGE
    )
    cfg = TokVLAConfig(
        chunk_size=4,
        n_action_steps=2,
        tiny_image_size=IMAGE,
        temperature=1.0,
        device="cpu",
        push_to_hub=False,
    )
    return cfg, env, 4, 2


@pytest.mark.parametrize("policy_type", ["rh_diffusion", "tok_vla", "dagger", "mlp"])
def test_rollout_recording_holds_the_planned_chunks(policy_type, tmp_path):
    cfg, env_cfg, horizon, ta = _case(policy_type)
    ckpt = save_untrained(cfg, env_cfg, tmp_path / "pretrained_model")
    rrd = tmp_path / "rollout.rrd"
    record = record_rollout(str(ckpt), env_cfg, seed=3, save=rrd)
    rows = rrd_rows(rrd)
    assert rows["/action/0"] == record.steps
    assert rows["/expert/action/0"] == record.steps  # the expert's label in every visited state
    chunks = sorted({e for e in rows if e.startswith("/policy/plan/0/chunk_")})
    starts = list(
        range(1, record.steps, ta)
    )  # a plan made at steps 0, Ta, 2 Ta, ...; its remainder from t + 1
    assert chunks == [f"/policy/plan/0/chunk_{t:04d}" for t in starts]
    assert {e for e in rows if e.startswith("/policy/plan/3/")} == {c.replace("/0/", "/3/") for c in chunks}
    assert record.plans == math.ceil(record.steps / ta)
    assert rows["/policy/plan/0/chunk_0001"] == horizon - 1  # the whole remainder of the first chunk
    if policy_type == "tok_vla":  # the policy's own camera, no extra render
        assert "/camera" not in rows and rows["/observation.image"] == record.steps
    else:  # a state-only policy: the env's rendered frame at every step
        assert rows["/camera"] == record.steps
    if policy_type == "tok_vla":
        assert rows["/policy/plan/tokens"] == len(starts)
    else:
        assert "/policy/plan/tokens" not in rows


@pytest.mark.parametrize("policy_type", ["rh_diffusion", "tok_vla", "dagger", "mlp"])
def test_planned_actions_are_the_unexecuted_remainder_of_the_chunk(policy_type, tmp_path):
    from lerobot.envs.factory import make_env
    from lerobot.envs.utils import preprocess_observation

    cfg, env_cfg, horizon, ta = _case(policy_type)
    torch.manual_seed(0)
    policy = make_policy(cfg, env_cfg=env_cfg).eval()
    envs = make_env(env_cfg, n_envs=1, use_async_envs=False)
    env = next(iter(next(iter(envs.values())).values()))
    raw, _ = env.reset(seed=0)
    obs = {k: v.float() if torch.is_tensor(v) else v for k, v in preprocess_observation(raw).items()}
    obs["task"] = ["reach the goal"]
    set_seed(1)  # LeRobot's seed fixes the sampling (item 2)
    policy.reset()
    assert planned_chunk(policy) is None  # nothing planned before the first step
    taken = []
    for step in range(ta + 1):
        taken.append(policy.select_action(obs))
        plan = planned_chunk(policy)  # (H', A)
        k = step % ta + 1  # actions of the current chunk already returned
        if k == horizon:  # mlp with H = Ta: the chunk is used up
            assert plan is None
            continue
        assert plan.shape == (horizon - k, taken[-1].shape[-1])
        if step == 0:
            first = plan
        if step == ta - 1:  # same chunk, Ta - 1 steps later: its tail, unchanged (H > Ta)
            torch.testing.assert_close(
                torch.as_tensor(plan), torch.as_tensor(first[ta - 1 :]), rtol=0, atol=0
            )
    env.close()
    torch.testing.assert_close(taken[1][0], torch.as_tensor(first[0]), rtol=0, atol=0)  # plan[0] ran next
    codes = planned_tokens(policy)
    assert (codes is not None) == (policy_type == "tok_vla")

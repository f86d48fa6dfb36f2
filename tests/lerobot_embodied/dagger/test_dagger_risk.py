"""Risk-gated querying: the learner asks for the expert only where its sampled chunks disagree, under a budget."""

import re

import numpy as np
import pytest
from dagger_helpers import tiny_run

from lerobot_embodied.dagger.config import DaggerRunError
from lerobot_embodied.dagger.loop import run_dagger
from lerobot_embodied.dagger.rollout import Gate


def test_gate_grants_holds_within_the_budget():
    gate = Gate("risk", 0.1, hold=8, budget=20)
    assert gate.grant(False) == 0 and gate.spent == 0
    assert [gate.grant(True) for _ in range(4)] == [8, 8, 4, 0] and gate.spent == 20
    assert Gate("risk", 0.1, hold=3).grant(True) == 3  # no budget: unlimited


def test_risk_gated_needs_a_sampling_learner_and_valid_options(tmp_path):
    from lerobot.policies.act.configuration_act import ACTConfig
    from lerobot_policy_dagger import DaggerConfig

    with pytest.raises(DaggerRunError, match=re.escape("policy.learner.type=rh_diffusion (got 'act')")):
        run_dagger(tiny_run(tmp_path / "a", variant="risk_gated", policy=DaggerConfig(learner=ACTConfig())))
    with pytest.raises(DaggerRunError, match="risk_samples must be >= 2"):
        run_dagger(tiny_run(tmp_path / "b", variant="risk_gated", risk_samples=1))
    with pytest.raises(DaggerRunError, match="query_budget must be >= 0 or None, got -5"):
        run_dagger(tiny_run(tmp_path / "c", variant="risk_gated", query_budget=-5))


@pytest.mark.timeout(400)
def test_risk_gated_round_spends_exactly_its_budget_and_gates_on_disagreement(tmp_path):
    import torch
    from lerobot.datasets.lerobot_dataset import LeRobotDataset
    from lerobot_env_embodied import FetchEnv

    from lerobot_embodied.dagger.rollout import learner_disagreement, load_learner, run_batch

    out = tmp_path / "risk"
    cfg = tiny_run(
        out, rounds=1, beta="0.5", variant="risk_gated", risk_threshold=0.0, query_budget=30, risk_hold=8
    )
    records = run_dagger(cfg)
    r1 = records[1]
    # threshold 0: every step is uncertain, so requests of 8 steps are granted until the 30 labels are spent.
    assert r1["expert_labels"] == 30 and r1["takeovers"] == 4
    ds = LeRobotDataset("local/dagger_test", root=out / "dataset")
    hf = ds.hf_dataset.with_format(None)
    rows = [r for r in hf if np.ravel(r["round"])[0] == 1]
    assert len(rows) == 30 and all(
        np.ravel(r["intervention"])[0] for r in rows
    )  # the expert acted where asked
    lengths = np.bincount([r["episode_index"] for r in rows])
    assert sorted(lengths[lengths > 0].tolist()) == [
        14,
        16,
    ]  # 2 envs asking at once: holds 8+8 and 8+6, merged

    env_cfg = FetchEnv(task="FetchReach-v4")
    bundle = load_learner(r1["checkpoint"], env_cfg)
    envs = [__import__("gymnasium").make(env_cfg.gym_id, disable_env_checker=True, **env_cfg.gym_kwargs)]
    try:
        never, _ = run_batch(envs, [5], env_cfg=env_cfg, learner=bundle, beta=0.0, rngs=[np.random.default_rng(0)],
                             gate=Gate("risk", 1e9, hold=8))  # fmt: skip
        assert never[0].expert_labels == 0 and never[0].length == 50
        always, _ = run_batch(envs, [5], env_cfg=env_cfg, learner=bundle, beta=0.0, rngs=[np.random.default_rng(0)],
                              gate=Gate("risk", 0.0, hold=8))  # fmt: skip
        assert always[0].expert_labels == always[0].length == 50 and always[0].expert_executed == 50
    finally:
        envs[0].close()

    # 6 in Reach's relative layout
    de = bundle["policy"].config.input_features["observation.environment_state"].shape[0]
    obs = {"observation.state": torch.zeros(3, 10), "observation.environment_state": torch.zeros(3, de)}
    d1 = learner_disagreement(bundle, [obs], 6, torch.Generator().manual_seed(1))
    d2 = learner_disagreement(bundle, [obs], 6, torch.Generator().manual_seed(1))
    assert d1.shape == (3,) and np.all(np.isfinite(d1)) and np.all(d1 > 0)
    np.testing.assert_array_equal(d1, d2)  # seeded

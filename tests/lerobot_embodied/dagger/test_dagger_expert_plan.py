"""``labels=expert_plan``: every labelled frame stores the expert's own H-step plan from its state, a chunked learner
trains on it instead of LeRobot's action window, and each labelled state costs H expert queries."""

from __future__ import annotations

import json

import numpy as np
import pytest
from dagger_helpers import tiny_learner, tiny_run

from lerobot_embodied.dagger.config import DaggerRunError
from lerobot_embodied.dagger.loop import run_dagger
from lerobot_embodied.dagger.rollout import run_batch

H = 8  # the tiny learner's horizon


def _rollout(cfg, seeds, *, plan: int, beta: float = 1.0, learner=None):
    import gymnasium as gym

    from lerobot_embodied.dagger.aggregate import dagger_features

    envs = [gym.make(cfg.gym_id, disable_env_checker=True, **cfg.gym_kwargs) for _ in seeds]
    try:
        results, _ = run_batch(envs, seeds, env_cfg=cfg, learner=learner, beta=beta,
                               rngs=[np.random.default_rng(s) for s in seeds],
                               record={"round": 0, "beta": beta},
                               features=dagger_features(cfg, plan_horizon=plan), plan_horizon=plan)  # fmt: skip
    finally:
        for e in envs:
            e.close()
    return results


def test_plans_are_the_experts_executed_steps_and_planning_changes_nothing_else():
    """Pure expert rollouts on the deterministic FetchPush: frame t's plan row k is the label executed at t + k
    (while the episode lasts), row 0 is the label, and the frames equal those of a run without plans."""
    from lerobot_env_embodied import FetchEnv

    cfg = FetchEnv(task="FetchPush-v4", episode_length=20)
    planned = _rollout(cfg, [3, 4], plan=H)
    plain = _rollout(cfg, [3, 4], plan=0)
    for res, ref in zip(planned, plain):
        frames = res.frames
        actions = np.stack([f["action"] for f in frames])  # (T, A)
        plans = np.stack([f["expert_plan"] for f in frames])  # (T, H, A)
        assert plans.shape == (20, H, 4)
        for t in range(len(frames)):
            k = min(H, len(frames) - t)
            np.testing.assert_array_equal(plans[t, :k], actions[t : t + k])
        assert res.expert_labels == 20 and res.expert_queries == 20 * H
        assert ref.expert_queries == 20 and "expert_plan" not in ref.frames[0]
        for f, g in zip(frames, ref.frames):
            for key in g:
                if isinstance(g[key], np.ndarray):
                    assert np.array_equal(f[key], g[key]), key


def test_hg_dagger_plans_only_its_takeover_frames():
    """HG-DAgger keeps only takeover frames: exactly those are planned, H queries each."""
    import torch
    from lerobot_env_embodied import FetchEnv

    from lerobot_embodied.dagger.rollout import Gate

    class _Zero:
        def reset(self):
            pass

        def select_action(self, obs):
            return torch.zeros(obs["observation.state"].shape[0], 4)

    ident = lambda x: x  # noqa: E731
    bundle = {"policy": _Zero(), "pre": ident, "post": ident, "env_pre": ident, "env_post": ident}
    cfg = FetchEnv(task="FetchReach-v4", episode_length=12)
    import gymnasium as gym

    from lerobot_embodied.dagger.aggregate import dagger_features

    envs = [gym.make(cfg.gym_id, disable_env_checker=True, **cfg.gym_kwargs) for _ in range(2)]
    try:
        results, _ = run_batch(envs, [0, 1], env_cfg=cfg, learner=bundle, beta=0.0,
                               rngs=[np.random.default_rng(s) for s in (0, 1)], gate=Gate("hg", 0.5),
                               record={"round": 1, "beta": 0.0},
                               features=dagger_features(cfg, plan_horizon=4), plan_horizon=4)  # fmt: skip
    finally:
        for e in envs:
            e.close()
    for res in results:
        assert 0 < res.expert_labels < res.length  # the expert took over some frames, not all
        assert len(res.frames) == res.expert_labels and res.expert_queries == 4 * res.expert_labels
        for f in res.frames:
            assert f["expert_plan"].shape == (4, 4) and np.array_equal(f["expert_plan"][0], f["action"])


def test_a_run_stores_plans_trains_on_them_and_counts_h_queries_per_label(tmp_path):
    """One tiny round on FetchReach: the aggregate's plan column, the training batch, the budget in rounds.json."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from lerobot_embodied.dagger.aggregate import read_provenance
    from lerobot_embodied.fast_data import InMemoryWindows

    out = tmp_path / "run"
    records = run_dagger(tiny_run(out, rounds=1, beta="0.5", labels="expert_plan"))
    data = json.loads((out / "rounds.json").read_text())
    assert data["config"]["labels"] == "expert_plan"
    frames = read_provenance(out / "dataset")["round"]
    for rec in records:
        stored = int((frames == rec["round"]).sum())
        assert rec["frames"] == stored and rec["queries_per_label"] == H
        assert rec["expert_labels_spent"] == H * stored  # every stored frame was planned: H queries each
    assert records[-1]["expert_labels_spent_total"] == H * len(frames)
    ts = {"action": [d / 25 for d in range(H)]}
    ds = LeRobotDataset("local/dagger_test", root=out / "dataset", delta_timestamps=ts)
    assert ds.fps == 25
    windows = InMemoryWindows(ds, action_plan="expert_plan")
    batch = windows.batch(list(range(len(ds))))
    plans = InMemoryWindows(ds).batch(list(range(len(ds))))["expert_plan"]  # (F, H, A) as stored
    assert batch["action"].shape == plans.shape == (len(ds), H, 4)
    assert np.array_equal(batch["action"].numpy(), plans.numpy()) and not batch["action_is_pad"].any()
    assert np.array_equal(plans[:, 0].numpy(), windows.columns["action"].numpy())  # row 0 is the label


def test_window_labels_stay_the_default_and_cost_one_query_each(tmp_path):
    cfg = tiny_run(tmp_path)
    assert cfg.labels == "window" and cfg.plan_horizon == 0
    assert tiny_run(tmp_path, labels="expert_plan").plan_horizon == H
    bare = tiny_run(tmp_path, labels="expert_plan", policy=tiny_learner(horizon=12, n_action_steps=4))
    assert bare.plan_horizon == 12


@pytest.mark.parametrize(
    ("overrides", "match"),
    [
        ({"labels": "plan"}, "labels must be one of window, expert_plan, got 'plan'"),
        ({"fast_data": "false"}, "use fast_data=auto, or labels=window"),
        ({"video": True}, "use video=false, or labels=window"),
        ({"variant": "human_gated", "n_envs": 1}, "a person at a teleoperator cannot plan"),
        ({"variant": "risk_gated", "query_budget": 10}, "query_budget=10 counts labelled states"),
    ],
)
def test_bad_combinations_are_refused_with_the_fix(tmp_path, overrides, match):
    labels = overrides.pop("labels", "expert_plan")
    with pytest.raises(DaggerRunError, match=match):
        run_dagger(tiny_run(tmp_path / "run", labels=labels, **overrides))
    assert not (tmp_path / "run").exists()  # refused before anything was written


def test_a_one_step_learner_is_refused(tmp_path):
    from lerobot_policy_dagger import DaggerConfig
    from lerobot_policy_mlp import MlpConfig

    policy = DaggerConfig(learner=MlpConfig(horizon=1, n_action_steps=1, device="cpu"), device="cpu")
    with pytest.raises(DaggerRunError, match=r"predicts one action per state.*use labels=window"):
        run_dagger(tiny_run(tmp_path / "run", labels="expert_plan", policy=policy))


def test_an_env_without_a_planner_is_refused():
    import gymnasium as gym

    from lerobot_embodied.dagger.collect import make_envs

    class _NoPlan(gym.Env):
        observation_space = gym.spaces.Box(-1, 1, (2,))
        action_space = gym.spaces.Box(-1, 1, (2,))

        def expert_action(self):
            return np.zeros(2, np.float32)

    gym.register("test_dagger_expert_plan/NoPlan-v0", entry_point=_NoPlan)

    class _Cfg:
        type, task, gym_id, gym_kwargs = "noplan", "NoPlan-v0", "test_dagger_expert_plan/NoPlan-v0", {}

    assert len(make_envs(_Cfg, 1)) == 1  # labels=window: an expert_action() is enough
    with pytest.raises(
        DaggerRunError, match=r"has no expert_plan\(\); labels=expert_plan needs .*labels=window"
    ):
        make_envs(_Cfg, 1, need_plan=True)


def test_help_text_says_what_the_budget_counts(capsys):
    from lerobot_embodied.commands.dagger import main

    assert main(["--help"]) == 0
    text = " ".join(capsys.readouterr().out.split())
    assert "labels" in text and "expert_plan" in text
    assert "expert_labels_spent counts queries (H per labelled state)" in text

"""The round loop end to end on tiny settings (FetchReach-v4, a tiny rh_diffusion, 3 training steps per round)."""

import json

import numpy as np
import pytest
from dagger_helpers import tiny_run

from lerobot_embodied.dagger.aggregate import PROVENANCE_FEATURES, episodes_per_round
from lerobot_embodied.dagger.config import DaggerRunError
from lerobot_embodied.dagger.loop import run_dagger


@pytest.fixture(scope="module")
def two_rounds(tmp_path_factory):
    out = tmp_path_factory.mktemp("dagger_run")
    cfg = tiny_run(out)
    seen = []
    records = run_dagger(cfg, on_round=seen.append)
    return cfg, out, records, seen


def _load(out):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    return LeRobotDataset("local/dagger_test", root=out / "dataset")


def test_two_round_loop_writes_every_output(two_rounds):
    from lerobot_env_embodied import do_nothing_floor

    cfg, out, records, seen = two_rounds
    # The floor is the do-nothing outcome of exactly the evaluation seeds (first_eval_seed + j), in that order.
    floor = do_nothing_floor(cfg.env, [cfg.first_eval_seed + j for j in range(cfg.eval_episodes)])
    assert [r["round"] for r in records] == [0, 1, 2] and seen == records
    on_disk = json.loads((out / "rounds.json").read_text())
    assert on_disk["rounds"] == records
    assert on_disk["config"]["learner_type"] == "rh_diffusion"
    assert [r["beta"] for r in records] == pytest.approx([1.0, 0.5, 0.25])
    assert [r["expert_labels_total"] for r in records] == [100, 200, 300]  # 2 x 50-step episodes per round
    for r in records:
        assert 0.0 <= r["ci_low"] <= r["success_rate"] <= r["ci_high"] <= 1.0
        assert r["eval_episodes"] == 2 and len(r["eval_successes"]) == 2
        # the do-nothing floor of the evaluation seeds, and the successes beyond it
        assert r["floor"] == sum(floor)
        assert r["beyond_floor"] == sum(1 for ok, z in zip(r["eval_successes"], floor) if ok and not z)
        assert (
            out / "checkpoints" / f"round_{r['round']}" / "pretrained_model" / "model.safetensors"
        ).exists()
    png = (out / "learning_curve.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n"


def test_checkpoint_is_a_dagger_policy_that_loads_like_any(two_rounds):
    from lerobot.configs.policies import PreTrainedConfig

    _cfg, _out, records, _ = two_rounds
    cfg = PreTrainedConfig.from_pretrained(records[-1]["checkpoint"])
    assert cfg.type == "dagger" and cfg.learner.type == "rh_diffusion"
    assert cfg.learner.input_features and cfg.learner.output_features


def test_provenance_columns_present_and_correct(two_rounds):
    _cfg, out, records, _ = two_rounds
    ds = _load(out)
    for key in (*PROVENANCE_FEATURES, "executed_action", "action", "episode_seed"):
        assert key in ds.features
    assert not any(k.startswith(("action", "observation")) for k in PROVENANCE_FEATURES)
    hf = ds.hf_dataset.with_format(None)
    rounds = np.array([np.ravel(x)[0] for x in hf["round"]])
    beta = np.array([np.ravel(x)[0] for x in hf["beta"]])
    inter = np.array([np.ravel(x)[0] for x in hf["intervention"]]).astype(bool)
    label = np.array(hf["action"], dtype=np.float32)
    executed = np.array(hf["executed_action"], dtype=np.float32)
    assert set(hf["labeler"]) == {"scripted_expert"}
    assert np.bincount(rounds).tolist() == [100, 100, 100]
    for r in records:
        assert np.allclose(beta[rounds == r["round"]], r["beta"])
        assert int(inter[rounds == r["round"]].sum()) == r["expert_executed"]
    assert inter[rounds == 0].all()  # round 0 = pure expert
    assert np.allclose(executed[inter], label[inter])  # the expert acted: executed == label
    mixed = (rounds > 0) & ~inter
    assert mixed.any() and not np.allclose(
        executed[mixed], label[mixed]
    )  # the learner acted; label kept apart


def test_aggregation_keeps_every_earlier_episode(two_rounds):
    _cfg, out, _records, _ = two_rounds
    per_round = episodes_per_round(out / "dataset")
    assert per_round == {
        0: [0, 1],
        1: [100_000, 100_001],
        2: [200_000, 200_001],
    }
    assert _load(out).num_episodes == 6


def test_finished_run_refuses_to_restart_and_resume_is_a_no_op(two_rounds):
    cfg, _out, records, _ = two_rounds
    with pytest.raises(DaggerRunError, match="resume=true"):
        run_dagger(cfg)
    cfg.resume = True
    assert run_dagger(cfg) == records
    cfg.resume = False


@pytest.mark.parametrize(
    ("answer", "match"),
    [
        (lambda: np.zeros(3, np.float32), r"shape \(3,\).*expected \(4,\)"),
        (lambda: np.array([0.0, np.inf, 0.0, 0.0]), "non-finite"),
        ("raise", "raised ZeroDivisionError"),
    ],
)
def test_bad_expert_stops_with_a_clear_error_and_keeps_completed_episodes(
    tmp_path, monkeypatch, answer, match
):
    from lerobot_embodied.dagger import ExpertError

    env_cls = _fetch_env_class()
    original = env_cls.expert_action
    calls = {"n": 0}

    def flaky(self):
        calls["n"] += 1
        if calls["n"] <= 50:  # the first episode (n_envs=1, 50 steps) is fine
            return original(self)
        if answer == "raise":
            return 1 / 0
        return answer()

    monkeypatch.setattr(env_cls, "expert_action", flaky)
    cfg = tiny_run(tmp_path, n_envs=1, rounds=0, beta="constant:0.5")
    with pytest.raises(ExpertError, match=match):
        run_dagger(cfg)
    assert episodes_per_round(tmp_path / "dataset") == {0: [0]}
    assert _load(tmp_path).num_episodes == 1


def _fetch_env_class():
    import gymnasium as gym
    from lerobot_env_embodied import FetchEnv

    cfg = FetchEnv(task="FetchReach-v4")
    env = gym.make(cfg.gym_id, disable_env_checker=True, **cfg.gym_kwargs)
    cls = type(env.unwrapped)
    env.close()
    return cls


@pytest.mark.slow
def test_round_checkpoint_evaluates_with_lerobot_eval(two_rounds, tmp_path):
    from lerobot_embodied.cli import main

    _cfg, _out, records, _ = two_rounds
    args = [
        "eval",
        f"policy.path={records[-1]['checkpoint']}",
        "env=fetch",
        "env.task=FetchReach-v4",
        "eval.n_episodes=2",
        "eval.batch_size=2",
        f"output_dir={tmp_path / 'eval'}",
    ]
    assert main(args) == 0
    info = json.loads((tmp_path / "eval" / "eval_info.json").read_text())
    assert len(info["per_task"][0]["metrics"]["successes"]) == 2

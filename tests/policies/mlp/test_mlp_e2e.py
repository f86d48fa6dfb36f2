"""End to end on recorded FetchReach-v4 demos: `lerobot train policy=mlp` (fast data path) -> `lerobot eval`;
LeRobot's item layout through the in-memory windows for per-step and chunked configs; a tiny DAgger run."""

import json
from pathlib import Path

import pytest
import torch
from cli_run import BIN, run_ok
from lerobot.utils.constants import ACTION, OBS_ENV_STATE, OBS_STATE


@pytest.fixture(scope="module")
def reach_demos_2(recorded_demos) -> tuple[str, Path]:
    """(repo_id, root) of 2 FetchReach-v4 expert episodes (seeds 0, 1)."""
    d = recorded_demos("FetchReach-v4", 2, 0, repo_id="local/mlp_reach2")
    return d.repo_id, d.root


@pytest.fixture(scope="module")
def mlp_checkpoint(recorded_demos, tiny_checkpoint) -> Path:
    demos = recorded_demos("FetchReach-v4", 2, 0, repo_id="local/mlp_reach2")
    trained = tiny_checkpoint(
        demos, ["policy=mlp", "policy.device=cpu", "batch_size=16", "num_workers=0"], 20
    )
    assert "fast data path" in trained.log
    return trained.pretrained


def test_lerobot_train_writes_an_mlp_checkpoint_with_lerobot_processors(mlp_checkpoint):
    from lerobot.policies.factory import make_pre_post_processors
    from lerobot_policy_mlp import MlpConfig
    from lerobot_policy_mlp.modeling_mlp import MlpPolicy

    names = {p.name for p in mlp_checkpoint.iterdir()}
    assert {
        "config.json",
        "model.safetensors",
        "policy_preprocessor.json",
        "policy_postprocessor.json",
    } <= names
    policy = MlpPolicy.from_pretrained(mlp_checkpoint).eval()
    assert isinstance(policy.config, MlpConfig) and policy.config.horizon == 1
    assert set(policy.config.input_features) == {OBS_STATE, OBS_ENV_STATE}
    pre, post = make_pre_post_processors(policy.config, pretrained_path=str(mlp_checkpoint))
    state_dim = policy.config.input_features[OBS_STATE].shape[0]
    env_dim = policy.config.input_features[OBS_ENV_STATE].shape[0]
    action = post(
        policy.select_action(pre({OBS_STATE: torch.zeros(state_dim), OBS_ENV_STATE: torch.zeros(env_dim)}))
    )
    assert action.shape == (1, 4) and torch.isfinite(action).all()


def test_lerobot_eval_runs_the_trained_mlp_on_fetch(mlp_checkpoint, tmp_path):
    """The eval's outcomes are the env's (sparse reward agrees with success), on seeds 1000 and 1001, and the
    deterministic mlp replayed in this process on those seeds gives the same successes and rewards; the floor line
    counts the same episodes."""
    from eval_checks import check_fetch_metrics, metrics, replay
    from lerobot_env_embodied import FetchEnv, do_nothing_floor

    from lerobot_embodied.floors import floor_summary

    out = tmp_path / "eval"
    proc = run_ok(
        [str(BIN / "lerobot"), "eval", f"policy.path={mlp_checkpoint}", "env=fetch", "env.task=FetchReach-v4",
         "eval.n_episodes=2", "eval.batch_size=2", f"output_dir={out}"],
        cwd=tmp_path,
    )  # fmt: skip
    m = metrics(out)
    check_fetch_metrics(m, n=2)
    env_cfg = FetchEnv(task="FetchReach-v4")
    again = replay(mlp_checkpoint, env_cfg, [1000, 1001])
    assert [r["success"] for r in again] == [bool(s) for s in m["successes"]]
    assert [r["return"] for r in again] == pytest.approx(m["sum_rewards"])
    floor = do_nothing_floor(env_cfg, [1000, 1001])
    assert proc.stdout.strip().splitlines()[-1] == floor_summary(m["successes"], floor)


@pytest.mark.parametrize(("to", "h", "ta"), [(1, 1, 1), (2, 4, 2)])
def test_in_memory_windows_give_the_shapes_the_config_asks_for(reach_demos_2, to, h, ta):
    """The fast data path's items follow the delta indices: action (B, A) for H = 1, (B, H, A) + pad otherwise."""
    from lerobot.datasets.dataset_metadata import LeRobotDatasetMetadata
    from lerobot.datasets.factory import resolve_delta_timestamps
    from lerobot.datasets.lerobot_dataset import LeRobotDataset
    from lerobot.policies.factory import make_policy
    from lerobot_policy_mlp import MlpConfig

    from lerobot_embodied.fast_data import InMemoryWindows

    repo_id, root = reach_demos_2
    meta = LeRobotDatasetMetadata(repo_id, root=root)
    cfg = MlpConfig(
        n_obs_steps=to, horizon=h, n_action_steps=ta, hidden_dims=(32,), device="cpu", push_to_hub=False
    )
    ds = LeRobotDataset(repo_id, root=root, delta_timestamps=resolve_delta_timestamps(cfg, meta))
    batch = InMemoryWindows(ds).batch(list(range(8)))
    a = meta.features[ACTION]["shape"][0]
    assert batch[ACTION].shape == ((8, a) if h == 1 else (8, h, a))
    assert batch[OBS_STATE].ndim == (2 if to == 1 else 3)
    policy = make_policy(cfg, ds_meta=meta)
    loss, _ = policy.forward(batch)
    assert torch.isfinite(loss)


def test_tiny_dagger_run_with_an_mlp_learner(tmp_path):
    from lerobot_env_embodied import FetchEnv
    from lerobot_policy_dagger import DaggerConfig
    from lerobot_policy_mlp import MlpConfig

    from lerobot_embodied.dagger.config import DaggerRunConfig
    from lerobot_embodied.dagger.loop import run_dagger

    learner = MlpConfig(hidden_dims=(32, 32), device="cpu", push_to_hub=False)
    cfg = DaggerRunConfig(
        env=FetchEnv(task="FetchReach-v4"), policy=DaggerConfig(learner=learner, device="cpu"), rounds=1,
        episodes_per_round=1, beta="0.5", steps_per_round=3, batch_size=8, eval_episodes=1, n_envs=1,
        out=str(tmp_path / "dagger"), repo_id="local/dagger_mlp",
    )  # fmt: skip
    records = run_dagger(cfg)
    assert [r["round"] for r in records] == [0, 1]
    assert [r["expert_labels_total"] for r in records] == [50, 100]
    ckpt = Path(records[-1]["checkpoint"])
    assert json.loads((ckpt / "config.json").read_text())["learner"]["type"] == "mlp"

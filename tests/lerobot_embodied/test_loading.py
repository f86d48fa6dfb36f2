"""lerobot_embodied.loading: one typed loader for a policy and its processors (issue 17 item 3)."""

import pytest
import torch
from lerobot.configs.types import FeatureType, PolicyFeature
from lerobot.utils.constants import ACTION, OBS_ENV_STATE, OBS_STATE
from lerobot_env_embodied import FetchEnv, ObstacleEnv
from lerobot_policy_mlp import MlpConfig, make_mlp_pre_post_processors
from lerobot_policy_mlp.modeling_mlp import MlpPolicy

from lerobot_embodied.args import CliError
from lerobot_embodied.compare import _load_policy
from lerobot_embodied.dagger.rollout import load_learner
from lerobot_embodied.loading import LoadedPolicy, load_policy


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory):
    """A tiny untrained mlp saved like lerobot-train's pretrained_model folder, for FetchReach-v4 (relative layout)."""
    path = tmp_path_factory.mktemp("mlp") / "pretrained_model"
    cfg = MlpConfig(input_features={OBS_STATE: PolicyFeature(FeatureType.STATE, (10,)),
                                    OBS_ENV_STATE: PolicyFeature(FeatureType.ENV, (6,))},
                    output_features={ACTION: PolicyFeature(FeatureType.ACTION, (4,))}, hidden_dims=(8,),
                    device="cpu", push_to_hub=False)  # fmt: skip
    policy = MlpPolicy(cfg)
    policy.save_pretrained(path)
    stats = {k: {"min": -torch.ones(ft.shape), "max": torch.ones(ft.shape), "mean": torch.zeros(ft.shape),
                 "std": torch.ones(ft.shape)} for k, ft in {**cfg.input_features, **cfg.output_features}.items()}  # fmt: skip
    pre, post = make_mlp_pre_post_processors(cfg, dataset_stats=stats)
    pre.save_pretrained(path)
    post.save_pretrained(path)
    return str(path)


def test_one_loader_for_compare_dagger_and_the_rerun_recorder(checkpoint):
    env_cfg = FetchEnv(task="FetchReach-v4")
    loaded = load_policy(checkpoint, env_cfg, device="cpu")
    assert isinstance(loaded, LoadedPolicy) and not loaded.policy.training
    assert loaded["policy"] is loaded.policy  # mapping-style access for older callers
    for other in (load_learner(checkpoint, env_cfg), _load_policy(checkpoint, env_cfg, "cpu")):
        assert isinstance(other, LoadedPolicy) and type(other.policy) is MlpPolicy
        torch.testing.assert_close(other.policy.state_dict(), loaded.policy.state_dict())


def test_compare_names_a_missing_checkpoint(tmp_path):
    with pytest.raises(CliError, match="Cannot load policy"):
        _load_policy(str(tmp_path / "missing"), FetchEnv(task="FetchReach-v4"), None)


@pytest.mark.parametrize(
    ("env_cfg", "phrase"),
    [
        (FetchEnv(task="FetchPush-v4"), "(observation.environment_state: 6 entries trained, 15 given)"),
        (
            ObstacleEnv(),
            "(action: 4 entries trained, 2 given; observation.environment_state: 6 entries trained, 2 given; "
            "observation.state: 10 entries trained, 4 given)",
        ),
        (FetchEnv(task="FetchReach-v4", obs_layout="world"), "6 entries trained, 3 given"),
    ],
)
def test_a_checkpoint_of_another_task_is_refused_before_its_weights_load(checkpoint, env_cfg, phrase):
    """Issue 35: a FetchReach checkpoint on FetchPush or on the obstacle env names the shapes that differ (LeRobot
    would fail loading the weights with a size-mismatch traceback, or FetchPush would pass a wrong layout fix)."""
    with pytest.raises(CliError, match="does not fit the env") as err:
        load_policy(checkpoint, env_cfg, device="cpu")
    assert phrase in str(err.value) and "\n" not in str(err.value)

"""The dagger wrapper against LeRobot's policy contract: registry, factory, parse, shapes, save -> load identical."""

import ast
import importlib.metadata
from pathlib import Path

import pytest
import torch
from dagger_helpers import tiny_learner
from lerobot.configs.policies import PreTrainedConfig
from lerobot.configs.types import FeatureType, PolicyFeature
from lerobot.policies.factory import get_policy_class, make_pre_post_processors
from lerobot.utils.constants import ACTION, OBS_ENV_STATE, OBS_STATE
from lerobot_policy_dagger import DaggerConfig

DS, DE, A = 10, 3, 4


def _features():
    return (
        {
            OBS_STATE: PolicyFeature(FeatureType.STATE, (DS,)),
            OBS_ENV_STATE: PolicyFeature(FeatureType.ENV, (DE,)),
        },
        {ACTION: PolicyFeature(FeatureType.ACTION, (A,))},
    )


def _config(**learner_overrides) -> DaggerConfig:
    inputs, outputs = _features()
    return DaggerConfig(
        learner=tiny_learner(**learner_overrides),
        input_features=inputs,
        output_features=outputs,
        device="cpu",
    )


def _obs(b=3, seed=0):
    g = torch.Generator().manual_seed(seed)
    return {
        OBS_STATE: torch.rand(b, DS, generator=g) * 2 - 1,
        OBS_ENV_STATE: torch.rand(b, DE, generator=g) * 2 - 1,
    }


def test_distribution_is_discoverable_and_init_imports_configuration_only():
    assert (
        importlib.metadata.distribution("lerobot_policy_dagger").metadata["Name"] == "lerobot_policy_dagger"
    )
    import lerobot_policy_dagger

    tree = ast.parse(Path(lerobot_policy_dagger.__file__).read_text())
    imported = {node.module for node in ast.walk(tree) if isinstance(node, ast.ImportFrom)}
    assert "configuration_dagger" in imported
    assert not any(m and "modeling" in m for m in imported)


def test_registry_resolves_dagger():
    from lerobot_policy_dagger.modeling_dagger import DaggerPolicy

    assert PreTrainedConfig.get_choice_class("dagger") is DaggerConfig
    cls = get_policy_class("dagger")
    assert cls is DaggerPolicy and cls.name == "dagger" and cls.config_class is DaggerConfig


def test_cli_flags_parse_the_learner_and_delegate_presets():
    import draccus
    from lerobot.configs.default import DatasetConfig
    from lerobot.configs.train import TrainPipelineConfig
    from lerobot.utils.import_utils import register_third_party_plugins

    register_third_party_plugins()  # as lerobot-train does: the learner types must be registered
    cfg = draccus.parse(
        TrainPipelineConfig,
        args=[
            "--dataset.repo_id=local/x",
            "--policy.type=dagger",
            "--policy.learner.type=rh_diffusion",
            "--policy.learner.horizon=8",
            "--policy.learner.n_action_steps=4",
            "--policy.device=cpu",
        ],
    )
    assert isinstance(cfg.dataset, DatasetConfig)
    pol = cfg.policy
    assert isinstance(pol, DaggerConfig) and pol.learner_type == "rh_diffusion" and pol.learner.horizon == 8
    assert pol.action_delta_indices == pol.learner.action_delta_indices
    assert pol.observation_delta_indices == pol.learner.observation_delta_indices
    assert type(pol.get_optimizer_preset()) is type(pol.learner.get_optimizer_preset())


def test_default_learner_is_rh_diffusion_at_its_defaults_and_recursion_says_what_to_pass():
    from lerobot.policies.factory import make_policy_config
    from lerobot_policy_rh_diffusion import RhDiffusionConfig

    for cfg in (DaggerConfig(), make_policy_config("dagger")):  # LeRobot's contract tests build it so
        assert type(cfg.learner) is RhDiffusionConfig and cfg.learner_type == "rh_diffusion"
        assert cfg.learner.horizon == RhDiffusionConfig().horizon
    with pytest.raises(ValueError, match="cannot be dagger"):
        DaggerConfig(learner=_config())


def test_select_action_shape_and_processors(tmp_path):
    from lerobot_policy_dagger.modeling_dagger import DaggerPolicy

    cfg = _config()
    policy = DaggerPolicy(cfg)
    policy.eval()
    policy.reset()
    action = policy.select_action(_obs(3))
    assert action.shape == (3, A)  # (B, A)
    chunk = policy.predict_action_chunk(_obs(3))
    assert chunk.shape[0] == 3 and chunk.shape[-1] == A  # (B, T, A)
    pre, _post = make_pre_post_processors(cfg, dataset_stats=None)
    pre_l, _ = make_pre_post_processors(cfg.learner, dataset_stats=None)
    assert [type(s) for s in pre.steps] == [type(s) for s in pre_l.steps]


def test_forward_trains_the_learner():
    from lerobot_policy_dagger.modeling_dagger import DaggerPolicy

    cfg = _config()
    policy = DaggerPolicy(cfg)
    b, to, h = 4, cfg.learner.n_obs_steps, cfg.learner.horizon
    batch = {k: v.unsqueeze(1).expand(b, to, -1) for k, v in _obs(b).items()}
    batch[ACTION] = torch.rand(b, h, A) * 2 - 1
    batch["action_is_pad"] = torch.zeros(b, h, dtype=torch.bool)
    loss, _ = policy.forward(batch)
    loss.backward()
    assert torch.isfinite(loss)
    assert any(p.grad is not None for p in policy.learner.parameters())
    assert {id(p) for p in policy.parameters()} >= {id(p) for p in policy.learner.parameters()}


def test_save_load_identical_and_bare_learner_export(tmp_path):
    from lerobot_policy_dagger.modeling_dagger import DaggerPolicy

    torch.manual_seed(0)
    policy = DaggerPolicy(_config(inference_seed=3))
    policy.save_pretrained(tmp_path / "dagger")
    loaded = DaggerPolicy.from_pretrained(tmp_path / "dagger")
    assert isinstance(loaded.config.learner, type(policy.config.learner))
    sd_a, sd_b = policy.state_dict(), loaded.state_dict()
    assert sd_a.keys() == sd_b.keys()
    assert all(torch.equal(sd_a[k], sd_b[k]) for k in sd_a)
    policy.eval()
    loaded.eval()
    policy.reset()
    loaded.reset()
    assert torch.equal(policy.select_action(_obs(2)), loaded.select_action(_obs(2)))

    bare_dir = policy.export_learner(tmp_path / "bare")
    bare_cfg = PreTrainedConfig.from_pretrained(bare_dir)
    assert bare_cfg.type == "rh_diffusion"
    bare = get_policy_class("rh_diffusion").from_pretrained(bare_dir)
    sd_l = policy.learner.state_dict()
    assert all(torch.equal(sd_l[k], v) for k, v in bare.state_dict().items())

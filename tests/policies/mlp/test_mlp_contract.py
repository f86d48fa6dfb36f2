"""LeRobot policy contract for `mlp`: discovery, registry, LeRobot's own three policy checks, save -> load."""

import importlib.metadata
import inspect

import pytest
import torch
from lerobot.configs.types import FeatureType
from lerobot.policies.factory import get_policy_class, make_policy_config
from lerobot.utils.constants import ACTION, OBS_IMAGES, OBS_STATE
from lerobot.utils.feature_utils import dataset_to_policy_features
from lerobot_policy_mlp import MlpConfig, make_mlp_pre_post_processors
from lerobot_policy_mlp.modeling_mlp import MlpPolicy
from mlp_helpers import observation, tiny_config, training_batch

# The features of LeRobot v0.6.1 tests/policies/test_policies.py::dummy_dataset_metadata.
_DUMMY_FEATURES = {
    f"{OBS_IMAGES}.laptop": {
        "dtype": "video",
        "shape": (84, 84, 3),
        "names": ["height", "width", "channels"],
    },
    ACTION: {"dtype": "float32", "shape": (6,), "names": [f"m{i}" for i in range(6)]},
    OBS_STATE: {"dtype": "float32", "shape": (6,), "names": [f"m{i}" for i in range(6)]},
}


def _default_config_with_dummy_features() -> MlpConfig:
    cfg = make_policy_config("mlp")  # no arguments: the defaults must build
    features = dataset_to_policy_features(_DUMMY_FEATURES)
    cfg.output_features = {k: ft for k, ft in features.items() if ft.type is FeatureType.ACTION}
    cfg.input_features = {k: ft for k, ft in features.items() if k not in cfg.output_features}
    return cfg


def test_distribution_name_is_discoverable():
    dist = importlib.metadata.distribution("lerobot_policy_mlp")
    assert dist.metadata["Name"] == "lerobot_policy_mlp"  # underscores: LeRobot imports this name


def test_package_init_does_not_import_modeling():
    import ast
    from pathlib import Path

    import lerobot_policy_mlp

    tree = ast.parse(Path(lerobot_policy_mlp.__file__).read_text())
    imported = {node.module for node in ast.walk(tree) if isinstance(node, ast.ImportFrom)}
    assert imported == {"configuration_mlp", "processor_mlp"}


def test_get_policy_and_config_classes():
    policy_cls = get_policy_class("mlp")
    policy_cfg = make_policy_config("mlp")
    assert policy_cls is MlpPolicy and policy_cls.name == "mlp" and policy_cls.config_class is MlpConfig
    assert issubclass(
        policy_cfg.__class__, inspect.signature(policy_cls.__init__).parameters["config"].annotation
    )


def test_policy_defaults():
    cfg = _default_config_with_dummy_features()
    assert (cfg.n_obs_steps, cfg.horizon, cfg.n_action_steps) == (1, 1, 1)
    assert cfg.observation_delta_indices is None and cfg.action_delta_indices is None
    policy = get_policy_class("mlp")(cfg)
    n_params = sum(p.numel() for p in policy.get_optim_params())
    assert 100_000 < n_params < 2_000_000
    b = 2
    obs = {OBS_STATE: torch.zeros(b, 6), f"{OBS_IMAGES}.laptop": torch.zeros(b, 3, 84, 84)}
    assert policy.eval().select_action(obs).shape == (b, 6)  # (B, A)


def test_save_and_load_pretrained(tmp_path):
    cfg = _default_config_with_dummy_features()
    policy_cls = get_policy_class("mlp")
    policy = policy_cls(cfg)
    policy.to(cfg.device)
    save_dir = tmp_path / "test_save_and_load_pretrained_MlpPolicy"
    policy.save_pretrained(save_dir)
    loaded = policy_cls.from_pretrained(save_dir, config=cfg)
    torch.testing.assert_close(list(policy.parameters()), list(loaded.parameters()), rtol=0, atol=0)


def test_save_load_trained_is_bit_identical_without_passing_the_config(tmp_path):
    policy = MlpPolicy(tiny_config(horizon=3, n_action_steps=2, n_obs_steps=2))
    opt = torch.optim.AdamW(policy.get_optim_params(), lr=1e-2)
    for seed in range(3):  # move the weights off their initialisation
        loss, _ = policy.forward(training_batch(policy.config, seed=seed))
        loss.backward()
        opt.step()
        opt.zero_grad()
    policy.eval().save_pretrained(tmp_path)
    names = {p.name for p in tmp_path.iterdir()}
    assert names == {"config.json", "model.safetensors"}
    loaded = MlpPolicy.from_pretrained(tmp_path)
    assert (loaded.config.horizon, loaded.config.n_action_steps, loaded.config.n_obs_steps) == (3, 2, 2)
    for (ka, a), (kb, b) in zip(policy.state_dict().items(), loaded.state_dict().items(), strict=True):
        assert ka == kb and torch.equal(a, b)
    hist = observation(3, seed=5, history=2)
    assert torch.equal(policy.predict_action_chunk(hist), loaded.predict_action_chunk(hist))


def test_processors_normalize_inputs_mean_std_and_unnormalize_actions_min_max():
    cfg = tiny_config()
    stats = {
        OBS_STATE: {"mean": torch.full((4,), 1.0), "std": torch.full((4,), 2.0)},
        "observation.environment_state": {"mean": torch.zeros(3), "std": torch.ones(3)},
        ACTION: {"min": torch.full((2,), -0.5), "max": torch.full((2,), 0.5)},
    }
    pre, post = make_mlp_pre_post_processors(cfg, dataset_stats=stats)
    out = pre({OBS_STATE: torch.full((4,), 3.0), "observation.environment_state": torch.zeros(3)})
    torch.testing.assert_close(out[OBS_STATE], torch.ones(1, 4))  # batched, (3 - 1) / 2
    torch.testing.assert_close(post(torch.ones(1, 2)), torch.full((1, 2), 0.5))


def test_optimizer_and_scheduler_presets_follow_the_config():
    cfg = tiny_config(optimizer_lr=3e-3, scheduler_warmup_steps=10)
    opt_cfg, sched_cfg = cfg.get_optimizer_preset(), cfg.get_scheduler_preset()
    assert (opt_cfg.type, opt_cfg.lr, sched_cfg.num_warmup_steps) == ("adamw", 3e-3, 10)
    params = [torch.nn.Parameter(torch.zeros(1))]
    opt = opt_cfg.build(params)
    sched = sched_cfg.build(opt, num_training_steps=110)
    lrs = []
    for _ in range(110):
        lrs.append(opt.param_groups[0]["lr"])
        opt.step()
        sched.step()
    assert lrs[0] == 0.0 and lrs[10] == pytest.approx(3e-3)  # linear warm-up to the peak
    assert lrs[60] == pytest.approx(1.5e-3)  # cosine: half-way through the decay, half the peak
    assert lrs[-1] < 1e-5

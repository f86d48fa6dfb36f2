"""LeRobot policy contract: discovery, registry, defaults, shapes, save -> load bit-identical, processors."""

import importlib.metadata

import pytest
import torch
from lerobot.policies.factory import get_policy_class
from lerobot.rollout.inference.rtc import supports_rtc_inference
from lerobot.utils.constants import ACTION, OBS_STATE
from lerobot_policy_rh_diffusion import RhDiffusionConfig, make_rh_diffusion_pre_post_processors
from lerobot_policy_rh_diffusion.modeling_rh_diffusion import RhDiffusionPolicy
from rh_helpers import ACTION_DIM, observation, tiny_config, training_batch


def test_distribution_name_is_discoverable():
    dist = importlib.metadata.distribution("lerobot_policy_rh_diffusion")
    assert dist.metadata["Name"] == "lerobot_policy_rh_diffusion"  # underscores: LeRobot imports this name


def test_factory_resolves_policy_class():
    cls = get_policy_class("rh_diffusion")
    assert cls is RhDiffusionPolicy
    assert cls.name == "rh_diffusion"
    assert cls.config_class is RhDiffusionConfig


def test_package_init_does_not_import_modeling():
    import ast
    from pathlib import Path

    import lerobot_policy_rh_diffusion

    tree = ast.parse(Path(lerobot_policy_rh_diffusion.__file__).read_text())
    imported = {node.module for node in ast.walk(tree) if isinstance(node, ast.ImportFrom)}
    assert imported == {"configuration_rh_diffusion", "processor_rh_diffusion"}


def test_defaults_instantiate_small():
    cfg = tiny_config(
        horizon=RhDiffusionConfig.horizon,
        n_action_steps=RhDiffusionConfig.n_action_steps,
        down_dims=RhDiffusionConfig.down_dims,
        state_encoder_dim=RhDiffusionConfig.state_encoder_dim,
        diffusion_step_embed_dim=RhDiffusionConfig.diffusion_step_embed_dim,
        num_inference_steps=RhDiffusionConfig.num_inference_steps,
    )
    policy = RhDiffusionPolicy(cfg, dataset_stats=None, dataset_meta=None)
    n_params = sum(p.numel() for p in policy.get_optim_params())
    assert 100_000 < n_params < 2_000_000
    assert isinstance(list(policy.get_optim_params()), list)


@pytest.mark.parametrize("denoiser", ["unet", "transformer"])
def test_shapes(denoiser):
    policy = RhDiffusionPolicy(tiny_config(denoiser=denoiser)).eval()
    cfg = policy.config
    assert policy.select_action(observation(3)).shape == (3, ACTION_DIM)  # (B, A)
    assert policy.predict_action_chunk(observation(3)).shape == (3, cfg.horizon, ACTION_DIM)  # (B, H, A)
    hist = observation(3, history=cfg.n_obs_steps)
    assert policy.predict_action_chunk(hist).shape == (3, cfg.horizon, ACTION_DIM)
    loss, info = policy.forward(training_batch(cfg))
    assert loss.ndim == 0 and loss.requires_grad and set(info) == {"loss"}
    with pytest.raises(ValueError, match="n_obs_steps=2"):
        policy.predict_action_chunk(observation(3, history=3))


def test_image_encoder_shapes():
    from lerobot.configs.types import FeatureType, PolicyFeature

    cfg = tiny_config()
    cfg.input_features["observation.images.front"] = PolicyFeature(FeatureType.VISUAL, (3, 24, 24))
    cfg.input_features["observation.images.side"] = PolicyFeature(FeatureType.VISUAL, (3, 24, 24))
    policy = RhDiffusionPolicy(cfg).eval()
    obs = observation(2)
    obs["observation.images.front"] = torch.rand(2, 3, 24, 24)
    obs["observation.images.side"] = torch.rand(2, 3, 24, 24)
    assert policy.select_action(obs).shape == (2, ACTION_DIM)
    batch = training_batch(cfg, batch_size=2)
    batch["observation.images.front"] = torch.rand(2, 2, 3, 24, 24)
    batch["observation.images.side"] = torch.rand(2, 2, 3, 24, 24)
    assert policy.forward(batch)[0].ndim == 0


def test_supports_rtc_interface():
    policy = RhDiffusionPolicy(tiny_config())
    assert policy.supports_rtc()
    assert supports_rtc_inference(policy)


@pytest.mark.parametrize("denoiser", ["unet", "transformer"])
def test_save_load_bit_identical(tmp_path, denoiser):
    policy = RhDiffusionPolicy(tiny_config(denoiser=denoiser))
    opt = torch.optim.Adam(policy.get_optim_params(), lr=1e-2)
    for seed in range(2):  # make the EMA weights differ from the online weights
        loss, _ = policy.forward(training_batch(policy.config, seed=seed))
        loss.backward()
        opt.step()
        opt.zero_grad()
        policy.update()
    policy.eval()
    policy.save_pretrained(tmp_path)
    loaded = RhDiffusionPolicy.from_pretrained(tmp_path)
    assert int(loaded.ema_step) == 2
    for a, b in zip(policy.state_dict().values(), loaded.state_dict().values(), strict=True):
        assert torch.equal(a, b)
    obs = observation(2)
    out = [p.predict_action_chunk(obs, generator=torch.Generator().manual_seed(0)) for p in (policy, loaded)]
    assert torch.equal(out[0], out[1])


def test_processors_normalize_and_unnormalize():
    cfg = tiny_config()
    stats = {
        OBS_STATE: {"min": torch.full((4,), -2.0), "max": torch.full((4,), 2.0)},
        "observation.environment_state": {"min": torch.zeros(3), "max": torch.ones(3)},
        ACTION: {"min": torch.full((2,), -0.5), "max": torch.full((2,), 0.5)},
    }
    pre, post = make_rh_diffusion_pre_post_processors(cfg, dataset_stats=stats)
    out = pre({OBS_STATE: torch.full((4,), 2.0), "observation.environment_state": torch.zeros(3)})
    torch.testing.assert_close(out[OBS_STATE], torch.ones(1, 4))  # batched and mapped to [-1, 1]
    torch.testing.assert_close(post(torch.ones(1, 2)), torch.full((1, 2), 0.5))


@pytest.mark.parametrize("suffix", [".pth", ".safetensors"])
def test_resnet18_encoder_loads_local_weights(tmp_path, suffix):
    import torchvision
    from lerobot.configs.types import FeatureType, PolicyFeature
    from safetensors.torch import save_file

    reference = torchvision.models.resnet18(weights=None)
    path = tmp_path / f"resnet18{suffix}"
    if suffix == ".pth":
        torch.save(reference.state_dict(), path)
    else:
        save_file(reference.state_dict(), str(path))
    cfg = tiny_config(image_encoder="resnet18", image_encoder_weights_path=str(path))
    cfg.input_features["observation.images.front"] = PolicyFeature(FeatureType.VISUAL, (3, 32, 32))
    policy = RhDiffusionPolicy(cfg).eval()
    backbone = policy.model.encoder.image_encoder.backbone
    assert torch.equal(backbone.conv1.weight, reference.conv1.weight)
    obs = observation(1)
    obs["observation.images.front"] = torch.rand(1, 3, 32, 32)
    assert policy.select_action(obs).shape == (1, ACTION_DIM)

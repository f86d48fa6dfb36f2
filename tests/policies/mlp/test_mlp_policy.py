"""mlp config checks, shapes, the action queue and planned_actions, losses, the image encoder, DAgger wrapping."""

import pytest
import torch
from lerobot.configs.types import FeatureType, PolicyFeature
from lerobot.utils.constants import ACTION, OBS_ENV_STATE, OBS_STATE
from lerobot_policy_mlp.modeling_mlp import MlpPolicy, conv_output_size
from mlp_helpers import ACTION_DIM, STATE_DIM, observation, tiny_config, training_batch


@pytest.mark.parametrize(
    ("overrides", "match"),
    [
        ({"n_obs_steps": 0}, r"`n_obs_steps` \(To\) must be >= 1. Got 0"),
        ({"horizon": 0}, r"`horizon` \(H\) must be >= 1. Got 0"),
        ({"horizon": 2, "n_action_steps": 3}, r"Lower --policy.n_action_steps or raise --policy.horizon"),
        ({"n_action_steps": 0}, r"must be in \[1, horizon=1\]. Got 0"),
        ({"hidden_dims": ()}, r"--policy.hidden_dims=\[256,256\]"),
        ({"hidden_dims": (32, 0)}, r"positive widths. Got \(32, 0\)"),
        ({"activation": "tanh"}, r"--policy.activation=relu"),
        ({"loss": "huber"}, r"Got 'huber'. Set --policy.loss=mse"),
        ({"dropout": 1.0}, r"`dropout` must be in \[0, 1\). Got 1.0"),
        ({"optimizer_lr": 0.0}, r"`optimizer_lr` must be > 0"),
        ({"scheduler_warmup_steps": -1}, r"Use 0 for no warm-up"),
        ({"image_encoder_channels": ()}, r"--policy.image_encoder_channels=\[16,32,64\]"),
    ],
)
def test_config_errors_name_the_value_and_the_fix(overrides, match):
    with pytest.raises(ValueError, match=match):
        tiny_config(**overrides)


def test_feature_errors():
    with pytest.raises(ValueError, match=r"needs at least one of `observation\.state`"):
        MlpPolicy(tiny_config(input_features={}))
    with pytest.raises(ValueError, match="needs an `action` output feature"):
        MlpPolicy(tiny_config(output_features={}))


@pytest.mark.parametrize(("to", "h", "ta"), [(1, 1, 1), (2, 4, 2), (1, 3, 3)])
def test_shapes(to, h, ta):
    policy = MlpPolicy(tiny_config(n_obs_steps=to, horizon=h, n_action_steps=ta))
    loss, info = policy.forward(training_batch(policy.config, batch_size=5))
    assert loss.ndim == 0 and loss.requires_grad and set(info) == {"loss"}
    per_sample, _ = policy.forward(training_batch(policy.config, batch_size=5), reduction="none")
    assert per_sample.shape == (5,)  # (B,)
    policy.eval()
    assert policy.select_action(observation(3)).shape == (3, ACTION_DIM)  # (B, A)
    assert policy.predict_action_chunk(observation(3)).shape == (3, h, ACTION_DIM)  # (B, H, A)
    assert policy.predict_action_chunk(observation(3, history=to)).shape == (3, h, ACTION_DIM)


def test_per_step_accepts_action_with_or_without_a_time_axis():
    policy = MlpPolicy(tiny_config())
    batch = training_batch(policy.config)  # action (B, A): no delta indices for H = 1
    with_axis = {**batch, ACTION: batch[ACTION][:, None]}  # (B, 1, A)
    assert torch.equal(policy.forward(batch)[0], policy.forward(with_axis)[0])


def test_shape_errors_say_what_was_expected():
    policy = MlpPolicy(tiny_config(horizon=4, n_action_steps=2, n_obs_steps=2))
    batch = training_batch(policy.config)
    with pytest.raises(ValueError, match=r"`action` must be \(B, horizon=4, 2\); got \(4, 3, 2\)"):
        policy.forward({**batch, ACTION: batch[ACTION][:, :3]})
    with pytest.raises(ValueError, match="n_obs_steps=2"):
        policy.forward({**batch, OBS_STATE: batch[OBS_STATE][:, 0]})
    with pytest.raises(KeyError, match=r"observation\.environment_state"):
        policy.predict_action_chunk({OBS_STATE: torch.zeros(1, 2, STATE_DIM)})


def test_padded_actions_are_left_out_of_the_loss():
    policy = MlpPolicy(tiny_config(horizon=3, n_action_steps=3))
    batch = training_batch(policy.config, batch_size=2)
    batch[f"{ACTION}_is_pad"][:, 2] = True
    changed = {**batch, ACTION: batch[ACTION].clone()}
    changed[ACTION][:, 2] += 100.0  # only padded entries differ
    assert torch.equal(policy.forward(batch)[0], policy.forward(changed)[0])
    unmasked = MlpPolicy(tiny_config(horizon=3, n_action_steps=3, do_mask_loss_for_padding=False))
    unmasked.load_state_dict(policy.state_dict())
    assert unmasked.forward(changed)[0] > 100 * policy.forward(batch)[0]


@pytest.mark.parametrize("loss", ["mse", "l1"])
def test_loss_is_the_configured_regression_loss(loss):
    policy = MlpPolicy(tiny_config(loss=loss))
    batch = training_batch(policy.config)
    pred = policy.model({k: batch[k][:, None] for k in (OBS_STATE, OBS_ENV_STATE)})[:, 0]  # (B, A)
    err = pred - batch[ACTION]
    expected = err.pow(2).mean() if loss == "mse" else err.abs().mean()
    torch.testing.assert_close(policy.forward(batch)[0], expected)


def test_queue_executes_ta_actions_of_each_prediction_and_planned_actions_is_the_remainder():
    policy = MlpPolicy(tiny_config(horizon=4, n_action_steps=3)).eval()
    calls = []
    real = policy.model.forward
    policy.model.forward = lambda obs: calls.append(1) or real(obs)
    obs = [observation(2, seed=s) for s in range(7)]
    assert policy.planned_actions() is None  # nothing planned before the first step
    chunk0 = policy.predict_action_chunk(obs[0])  # (B, H, A)
    policy.reset()
    calls.clear()
    actions, remainders = [], []
    for o in obs:
        actions.append(policy.select_action(o))
        rem = policy.planned_actions()
        remainders.append(0 if rem is None else rem.shape[1])
    assert len(calls) == 3  # predictions at steps 0, 3, 6
    assert remainders == [2, 1, 0, 2, 1, 0, 2]  # (B, Ta', A): what is left after the returned action
    torch.testing.assert_close(torch.stack(actions[:3], dim=1), chunk0[:, :3])
    rem = policy.planned_actions()
    assert rem.shape == (2, 2, ACTION_DIM)
    torch.testing.assert_close(rem, policy.predict_action_chunk(obs[6])[:, 1:3])


def test_planned_chunk_of_the_viz_reads_the_remainder():
    from lerobot_embodied.viz import planned_chunk

    policy = MlpPolicy(tiny_config(horizon=3, n_action_steps=3)).eval()
    policy.select_action(observation(1))
    assert planned_chunk(policy).shape == (2, ACTION_DIM)  # (H', A)
    per_step = MlpPolicy(tiny_config()).eval()
    per_step.select_action(observation(1))
    assert planned_chunk(per_step) is None  # per-step control plans nothing ahead


def test_reset_clears_the_queue_and_the_history():
    policy = MlpPolicy(tiny_config(n_obs_steps=2, horizon=2, n_action_steps=2)).eval()
    first, second = observation(1, seed=0), observation(1, seed=1)
    fresh = policy.select_action(second)
    policy.reset()
    policy.select_action(first)
    assert policy.planned_actions() is not None
    policy.reset()
    assert policy.planned_actions() is None
    # After reset the history is the new first observation repeated, not [first, second].
    assert torch.equal(policy.select_action(second), fresh)


def test_observation_history_is_the_last_to_steps():
    policy = MlpPolicy(tiny_config(n_obs_steps=2)).eval()
    obs = [observation(1, seed=s) for s in range(3)]
    for o in obs:
        out = policy.select_action(o)
    hist = {k: torch.stack([obs[1][k], obs[2][k]], dim=1) for k in obs[0]}  # (B, To, D)
    assert torch.equal(out, policy.predict_action_chunk(hist)[:, 0])


def test_deterministic_same_observation_same_action():
    policy = MlpPolicy(tiny_config(dropout=0.5)).eval()
    obs = observation(4)
    assert torch.equal(policy.select_action(obs), policy.select_action(obs))


def test_image_encoder_shapes_and_gradients():
    assert conv_output_size(84, 3) == 11 and conv_output_size(64, 3) == 8 and conv_output_size(5, 1) == 3
    cfg = tiny_config(image_encoder_channels=(8, 8), image_feature_dim=16, n_obs_steps=2)
    cfg.input_features["observation.image"] = PolicyFeature(FeatureType.VISUAL, (3, 24, 20))
    cfg.input_features["observation.images.side"] = PolicyFeature(FeatureType.VISUAL, (3, 16, 16))
    policy = MlpPolicy(cfg)
    assert len(policy.model.image_encoders) == 2
    batch = training_batch(cfg, batch_size=2)
    batch["observation.image"] = torch.rand(2, 2, 3, 24, 20)
    batch["observation.images.side"] = torch.rand(2, 2, 3, 16, 16)
    loss, _ = policy.forward(batch)
    loss.backward()
    assert all(p.grad is not None for p in policy.model.image_encoders.parameters())
    obs = observation(2)
    obs["observation.image"] = torch.rand(2, 3, 24, 20)
    obs["observation.images.side"] = torch.rand(2, 3, 16, 16)
    assert policy.eval().select_action(obs).shape == (2, ACTION_DIM)


def test_dagger_wraps_mlp_as_its_learner(tmp_path):
    from lerobot.configs.policies import PreTrainedConfig
    from lerobot_policy_dagger import DaggerConfig
    from lerobot_policy_dagger.configuration_dagger import LearnerConfig
    from lerobot_policy_dagger.modeling_dagger import DaggerPolicy

    assert LearnerConfig.get_choice_class("mlp") is PreTrainedConfig.get_choice_class("mlp")
    learner = tiny_config(horizon=2, n_action_steps=1)
    cfg = DaggerConfig(learner=learner, device="cpu")
    assert cfg.action_delta_indices == [0, 1] and cfg.get_optimizer_preset().type == "adamw"
    policy = DaggerPolicy(cfg)
    loss, _ = policy.forward(training_batch(learner))
    loss.backward()
    assert all(p.grad is not None for p in policy.learner.parameters())
    assert policy.eval().select_action(observation(2)).shape == (2, ACTION_DIM)
    policy.save_pretrained(tmp_path)
    loaded = DaggerPolicy.from_pretrained(tmp_path)
    assert loaded.config.learner.type == "mlp"
    assert torch.equal(
        policy.predict_action_chunk(observation(2)), loaded.predict_action_chunk(observation(2))
    )

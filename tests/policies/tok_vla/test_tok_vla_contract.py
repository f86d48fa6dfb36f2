"""tok_vla policy contract: registration, defaults, shapes, receding horizon, save -> load, the real loading path."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
import torch
from lerobot.configs.policies import PreTrainedConfig
from lerobot.utils.constants import ACTION
from lerobot_policy_tok_vla import TokVLAConfig
from lerobot_policy_tok_vla.modeling_tok_vla import TokVLAPolicy
from lerobot_policy_tok_vla.tokenizers import load_tokenizer, make_tokenizer
from tok_vla_helpers import ACTION_DIM, CHUNK, batch, tiny_config


def _rvq(seed: int = 0):
    rng = np.random.default_rng(seed)
    chunks = np.cumsum(rng.normal(0, 0.1, (256, CHUNK, ACTION_DIM)), axis=1).clip(-1, 1)
    return make_tokenizer(
        "rvq", levels=2, codebook_size=16, latents=2, steps=30, batch_size=64, progress=False, seed=seed
    ).fit(chunks)


def test_registry_resolves_the_type_in_a_fresh_lerobot_process():
    code = (
        "from lerobot.utils.import_utils import register_third_party_plugins; register_third_party_plugins()\n"
        "from lerobot.configs.policies import PreTrainedConfig\n"
        "from lerobot.policies.factory import get_policy_class\n"
        "print(PreTrainedConfig.get_choice_class('tok_vla').__name__, get_policy_class('tok_vla').__name__)"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=240, check=True
    )
    assert out.stdout.split()[-2:] == ["TokVLAConfig", "TokVLAPolicy"]


def test_defaults_instantiate_and_policy_name():
    cfg = TokVLAConfig()
    assert PreTrainedConfig.get_choice_class("tok_vla") is TokVLAConfig
    assert (cfg.vlm_config, cfg.action_tokenizer, cfg.n_bins, cfg.decoding) == (
        "tiny",
        "quantile",  # the tokenizer table's winner (bench/tok_vla_tokenizers_seed1.json)
        256,
        "parallel",
    )
    assert (cfg.chunk_size, cfg.n_action_steps) == (8, 1)  # the FetchPush recipe: H 8, re-plan every step
    assert cfg.action_delta_indices == list(range(cfg.chunk_size)) and cfg.observation_delta_indices is None
    assert TokVLAPolicy.name == "tok_vla" and TokVLAPolicy.config_class is TokVLAConfig
    policy = TokVLAPolicy(tiny_config())
    assert policy.n_action_tokens == CHUNK * ACTION_DIM  # binning (quantile): K = H * A
    assert policy.action_tokenizer.vocab_size == 256
    assert policy.vocab.offset + 257 == policy.processor.tokenizer.vocab_size  # tail of the base vocabulary


@pytest.mark.parametrize("decoding", ["autoregressive", "parallel"])
def test_shapes_of_forward_chunk_and_select_action(decoding):
    policy = TokVLAPolicy(tiny_config(decoding=decoding))
    b = batch(3)
    policy.train()
    loss, info = policy.forward(b)
    assert loss.ndim == 0 and torch.isfinite(loss) and {"loss", "ce", "token_accuracy"} <= set(info)
    assert ("first_action_mae" in info) == (decoding == "parallel")  # the offline gate of parallel decoding
    loss.backward()
    assert any(p.grad is not None for p in policy.get_optim_params())
    per_sample, _ = policy.forward(b, reduction="none")
    assert per_sample.shape == (3,)
    policy.eval()
    chunk = policy.predict_action_chunk(b)
    assert chunk.shape == (3, CHUNK, ACTION_DIM) and chunk.dtype == torch.float32
    assert chunk.abs().max() <= 1.0  # binning tokenizers decode to bin centres inside their bounds
    policy.reset()
    assert policy.select_action({k: v for k, v in b.items() if k != ACTION}).shape == (3, ACTION_DIM)


def test_receding_horizon_replans_every_n_action_steps(monkeypatch):
    policy = TokVLAPolicy(tiny_config(n_action_steps=3)).eval()
    calls = []
    real = policy.predict_action_chunk

    def spy(b, generator=None):
        calls.append(1)
        return real(b, generator)

    monkeypatch.setattr(policy, "predict_action_chunk", spy)
    b = batch(2, with_action=False)
    chunk = real(b)
    policy.reset()
    actions = [policy.select_action(b) for _ in range(7)]
    assert len(calls) == 3  # steps 0, 3, 6
    assert torch.equal(torch.stack(actions[:3], 1), chunk[:, :3])  # executed in order from the chunk


def test_greedy_is_deterministic_and_sampling_follows_the_seed():
    b = batch(2, with_action=False)
    greedy = TokVLAPolicy(tiny_config()).eval()
    assert torch.equal(greedy.generate_codes(b), greedy.generate_codes(b))
    policy = TokVLAPolicy(tiny_config(temperature=2.0)).eval()
    policy.reset(seed=5)
    a = policy.generate_codes(b)
    policy.reset(seed=5)
    assert torch.equal(a, policy.generate_codes(b))
    draws = {tuple(policy.generate_codes(b).flatten().tolist()) for _ in range(4)}
    assert len(draws) > 1  # temperature 2 on a random model: the draws differ
    state = torch.random.get_rng_state()
    policy.generate_codes(b)
    assert torch.equal(state, torch.random.get_rng_state())  # the global RNG is untouched


def _assert_same_weights(a: TokVLAPolicy, b: TokVLAPolicy) -> None:
    sa, sb = a.state_dict(), b.state_dict()
    assert set(sa) == set(sb)
    for k in sa:
        assert torch.equal(sa[k], sb[k]), k


@pytest.mark.parametrize("kind", ["quantile", "uniform", "rvq", "lora_parallel"])
def test_save_load_is_bit_identical_including_the_tokenizer(tmp_path, kind):
    overrides, tok = {}, None
    if kind == "uniform":
        overrides = {"action_tokenizer": "uniform"}
    if kind == "rvq":
        tok = _rvq()
    if kind == "lora_parallel":
        overrides = {"lora_rank": 4, "decoding": "parallel"}
    policy = TokVLAPolicy(tiny_config(**overrides), action_tokenizer=tok)
    policy.train()
    opt = torch.optim.AdamW(policy.get_optim_params(), lr=1e-3)
    policy.forward(batch(3))[0].backward()
    opt.step()  # move the weights off their initialisation
    policy.eval()
    policy.save_pretrained(tmp_path / "ck")
    names = {p.name for p in (tmp_path / "ck").iterdir()}
    assert {"config.json", "model.safetensors", "action_tokenizer", "vlm"} <= names
    loaded = TokVLAPolicy.from_pretrained(tmp_path / "ck")
    _assert_same_weights(policy, loaded)
    b = batch(3, seed=1, with_action=False)
    assert torch.equal(policy.generate_codes(b), loaded.generate_codes(b))
    assert torch.equal(policy.predict_action_chunk(b), loaded.predict_action_chunk(b))
    chunks = batch(5, seed=2)[ACTION].numpy()
    saved_tok = load_tokenizer(tmp_path / "ck" / "action_tokenizer")
    np.testing.assert_array_equal(saved_tok.encode(chunks), policy.action_tokenizer.encode(chunks))
    assert loaded.processor.tokenizer.get_vocab() == policy.processor.tokenizer.get_vocab()


def test_local_backbone_loads_through_the_real_path(tmp_path):
    """A tiny PaliGemma saved with save_pretrained loads via AutoModelForImageTextToText / AutoProcessor."""
    from lerobot_policy_tok_vla.backbone_tok_vla import build_tiny_backbone

    cfg = tiny_config()
    model, processor = build_tiny_backbone(cfg, ["What action should the robot take to reach the goal?"], 257)
    model.save_pretrained(tmp_path / "vlm")
    processor.save_pretrained(tmp_path / "vlm")
    policy = TokVLAPolicy(tiny_config(vlm_path=str(tmp_path / "vlm"))).eval()
    assert type(policy.vlm).__name__ == "PaliGemmaForConditionalGeneration"
    for name, p in model.state_dict().items():
        assert torch.equal(policy.vlm.state_dict()[name], p), name
    b = batch(2, with_action=False)
    assert policy.predict_action_chunk(b).shape == (2, CHUNK, ACTION_DIM)
    assert policy.vocab.offset == processor.tokenizer.vocab_size - 257


def test_finetuning_flags_select_the_trainable_parameters():
    full = TokVLAPolicy(tiny_config())
    frozen = TokVLAPolicy(tiny_config(freeze_vision_tower=True))
    lora = TokVLAPolicy(tiny_config(lora_rank=4))
    n = {
        k: sum(p.numel() for p in pol.get_optim_params())
        for k, pol in [("full", full), ("frozen", frozen), ("lora", lora)]
    }
    vision = sum(p.numel() for p in full.vlm.model.vision_tower.parameters())
    assert n["frozen"] == n["full"] - vision
    lora_names = [name for name, p in lora.named_parameters() if p.requires_grad]
    new_inputs = (
        "state_proj.",
        "state_dim_",
        "action_queries",
    )  # new modules (not in the backbone) train fully
    assert lora_names and all("lora_" in name or name.startswith(new_inputs) for name in lora_names)
    assert any("lora_" in name for name in lora_names) and n["lora"] < n["full"] / 5
    ckpt = TokVLAPolicy(tiny_config(gradient_checkpointing=True))
    assert ckpt.vlm.is_gradient_checkpointing
    ckpt.train()
    ckpt.forward(batch(2))[0].backward()


def test_bfloat16_flag():
    policy = TokVLAPolicy(tiny_config(dtype="bfloat16"))
    assert next(policy.vlm.parameters()).dtype == torch.bfloat16
    policy.train()
    loss, _ = policy.forward(batch(2))
    assert torch.isfinite(loss)
    policy.eval()
    assert policy.predict_action_chunk(batch(2, with_action=False)).dtype == torch.float32

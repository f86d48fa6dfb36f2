"""save_pretrained -> from_pretrained (safetensors + JSON only) reproduces codes and decodes exactly."""

from __future__ import annotations

import json

import numpy as np
import pytest
from lerobot_policy_tok_vla.tokenizers import ActionTokenizer, load_tokenizer, make_tokenizer

OPTIONS = {
    "uniform": {"n_bins": 64, "bounds": "q01_q99"},
    "quantile": {"n_bins": 32},
    "rvq": {
        "levels": 2,
        "codebook_size": 16,
        "latents": 2,
        "latent_dim": 4,
        "hidden": 16,
        "steps": 20,
        "batch_size": 32,
        "progress": False,
    },
    "fast": {"scale": 5.0, "vocab_size": 128, "bounds": "minmax"},
}


def chunks(n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.cumsum(rng.normal(scale=0.1, size=(n, 6, 3)), axis=1)


@pytest.mark.parametrize("kind", list(OPTIONS))
def test_save_load_reproduces_codes_exactly(kind, tmp_path):
    tok = make_tokenizer(kind, **OPTIONS[kind]).fit(chunks(200, 0))
    tok.meta["dataset"] = {"repo_id": "local/x"}
    out = tok.save_pretrained(tmp_path / kind)
    files = sorted(p.name for p in out.iterdir())
    assert all(f.endswith((".json", ".safetensors")) for f in files), files
    for f in out.iterdir():  # no pickle anywhere: every JSON parses, safetensors has no pickle opcodes
        if f.suffix == ".json":
            json.loads(f.read_text())
    cfg = json.loads((out / "tokenizer_config.json").read_text())
    assert cfg["kind"] == kind and cfg["meta"]["dataset"]["repo_id"] == "local/x"

    again = load_tokenizer(out)
    assert type(again) is type(tok) and again.vocab_size == tok.vocab_size
    assert again.tokens_per_chunk == tok.tokens_per_chunk
    test = chunks(50, 1)
    codes = tok.encode(test)
    np.testing.assert_array_equal(again.encode(test), codes)
    np.testing.assert_array_equal(again.decode(codes), tok.decode(codes))
    assert type(tok).from_pretrained(out).encode(test).tolist() == codes.tolist()


def test_load_errors_say_what_to_do(tmp_path):
    with pytest.raises(FileNotFoundError, match="save_pretrained"):
        load_tokenizer(tmp_path)
    make_tokenizer("uniform").fit(chunks(10, 0)).save_pretrained(tmp_path / "u")
    from lerobot_policy_tok_vla.tokenizers import QuantileTokenizer

    with pytest.raises(ValueError, match="'uniform' tokenizer"):
        QuantileTokenizer.from_pretrained(tmp_path / "u")
    assert isinstance(ActionTokenizer.from_pretrained(tmp_path / "u"), ActionTokenizer)


def test_unfitted_tokenizer_cannot_save_or_encode(tmp_path):
    from lerobot_policy_tok_vla.tokenizers import NotFittedError

    tok = make_tokenizer("uniform")
    with pytest.raises(NotFittedError, match="fit"):
        tok.encode(chunks(2, 0))
    with pytest.raises(NotFittedError):
        tok.save_pretrained(tmp_path)

"""The registry of tokenizer kinds: ``kind -> "module:Class"``, imported on first use (so torch is not imported for
the binning kinds). Its own module so that ``ActionTokenizer.from_pretrained`` (``base``) can look a kind up
without importing the package that imports ``base``."""

from __future__ import annotations

import importlib

#: kind -> "module:Class" (imported on first use, so torch is not imported for the binning kinds).
TOKENIZER_KINDS: dict[str, str] = {
    "uniform": "lerobot_policy_tok_vla.tokenizers.binning:UniformTokenizer",
    "quantile": "lerobot_policy_tok_vla.tokenizers.binning:QuantileTokenizer",
    "rvq": "lerobot_policy_tok_vla.tokenizers.rvq:RVQTokenizer",
    "fast": "lerobot_policy_tok_vla.tokenizers.fast:FASTTokenizer",
}


def tokenizer_class(kind: str) -> type:
    """The tokenizer class registered as ``kind``.

    Raises:
        ValueError: an unknown kind (the message lists the known ones).
    """
    if kind not in TOKENIZER_KINDS:
        raise ValueError(f"Unknown tokenizer {kind!r}; choose one of {', '.join(TOKENIZER_KINDS)}.")
    module, name = TOKENIZER_KINDS[kind].split(":")
    return getattr(importlib.import_module(module), name)

"""Action tokenizers: (B, H, A) action chunks <-> (B, K) int64 tokens.

Kinds (``make_tokenizer(kind, **options)``):

* ``uniform``  -- N equal-width bins per dimension (default 256), bounds ``minmax`` or ``q01_q99``; K = H * A.
* ``quantile`` -- N equal-mass bins per dimension; K = H * A.
* ``rvq``      -- residual VQ (Q levels) of normalized chunks through a small encoder/decoder; K = latents * Q.
* ``fast``     -- DCT per dimension, scale-and-round, byte-pair encoding trained locally; K varies per chunk.

Load any saved one with ``load_tokenizer(dir)``. The binning kinds need only numpy; ``rvq`` (torch) and ``fast``
(scipy, tokenizers) are imported when first used.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from lerobot_policy_tok_vla.tokenizers.base import ActionTokenizer, NotFittedError, check_chunks, check_tokens
from lerobot_policy_tok_vla.tokenizers.binning import QuantileTokenizer, UniformTokenizer
from lerobot_policy_tok_vla.tokenizers.registry import TOKENIZER_KINDS, tokenizer_class


def make_tokenizer(kind: str, **options: Any) -> ActionTokenizer:
    """An unfitted tokenizer of ``kind`` with its constructor ``options`` (e.g. ``n_bins=256``)."""
    return tokenizer_class(kind)(**options)


def load_tokenizer(directory: str | Path) -> ActionTokenizer:
    """Load a tokenizer of any kind from a folder written by ``save_pretrained`` / ``lerobot tokenizer fit``."""
    return ActionTokenizer.from_pretrained(directory)


def __getattr__(name: str) -> Any:  # lazy: RVQTokenizer / FASTTokenizer without importing torch eagerly
    if name == "RVQTokenizer":
        return tokenizer_class("rvq")
    if name == "FASTTokenizer":
        return tokenizer_class("fast")
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = [
    "TOKENIZER_KINDS",
    "ActionTokenizer",
    "FASTTokenizer",
    "NotFittedError",
    "QuantileTokenizer",
    "RVQTokenizer",
    "UniformTokenizer",
    "check_chunks",
    "check_tokens",
    "load_tokenizer",
    "make_tokenizer",
    "tokenizer_class",
]

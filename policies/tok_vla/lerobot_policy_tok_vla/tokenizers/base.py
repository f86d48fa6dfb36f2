"""The action-tokenizer API shared by every tokenizer, input checks, and safetensors + JSON persistence.

Shapes (README axis glossary): ``B`` batch, ``H`` chunk length (horizon), ``A`` action dimension, ``K`` tokens per
chunk, ``Q`` residual VQ levels, ``V`` vocabulary size.

Every tokenizer maps action chunks ``(B, H, A)`` float to tokens ``(B, K)`` int64 in ``[0, V)`` and back::

    tok = make_tokenizer("uniform", n_bins=256).fit(chunks)      # chunks: (B, H, A)
    codes = tok.encode(chunks)                                   # (B, K) int64
    recon = tok.decode(codes)                                    # (B, H, A) float32
    tok.save_pretrained(DIR); tok2 = load_tokenizer(DIR)         # safetensors + JSON, never pickle
"""

from __future__ import annotations

import json
import shutil
from abc import ABC, abstractmethod
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

CONFIG_NAME = "tokenizer_config.json"
WEIGHTS_NAME = "tokenizer.safetensors"
FORMAT_VERSION = 1


class NotFittedError(RuntimeError):
    """A tokenizer was used before ``fit`` (or loading); call ``fit(chunks)`` or ``from_pretrained(dir)`` first."""


def check_chunks(chunks: Any, *, name: str = "chunks", action_dim: int | None = None) -> np.ndarray:
    """Validate action chunks and return them as float64 ``(B, H, A)``.

    Raises:
        ValueError: wrong rank, empty, non-numeric, NaN or inf values, or an action dimension other than
            ``action_dim``; the message names the problem and the shape that arrived.
    """
    if hasattr(chunks, "detach"):  # a torch tensor
        chunks = chunks.detach().cpu().numpy()
    arr = np.asarray(chunks)
    if arr.dtype == object or not (np.issubdtype(arr.dtype, np.number) or arr.dtype == bool):
        raise ValueError(f"`{name}` must be a numeric array of shape (B, H, A); got dtype {arr.dtype}.")
    if arr.ndim != 3:
        raise ValueError(
            f"`{name}` must have rank 3, shape (B, H, A) (batch, chunk length, action dim); got rank {arr.ndim}, "
            f"shape {tuple(arr.shape)}. For a single chunk use chunks[None]; for flat actions (N, A) use "
            f"actions[:, None, :]."
        )
    if arr.size == 0:
        raise ValueError(f"`{name}` is empty: shape {tuple(arr.shape)}.")
    arr = arr.astype(np.float64, copy=False)
    finite = np.isfinite(arr)
    if not finite.all():
        bad = np.argwhere(~finite)[0]
        n_nan, n_inf = int(np.isnan(arr).sum()), int(np.isinf(arr).sum())
        raise ValueError(
            f"`{name}` holds non-finite actions ({n_nan} NaN, {n_inf} inf; first at index {tuple(int(i) for i in bad)}"
            f" = {arr[tuple(bad)]}). Drop or repair those frames before tokenizing."
        )
    if action_dim is not None and arr.shape[2] != action_dim:
        raise ValueError(
            f"`{name}` has action dim A={arr.shape[2]} but the tokenizer was fitted with A={action_dim} "
            f"(shape {tuple(arr.shape)})."
        )
    return arr


def check_tokens(tokens: Any, *, name: str = "tokens") -> np.ndarray:
    """Validate tokens and return them as int64 ``(B, K)``.

    Raises:
        ValueError: wrong rank or a non-integer dtype.
    """
    if hasattr(tokens, "detach"):
        tokens = tokens.detach().cpu().numpy()
    arr = np.asarray(tokens)
    if arr.ndim != 2:
        raise ValueError(
            f"`{name}` must have rank 2, shape (B, K); got rank {arr.ndim}, shape {tuple(arr.shape)}."
        )
    if not np.issubdtype(arr.dtype, np.integer):
        raise ValueError(f"`{name}` must be integers (int64 token ids); got dtype {arr.dtype}.")
    return arr.astype(np.int64, copy=False)


def code_usage(codes: np.ndarray, n_codes: int) -> tuple[float, float]:
    """Fraction of ``n_codes`` used and perplexity ``exp(H(p))`` of codes ``(N,)`` in ``[0, n_codes)``.

    Negative codes (a level dropped by quantizer dropout) are ignored.
    """
    codes = np.asarray(codes, dtype=np.int64).ravel()
    counts = np.bincount(codes[codes >= 0], minlength=n_codes).astype(np.float64)
    p = counts / max(counts.sum(), 1.0)
    nz = p[p > 0]
    return float((counts > 0).mean()), float(np.exp(-(nz * np.log(nz)).sum()))


class ActionTokenizer(ABC):
    """Base class: ``fit`` on chunks, ``encode`` (B, H, A) -> (B, K) int64, ``decode`` (B, K) -> (B, H, A).

    Subclasses set ``kind`` (the registry name), implement ``_fit``, ``encode``, ``decode``, ``vocab_size``,
    ``tokens_per_chunk``, and ``_state`` / ``_load_state`` (arrays for safetensors plus JSON-able extras).
    """

    kind: ClassVar[str] = ""

    def __init__(self) -> None:
        self.horizon: int | None = None  # H the tokenizer was fitted on
        self.action_dim: int | None = None  # A
        self.meta: dict[str, Any] = {}  # provenance (dataset, episodes, held-out episodes); saved in the JSON
        self.n_values_seen = 0  # action values passed to encode()
        self.n_clipped = 0  # of which outside the tokenizer's range (clipped)

    # ---- API ----
    def fit(self, chunks: Any, **kwargs: Any) -> ActionTokenizer:
        """Fit on action chunks ``(B, H, A)`` (flat actions as ``(N, 1, A)``); returns ``self``."""
        arr = check_chunks(chunks)
        self.horizon, self.action_dim = int(arr.shape[1]), int(arr.shape[2])
        self._fit(arr, **kwargs)
        return self

    @abstractmethod
    def _fit(self, chunks: np.ndarray, **kwargs: Any) -> None: ...

    @abstractmethod
    def encode(self, chunks: Any) -> np.ndarray:
        """Action chunks ``(B, H, A)`` -> tokens ``(B, K)`` int64 in ``[0, vocab_size)``."""

    @abstractmethod
    def decode(self, tokens: Any) -> np.ndarray:
        """Tokens ``(B, K)`` -> action chunks ``(B, H, A)`` float32."""

    @property
    @abstractmethod
    def vocab_size(self) -> int:
        """V: token ids lie in ``[0, V)``."""

    @property
    @abstractmethod
    def tokens_per_chunk(self) -> float:
        """K for a chunk of the fitted length H (FAST: the mean over the fitted chunks, it varies)."""

    def out_of_range(self, chunks: Any) -> np.ndarray:
        """Boolean mask ``(B, H, A)``: values outside the range the tokenizer represents (clipped on encode)."""
        arr = check_chunks(chunks, action_dim=self.action_dim)
        return np.zeros(arr.shape, dtype=bool)

    def usage(self, tokens: np.ndarray) -> dict[str, Any]:
        """Code usage (fraction of the vocabulary used) and perplexity of tokens ``(B, K)``."""
        used, ppl = code_usage(tokens, self.vocab_size)
        return {"usage": used, "perplexity": ppl}

    @property
    def clip_rate(self) -> float:
        """Fraction of the action values seen by ``encode`` that were clipped."""
        return self.n_clipped / self.n_values_seen if self.n_values_seen else 0.0

    def _require_fitted(self) -> None:
        if self.action_dim is None:
            raise NotFittedError(
                f"This {type(self).__name__} is not fitted: call .fit(chunks) with chunks (B, H, A) or load one "
                f"with from_pretrained(dir)."
            )

    # ---- persistence ----
    def config(self) -> dict[str, Any]:
        """Constructor keyword arguments (JSON-able)."""
        return {}

    @abstractmethod
    def _state(self, path: Path) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """``(arrays, extras)``: arrays go to safetensors, extras (JSON-able) to the config file; ``path`` is the
        save folder, for kinds that write one more JSON file (FAST's BPE vocabulary)."""

    @abstractmethod
    def _load_state(self, arrays: dict[str, np.ndarray], extras: dict[str, Any], path: Path) -> None: ...

    def save_pretrained(self, save_directory: str | Path) -> Path:
        """Write ``tokenizer_config.json`` and ``tokenizer.safetensors`` (plus kind-specific JSON) into a folder."""
        from safetensors.numpy import save_file

        self._require_fitted()
        path = Path(save_directory)
        path.mkdir(parents=True, exist_ok=True)
        arrays, extras = self._state(path)
        cfg = {
            "format_version": FORMAT_VERSION,
            "kind": self.kind,
            "config": self.config(),
            "horizon": self.horizon,
            "action_dim": self.action_dim,
            "vocab_size": self.vocab_size,
            "tokens_per_chunk": self.tokens_per_chunk,
            "meta": self.meta,
            "state": extras,
        }
        (path / CONFIG_NAME).write_text(json.dumps(cfg, indent=2, sort_keys=True) + "\n")
        save_file({k: np.ascontiguousarray(v) for k, v in arrays.items()}, str(path / WEIGHTS_NAME))
        shutil.copymode(
            path / CONFIG_NAME, path / WEIGHTS_NAME
        )  # safetensors writes 0600; share like the JSON
        return path

    @classmethod
    def from_pretrained(cls, directory: str | Path) -> ActionTokenizer:
        """Load a tokenizer saved by ``save_pretrained`` (any kind when called on the base class)."""
        from safetensors.numpy import load_file

        path = Path(directory)
        cfg_path = path / CONFIG_NAME
        if not cfg_path.is_file():
            raise FileNotFoundError(
                f"No {CONFIG_NAME} in {path}: expected a folder written by save_pretrained() or "
                f"`lerobot tokenizer fit ... out={path}`."
            )
        cfg = json.loads(cfg_path.read_text())
        from lerobot_policy_tok_vla.tokenizers.registry import tokenizer_class

        klass = tokenizer_class(cfg["kind"])
        if cls is not ActionTokenizer and not issubclass(klass, cls):
            raise ValueError(f"{path} holds a {cfg['kind']!r} tokenizer, not a {cls.kind!r} one.")
        tok = klass(**cfg["config"])
        tok.horizon, tok.action_dim = cfg["horizon"], cfg["action_dim"]
        tok.meta = cfg.get("meta", {})
        arrays = load_file(str(path / WEIGHTS_NAME)) if (path / WEIGHTS_NAME).is_file() else {}
        tok._load_state(arrays, cfg.get("state", {}), path)
        return tok

    def __repr__(self) -> str:
        args = ", ".join(f"{k}={v!r}" for k, v in self.config().items())
        fitted = f", H={self.horizon}, A={self.action_dim}" if self.action_dim is not None else ", unfitted"
        return f"{type(self).__name__}({args}{fitted})"

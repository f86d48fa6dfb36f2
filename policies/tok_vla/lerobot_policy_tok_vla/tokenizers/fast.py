"""``fast``: FAST-style tokens (Pertsch et al. 2025) trained locally, no Hub download.

::

    chunk (B, H, A) --bounds--> [-1, 1] --DCT-II over H (orthonormal)--> coefficients (B, H, A)
    --round(scale * c)--> integers, ordered frequency-major (all dims' DC terms first) --one char each-->
    string of H*A chars --byte-pair encoding (HF `tokenizers`, trained on the fitted chunks)--> ids (B, K_b)

K varies per chunk (smooth chunks compress more); ``encode`` pads each batch to its longest sequence with
``pad_id`` (the last id, V - 1). Because the DCT is orthonormal, the rounding error of a chunk is at most
``0.5 / scale`` RMS per dimension in normalized units, i.e. ``0.5 / scale * (high - low) / 2`` in action units.

``decode`` never raises on a malformed sequence (unknown ids, pads in the middle, too many or too few
coefficients): it drops what cannot be read, truncates or zero-fills the coefficients (zero high frequencies: the
nearest valid chunk) and counts the repair in ``n_repaired`` (chunks) .
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
from einops import rearrange

from lerobot_policy_tok_vla.tokenizers.base import ActionTokenizer, check_chunks, check_tokens
from lerobot_policy_tok_vla.tokenizers.binning import BOUNDS

BPE_NAME = "fast_bpe.json"
_CHAR_BASE = 0x4E00  # CJK block: printable, no whitespace, thousands of code points
_MIN_WIDTH = 1e-6


class FASTTokenizer(ActionTokenizer):
    """DCT + scale-and-round + byte-pair encoding of action chunks.

    Args:
        scale: multiplies the DCT coefficients before rounding (precision: ``0.5 / scale`` RMS, normalized).
        vocab_size: the BPE vocabulary size asked for (V, including the pad id; the trainer may stop earlier).
        bounds: ``"q01_q99"`` (FAST's choice) or ``"minmax"``: the range mapped to [-1, 1]; outside is clipped.
        min_frequency: BPE merges need at least this many occurrences.
    """

    kind: ClassVar[str] = "fast"

    def __init__(
        self, *, scale: float = 10.0, vocab_size: int = 1024, bounds: str = "q01_q99", min_frequency: int = 2
    ) -> None:
        super().__init__()
        if not scale > 0:
            raise ValueError(f"`scale` must be > 0. Got {scale}.")
        if bounds not in BOUNDS:
            raise ValueError(f"`bounds` must be one of {BOUNDS}. Got {bounds!r}.")
        if not isinstance(vocab_size, int) or vocab_size < 2:
            raise ValueError(f"`vocab_size` must be an integer >= 2. Got {vocab_size!r}.")
        self.scale, self.requested_vocab_size, self.bounds = float(scale), int(vocab_size), bounds
        self.min_frequency = int(min_frequency)
        self.low: np.ndarray | None = None  # (A,)
        self.high: np.ndarray | None = None  # (A,)
        self.max_int = 0  # integers lie in [-max_int, max_int]
        self.bpe = None  # tokenizers.Tokenizer
        self.pad_id = 0
        self._mean_tokens = 0.0
        self.n_repaired = 0  # chunks whose token sequence decode() had to repair

    @property
    def vocab_size(self) -> int:
        return self.pad_id + 1

    @property
    def tokens_per_chunk(self) -> float:
        return self._mean_tokens

    # ---- the transform ----
    def _to_ints(self, arr: np.ndarray) -> np.ndarray:
        """``(B, H, A)`` action units -> ``(B, H*A)`` int64 rounded DCT coefficients, frequency-major."""
        from scipy.fft import dct

        xn = np.clip(2 * (arr - self.low) / (self.high - self.low) - 1, -1, 1)
        coef = dct(xn, type=2, norm="ortho", axis=1)  # (B, H, A)
        ints = np.rint(coef * self.scale).astype(np.int64)
        return rearrange(np.clip(ints, -self.max_int, self.max_int), "b h a -> b (h a)")

    def _from_ints(self, ints: np.ndarray) -> np.ndarray:
        """``(B, H*A)`` integers -> ``(B, H, A)`` float32 action units."""
        from scipy.fft import idct

        coef = rearrange(ints.astype(np.float64), "b (h a) -> b h a", a=self.action_dim) / self.scale
        xn = np.clip(idct(coef, type=2, norm="ortho", axis=1), -1, 1)
        return ((xn + 1) / 2 * (self.high - self.low) + self.low).astype(np.float32)

    def _strings(self, ints: np.ndarray) -> list[str]:
        base = _CHAR_BASE + self.max_int
        return ["".join(map(chr, row)) for row in (ints + base).tolist()]

    def _fit(self, chunks: np.ndarray, **kwargs: Any) -> None:
        from tokenizers import Tokenizer, models, trainers

        flat = rearrange(chunks, "b h a -> (b h) a")
        if self.bounds == "minmax":
            lo, hi = flat.min(axis=0), flat.max(axis=0)
        else:
            lo, hi = np.quantile(flat, 0.01, axis=0), np.quantile(flat, 0.99, axis=0)
        narrow = (hi - lo) < _MIN_WIDTH
        self.low = np.where(narrow, (lo + hi) / 2 - _MIN_WIDTH / 2, lo)
        self.high = np.where(narrow, (lo + hi) / 2 + _MIN_WIDTH / 2, hi)
        # |orthonormal DCT coefficient| <= ||x||_2 <= sqrt(H) for x in [-1, 1]^H: a fixed, complete alphabet
        self.max_int = math.ceil(math.sqrt(self.horizon) * self.scale)
        alphabet = [chr(_CHAR_BASE + i) for i in range(2 * self.max_int + 1)]
        if self.requested_vocab_size - 1 < len(alphabet):
            raise ValueError(
                f"`vocab_size`={self.requested_vocab_size} is smaller than the {len(alphabet)} symbols that scale="
                f"{self.scale} and H={self.horizon} need (+1 pad); use vocab_size>={len(alphabet) + 1} or a smaller scale."
            )
        bpe = Tokenizer(models.BPE())
        trainer = trainers.BpeTrainer(
            vocab_size=self.requested_vocab_size - 1,
            min_frequency=self.min_frequency,
            initial_alphabet=alphabet,
            show_progress=False,
            special_tokens=[],
            limit_alphabet=len(alphabet),
        )
        strings = self._strings(self._to_ints(chunks))
        bpe.train_from_iterator(strings, trainer=trainer, length=len(strings))
        self.bpe = bpe
        self.pad_id = bpe.get_vocab_size()
        self._mean_tokens = float(np.mean([len(e.ids) for e in bpe.encode_batch(strings)]))

    # ---- encode / decode ----
    def encode(self, chunks: Any) -> np.ndarray:
        """Chunks ``(B, H, A)`` -> tokens ``(B, K_b)`` int64, each row padded with ``pad_id`` to the batch's longest."""
        self._require_fitted()
        arr = check_chunks(chunks, action_dim=self.action_dim)
        if arr.shape[1] != self.horizon:
            raise ValueError(
                f"FAST tokenizer was fitted on chunks of H={self.horizon} steps; got H={arr.shape[1]} "
                f"(shape {tuple(arr.shape)})."
            )
        self.n_values_seen += arr.size
        self.n_clipped += int(np.count_nonzero((arr < self.low) | (arr > self.high)))
        ids = [e.ids for e in self.bpe.encode_batch(self._strings(self._to_ints(arr)))]
        out = np.full((len(ids), max(len(r) for r in ids)), self.pad_id, dtype=np.int64)
        for i, r in enumerate(ids):
            out[i, : len(r)] = r
        return out

    def lengths(self, tokens: Any) -> np.ndarray:
        """Non-pad tokens per row of ``(B, K)`` -> ``(B,)``: the actual tokens per chunk."""
        return (check_tokens(tokens) != self.pad_id).sum(axis=1)

    def decode(self, tokens: Any) -> np.ndarray:
        """Tokens ``(B, K)`` -> chunks ``(B, H, A)`` float32; malformed rows are repaired (counted), never raised on."""
        self._require_fitted()
        tok = check_tokens(tokens)
        n = self.horizon * self.action_dim
        base, top = _CHAR_BASE, _CHAR_BASE + 2 * self.max_int
        ints = np.zeros((tok.shape[0], n), dtype=np.int64)
        for i, row in enumerate(tok.tolist()):
            repaired = False
            pieces = []
            seen_pad = False
            for t in row:
                if t == self.pad_id:
                    seen_pad = True
                    continue
                piece = self.bpe.id_to_token(t) if 0 <= t < self.pad_id else None
                if piece is None or seen_pad:  # unknown id, or content after padding
                    repaired = True
                if piece is not None:
                    pieces.append(piece)
            vals = [ord(c) - base - self.max_int for c in "".join(pieces) if base <= ord(c) <= top]
            if len(vals) != sum(len(p) for p in pieces) or len(vals) != n:
                repaired = True
            vals = vals[:n]
            ints[i, : len(vals)] = vals
            self.n_repaired += int(repaired)
        return self._from_ints(ints)

    def out_of_range(self, chunks: Any) -> np.ndarray:
        """Mask ``(B, H, A)`` of values outside ``[low, high]`` (clipped before the DCT)."""
        self._require_fitted()
        arr = check_chunks(chunks, action_dim=self.action_dim)
        return (arr < self.low) | (arr > self.high)

    # ---- persistence ----
    def config(self) -> dict[str, Any]:
        return {"scale": self.scale, "vocab_size": self.requested_vocab_size, "bounds": self.bounds,
                "min_frequency": self.min_frequency}  # fmt: skip

    def _state(self, path: Path) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        (path / BPE_NAME).write_text(self.bpe.to_str(pretty=True))
        extras = {
            "max_int": self.max_int,
            "pad_id": self.pad_id,
            "mean_tokens": self._mean_tokens,
            "bpe": BPE_NAME,
        }
        return {"low": self.low, "high": self.high}, extras

    def _load_state(self, arrays: dict[str, np.ndarray], extras: dict[str, Any], path: Path) -> None:
        from tokenizers import Tokenizer

        self.low, self.high = arrays["low"].astype(np.float64), arrays["high"].astype(np.float64)
        self.max_int, self.pad_id = int(extras["max_int"]), int(extras["pad_id"])
        self._mean_tokens = float(extras["mean_tokens"])
        self.bpe = Tokenizer.from_str((path / extras["bpe"]).read_text())
        json.loads((path / extras["bpe"]).read_text())  # it is JSON (no pickle anywhere)

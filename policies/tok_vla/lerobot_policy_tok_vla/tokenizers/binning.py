"""Per-dimension binning tokenizers: ``uniform`` (RT-2 / OpenVLA style, exactly N bins) and ``quantile``.

Both map every action value to one token, so a chunk ``(H, A)`` costs ``K = H * A`` tokens, ordered time-major
(``k = h * A + a``); ids are bin indices in ``[0, V)`` with ``V = n_bins``, shared across dimensions.

Edges versus bins: OpenVLA's ``np.linspace(-1, 1, 256)`` makes 256 *edges*, i.e. 255 bins. Here
``edges = linspace(lo, hi, N + 1)`` per dimension, so there are exactly ``N`` bins of width ``(hi - lo) / N`` and
decoding to the bin centre is off by at most half a bin inside ``[lo, hi]``. Values outside are clipped into the
first / last bin and counted (``n_clipped``, ``out_of_range``).
"""

from __future__ import annotations

from abc import abstractmethod
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
from einops import rearrange

from lerobot_policy_tok_vla.tokenizers.base import ActionTokenizer, check_chunks, check_tokens, code_usage

BOUNDS = ("minmax", "q01_q99")
_MIN_WIDTH = (
    1e-6  # a constant dimension (e.g. Fetch's unused gripper) gets a range this wide around its value
)


class _BinningTokenizer(ActionTokenizer):
    """Shared by uniform and quantile: per-dimension ``edges`` ``(A, N + 1)`` and decode values ``(A, N)``."""

    def __init__(self, *, n_bins: int = 256) -> None:
        super().__init__()
        if not isinstance(n_bins, int | np.integer) or n_bins < 2:
            raise ValueError(f"`n_bins` must be an integer >= 2. Got {n_bins!r}.")
        self.n_bins = int(n_bins)
        self.edges: np.ndarray | None = None  # (A, N + 1), non-decreasing per dimension
        self.centers: np.ndarray | None = None  # (A, N), what each code decodes to

    @property
    def vocab_size(self) -> int:
        return self.n_bins

    @property
    def tokens_per_chunk(self) -> float:
        self._require_fitted()
        return float(self.horizon * self.action_dim)

    @property
    def low(self) -> np.ndarray:
        """Lower bound per dimension ``(A,)``."""
        self._require_fitted()
        return self.edges[:, 0]

    @property
    def high(self) -> np.ndarray:
        """Upper bound per dimension ``(A,)``."""
        self._require_fitted()
        return self.edges[:, -1]

    def out_of_range(self, chunks: Any) -> np.ndarray:
        """Boolean mask ``(B, H, A)`` of values outside ``[low, high]`` (clipped on encode)."""
        self._require_fitted()
        arr = check_chunks(chunks, action_dim=self.action_dim)
        return (arr < self.low) | (arr > self.high)

    @abstractmethod
    def _codes(self, arr: np.ndarray) -> np.ndarray:
        """Bin index per value: ``(B, H, A)`` float64 (already clipped) -> ``(B, H, A)`` int64."""

    def encode(self, chunks: Any) -> np.ndarray:
        """Action chunks ``(B, H, A)`` (any H) -> tokens ``(B, H * A)`` int64 in ``[0, n_bins)``; counts clipping."""
        self._require_fitted()
        arr = check_chunks(chunks, action_dim=self.action_dim)
        clipped = np.clip(arr, self.low, self.high)
        self.n_values_seen += arr.size
        self.n_clipped += int(np.count_nonzero(clipped != arr))
        codes = self._codes(clipped)  # (B, H, A)
        return rearrange(codes, "b h a -> b (h a)").astype(np.int64)

    def decode(self, tokens: Any) -> np.ndarray:
        """Tokens ``(B, K)`` with ``K = H * A`` -> chunks ``(B, H, A)`` float32 at the bins' decode values.

        Raises:
            ValueError: K not a multiple of A, or ids outside ``[0, n_bins)``.
        """
        self._require_fitted()
        tok = check_tokens(tokens)
        A = self.action_dim  # noqa: N806 (axis letter)
        if tok.shape[1] % A:
            raise ValueError(f"`tokens` length K={tok.shape[1]} is not a multiple of the action dim A={A}.")
        if tok.size and (tok.min() < 0 or tok.max() >= self.n_bins):
            raise ValueError(
                f"`tokens` must lie in [0, {self.n_bins}); got ids in [{tok.min()}, {tok.max()}]."
            )
        codes = rearrange(tok, "b (h a) -> b h a", a=A)
        out = self.centers[np.arange(A), codes]  # (B, H, A)
        return out.astype(np.float32)

    def usage(self, tokens: np.ndarray) -> dict[str, Any]:
        """Per-dimension fraction of bins used and perplexity, from tokens ``(B, H * A)``."""
        codes = rearrange(check_tokens(tokens), "b (h a) -> (b h) a", a=self.action_dim)
        per = [code_usage(codes[:, a], self.n_bins) for a in range(self.action_dim)]
        return {"usage": [u for u, _ in per], "perplexity": [p for _, p in per]}

    def config(self) -> dict[str, Any]:
        return {"n_bins": self.n_bins}

    def _state(self, path: Path) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        return {"edges": self.edges, "centers": self.centers}, {}

    def _load_state(self, arrays: dict[str, np.ndarray], extras: dict[str, Any], path: Path) -> None:
        self.edges, self.centers = arrays["edges"].astype(np.float64), arrays["centers"].astype(np.float64)


class UniformTokenizer(_BinningTokenizer):
    """Exactly ``n_bins`` equal-width bins per dimension between bounds from the data, decoded to bin centres.

    Args:
        n_bins: N, bins per dimension (the vocabulary size V).
        bounds: ``"minmax"`` (the data's min / max per dimension) or ``"q01_q99"`` (its 1st / 99th percentiles; the
            tails are clipped and counted).
    """

    kind: ClassVar[str] = "uniform"

    def __init__(self, *, n_bins: int = 256, bounds: str = "minmax") -> None:
        super().__init__(n_bins=n_bins)
        if bounds not in BOUNDS:
            raise ValueError(f"`bounds` must be one of {BOUNDS}. Got {bounds!r}.")
        self.bounds = bounds

    def _fit(self, chunks: np.ndarray, **kwargs: Any) -> None:
        flat = rearrange(chunks, "b h a -> (b h) a")
        if self.bounds == "minmax":
            lo, hi = flat.min(axis=0), flat.max(axis=0)
        else:
            lo, hi = np.quantile(flat, 0.01, axis=0), np.quantile(flat, 0.99, axis=0)
        self.set_bounds(lo, hi)

    def set_bounds(self, low: Any, high: Any) -> UniformTokenizer:
        """Use fixed bounds ``(A,)`` instead of fitting (e.g. the action space ``[-1, 1]``); returns ``self``."""
        lo = np.atleast_1d(np.asarray(low, dtype=np.float64))
        hi = np.atleast_1d(np.asarray(high, dtype=np.float64))
        if lo.shape != hi.shape or lo.ndim != 1 or not (np.isfinite(lo).all() and np.isfinite(hi).all()):
            raise ValueError(
                f"`low`/`high` must be finite (A,) arrays of one shape; got {lo.shape} and {hi.shape}."
            )
        if (hi < lo).any():
            raise ValueError(f"`high` must be >= `low` per dimension; got low={lo}, high={hi}.")
        narrow = (hi - lo) < _MIN_WIDTH
        mid = (lo + hi) / 2
        lo = np.where(narrow, mid - _MIN_WIDTH / 2, lo)
        hi = np.where(narrow, mid + _MIN_WIDTH / 2, hi)
        if self.action_dim is None:
            self.action_dim, self.horizon = int(lo.shape[0]), 1
        self.edges = np.linspace(lo, hi, self.n_bins + 1, axis=1)  # (A, N + 1)
        self.centers = (self.edges[:, :-1] + self.edges[:, 1:]) / 2  # (A, N)
        return self

    @property
    def bin_width(self) -> np.ndarray:
        """Bin width per dimension ``(A,)``: ``(high - low) / n_bins``."""
        return (self.high - self.low) / self.n_bins

    def _codes(self, arr: np.ndarray) -> np.ndarray:
        idx = np.floor((arr - self.low) / self.bin_width)
        return np.clip(idx, 0, self.n_bins - 1).astype(np.int64)

    def config(self) -> dict[str, Any]:
        return {"n_bins": self.n_bins, "bounds": self.bounds}


class QuantileTokenizer(_BinningTokenizer):
    """Equal-mass bins per dimension: edges at the data's ``i / n_bins`` quantiles, so dense regions get fine bins.

    A value decodes to the centre of its bin (error at most half that bin's width inside the data's range). Atoms
    (a value repeated so often that several edges coincide, e.g. actions saturated at +-1) get a zero-width bin of
    their own and decode exactly.

    Args:
        n_bins: N, bins per dimension (the vocabulary size V).
    """

    kind: ClassVar[str] = "quantile"

    def __init__(self, *, n_bins: int = 256) -> None:
        super().__init__(n_bins=n_bins)
        self._atoms: list[tuple[np.ndarray, np.ndarray]] = []  # per dim: (atom values, their bin ids)

    def _fit(self, chunks: np.ndarray, **kwargs: Any) -> None:
        flat = rearrange(chunks, "b h a -> (b h) a")
        edges = np.quantile(flat, np.linspace(0.0, 1.0, self.n_bins + 1), axis=0).T  # (A, N + 1)
        edges = np.maximum.accumulate(edges, axis=1)  # guard against float round-off
        narrow = (edges[:, -1] - edges[:, 0]) < _MIN_WIDTH
        if narrow.any():  # a constant dimension: a tiny uniform grid around the value
            mid = edges[narrow, 0:1]
            edges[narrow] = mid + np.linspace(-_MIN_WIDTH / 2, _MIN_WIDTH / 2, self.n_bins + 1)
        self.edges = edges
        self.centers = (edges[:, :-1] + edges[:, 1:]) / 2
        self._index_atoms()

    def _index_atoms(self) -> None:
        self._atoms = []
        for a in range(self.edges.shape[0]):
            e = self.edges[a]
            zero = np.flatnonzero(e[:-1] == e[1:])  # zero-width bins
            vals, first = np.unique(e[zero], return_index=True)
            self._atoms.append((vals, zero[first]))

    def _codes(self, arr: np.ndarray) -> np.ndarray:
        codes = np.empty(arr.shape, dtype=np.int64)
        for a in range(arr.shape[-1]):
            x = arr[..., a]
            c = np.searchsorted(self.edges[a, 1:-1], x, side="left")  # bin j holds (e_j, e_{j+1}]
            vals, bins = self._atoms[a]
            if vals.size:
                pos = np.clip(np.searchsorted(vals, x), 0, vals.size - 1)
                hit = vals[pos] == x
                c = np.where(hit, bins[pos], c)
            codes[..., a] = c
        return np.clip(codes, 0, self.n_bins - 1)

    def _load_state(self, arrays: dict[str, np.ndarray], extras: dict[str, Any], path: Path) -> None:
        super()._load_state(arrays, extras, path)
        self._index_atoms()

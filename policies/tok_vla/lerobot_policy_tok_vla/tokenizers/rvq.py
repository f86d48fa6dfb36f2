"""``rvq``: residual vector quantization of whole normalized action chunks through a small encoder/decoder.

::

    chunk (B, H, A) --normalize--> (B, H*A) --encoder MLP--> (B, L, D) --ResidualVQ, Q levels--> codes (B, L, Q)
    tokens (B, K), K = Q * L, ordered level-major: [level 1: latent 1..L | level 2: latent 1..L | ...]
    token id = q * C + code (level q in 0..Q-1, codebook size C), so V = Q * C and ids never collide across levels

Because quantizer dropout trains the decoder on every prefix of levels, the first ``q * L`` tokens of a chunk
decode on their own (``decode`` accepts any ``K = q * L``; ``encode(..., n_levels=q)`` emits that prefix).
The quantizer is vector-quantize-pytorch's ``ResidualVQ`` with k-means initialisation, EMA codebook updates and
dead-code revival (``dead_code_threshold_ratio``: vector-quantize-pytorch 1.34 deprecates
``threshold_ema_dead_code`` and converts it to the ratio ``threshold / codebook_size`` anyway). Training draws every random number inside
``torch.random.fork_rng`` from ``seed``: same seed, same codes; the caller's global RNG is left as it was.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
import torch
from einops import rearrange
from torch import nn

from lerobot_policy_tok_vla.tokenizers.base import ActionTokenizer, check_chunks, check_tokens, code_usage

_MIN_STD = 1e-3


def _mlp(d_in: int, hidden: int, d_out: int) -> nn.Sequential:
    return nn.Sequential(
        nn.Linear(d_in, hidden), nn.GELU(), nn.Linear(hidden, hidden), nn.GELU(), nn.Linear(hidden, d_out)
    )


class LinearPlusMLP(nn.Module):
    """``y = x @ W + MLP(x)``: a linear map (initialised from PCA) plus a nonlinear correction (starts at zero)."""

    def __init__(self, d_in: int, hidden: int, d_out: int) -> None:
        super().__init__()
        self.linear = nn.Linear(d_in, d_out)
        self.mlp = _mlp(d_in, hidden, d_out)
        nn.init.zeros_(self.mlp[-1].weight)
        nn.init.zeros_(self.mlp[-1].bias)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.linear(x) + self.mlp(x)


class ChunkRVQ(nn.Module):
    """Normalized chunk ``(B, H*A)`` -> latents ``(B, L, D)`` -> ResidualVQ -> reconstruction ``(B, H*A)``."""

    def __init__(
        self,
        *,
        chunk_numel: int,
        latents: int,
        latent_dim: int,
        hidden: int,
        levels: int,
        codebook_size: int,
        ema_decay: float,
        kmeans_iters: int,
        dead_code_ratio: float,
        quantizer_dropout: bool,
        commitment_weight: float,
    ) -> None:
        super().__init__()
        from vector_quantize_pytorch import ResidualVQ

        self.latents, self.latent_dim = latents, latent_dim
        self.encoder = LinearPlusMLP(chunk_numel, hidden, latents * latent_dim)
        self.decoder = LinearPlusMLP(latents * latent_dim, hidden, chunk_numel)
        self.rvq = ResidualVQ(
            dim=latent_dim,
            num_quantizers=levels,
            codebook_size=codebook_size,
            kmeans_init=True,
            kmeans_iters=kmeans_iters,
            decay=ema_decay,
            dead_code_threshold_ratio=dead_code_ratio,
            quantize_dropout=quantizer_dropout,
            quantize_dropout_cutoff_index=0,
            commitment_weight=commitment_weight,
        )

    @torch.no_grad()
    def init_linear_from_pca(self, data: torch.Tensor) -> None:
        """Set the encoder's / decoder's linear maps to the top principal directions of ``data`` ``(N, H*A)``.

        Latent ``j`` of ``L * D`` gets principal direction ``j`` (directions beyond the data's rank are zero), so
        before training the model is PCA truncated to ``L * D`` components and the codebooks start from k-means
        on PCA coordinates.
        """
        n_lat = self.latents * self.latent_dim
        _, _, vh = torch.linalg.svd(data - data.mean(0), full_matrices=False)  # (r, H*A)
        basis = torch.zeros(n_lat, data.shape[1])
        r = min(n_lat, vh.shape[0])
        basis[:r] = vh[:r]
        # interleave so every latent vector gets a share of the leading directions: latent l, dim d <- j = d * L + l
        order = rearrange(torch.arange(n_lat), "(d l) -> (l d)", l=self.latents)
        basis = basis[order]
        self.encoder.linear.weight.copy_(basis)
        self.encoder.linear.bias.copy_(-basis @ data.mean(0))
        self.decoder.linear.weight.copy_(basis.T)
        self.decoder.linear.bias.copy_(data.mean(0))

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """x ``(B, H*A)`` -> (reconstruction ``(B, H*A)``, indices ``(B, L, Q)``, commitment loss scalar)."""
        z = rearrange(self.encoder(x), "b (l d) -> b l d", l=self.latents)  # (B, L, D)
        zq, indices, commit = self.rvq(z)
        return self.decoder(rearrange(zq, "b l d -> b (l d)")), indices, commit.sum()

    def decode_indices(self, indices: torch.Tensor) -> torch.Tensor:
        """Indices ``(B, L, q)`` with ``q <= Q`` (missing levels count as dropped) -> ``(B, H*A)``."""
        q = indices.shape[-1]
        if q < self.rvq.num_quantizers:  # missing levels are "dropped" (-1): masked out by ResidualVQ
            indices = torch.nn.functional.pad(indices, (0, self.rvq.num_quantizers - q), value=-1)
        zq = self.rvq.get_output_from_indices(indices)  # (B, L, D)
        return self.decoder(rearrange(zq, "b l d -> b (l d)"))


class RVQTokenizer(ActionTokenizer):
    """Residual VQ over whole action chunks: ``K = levels * latents`` tokens per chunk, ``V = levels * codebook_size``.

    The defaults (Q=8 levels x L=2 latents = 16 tokens, C=1024) spend a quarter of 256-bin binning's 64 tokens on
    chunks of H=16, A=4. Keep ``latents * latent_dim`` at least the rank of the chunks: the encoder's linear part
    is a PCA, so a smaller latent truncates before anything is quantized (on FetchPush chunks, rank 48 of 64,
    32 latent numbers alone leave a 0.022 mean abs error); ``levels=16, latents=1, latent_dim=64`` measured
    better there than the defaults (see bench/RESULTS.md, ``## tokenizers``).

    Args:
        levels: Q, residual quantizer levels.
        codebook_size: C, codes per level.
        latents: L, latent vectors per chunk (each quantized by the Q levels).
        latent_dim: D, size of each latent vector.
        hidden: width of the encoder / decoder MLPs.
        steps: training steps (Adam) after the k-means initialisation.
        batch_size: chunks per training step.
        lr: Adam learning rate (cosine-decayed to 10% over ``steps``).
        ema_decay: EMA decay of the codebook updates.
        kmeans_iters: k-means iterations of the codebook initialisation (on the first, large batch).
        dead_code_ratio: codes whose EMA cluster size falls below this fraction of the mean cluster size are
            replaced by vectors of the current batch (dead-code revival); 0 turns it off.
        quantizer_dropout: train on random prefixes of levels so fewer levels decode too.
        commitment_weight: weight of the commitment loss.
        pca_init: start the encoder's / decoder's linear maps at PCA of the chunks (their MLP corrections start
            at zero); otherwise a random initialisation.
        seed: seeds initialisation, k-means, batches, dropout and dead-code revival.
        progress: show a tqdm progress bar while fitting.
    """

    kind: ClassVar[str] = "rvq"

    def __init__(
        self,
        *,
        levels: int = 8,
        codebook_size: int = 1024,
        latents: int = 2,
        latent_dim: int = 16,
        hidden: int = 256,
        steps: int = 3000,
        batch_size: int = 256,
        lr: float = 2e-3,
        ema_decay: float = 0.9,
        kmeans_iters: int = 10,
        dead_code_ratio: float = 0.1,
        quantizer_dropout: bool = True,
        commitment_weight: float = 0.25,
        pca_init: bool = True,
        seed: int = 0,
        progress: bool = True,
    ) -> None:
        super().__init__()
        for name, val in [("levels", levels), ("codebook_size", codebook_size), ("latents", latents),
                          ("latent_dim", latent_dim), ("hidden", hidden), ("batch_size", batch_size)]:  # fmt: skip
            if not isinstance(val, int | np.integer) or val < 1:
                raise ValueError(f"`{name}` must be a positive integer. Got {val!r}.")
        if not isinstance(steps, int | np.integer) or steps < 0:
            raise ValueError(f"`steps` must be a non-negative integer. Got {steps!r}.")
        if not 0.0 < ema_decay < 1.0:
            raise ValueError(f"`ema_decay` must be in (0, 1). Got {ema_decay}.")
        if not 0.0 <= dead_code_ratio < 1.0:
            raise ValueError(f"`dead_code_ratio` must be in [0, 1). Got {dead_code_ratio}.")
        if not lr > 0:
            raise ValueError(f"`lr` must be > 0. Got {lr}.")
        self.levels, self.codebook_size, self.latents = int(levels), int(codebook_size), int(latents)
        self.latent_dim, self.hidden, self.steps, self.batch_size = (
            int(latent_dim),
            int(hidden),
            int(steps),
            int(batch_size),
        )
        self.lr, self.ema_decay, self.kmeans_iters = float(lr), float(ema_decay), int(kmeans_iters)
        self.dead_code_ratio, self.quantizer_dropout = float(dead_code_ratio), bool(quantizer_dropout)
        self.commitment_weight, self.seed, self.progress = float(commitment_weight), int(seed), bool(progress)
        self.pca_init = bool(pca_init)
        self.model: ChunkRVQ | None = None
        self.mean: np.ndarray | None = None  # (A,) normalization
        self.std: np.ndarray | None = None  # (A,)
        self.data_min: np.ndarray | None = None  # (A,) range of the fitted data (out_of_range)
        self.data_max: np.ndarray | None = None
        self.history: list[
            dict[str, Any]
        ] = []  # training log: step, loss, recon MSE, usage / perplexity per level

    # ---- shape bookkeeping ----
    @property
    def vocab_size(self) -> int:
        return self.levels * self.codebook_size

    @property
    def tokens_per_chunk(self) -> float:
        return float(self.levels * self.latents)

    def _build(self) -> ChunkRVQ:
        return ChunkRVQ(
            chunk_numel=self.horizon * self.action_dim,
            latents=self.latents,
            latent_dim=self.latent_dim,
            hidden=self.hidden,
            levels=self.levels,
            codebook_size=self.codebook_size,
            ema_decay=self.ema_decay,
            kmeans_iters=self.kmeans_iters,
            dead_code_ratio=self.dead_code_ratio,
            quantizer_dropout=self.quantizer_dropout,
            commitment_weight=self.commitment_weight,
        )

    def _normalize(self, arr: np.ndarray) -> torch.Tensor:
        """``(B, H, A)`` action units -> ``(B, H*A)`` float32 normalized."""
        x = (arr - self.mean) / self.std
        return torch.from_numpy(rearrange(x, "b h a -> b (h a)").astype(np.float32))

    def _denormalize(self, x: torch.Tensor) -> np.ndarray:
        """``(B, H*A)`` normalized -> ``(B, H, A)`` float32 action units, clipped to the fitted data's range."""
        arr = rearrange(x.detach().numpy().astype(np.float64), "b (h a) -> b h a", a=self.action_dim)
        # clip to the fitted data's range: saturated actions (e.g. +-1 limits) decode exactly
        return np.clip(arr * self.std + self.mean, self.data_min, self.data_max).astype(np.float32)

    # ---- fitting ----
    def _fit(self, chunks: np.ndarray, **kwargs: Any) -> None:
        from tqdm.auto import tqdm

        flat = rearrange(chunks, "b h a -> (b h) a")
        self.mean = flat.mean(axis=0)
        self.std = np.maximum(flat.std(axis=0), _MIN_STD)
        self.data_min, self.data_max = flat.min(axis=0), flat.max(axis=0)
        data = self._normalize(chunks)  # (N, H*A)
        n = data.shape[0]
        self.history = []
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(self.seed)
            gen = torch.Generator().manual_seed(self.seed)
            self.model = model = self._build()
            if self.pca_init:
                model.init_linear_from_pca(data)
            model.train()
            # k-means initialisation of every level (in turn, on the residuals) from one large batch
            init_idx = torch.randperm(n, generator=gen)[: max(self.batch_size, min(n, 4096))]
            with torch.no_grad():
                model(data[init_idx])
            self.history.append({"step": 0, **self._evaluate(data)})
            model.train()
            opt = torch.optim.Adam(model.parameters(), lr=self.lr)
            sched = torch.optim.lr_scheduler.LambdaLR(
                opt, lambda s: 0.1 + 0.9 * 0.5 * (1 + math.cos(math.pi * min(s / max(self.steps, 1), 1.0)))
            )
            log_every = max(1, self.steps // 10)
            bar = tqdm(range(1, self.steps + 1), desc="fit rvq", disable=not self.progress, leave=False)
            for step in bar:
                batch = data[torch.randint(n, (self.batch_size,), generator=gen)]
                recon, indices, commit = model(batch)
                mse = torch.mean((recon - batch) ** 2)
                loss = mse + commit
                if not torch.isfinite(loss):
                    raise FloatingPointError(
                        f"RVQ training diverged at step {step} (loss {loss.item()}); lower lr (now {self.lr})."
                    )
                opt.zero_grad(set_to_none=True)
                loss.backward()
                opt.step()
                sched.step()
                if step % log_every == 0 or step == self.steps:
                    used, ppl = zip(
                        *[code_usage(indices[..., q].numpy(), self.codebook_size) for q in range(self.levels)]
                    )
                    bar.set_postfix(
                        mse=f"{mse.item():.4g}", usage=f"{np.mean(used):.2f}", ppl=f"{np.mean(ppl):.1f}"
                    )
                    self.history.append(
                        {
                            "step": step,
                            "train_loss": float(loss.item()),
                            "train_mse": float(mse.item()),
                            "usage": list(used),
                            "perplexity": list(ppl),
                        }
                    )
            bar.close()
        model.eval()
        self.history.append({"step": self.steps, **self._evaluate(data)})
        self.meta["history"] = self.history

    @torch.no_grad()
    def _evaluate(self, data: torch.Tensor) -> dict[str, Any]:
        """Normalized-space MSE with all levels, and per-level usage / perplexity, on normalized chunks."""
        was_training = self.model.training
        self.model.eval()
        recon, indices, _ = self.model(data)
        self.model.train(was_training)
        per = [code_usage(indices[..., q].numpy(), self.codebook_size) for q in range(self.levels)]
        return {"mse": float(torch.mean((recon - data) ** 2)), "usage": [u for u, _ in per],
                "perplexity": [p for _, p in per]}  # fmt: skip

    # ---- encode / decode ----
    def _check_chunks(self, chunks: Any) -> np.ndarray:
        self._require_fitted()
        arr = check_chunks(chunks, action_dim=self.action_dim)
        if arr.shape[1] != self.horizon:
            raise ValueError(
                f"RVQ tokenizer was fitted on chunks of H={self.horizon} steps; got H={arr.shape[1]} "
                f"(shape {tuple(arr.shape)}). Fit another one for chunk={arr.shape[1]}."
            )
        return arr

    @torch.no_grad()
    def encode(self, chunks: Any, *, n_levels: int | None = None) -> np.ndarray:
        """Chunks ``(B, H, A)`` -> tokens ``(B, q * L)`` int64, level-major; ``q = n_levels`` (default all Q)."""
        arr = self._check_chunks(chunks)
        q = self.levels if n_levels is None else int(n_levels)
        if not 1 <= q <= self.levels:
            raise ValueError(f"`n_levels` must be in [1, {self.levels}]. Got {n_levels!r}.")
        self.n_values_seen += arr.size
        self.n_clipped += (
            0  # nothing is clipped; out_of_range() reports values outside the fitted data's range
        )
        self.model.eval()
        z = rearrange(self.model.encoder(self._normalize(arr)), "b (l d) -> b l d", l=self.latents)
        _, indices, _ = self.model.rvq(z)  # (B, L, Q)
        offsets = torch.arange(q) * self.codebook_size
        return rearrange(indices[..., :q] + offsets, "b l q -> b (q l)").numpy().astype(np.int64)

    @torch.no_grad()
    def decode(self, tokens: Any) -> np.ndarray:
        """Tokens ``(B, q * L)`` for any ``1 <= q <= Q`` (a level prefix) -> chunks ``(B, H, A)`` float32.

        Raises:
            ValueError: K not a multiple of L or more than Q levels, or an id outside its level's range.
        """
        self._require_fitted()
        tok = check_tokens(tokens)
        K, L, C = tok.shape[1], self.latents, self.codebook_size  # noqa: N806 (axis letters)
        if K == 0 or K % L or self.levels < K // L:
            raise ValueError(
                f"`tokens` length K={K} must be q * L with L={L} latents and 1 <= q <= Q={self.levels} levels "
                f"(K in {[q * L for q in range(1, self.levels + 1)]})."
            )
        q = K // L
        codes = rearrange(tok, "b (q l) -> b l q", l=L) - np.arange(q) * C
        if codes.min() < 0 or codes.max() >= C:
            raise ValueError(
                f"`tokens` hold ids outside their level's range: level j uses ids [j*{C}, (j+1)*{C}) in a "
                f"level-major sequence (what encode() returns)."
            )
        self.model.eval()
        out = self.model.decode_indices(torch.from_numpy(codes))
        return self._denormalize(out)

    def out_of_range(self, chunks: Any) -> np.ndarray:
        """Mask ``(B, H, A)`` of values outside the range of the data the tokenizer was fitted on."""
        arr = self._check_chunks(chunks)
        return (arr < self.data_min) | (arr > self.data_max)

    def usage(self, tokens: np.ndarray) -> dict[str, Any]:
        """Per-level fraction of the codebook used and perplexity, from tokens ``(B, q * L)``."""
        tok = check_tokens(tokens)
        codes = rearrange(tok, "b (q l) -> q (b l)", l=self.latents)
        per = [
            code_usage(codes[j] - j * self.codebook_size, self.codebook_size) for j in range(codes.shape[0])
        ]
        return {"usage": [u for u, _ in per], "perplexity": [p for _, p in per]}

    # ---- persistence ----
    def config(self) -> dict[str, Any]:
        keys = ["levels", "codebook_size", "latents", "latent_dim", "hidden", "steps", "batch_size", "lr",
                "ema_decay", "kmeans_iters", "dead_code_ratio", "quantizer_dropout", "commitment_weight",
                "pca_init", "seed", "progress"]  # fmt: skip
        return {k: getattr(self, k) for k in keys}

    def _state(self, path: Path) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        arrays = {f"model.{k}": v.detach().cpu().numpy() for k, v in self.model.state_dict().items()}
        arrays.update(mean=self.mean, std=self.std, data_min=self.data_min, data_max=self.data_max)
        return arrays, {}

    def _load_state(self, arrays: dict[str, np.ndarray], extras: dict[str, Any], path: Path) -> None:
        self.mean, self.std = arrays["mean"], arrays["std"]
        self.data_min, self.data_max = arrays["data_min"], arrays["data_max"]
        with torch.random.fork_rng(
            devices=[]
        ):  # module construction draws init weights; keep the caller's RNG
            self.model = self._build()
        state = {
            k[len("model.") :]: torch.from_numpy(v.copy())
            for k, v in arrays.items()
            if k.startswith("model.")
        }
        self.model.load_state_dict(state, strict=True)
        self.model.eval()
        self.history = self.meta.get("history", [])

"""Tokenized vision-language-action policy: image(s) + instruction (+ state) -> K action tokens -> chunk (B, H, A).

Axis letters: B batch, H prediction horizon (chunk), Ta executed steps, A action dim, K action tokens per chunk,
V action-code vocabulary, L prompt length (tokens), Vf the backbone's full vocabulary.

Pieces, top to bottom:
  - `constrained_pick`: the one place a token is chosen; only ids in a position's action range can come out,
    whatever the logits hold (NaN, inf, huge values on other ids);
  - `fit_action_tokenizer`: the action tokenizer from a folder, the dataset's action statistics or its chunks;
  - `TokVLAPolicy`: prompt building, teacher-forced CE on the action tokens, autoregressive (KV cache) or
    parallel decoding, receding-horizon execution, save / load with the tokenizer and the VLM processor.
"""

# No `from __future__ import annotations`: LeRobot's contract test reads the `config` annotation of `__init__`
# as a class (`issubclass(cfg_cls, annotation)`).
import math
import os
from collections import deque
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F
from lerobot.configs import PreTrainedConfig
from lerobot.policies.pretrained import PreTrainedPolicy
from lerobot.utils.constants import ACTION, OBS_STATE
from torch import Tensor

from .backbone_tok_vla import (
    ActionVocab,
    apply_finetuning,
    backbone_from_config,
    build_tiny_backbone,
    load_backbone,
    place_action_ids,
    text_max_length,
)
from .configuration_tok_vla import TokVLAConfig

TOKENIZER_DIR = "action_tokenizer"
VLM_DIR = "vlm"
TASK_KEY = "task"
# Families whose position ids we compute from the attention mask (left padding): model_type -> first position.
_POSITION_BASE = {"paligemma": 1, "gemma": 0, "llama": 0}


# ----------------------------------------------------------------------------------------------------------
# Constrained choice of one token
# ----------------------------------------------------------------------------------------------------------


def constrained_pick(
    logits: Tensor,
    lo: Tensor,
    hi: Tensor,
    temperature: float = 0.0,
    generator: torch.Generator | None = None,
) -> Tensor:
    """Choose one id per row among `[lo, hi)` only: greedy, or sampled at `temperature` with `generator`.

    Args:
        logits: (B, Vf) scores over the full vocabulary; NaN counts as the lowest score, +-inf are clamped, so
            any input gives a valid id.
        lo, hi: (B,) int64 id bounds per row (lo < hi).
        temperature: 0 = argmax; > 0 samples from softmax(logits / temperature).
        generator: CPU generator of the sampling (required for reproducible sampling).
    Returns: (B,) int64 ids with lo <= id < hi.
    """
    x = torch.nan_to_num(logits.detach().float(), nan=-math.inf).clamp(-1e30, 1e30)  # (B, Vf), -inf -> -1e30
    ids = torch.arange(x.shape[-1], device=x.device)[None]  # (1, Vf)
    allowed = (ids >= lo[:, None].to(x.device)) & (ids < hi[:, None].to(x.device))  # (B, Vf)
    x = x.masked_fill(~allowed, -math.inf)
    if temperature <= 0:
        return x.argmax(dim=-1)  # ties and all -1e30 rows pick the first allowed id
    x = (x - x.max(dim=-1, keepdim=True).values) / temperature  # allowed entries finite and <= 0
    probs = torch.softmax(x.clamp_min(-1e4).masked_fill(~allowed, -math.inf), dim=-1)
    return torch.multinomial(probs.cpu(), 1, generator=generator).squeeze(-1).to(logits.device)


# ----------------------------------------------------------------------------------------------------------
# Action tokenizer
# ----------------------------------------------------------------------------------------------------------


def fit_action_tokenizer(config: TokVLAConfig, dataset_stats=None, dataset_meta=None):
    """The action tokenizer of a new policy.

    From `config.action_tokenizer_path` if set; else `uniform` from the dataset's action min / max
    (`dataset_stats["action"]`, or `config.default_action_bounds` without statistics); else `quantile`, `rvq`
    or `fast` fitted on the dataset's action chunks of H = `chunk_size` steps (read through `dataset_meta`).

    Raises:
        ValueError: a data-fitted kind without a dataset, or a loaded tokenizer whose A or H does not match.
    """
    from .tokenizers import load_tokenizer, make_tokenizer

    A, H = config.action_feature.shape[0], config.chunk_size  # noqa: N806 (axis letters)
    if config.action_tokenizer_path:
        tok = load_tokenizer(config.action_tokenizer_path)
    elif config.action_tokenizer == "uniform":
        tok = make_tokenizer("uniform", n_bins=config.n_bins)
        stats = (dataset_stats or {}).get(ACTION)
        if stats is not None and "min" in stats and "max" in stats:
            lo, hi = np.asarray(stats["min"], np.float64), np.asarray(stats["max"], np.float64)
        else:
            lo, hi = np.full(A, config.default_action_bounds[0]), np.full(A, config.default_action_bounds[1])
        tok.set_bounds(lo.reshape(-1), hi.reshape(-1))
        tok.horizon = H
    else:
        if dataset_meta is None or not hasattr(dataset_meta, "repo_id"):
            raise ValueError(
                f"`action_tokenizer={config.action_tokenizer!r}` is fitted on a dataset's action chunks, but no "
                "dataset was given: train with lerobot-train (which passes the dataset), pass "
                "--policy.action_tokenizer_path=DIR (`lerobot tokenizer fit ...`), or use action_tokenizer=uniform."
            )
        from .tokenizers.data import load_action_chunks

        chunks = load_action_chunks(dataset_meta.repo_id, str(dataset_meta.root), chunk=H).chunks  # (N, H, A)
        options = {
            "quantile": {"n_bins": config.n_bins},
            "rvq": {
                "levels": config.rvq_levels,
                "codebook_size": config.rvq_codebook_size,
                "latents": config.rvq_latents,
                "steps": config.rvq_steps,
                "batch_size": min(256, len(chunks)),
            },
            "fast": {"vocab_size": config.fast_vocab_size, "scale": config.fast_scale},
        }[config.action_tokenizer]
        tok = make_tokenizer(config.action_tokenizer, **options).fit(chunks)
        if tok.kind == "fast" and config.max_action_tokens is None:
            config.max_action_tokens = int(tok.lengths(tok.encode(chunks)).max())
    if tok.action_dim != A:
        raise ValueError(
            f"The action tokenizer was fitted on A={tok.action_dim} action dims but the policy's action has A={A}. "
            "Fit one on this dataset (`lerobot tokenizer fit ...`)."
        )
    if tok.kind in ("rvq", "fast") and tok.horizon != H:
        raise ValueError(
            f"The {tok.kind} action tokenizer was fitted on chunks of H={tok.horizon} steps but chunk_size={H}. Set "
            f"--policy.chunk_size={tok.horizon} or fit one with chunk={H}."
        )
    tok.horizon = H if tok.kind in ("uniform", "quantile") else tok.horizon
    return tok


def action_layout(tok, config: TokVLAConfig) -> tuple[int, Tensor, Tensor, int | None]:
    """(K, lo (K,), hi (K,), pad_code) in code space for the tokenizer: per-position allowed codes [lo, hi)."""
    V = tok.vocab_size  # noqa: N806
    if tok.kind == "rvq":
        K = int(tok.levels * tok.latents)  # noqa: N806 (level-major: position k is level k // L)
        level = torch.arange(K) // tok.latents
        return K, level * tok.codebook_size, (level + 1) * tok.codebook_size, None
    if tok.kind == "fast":
        if config.max_action_tokens is None:
            config.max_action_tokens = math.ceil(2 * tok.tokens_per_chunk)
        K = config.max_action_tokens  # noqa: N806
        return K, torch.zeros(K, dtype=torch.long), torch.full((K,), V), int(tok.pad_id)
    K = config.chunk_size * tok.action_dim  # noqa: N806
    return K, torch.zeros(K, dtype=torch.long), torch.full((K,), V), None


# ----------------------------------------------------------------------------------------------------------
# Policy
# ----------------------------------------------------------------------------------------------------------


class TokVLAPolicy(PreTrainedPolicy):
    """Tokenized VLA on a Hugging Face vision-language backbone.

    Data contract: training batch `observation.image(s)` (B, C, Hi, Wi) float in [0, 1], optional
    `observation.state` (B, Ds) (normalized), `task` list of B strings, `action` (B, H, A) in the action's units;
    `forward` -> (CE loss over the K action tokens, logs). `predict_action_chunk` -> (B, H, A);
    `select_action` -> (B, A), re-planning every Ta = `n_action_steps` steps.
    """

    config_class = TokVLAConfig
    name = "tok_vla"

    def __init__(
        self,
        config: TokVLAConfig,
        dataset_stats: dict | None = None,
        dataset_meta=None,
        *,
        pretrained_dir: str | Path | None = None,
        action_tokenizer=None,
        **kwargs,
    ):
        """Build the tokenizer, the backbone and the id layout.

        Args:
            config: the policy config.
            dataset_stats: `dataset.meta.stats` (the uniform tokenizer's bounds), from `make_policy`.
            dataset_meta: `dataset.meta` (task strings of the tiny vocabulary, chunks of data-fitted tokenizers).
            pretrained_dir: a saved tok_vla folder: tokenizer, processor and architecture come from it (weights
                are loaded by `from_pretrained`).
            action_tokenizer: an already-fitted tokenizer to use instead of fitting / loading one.
        """
        super().__init__(config)
        config.validate_features()
        self.config = config
        dtype = torch.bfloat16 if config.dtype == "bfloat16" else torch.float32
        from .tokenizers import load_tokenizer

        if pretrained_dir is not None:
            tok = load_tokenizer(Path(pretrained_dir) / TOKENIZER_DIR)
        elif action_tokenizer is not None:
            tok = action_tokenizer
        else:
            tok = fit_action_tokenizer(config, dataset_stats, dataset_meta)
        self.action_tokenizer = tok
        K, lo, hi, pad = action_layout(tok, config)  # noqa: N806
        self.n_action_tokens = K
        self.n_truncated_chunks = 0  # FAST training chunks longer than K tokens (cut to K)

        if pretrained_dir is not None:
            vlm, processor = backbone_from_config(str(Path(pretrained_dir) / VLM_DIR), dtype)
        elif config.vlm_path:
            vlm, processor = load_backbone(config.vlm_path, dtype)
        else:
            tasks = self._dataset_tasks(dataset_meta)
            texts = [config.prompt_template.replace("{task}", t) for t in [*tasks, config.default_task]]
            vlm, processor = build_tiny_backbone(config, texts, tok.vocab_size + 1)
        self.processor = processor
        n_emb = vlm.get_input_embeddings().weight.shape[0]
        image_id = getattr(processor, "image_token_id", None)
        offset = place_action_ids(
            processor.tokenizer,
            n_emb,
            tok.vocab_size,
            config.action_token_offset,
            () if image_id is None else (int(image_id),),
        )
        self.vocab = ActionVocab(offset=offset, n_codes=tok.vocab_size, lo=lo, hi=hi, pad_code=pad)
        self.max_length = text_max_length(vlm)
        self.vlm = apply_finetuning(vlm.to(dtype), config)
        self.reset()

    @staticmethod
    def _dataset_tasks(dataset_meta) -> list[str]:
        tasks = getattr(dataset_meta, "tasks", None)
        if tasks is None:
            return []
        if hasattr(tasks, "index"):  # LeRobot v3: a DataFrame indexed by the task string
            return [str(t) for t in tasks.index]
        return [str(t) for t in (tasks.values() if isinstance(tasks, dict) else tasks)]

    # -- LeRobot hooks ---------------------------------------------------------------------------------------

    def get_optim_params(self):
        return [p for p in self.parameters() if p.requires_grad]

    def reset(self, seed: int | None = None) -> None:
        """Start an episode: empty the action queue and reseed the sampling generator.

        The same seed gives the same rollout. LeRobot's `set_seed(seed)` before the episode (lerobot-eval,
        `lerobot compare`, DAgger's evaluation) fixes it when no seed is configured.

        Args:
            seed: seed of the sampling generator; defaults to `config.inference_seed`; when both are None, one
                draw from torch's global RNG (the only use of global state: it reads LeRobot's seed).
        """
        seed = self.config.inference_seed if seed is None else seed
        if seed is None:
            seed = int(torch.randint(2**62, ()))  # from torch's global RNG, i.e. LeRobot's set_seed
        self._generator = torch.Generator().manual_seed(seed)
        self._queue: deque[Tensor] = deque()
        self._codes: Tensor | None = None  # (B, K) action codes of the last decoded chunk
        self._plan: Tensor | None = None  # (B, H, A) the chunk select_action is following
        self._plan_codes: Tensor | None = None  # (B, K) its action codes
        self._plan_pos = 0  # index in _plan of the next action to return

    def planned_actions(self) -> Tensor | None:
        """The current plan's actions from the next step on, (B, H - executed, A), or None (no plan yet).

        The unexecuted remainder of the chunk `select_action` is following, in the space of its outputs (those
        past the Ta window included: the next re-plan replaces them). Read by the Rerun rollout overlay
        (`lerobot_embodied.viz.planned_chunk`).
        """
        if self._plan is None or self._plan_pos >= self._plan.shape[1]:
            return None
        return self._plan[:, self._plan_pos :]  # (B, H - pos, A)

    def planned_tokens(self) -> Tensor | None:
        """The K action codes (B, K) int64 decoded for the current plan (each in `[0, V)`), or None (no plan yet)."""
        return self._plan_codes

    # -- Persistence -----------------------------------------------------------------------------------------

    def _save_pretrained(self, save_directory: Path, state_dict: dict[str, Tensor] | None = None) -> None:
        """config.json + model.safetensors (LeRobot), plus `action_tokenizer/` and `vlm/` (config + processor)."""
        super()._save_pretrained(save_directory, state_dict=state_dict)
        save_directory = Path(save_directory)
        self.action_tokenizer.save_pretrained(save_directory / TOKENIZER_DIR)
        self.processor.save_pretrained(save_directory / VLM_DIR)
        base = self.vlm.config
        base.save_pretrained(save_directory / VLM_DIR)

    @classmethod
    def from_pretrained(
        cls,
        pretrained_name_or_path: str | Path,
        *,
        config: PreTrainedConfig | None = None,
        force_download: bool = False,
        resume_download: bool | None = None,
        proxies: dict | None = None,
        token: str | bool | None = None,
        cache_dir: str | Path | None = None,
        local_files_only: bool = False,
        revision: str | None = None,
        strict: bool = True,
        **kwargs,
    ) -> "TokVLAPolicy":
        """Load a saved tok_vla (a local folder or a Hub id in the cache), its tokenizer and VLM processor included."""
        kwargs.pop("dataset_stats", None)
        kwargs.pop("dataset_meta", None)
        path = str(pretrained_name_or_path)
        if not os.path.isdir(path):
            from huggingface_hub import snapshot_download

            path = snapshot_download(
                repo_id=path,
                revision=revision,
                cache_dir=cache_dir,
                force_download=force_download,
                proxies=proxies,
                token=token,
                local_files_only=local_files_only,
            )
        if config is None:
            config = PreTrainedConfig.from_pretrained(path, **kwargs)
        instance = cls(config, pretrained_dir=path)
        policy = cls._load_as_safetensor(
            instance, os.path.join(path, "model.safetensors"), config.device, strict
        )
        policy.to(config.device)
        policy.eval()
        return policy

    # -- Inputs ----------------------------------------------------------------------------------------------

    @property
    def device(self) -> torch.device:
        return self.vlm.get_input_embeddings().weight.device

    def _tasks(self, batch: dict, B: int) -> list[str]:  # noqa: N803
        tasks = batch.get(TASK_KEY)
        if tasks is None:
            return [self.config.default_task] * B
        if isinstance(tasks, str):
            return [tasks] * B
        tasks = [str(t) for t in tasks]
        if len(tasks) != B:
            raise ValueError(f"`task` holds {len(tasks)} strings for a batch of {B}. Pass one per sample.")
        return tasks

    def _images(self, batch: dict) -> list[list[Tensor]]:
        """B lists of camera images (C, Hi, Wi) float in [0, 1] on the CPU (the processor's input)."""
        missing = [k for k in self.config.image_features if k not in batch]
        if missing:
            raise ValueError(
                f"tok_vla's backbone needs the camera image(s) {missing} but the batch has only {sorted(batch)}. "
                "Use an env with obs_type=pixels_agent_pos / a dataset recorded with images."
            )
        cams = [batch[k] for k in self.config.image_features]
        for k, img in zip(self.config.image_features, cams, strict=True):
            if img.ndim != 4:
                raise ValueError(f"`{k}` must be (B, C, H, W); got shape {tuple(img.shape)}.")
        cams = [c.detach().float().cpu().clamp(0, 1) for c in cams]
        return [[c[b] for c in cams] for b in range(cams[0].shape[0])]

    def prompts(self, batch: dict, B: int) -> list[str]:  # noqa: N803
        """The text prompt of each sample (without image tokens): instruction (+ binned state)."""
        texts = [self.config.prompt_template.replace("{task}", t.strip()) for t in self._tasks(batch, B)]
        if self.config.state_mode == "text" and OBS_STATE in batch:
            s = batch[OBS_STATE].detach().float().cpu()  # (B, Ds) normalized to [-1, 1]
            n = self.config.state_bins
            bins = ((s.clamp(-1, 1) + 1) / 2 * (n - 1)).round().long()  # (B, Ds)
            texts = [
                f"{t} State: {' '.join(str(int(v)) for v in row)}" for t, row in zip(texts, bins, strict=True)
            ]
        return texts

    def encode_prompt(self, batch: dict) -> dict[str, Tensor]:
        """Processor outputs for the batch, left-padded: input_ids / attention_mask (B, L), pixel_values, ...

        Raises:
            ValueError: a missing image, a prompt longer than the backbone's context, or a prompt token inside
                the reserved action ids.
        """
        images = self._images(batch)
        B = len(images)  # noqa: N806
        texts = self.prompts(batch, B)
        image_token = getattr(self.processor, "image_token", "<image>")
        full = [image_token * len(images[0]) + t for t in texts]
        enc = self.processor(
            text=full,
            images=images,
            return_tensors="pt",
            padding="longest",
            padding_side="left",
            do_rescale=False,
        )
        out = {k: v for k, v in enc.items() if k != "labels"}
        L = out["input_ids"].shape[1]  # noqa: N806
        if self.max_length is not None and L + self.n_action_tokens > self.max_length:
            longest = max(range(B), key=lambda i: int(out["attention_mask"][i].sum()))
            raise ValueError(
                f"The prompt of task {self._tasks(batch, B)[longest]!r} is {L} tokens (image tokens included); with "
                f"the K={self.n_action_tokens} action tokens it exceeds the backbone's context of {self.max_length}. "
                "Shorten the instruction, use fewer action tokens (e.g. action_tokenizer=rvq) or a smaller image."
            )
        lo, hi = self.vocab.id_range()
        ids, mask = out["input_ids"], out["attention_mask"].bool()
        if ((ids >= lo) & (ids < hi) & mask).any():
            bad = int(((ids >= lo) & (ids < hi) & mask).any(dim=1).nonzero()[0])
            raise ValueError(
                f"The prompt {full[bad]!r} contains ids in the reserved action range [{lo}, {hi}). Set "
                "--policy.action_token_offset to a range the prompts do not use."
            )
        dtype = next(self.vlm.parameters()).dtype
        dev = self.device
        return {k: (v.to(dev, dtype) if v.is_floating_point() else v.to(dev)) for k, v in out.items()}

    def _position_ids(self, mask: Tensor) -> Tensor | None:
        """(B, L) positions counted over real tokens (left padding), for the families that take them."""
        base = _POSITION_BASE.get(getattr(self.vlm.config, "model_type", ""))
        if base is None:
            return None
        return (mask.long().cumsum(dim=1) - 1).clamp_min(0) + base

    def encode_actions(self, actions: Tensor) -> Tensor:
        """Action chunks (B, H, A) -> codes (B, K) int64 on the policy's device (FAST padded to K with its pad)."""
        if actions.ndim != 3 or actions.shape[1] != self.config.chunk_size:
            raise ValueError(
                f"`action` must be (B, chunk_size={self.config.chunk_size}, A); got {tuple(actions.shape)}. Build "
                "the dataset with delta_timestamps from this config (lerobot-train does this)."
            )
        codes = self.action_tokenizer.encode(actions.detach().float().cpu().numpy())  # (B, K')
        K = self.n_action_tokens  # noqa: N806
        if codes.shape[1] != K:  # FAST: variable length, pad / truncate to the fixed K
            fixed = np.full((codes.shape[0], K), self.vocab.pad_code, dtype=np.int64)
            n = min(K, codes.shape[1])
            fixed[:, :n] = codes[:, :n]
            if codes.shape[1] > K:  # counted: raise --policy.max_action_tokens if this grows
                self.n_truncated_chunks += int((codes[:, K:] != self.vocab.pad_code).any(axis=1).sum())
            codes = fixed
        return torch.from_numpy(codes).to(self.device)

    def decode_actions(self, codes: Tensor) -> Tensor:
        """Codes (B, K) -> action chunks (B, H, A) float32 in the action's units."""
        chunk = self.action_tokenizer.decode(codes.cpu().numpy())  # (B, H, A)
        return torch.from_numpy(np.ascontiguousarray(chunk, dtype=np.float32))

    def _sequence(self, enc: dict[str, Tensor], tail: Tensor, tail_type: int) -> dict[str, Tensor]:
        """Append `tail` ids (B, T) to the prompt; `tail_type` is their token type (PaliGemma: 1 causal, 0 prefix)."""
        B, T = tail.shape  # noqa: N806
        ones = torch.ones(B, T, dtype=enc["attention_mask"].dtype, device=tail.device)
        inputs = {k: v for k, v in enc.items() if k not in ("input_ids", "attention_mask", "token_type_ids")}
        inputs["input_ids"] = torch.cat([enc["input_ids"], tail], dim=1)
        inputs["attention_mask"] = torch.cat([enc["attention_mask"], ones], dim=1)
        if "token_type_ids" in enc:
            tt = torch.full_like(tail, tail_type)
            inputs["token_type_ids"] = torch.cat([enc["token_type_ids"], tt], dim=1)
        pos = self._position_ids(inputs["attention_mask"])
        if pos is not None:
            inputs["position_ids"] = pos
        return self._with_prefix_mask(inputs)

    def _with_prefix_mask(self, inputs: dict[str, Tensor]) -> dict[str, Tensor]:
        """PaliGemma (sdpa / eager attention): replace the (B, T) padding mask by the 4D prefix-LM mask.

        Prefix tokens (token type 0) attend to each other both ways, suffix tokens (type 1) causally; padded keys
        are hidden. Numerically the mask PaliGemma builds itself (tested), but built directly: transformers
        builds it through torch.func.vmap, which costs ~2/3 of a tiny model's forward pass on the CPU.
        """
        impl = getattr(self.vlm.config.get_text_config(), "_attn_implementation", None)
        if (
            self.vlm.config.model_type != "paligemma"
            or "token_type_ids" not in inputs
            or impl not in ("sdpa", "eager")
        ):
            return inputs
        am, tt = inputs["attention_mask"].bool(), inputs["token_type_ids"]
        T = am.shape[1]  # noqa: N806
        eye = torch.eye(T, dtype=torch.bool, device=am.device)
        prefix = tt == 0  # (B, T)
        mask = torch.ones(T, T, dtype=torch.bool, device=am.device).tril()[None]  # (1, T, T) causal
        mask = (mask | (prefix[:, :, None] & prefix[:, None, :])) & am[:, None, :]  # (B, T, T)
        mask = (mask | eye[None])[:, None]  # (B, 1, T, T); a padded query sees itself (no empty rows)
        if impl == "eager":
            dtype = next(self.vlm.parameters()).dtype
            mask = torch.zeros(mask.shape, dtype=dtype, device=am.device).masked_fill(
                ~mask, torch.finfo(dtype).min
            )
        return {**inputs, "attention_mask": mask}

    # -- Training --------------------------------------------------------------------------------------------

    def action_logits(self, batch: dict, codes: Tensor | None = None) -> Tensor:
        """Teacher-forced logits over the action codes (B, K, V) (autoregressive) or parallel logits (B, K, V)."""
        enc = self.encode_prompt(batch)
        B, K, off, V = enc["input_ids"].shape[0], self.n_action_tokens, self.vocab.offset, self.vocab.n_codes  # noqa: N806
        if self.config.decoding == "parallel":
            tail = torch.full((B, K), self.vocab.placeholder_id, dtype=torch.long, device=self.device)
            inputs = self._sequence(enc, tail, tail_type=0)
        else:
            inputs = self._sequence(enc, off + codes[:, :-1], tail_type=1)
        out = self.vlm(**inputs, use_cache=False, logits_to_keep=K)
        return out.logits[:, -K:, off : off + V].float()  # (B, K, V)

    def forward(self, batch: dict, reduction: str = "mean") -> tuple[Tensor, dict]:
        """Cross-entropy on the K action tokens only (the prompt carries no loss).

        Returns: (loss () or (B,) with reduction="none", {"loss", "token_accuracy"}).
        """
        codes = self.encode_actions(batch[ACTION])  # (B, K)
        logits = self.action_logits(batch, codes)  # (B, K, V)
        # positions outside their level's range (RVQ) are never decoded: mask them out of the softmax too
        k_lo, k_hi = self.vocab.lo.to(logits.device), self.vocab.hi.to(logits.device)
        v = torch.arange(logits.shape[-1], device=logits.device)
        allowed = (v[None] >= k_lo[:, None]) & (v[None] < k_hi[:, None])  # (K, V)
        logits = logits.masked_fill(~allowed[None], torch.finfo(logits.dtype).min)
        ce = F.cross_entropy(logits.transpose(1, 2), codes, reduction="none")  # (B, K)
        per_sample = ce.mean(dim=1)  # (B,)
        acc = (logits.argmax(-1) == codes).float().mean().item()
        if reduction == "none":
            return per_sample, {"loss": per_sample.mean().item(), "token_accuracy": acc}
        loss = per_sample.mean()
        return loss, {"loss": loss.item(), "token_accuracy": acc}

    # -- Decoding --------------------------------------------------------------------------------------------

    def _bounds(self, k: int, prev: Tensor | None, B: int) -> tuple[Tensor, Tensor]:  # noqa: N803
        """(B,) id bounds of position k; after FAST's pad only pad may follow."""
        off = self.vocab.offset
        lo = torch.full((B,), int(self.vocab.lo[k]) + off, dtype=torch.long)
        hi = torch.full((B,), int(self.vocab.hi[k]) + off, dtype=torch.long)
        if self.vocab.pad_code is not None and prev is not None:
            is_pad = prev.cpu() == self.vocab.pad_code
            lo = torch.where(is_pad, self.vocab.pad_code + off, lo)
            hi = torch.where(is_pad, self.vocab.pad_code + off + 1, hi)
        return lo, hi

    @torch.no_grad()
    def generate_codes(self, batch: dict, generator: torch.Generator | None = None) -> Tensor:
        """Constrained decoding of K action codes (B, K) int64 (each in its position's range)."""
        g = generator or self._generator
        T, off = self.config.temperature, self.vocab.offset  # noqa: N806
        enc = self.encode_prompt(batch)
        B, K = enc["input_ids"].shape[0], self.n_action_tokens  # noqa: N806
        if self.config.decoding == "parallel":
            tail = torch.full((B, K), self.vocab.placeholder_id, dtype=torch.long, device=self.device)
            logits = self.vlm(**self._sequence(enc, tail, 0), use_cache=False, logits_to_keep=K).logits[
                :, -K:
            ]
            codes, prev = [], None
            for k in range(K):
                lo, hi = self._bounds(k, prev, B)
                prev = constrained_pick(logits[:, k], lo, hi, T, g) - off
                codes.append(prev)
            return torch.stack(codes, dim=1)
        inputs = dict(enc)
        pos = self._position_ids(enc["attention_mask"])
        if pos is not None:
            inputs["position_ids"] = pos
        out = self.vlm(**self._with_prefix_mask(inputs), use_cache=True, logits_to_keep=1)
        mask = enc["attention_mask"]
        codes, prev = [], None
        for k in range(K):
            lo, hi = self._bounds(k, prev, B)
            prev = constrained_pick(out.logits[:, -1], lo, hi, T, g) - off  # (B,)
            codes.append(prev)
            if k == K - 1:
                break
            mask = torch.cat([mask, torch.ones_like(mask[:, :1])], dim=1)
            step = {"input_ids": (prev + off)[:, None].to(self.device), "attention_mask": mask}
            if pos is not None:
                pos = pos[:, -1:] + 1
                step["position_ids"] = pos
            out = self.vlm(**step, past_key_values=out.past_key_values, use_cache=True, logits_to_keep=1)
        return torch.stack(codes, dim=1)  # (B, K)

    @torch.no_grad()
    def predict_action_chunk(self, batch: dict, generator: torch.Generator | None = None, **kwargs) -> Tensor:
        """Decode one chunk (B, H, A) starting at the current step (constrained, exactly K tokens)."""
        codes = self.generate_codes(batch, generator)
        self._codes = codes  # (B, K), for select_action's plan (planned_tokens)
        return self.decode_actions(codes).to(self.device)  # (B, H, A)

    @torch.no_grad()
    def select_action(self, batch: dict, generator: torch.Generator | None = None, **kwargs) -> Tensor:
        """One action (B, A) for the current step: re-plans H actions every Ta = n_action_steps steps."""
        if not self._queue:
            chunk = self.predict_action_chunk(batch, generator)  # (B, H, A)
            self._plan, self._plan_codes, self._plan_pos = chunk, self._codes, 0
            self._queue.extend(chunk[:, : self.config.n_action_steps].transpose(0, 1))  # Ta x (B, A)
        self._plan_pos += 1
        return self._queue.popleft()

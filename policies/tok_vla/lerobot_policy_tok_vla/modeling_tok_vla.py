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
import logging
import math
import os
from collections import deque
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F
from lerobot.configs import PreTrainedConfig
from lerobot.policies.pretrained import PreTrainedPolicy
from lerobot.utils.constants import ACTION
from torch import Tensor, nn

from .backbone_tok_vla import (
    ActionVocab,
    apply_finetuning,
    backbone_from_config,
    build_tiny_backbone,
    drop_vision_tower,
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
logger = logging.getLogger(__name__)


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
    A `quantile` policy built without a dataset (LeRobot's contract tests, a policy made by hand before
    `from_pretrained` fills it) gets the quantiles of a uniform prior over the same bounds as `uniform`, i.e.
    evenly spaced bins, with a warning; `lerobot train` always passes the dataset.

    Raises:
        ValueError: rvq / fast without a dataset, or a loaded tokenizer whose A or H does not match.
    """
    from .tokenizers import load_tokenizer, make_tokenizer

    A, H = config.action_feature.shape[0], config.chunk_size  # noqa: N806 (axis letters)
    has_dataset = dataset_meta is not None and hasattr(dataset_meta, "repo_id")
    stats = (dataset_stats or {}).get(ACTION)
    if stats is not None and "min" in stats and "max" in stats:
        lo, hi = (
            np.asarray(stats["min"], np.float64).reshape(-1),
            np.asarray(stats["max"], np.float64).reshape(-1),
        )
    else:
        lo, hi = np.full(A, config.default_action_bounds[0]), np.full(A, config.default_action_bounds[1])
    if config.action_tokenizer_path:
        tok = load_tokenizer(config.action_tokenizer_path)
    elif config.action_tokenizer == "uniform":
        tok = make_tokenizer("uniform", n_bins=config.n_bins)
        tok.set_bounds(lo, hi)
        tok.horizon = H
    elif config.action_tokenizer == "quantile" and not has_dataset:
        logging.getLogger(__name__).warning(
            "action_tokenizer='quantile' is fitted on a dataset's action chunks, but no dataset was given: its %d "
            "bins are evenly spaced over the action bounds until trained with lerobot-train (which passes the "
            "dataset) or loaded with from_pretrained.",
            config.n_bins,
        )
        grid = np.linspace(lo, hi, 2 * config.n_bins + 1)  # (M, A): a uniform prior; its quantiles are even
        tok = make_tokenizer("quantile", n_bins=config.n_bins).fit(grid[:, None, :])  # chunks (M, 1, A)
    else:
        if not has_dataset:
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
        if not config.image_features:  # state-only: no vision tower that never gets a gradient
            drop_vision_tower(vlm)
        self.vlm = apply_finetuning(vlm.to(dtype), config)
        self._init_inputs()
        for module in (self.state_proj,):
            module.to(dtype)
        for name in ("state_dim_w", "state_dim_b", "action_queries"):
            p = getattr(self, name)
            if p is not None:
                p.data = p.data.to(dtype)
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
    #
    # The sequence is built as embeddings (B, T, D) and run through the backbone's language model directly:
    #
    #     [image features x n_img] [pad .. <bos> prompt (State: bins) \n] [state tokens] | [K action tail]
    #     '------------------------------ prefix: bidirectional ------------------------'   '- queries / codes -'
    #
    # Left padding sits inside the text block; padded keys are masked and the position ids count real tokens
    # only, so a sample's logits do not depend on its batch (tested). The prompt ids are tokenized once per
    # instruction (cached) and the state bins are looked up, so a training step re-tokenizes nothing.

    @property
    def device(self) -> torch.device:
        return self.vlm.get_input_embeddings().weight.device

    def _init_inputs(self) -> None:
        """New input modules: continuous state projections and the K parallel query embeddings."""
        D = self.vlm.config.get_text_config().hidden_size  # noqa: N806
        emb = self.vlm.get_input_embeddings()
        scale = float(getattr(emb, "scalar_embed_scale", 1.0))
        std = 0.02 * scale  # the scale of the backbone's (scaled) word embeddings at init
        keys, n = self.config.state_keys(), self.config.max_state_dim
        g = torch.Generator().manual_seed(self.config.tiny_seed)
        self.state_proj = nn.ModuleList()
        self.state_dim_w = self.state_dim_b = None
        if self.config.state_mode == "vector":
            self.state_proj = nn.ModuleList(nn.Linear(n, D) for _ in keys)
            for lin in self.state_proj:
                nn.init.normal_(lin.weight, std=std, generator=g)
                nn.init.zeros_(lin.bias)
        elif self.config.state_mode == "dim":
            self.state_dim_w = nn.Parameter(torch.randn(len(keys), n, D, generator=g) * std)
            self.state_dim_b = nn.Parameter(torch.randn(len(keys), n, D, generator=g) * std)
        self.action_queries = None
        if self.config.decoding == "parallel":
            self.action_queries = nn.Parameter(torch.randn(self.n_action_tokens, D, generator=g) * std)
        self._prompt_cache: dict[str, list[int]] = {}
        self._bin_ids: list[list[int]] | None = None
        tok = self.action_tokenizer
        centers = None
        if tok.kind in ("uniform", "quantile"):  # (K, V) value of every code at every position (time-major)
            c = torch.as_tensor(np.asarray(tok.centers, np.float32))  # (A, V)
            centers = c.repeat(self.config.chunk_size, 1)
        self.register_buffer("code_values", centers, persistent=False)

    def _tasks(self, batch: dict, B: int) -> list[str]:  # noqa: N803
        """The B instructions: `config.instruction` when set, else the batch's `task` strings, else `default_task`."""
        if self.config.instruction is not None:
            return [self.config.instruction] * B
        tasks = batch.get(TASK_KEY)
        if tasks is None:
            return [self.config.default_task] * B
        if isinstance(tasks, str):
            return [tasks] * B
        tasks = [str(t) for t in tasks]
        if len(tasks) != B:
            raise ValueError(f"`task` holds {len(tasks)} strings for a batch of {B}. Pass one per sample.")
        return tasks

    def _batch_size(self, batch: dict) -> int:
        for key in (*self.config.image_features, *self.config.state_keys(), ACTION):
            if key in batch and hasattr(batch[key], "shape"):
                return int(batch[key].shape[0])
        tasks = batch.get(TASK_KEY)
        if isinstance(tasks, (list, tuple)):
            return len(tasks)
        raise ValueError(
            f"Cannot tell the batch size: the batch has none of the policy's inputs ({sorted(batch)})."
        )

    def _images(self, batch: dict) -> list[list[Tensor]]:
        """B lists of camera images (C, Hi, Wi) float in [0, 1] on the CPU (the image processor's input)."""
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

    def _states(self, batch: dict) -> list[Tensor]:
        """The normalized state vectors the model reads, each (B, Ds) float, in `config.state_keys()` order."""
        if self.config.state_mode == "none":
            return []
        missing = [k for k in self.config.state_keys() if k not in batch]
        if missing:
            raise ValueError(
                f"tok_vla reads {missing} (state_mode={self.config.state_mode}) but the batch has only "
                f"{sorted(batch)}. Record the dataset with that feature or set --policy.state_mode=none."
            )
        states = [batch[k].detach().float().to(self.device) for k in self.config.state_keys()]
        std = self.config.state_noise_std
        if self.training and std > 0:  # torch's global RNG: LeRobot's --seed fixes it, as it fixes dropout
            states = [s + std * torch.randn_like(s) for s in states]
        return states

    def prompt_text(self, task: str) -> str:
        """The text prompt of one instruction (the state bins, in text mode, follow it)."""
        text = self.config.prompt_template.replace("{task}", task.strip())
        if self.config.state_mode == "text" and self.config.state_keys():
            text += " State:"
        return text

    def _prompt_ids(self, task: str) -> list[int]:
        """`<bos>` + the prompt's ids (cached per instruction), checked against the reserved action ids."""
        ids = self._prompt_cache.get(task)
        if ids is None:
            tk = self.processor.tokenizer
            text = self.prompt_text(task)
            ids = [int(tk.bos_token_id)] if tk.bos_token_id is not None else []
            ids += [int(i) for i in tk(text, add_special_tokens=False)["input_ids"]]
            self._check_ids(ids, text)
            self._prompt_cache[task] = ids
        return ids

    def _check_ids(self, ids: list[int], text: str) -> None:
        lo, hi = self.vocab.id_range()
        if any(lo <= i < hi for i in ids):
            raise ValueError(
                f"The prompt {text!r} contains ids in the reserved action range [{lo}, {hi}). Set "
                "--policy.action_token_offset to a range the prompts do not use."
            )

    def _state_bin_ids(self) -> list[list[int]]:
        """Token ids of every state bin value 0 .. state_bins - 1 as text (looked up, not re-tokenized)."""
        if self._bin_ids is None:
            tk = self.processor.tokenizer
            words = [f" {v}" for v in range(self.config.state_bins)]
            self._bin_ids = [
                [int(i) for i in row] for row in tk(words, add_special_tokens=False)["input_ids"]
            ]
            for w, row in zip(words, self._bin_ids, strict=True):
                self._check_ids(row, w)
        return self._bin_ids

    def prompts(self, batch: dict, B: int) -> list[str]:  # noqa: N803
        """The text prompt of each sample (without image tokens): instruction (+ binned state in text mode)."""
        texts = [self.prompt_text(t) for t in self._tasks(batch, B)]
        if self.config.state_mode == "text" and self.config.state_keys():
            bins = self._state_bins(self._states(batch)).cpu()  # (B, sum Ds)
            texts = [f"{t} {' '.join(str(int(v)) for v in row)}" for t, row in zip(texts, bins, strict=True)]
        return texts

    def _state_bins(self, states: list[Tensor]) -> Tensor:
        """(B, sum Ds) int64 bins of the [-1, 1]-normalized state values (pi0-FAST's text state)."""
        s = torch.cat(states, dim=1)
        n = self.config.state_bins
        return ((s.clamp(-1, 1) + 1) / 2 * (n - 1)).round().long()

    def _state_tokens(self, states: list[Tensor]) -> Tensor | None:
        """Continuous state tokens (B, S, D): one per feature ("vector") or one per dimension ("dim")."""
        mode = self.config.state_mode
        if mode not in ("vector", "dim") or not states:
            return None
        dtype = self.vlm.get_input_embeddings().weight.dtype
        out = []
        for i, s in enumerate(states):  # s: (B, Ds)
            s = s.to(dtype)
            if mode == "vector":
                padded = F.pad(s, (0, self.config.max_state_dim - s.shape[1]))  # (B, max_state_dim)
                out.append(self.state_proj[i](padded)[:, None])  # (B, 1, D)
            else:
                d = s.shape[1]
                out.append(s[:, :, None] * self.state_dim_w[i, :d] + self.state_dim_b[i, :d])  # (B, Ds, D)
        return torch.cat(out, dim=1)

    def encode_prefix(self, batch: dict) -> tuple[Tensor, Tensor]:
        """The prompt as embeddings (B, L, D) and its padding mask (B, L) bool (left padding in the text)."""
        B = self._batch_size(batch)  # noqa: N806
        dev = self.device
        emb = self.vlm.get_input_embeddings()
        states = self._states(batch)
        rows = [list(self._prompt_ids(t)) for t in self._tasks(batch, B)]
        if self.config.state_mode == "text" and states:
            table = self._state_bin_ids()
            for row, bins in zip(rows, self._state_bins(states).tolist(), strict=True):
                for v in bins:
                    row.extend(table[v])
        L = max(len(r) for r in rows)  # noqa: N806
        pad = int(self.processor.tokenizer.pad_token_id or 0)
        ids = torch.full((B, L), pad, dtype=torch.long)
        mask = torch.zeros(B, L, dtype=torch.bool)
        for b, r in enumerate(rows):
            ids[b, L - len(r) :] = torch.as_tensor(r, dtype=torch.long)
            mask[b, L - len(r) :] = True
        parts, masks = [emb(ids.to(dev))], [mask.to(dev)]
        if self.config.image_features:
            img = self._image_features(batch)  # (B, n_img, D)
            parts.insert(0, img)
            masks.insert(0, torch.ones(B, img.shape[1], dtype=torch.bool, device=dev))
        tokens = self._state_tokens(states)
        if tokens is not None:
            parts.append(tokens)
            masks.append(torch.ones(B, tokens.shape[1], dtype=torch.bool, device=dev))
        x, m = torch.cat(parts, dim=1), torch.cat(masks, dim=1)
        if self.max_length is not None and x.shape[1] + self.n_action_tokens > self.max_length:
            raise ValueError(
                f"The prompt is {x.shape[1]} tokens (image and state tokens included); with the "
                f"K={self.n_action_tokens} action tokens it exceeds the backbone's context of {self.max_length}. "
                "Shorten the instruction, use fewer action tokens (e.g. action_tokenizer=rvq), a smaller image or "
                "state_mode=vector."
            )
        return x, m

    def _image_features(self, batch: dict) -> Tensor:
        """Camera images -> the backbone's projected image features (B, n_cam * n_patch, D)."""
        images = self._images(batch)
        flat = [im for row in images for im in row]
        pix = self.processor.image_processor(images=flat, return_tensors="pt", do_rescale=False)[
            "pixel_values"
        ]
        dtype = self.vlm.get_input_embeddings().weight.dtype
        feats = self.vlm.model.get_image_features(pix.to(self.device, dtype))
        feats = getattr(feats, "pooler_output", feats)  # (B * n_cam, n_patch, D)
        return feats.reshape(len(images), -1, feats.shape[-1])

    def encode_prompt(self, batch: dict) -> dict[str, Tensor]:
        """The backbone processor's own encoding of the same prompt (input_ids, attention_mask, pixel_values, ...).

        Not used by training or decoding (they run on `encode_prefix`); kept to check the embedding path against
        the backbone's own forward pass (text state mode).
        """
        images = self._images(batch)
        B = len(images)  # noqa: N806
        image_token = getattr(self.processor, "image_token", "<image>")
        full = [image_token * len(images[0]) + t for t in self.prompts(batch, B)]
        enc = self.processor(
            text=full,
            images=images,
            return_tensors="pt",
            padding="longest",
            padding_side="left",
            do_rescale=False,
        )
        return {k: v for k, v in enc.items() if k != "labels"}

    def _attention(self, mask: Tensor, prefix: Tensor) -> Tensor:
        """4D prefix-LM mask (B, 1, T, T) from the padding mask (B, T) and the prefix flags (B, T).

        Prefix tokens attend to each other both ways, the others causally; padded keys are hidden (a padded query
        sees itself, so no row is empty). Bool for sdpa, additive float for eager attention.
        """
        T = mask.shape[1]  # noqa: N806
        causal = torch.ones(T, T, dtype=torch.bool, device=mask.device).tril()[None]  # (1, T, T)
        m = (causal | (prefix[:, :, None] & prefix[:, None, :])) & mask[:, None, :]  # (B, T, T)
        m = (m | torch.eye(T, dtype=torch.bool, device=mask.device)[None])[:, None]  # (B, 1, T, T)
        if self._attn_impl() == "eager":
            dtype = self.vlm.get_input_embeddings().weight.dtype
            return torch.zeros(m.shape, dtype=dtype, device=m.device).masked_fill(~m, torch.finfo(dtype).min)
        return m

    def _attn_impl(self) -> str:
        return getattr(self.vlm.config.get_text_config(), "_attn_implementation", None) or "sdpa"

    def _positions(self, mask: Tensor) -> Tensor:
        """(B, T) positions counted over real tokens (left padding)."""
        base = _POSITION_BASE.get(getattr(self.vlm.config, "model_type", ""), 0)
        return (mask.long().cumsum(dim=1) - 1).clamp_min(0) + base

    def _language_model(self):
        lm = getattr(getattr(self.vlm, "model", None), "language_model", None)
        if lm is None:
            raise ValueError(
                f"tok_vla runs the backbone's language model on embeddings (`model.language_model`), which "
                f"{type(self.vlm).__name__} does not have: use a PaliGemma-family vlm_path or vlm_config=tiny."
            )
        return lm

    def code_logits(self, hidden: Tensor) -> Tensor:
        """Hidden states (B, K, D) -> logits over the V action codes (B, K, V) (the LM head's action rows)."""
        off, V = self.vocab.offset, self.vocab.n_codes  # noqa: N806
        w = self.vlm.get_output_embeddings().weight[off : off + V]  # (V, D)
        return F.linear(hidden, w).float()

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

    def _run(self, x: Tensor, mask: Tensor, prefix: Tensor, **kwargs):
        """The language model on embeddings x (B, T, D) with the prefix-LM mask; returns its output."""
        return self._language_model()(
            inputs_embeds=x,
            attention_mask=self._attention(mask, prefix),
            position_ids=self._positions(mask),
            **kwargs,
        )

    # -- Training --------------------------------------------------------------------------------------------

    def action_logits(self, batch: dict, codes: Tensor | None = None) -> Tensor:
        """Logits over the action codes (B, K, V): parallel (from the K queries) or teacher-forced (from `codes`)."""
        x, mask = self.encode_prefix(batch)
        B = mask.shape[0]  # noqa: N806
        K = self.n_action_tokens  # noqa: N806
        emb = self.vlm.get_input_embeddings()
        if self.config.decoding == "parallel":
            ph = torch.full((B, K), self.vocab.placeholder_id, dtype=torch.long, device=self.device)
            tail = emb(ph) + self.action_queries[None]  # (B, K, D) distinct learned query positions
            tail_prefix = True
        else:
            tail = emb(self.vocab.offset + codes[:, :-1])  # (B, K - 1, D), teacher forcing
            tail_prefix = False
        T = tail.shape[1]  # noqa: N806
        x = torch.cat([x, tail], dim=1)
        ones = torch.ones(B, T, dtype=torch.bool, device=mask.device)
        prefix = torch.cat([torch.ones_like(mask), ones if tail_prefix else ~ones], dim=1)
        h = self._run(x, torch.cat([mask, ones], dim=1), prefix, use_cache=False).last_hidden_state
        return self.code_logits(h[:, -K:])  # (B, K, V)

    def _allowed(self, device) -> Tensor:
        """(K, V) bool: the codes each position may take."""
        v = torch.arange(self.vocab.n_codes, device=device)
        return (v[None] >= self.vocab.lo.to(device)[:, None]) & (v[None] < self.vocab.hi.to(device)[:, None])

    def token_weights(self, batch: dict) -> Tensor | None:
        """(B, K) float weights from `action_is_pad`: 0 on the tokens of padded steps (binning kinds, time-major).

        RVQ / FAST tokens describe a whole chunk, so there a chunk counts fully (its padded tail is LeRobot's
        repeated boundary action). None when the batch has no `action_is_pad`.
        """
        pad = batch.get(f"{ACTION}_is_pad")
        if pad is None or self.action_tokenizer.kind not in ("uniform", "quantile"):
            return None
        A = self.action_tokenizer.action_dim  # noqa: N806
        keep = (~pad.bool()).float().to(self.device)  # (B, H)
        return keep.repeat_interleave(A, dim=1)  # (B, H * A), token k = h * A + a

    def forward(self, batch: dict, reduction: str = "mean") -> tuple[Tensor, dict]:
        """Loss on the K action tokens only (the prompt carries no loss); padded steps (`action_is_pad`) excluded.

        Ordered codes (uniform / quantile): cross-entropy against Gaussian soft labels over neighbouring bins
        (`label_sigma`; one-hot at 0) plus `l1_weight` x L1 between the expected bin value and the target action.
        Unordered codes (rvq / fast): cross-entropy.

        Returns: (loss () or (B,) with reduction="none", {"loss", "ce", "l1", "token_accuracy", "first_action_mae"}).
        """
        actions = batch[ACTION]
        codes = self.encode_actions(actions)  # (B, K)
        logits = self.action_logits(batch, codes)  # (B, K, V)
        logits = logits.masked_fill(~self._allowed(logits.device)[None], torch.finfo(logits.dtype).min)
        logp = F.log_softmax(logits, dim=-1)  # (B, K, V)
        sigma = self.config.label_sigma
        if sigma > 0 and self.code_values is not None:
            j = torch.arange(logits.shape[-1], device=logits.device, dtype=torch.float32)
            target = torch.softmax(
                -((j[None, None] - codes[..., None].float()) ** 2) / (2 * sigma**2), dim=-1
            )
            ce = -(target * logp).sum(-1)  # (B, K)
        else:
            ce = -logp.gather(-1, codes[..., None]).squeeze(-1)  # (B, K)
        loss_k = ce
        l1 = None
        if self.config.l1_weight > 0 and self.code_values is not None:
            expected = (logp.exp() * self.code_values.to(logits.device)[None]).sum(-1)  # (B, K)
            l1 = (expected - actions.to(logits.device).float().flatten(1)).abs()  # (B, K), time-major
            loss_k = ce + self.config.l1_weight * l1
        w = self.token_weights(batch)
        if w is None:
            w = torch.ones_like(loss_k)
        per_sample = (loss_k * w).sum(1) / w.sum(1).clamp_min(1.0)  # (B,)
        pred = logits.detach().argmax(-1)
        n = w.sum().clamp_min(1.0)
        info = {
            "ce": float((ce.detach() * w).sum() / n),
            "token_accuracy": float(((pred == codes).float() * w).sum() / n),
        }
        if l1 is not None:
            info["l1"] = float((l1.detach() * w).sum() / n)
        if self.config.decoding == "parallel":  # the greedy chunk is the argmax: the offline gate comes free
            first = self.decode_actions(pred.detach())[:, 0]  # (B, A)
            info["first_action_mae"] = float((first - actions[:, 0].detach().float().cpu()).abs().mean())
            self._log_gate(info["first_action_mae"])
        loss = per_sample if reduction == "none" else per_sample.mean()
        info["loss"] = float(per_sample.detach().mean())
        return loss, info

    def _log_gate(self, mae: float) -> None:
        """Training log line of the offline gate (every `gate_log_every` training batches; every eval batch)."""
        every = self.config.gate_log_every
        if every <= 0:
            return
        if not self.training:
            logger.info(f"tok_vla gate: first-action MAE {mae:.4f} (held-out batch)")
            return
        self._n_forward = getattr(self, "_n_forward", 0) + 1
        if self._n_forward % every == 0:
            logger.info(f"tok_vla gate: first-action MAE {mae:.4f} (training batch {self._n_forward})")

    # -- Decoding --------------------------------------------------------------------------------------------

    def _bounds(self, k: int, prev: Tensor | None, B: int) -> tuple[Tensor, Tensor]:  # noqa: N803
        """(B,) code bounds of position k; after FAST's pad only pad may follow."""
        lo = torch.full((B,), int(self.vocab.lo[k]), dtype=torch.long)
        hi = torch.full((B,), int(self.vocab.hi[k]), dtype=torch.long)
        if self.vocab.pad_code is not None and prev is not None:
            is_pad = prev.cpu() == self.vocab.pad_code
            lo = torch.where(is_pad, self.vocab.pad_code, lo)
            hi = torch.where(is_pad, self.vocab.pad_code + 1, hi)
        return lo, hi

    @torch.no_grad()
    def generate_codes(
        self, batch: dict, generator: torch.Generator | None = None, logits: Tensor | None = None
    ) -> Tensor:
        """Constrained decoding of K action codes (B, K) int64 (each in its position's range).

        `logits` (B, K, V): parallel decoding's one pass, when the caller already ran it.
        """
        g = generator or self._generator
        T = self.config.temperature  # noqa: N806
        K = self.n_action_tokens  # noqa: N806
        if self.config.decoding == "parallel":
            logits = self.action_logits(batch) if logits is None else logits  # (B, K, V)
            B = logits.shape[0]  # noqa: N806
            codes, prev = [], None
            for k in range(K):
                lo, hi = self._bounds(k, prev, B)
                prev = constrained_pick(logits[:, k], lo, hi, T, g)
                codes.append(prev)
            return torch.stack(codes, dim=1)
        x, mask = self.encode_prefix(batch)
        B = x.shape[0]  # noqa: N806
        out = self._run(x, mask, torch.ones_like(mask), use_cache=True)
        pos = self._positions(mask)[:, -1:]  # (B, 1)
        cache, h = out.past_key_values, out.last_hidden_state[:, -1:]
        emb, lm = self.vlm.get_input_embeddings(), self._language_model()
        codes, prev = [], None
        for k in range(K):
            lo, hi = self._bounds(k, prev, B)
            prev = constrained_pick(self.code_logits(h)[:, -1], lo, hi, T, g)  # (B,)
            codes.append(prev)
            if k == K - 1:
                break
            mask = torch.cat([mask, torch.ones_like(mask[:, :1])], dim=1)  # (B, L + k + 1)
            keys = mask[:, None, None, :]  # (B, 1, 1, T): the new token sees every real key
            if self._attn_impl() == "eager":
                dtype = emb.weight.dtype
                keys = torch.zeros(keys.shape, dtype=dtype, device=keys.device).masked_fill(
                    ~keys, torch.finfo(dtype).min
                )
            pos = pos + 1
            step = emb((prev + self.vocab.offset)[:, None].to(self.device))
            out = lm(
                inputs_embeds=step,
                attention_mask=keys,
                position_ids=pos,
                past_key_values=cache,
                use_cache=True,
            )
            cache, h = out.past_key_values, out.last_hidden_state
        return torch.stack(codes, dim=1)  # (B, K)

    @torch.no_grad()
    def predict_action_chunk(self, batch: dict, generator: torch.Generator | None = None, **kwargs) -> Tensor:
        """Decode one chunk (B, H, A) starting at the current step (constrained, exactly K tokens)."""
        if self.config.action_readout == "expected":
            logits = self.action_logits(batch)  # (B, K, V)
            codes = self.generate_codes(batch, generator, logits=logits)
            self._codes = codes
            return self.expected_actions(logits)  # (B, H, A)
        codes = self.generate_codes(batch, generator)
        self._codes = codes  # (B, K), for select_action's plan (planned_tokens)
        return self.decode_actions(codes).to(self.device)  # (B, H, A)

    def expected_actions(self, logits: Tensor) -> Tensor:
        """Logits (B, K, V) -> the expected bin value of every position, as a chunk (B, H, A) (ordered codes)."""
        if self.code_values is None:
            raise ValueError(
                f"The expected-bin readout needs ordered codes (uniform / quantile); this policy's tokenizer is "
                f"{self.action_tokenizer.kind!r}: use --policy.action_readout=token."
            )
        logits = logits.masked_fill(~self._allowed(logits.device)[None], torch.finfo(logits.dtype).min)
        values = (logits.softmax(-1) * self.code_values.to(logits.device)[None]).sum(-1)  # (B, K), time-major
        return values.reshape(logits.shape[0], self.config.chunk_size, -1).float()

    @torch.no_grad()
    def select_action(self, batch: dict, generator: torch.Generator | None = None, **kwargs) -> Tensor:
        """One action (B, A) for the current step: re-plans H actions every Ta = n_action_steps steps."""
        if not self._queue:
            chunk = self.predict_action_chunk(batch, generator)  # (B, H, A)
            self._plan, self._plan_codes, self._plan_pos = chunk, self._codes, 0
            self._queue.extend(chunk[:, : self.config.n_action_steps].transpose(0, 1))  # Ta x (B, A)
        self._plan_pos += 1
        return self._queue.popleft()

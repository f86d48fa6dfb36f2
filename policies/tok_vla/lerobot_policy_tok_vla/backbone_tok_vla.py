"""The vision-language backbone of `tok_vla`: load a Hugging Face VLM or build a tiny one, lay out action ids.

* `load_backbone(path)`: `AutoModelForImageTextToText` + `AutoProcessor` from a local folder or Hub id (offline).
* `build_tiny_backbone(config, texts, n_reserved)`: a small PaliGemma (SigLIP vision tower + Gemma decoder) with
  random weights and a word-level tokenizer built from `texts` (the dataset's task strings), whose base vocabulary
  ends in `n_reserved` action tokens, so the same tail rule places the action ids as for a real checkpoint.
* `ActionVocab`: where the K action codes of a chunk live in the vocabulary, and which ids each position may take.
* `drop_vision_tower(model)`: remove the vision tower of a config that reads no camera.
* `apply_finetuning(model, config)`: freeze the vision tower / inject LoRA adapters (peft) / gradient checkpointing.

Only this module imports `transformers`, `tokenizers` and `peft`.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import torch
from torch import nn

from .configuration_tok_vla import TokVLAConfig

SPECIAL_TOKENS = ("<pad>", "<eos>", "<bos>", "<unk>")
PROMPT_WORDS = ("state", ":", "?", ".", ",")
_WORD_RE = re.compile(r"\w+|[^\w\s]+")


def task_words(texts: list[str]) -> list[str]:
    """Lower-cased word / punctuation pieces of `texts`, in first-seen order (the tiny vocabulary's words)."""
    seen: dict[str, None] = {}
    for text in texts:
        for w in _WORD_RE.findall(text.lower()):
            seen.setdefault(w, None)
    return list(seen)


def build_word_tokenizer(texts: list[str], n_reserved: int, extra_words: tuple[str, ...] = ()):
    """A word-level `PreTrainedTokenizerFast`: specials, the words of `texts`, then `n_reserved` action tokens.

    Base vocabulary layout: `<pad> <eos> <bos> <unk>`, words, `<act_0> ... <act_{n_reserved - 1}>`; unknown words
    map to `<unk>`. Lower-cases its input and splits on whitespace and punctuation.
    """
    from tokenizers import Tokenizer, models, normalizers, pre_tokenizers
    from transformers import PreTrainedTokenizerFast

    words = [w for w in task_words([*texts, *extra_words, *PROMPT_WORDS]) if w not in SPECIAL_TOKENS]
    pieces = [*SPECIAL_TOKENS, *words, *(f"<act_{i}>" for i in range(n_reserved))]
    vocab = {p: i for i, p in enumerate(pieces)}
    tok = Tokenizer(models.WordLevel(vocab, unk_token="<unk>"))
    tok.normalizer = normalizers.Lowercase()
    tok.pre_tokenizer = pre_tokenizers.Whitespace()
    return PreTrainedTokenizerFast(
        tokenizer_object=tok, pad_token="<pad>", eos_token="<eos>", bos_token="<bos>", unk_token="<unk>"
    )


def build_tiny_backbone(config: TokVLAConfig, texts: list[str], n_reserved: int):
    """A small PaliGemma with random initialisation (seeded by `config.tiny_seed`) and its processor.

    Args:
        config: the policy config (the `tiny_*` sizes).
        texts: strings whose words form the vocabulary (task strings, the prompt template).
        n_reserved: action ids to reserve at the tail of the base vocabulary (V codes + 1 placeholder).
    Returns: (model, processor).
    """
    from transformers import (
        PaliGemmaConfig,
        PaliGemmaForConditionalGeneration,
        PaliGemmaProcessor,
        SiglipImageProcessor,
    )

    digits = tuple(str(i) for i in range(config.state_bins)) if config.state_mode == "text" else ()
    tokenizer = build_word_tokenizer(texts, n_reserved, (*config.tiny_extra_words, *digits))
    n_patches = (config.tiny_image_size // config.tiny_patch_size) ** 2
    image_processor = SiglipImageProcessor(
        size={"height": config.tiny_image_size, "width": config.tiny_image_size},
        image_seq_length=n_patches,
        do_rescale=False,
    )
    processor = PaliGemmaProcessor(image_processor=image_processor, tokenizer=tokenizer)
    vocab = len(processor.tokenizer)
    heads = config.tiny_heads
    hf_config = PaliGemmaConfig(
        vision_config={
            "model_type": "siglip_vision_model",
            "hidden_size": config.tiny_vision_hidden_size,
            "intermediate_size": 2 * config.tiny_vision_hidden_size,
            "num_hidden_layers": config.tiny_vision_layers,
            "num_attention_heads": max(1, config.tiny_vision_hidden_size // 16),
            "image_size": config.tiny_image_size,
            "patch_size": config.tiny_patch_size,
        },
        text_config={
            "model_type": "gemma",
            "hidden_size": config.tiny_hidden_size,
            "intermediate_size": config.tiny_intermediate_size,
            "num_hidden_layers": config.tiny_layers,
            "num_attention_heads": heads,
            "num_key_value_heads": 1,
            "head_dim": config.tiny_hidden_size // heads,
            "vocab_size": vocab,
            "max_position_embeddings": config.tiny_max_length,
            "pad_token_id": processor.tokenizer.pad_token_id,
        },
        image_token_id=processor.image_token_id,
        vocab_size=vocab,
        projection_dim=config.tiny_hidden_size,
        pad_token_id=processor.tokenizer.pad_token_id,
    )
    state = torch.random.get_rng_state()  # seed the init without leaving a trace on the global RNG
    try:
        torch.manual_seed(config.tiny_seed)
        model = PaliGemmaForConditionalGeneration(hf_config)
    finally:
        torch.random.set_rng_state(state)
    return model, processor


def load_backbone(path: str, dtype: torch.dtype | None = None):
    """`AutoModelForImageTextToText` + `AutoProcessor` from a local folder or a cached Hub id.

    Raises:
        ValueError: `path` is neither a local model folder nor in the Hub cache (nothing is downloaded offline).
    """
    from transformers import AutoModelForImageTextToText, AutoProcessor

    try:
        model = AutoModelForImageTextToText.from_pretrained(path, dtype=dtype)
        processor = AutoProcessor.from_pretrained(path)
    except OSError as e:
        raise ValueError(
            f"Could not load a vision-language model from vlm_path={path!r}: {e}. Give a folder written by "
            "`save_pretrained` (model + processor) or a Hub id already in the local cache, or use "
            "--policy.vlm_config=tiny."
        ) from e
    return model, processor


def backbone_from_config(config_dir: str, dtype: torch.dtype | None = None):
    """The architecture saved in `config_dir` (config.json + processor files), weights uninitialised-random.

    Used when loading a tok_vla checkpoint: the weights then come from the policy's model.safetensors.
    """
    from transformers import AutoConfig, AutoModelForImageTextToText, AutoProcessor

    hf_config = AutoConfig.from_pretrained(config_dir)
    model = AutoModelForImageTextToText.from_config(hf_config, dtype=dtype)
    return model, AutoProcessor.from_pretrained(config_dir)


def text_max_length(model) -> int | None:
    """The decoder's context length (`max_position_embeddings`), or None if the config has none."""
    cfg = model.config
    text_cfg = getattr(cfg, "text_config", None) or cfg
    return getattr(text_cfg, "max_position_embeddings", None)


@dataclass
class ActionVocab:
    """Action codes <-> vocabulary ids, and the per-position id ranges of constrained decoding.

    Code c of any position is id `offset + c`; `placeholder_id = offset + V` is the input of parallel decoding.
    Position k of a chunk may take codes in `[lo[k], hi[k])` (RVQ: level k // L has its own codebook range).

    Attributes:
        offset: first action id.
        n_codes: V, the action tokenizer's vocabulary size.
        lo, hi: (K,) int64 per-position code bounds.
        pad_code: FAST's pad code (after it only pad may follow), or None.
    """

    offset: int
    n_codes: int
    lo: torch.Tensor
    hi: torch.Tensor
    pad_code: int | None = None

    @property
    def placeholder_id(self) -> int:
        return self.offset + self.n_codes

    @property
    def length(self) -> int:
        return int(self.lo.numel())

    def id_range(self) -> tuple[int, int]:
        """[first, last + 1) of every reserved id (codes and placeholder)."""
        return self.offset, self.offset + self.n_codes + 1


def place_action_ids(
    tokenizer, n_embeddings: int, n_codes: int, offset: int | None, extra_reserved: tuple[int, ...] = ()
) -> int:
    """The first id of the V + 1 reserved action ids, checked against the text vocabulary.

    With `offset=None` the ids are the tail of the base vocabulary (`tokenizer.vocab_size - V - 1`, OpenVLA's
    choice), which leaves added special tokens (PaliGemma's `<image>`, `<loc....>`) untouched.

    Raises:
        ValueError: the V + 1 ids do not fit inside the embedding table, or overlap a special token.
    """
    need = n_codes + 1
    base = int(tokenizer.vocab_size)
    if offset is None:
        offset = base - need
    if offset < 0 or offset + need > n_embeddings:
        raise ValueError(
            f"The action tokenizer's vocabulary does not fit the backbone: it needs V + 1 = {need} reserved ids "
            f"(V={n_codes} codes + 1 placeholder) at offset {offset}, but the text vocabulary has {base} base ids "
            f"and the embedding table {n_embeddings} rows. Use a tokenizer with fewer codes (e.g. "
            "--policy.n_bins=256, fewer rvq levels or a smaller codebook) or set --policy.action_token_offset."
        )
    specials = {int(i) for i in getattr(tokenizer, "all_special_ids", [])} | {int(i) for i in extra_reserved}
    clash = sorted(i for i in specials if offset <= i < offset + need)
    if clash:
        names = tokenizer.convert_ids_to_tokens(clash[:5])
        raise ValueError(
            f"The reserved action ids [{offset}, {offset + need}) overlap special tokens {clash[:5]} ({names}). Set "
            "--policy.action_token_offset to a range of ordinary tokens."
        )
    return offset


def vision_tower(model) -> nn.Module | None:
    """The model's vision encoder (`vision_tower` / `vision_model` / `visual`), searched on model and model.model."""
    for owner in (getattr(model, "model", None), model):
        for name in ("vision_tower", "vision_model", "visual"):
            mod = getattr(owner, name, None) if owner is not None else None
            if isinstance(mod, nn.Module):
                return mod
    return None


def drop_vision_tower(model) -> int:
    """Remove the vision tower and its projector (PaliGemma's `multi_modal_projector`) from a model in place.

    For configs that read no camera: the tower would sit in the state dict and the optimizer without ever getting
    a gradient (DDP with `find_unused_parameters=False` refuses such parameters). Called on the freshly built or
    loaded backbone and again when a checkpoint is rebuilt from its config, so the saved and rebuilt state dicts
    match. Returns the number of parameters removed.
    """
    removed = 0
    for owner in (getattr(model, "model", None), model):
        if owner is None:
            continue
        for name in ("vision_tower", "vision_model", "visual", "multi_modal_projector"):
            mod = getattr(owner, name, None)
            if isinstance(mod, nn.Module):
                removed += sum(p.numel() for p in mod.parameters())
                setattr(owner, name, None)
    return removed


def apply_finetuning(model, config: TokVLAConfig):
    """Freeze the vision tower, inject LoRA adapters (peft, every linear layer), enable gradient checkpointing.

    With `lora_rank > 0` only the adapters train (the base weights are frozen). Returns the (same) model.

    Raises:
        ValueError: `freeze_vision_tower` on a model without a recognisable vision tower.
    """
    if config.lora_rank > 0:
        from peft import LoraConfig, inject_adapter_in_model

        lora = LoraConfig(
            r=config.lora_rank,
            lora_alpha=config.lora_alpha,
            lora_dropout=0.0,
            target_modules=r".*\.(q_proj|k_proj|v_proj|o_proj|out_proj|gate_proj|up_proj|down_proj|fc1|fc2|linear)$",
        )
        model = inject_adapter_in_model(lora, model)
        for name, p in model.named_parameters():
            p.requires_grad_("lora_" in name)
    if config.freeze_vision_tower:
        tower = vision_tower(model)
        if tower is None:
            raise ValueError(
                f"`freeze_vision_tower=True` but {type(model).__name__} has no vision_tower / vision_model / visual "
                "module to freeze."
            )
        tower.requires_grad_(False)
    if config.gradient_checkpointing:
        model.gradient_checkpointing_enable(gradient_checkpointing_kwargs={"use_reentrant": False})
    return model

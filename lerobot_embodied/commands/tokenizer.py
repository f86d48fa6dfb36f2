"""``lerobot tokenizer fit | report``: fit an action tokenizer on a LeRobotDataset, and compare several.

Usage::

    lerobot tokenizer fit dataset.repo_id=local/fetch_push dataset.root=DIR tokenizer=rvq chunk=16 out=DIR \\
        [holdout=N] [episodes=0:160] [stride=1] [action_key=action] [<tokenizer option>=VALUE ...]
    lerobot tokenizer report TOKENIZER_DIR... dataset.repo_id=local/fetch_push dataset.root=DIR out=DIR \\
        [heldout=true] [episodes=160:200] [stride=1] [gripper_dim=-1|none]

Tokenizer options (``key=value``, also written ``tokenizer.key=value``):

* ``uniform``:  n_bins=256 bounds=minmax|q01_q99
* ``quantile``: n_bins=256
* ``rvq``:      levels=8 codebook_size=1024 latents=2 latent_dim=16 hidden=256 steps=3000 batch_size=256 lr=0.002
                ema_decay=0.9 kmeans_iters=10 dead_code_ratio=0.1 quantizer_dropout=true commitment_weight=0.25
                pca_init=true seed=0 progress=true
* ``fast``:     scale=10 vocab_size=1024 bounds=q01_q99|minmax min_frequency=2

``holdout=N`` keeps the last N episodes out of fitting and records them; ``report ... heldout=true`` evaluates on
them. Chunks never cross episode boundaries. The entry point is ``main(argv)`` with argv the tokens after
``lerobot tokenizer``; it returns the exit status (2 for a usage error, with a message saying what to fix).
"""

from __future__ import annotations

import dataclasses
import inspect
import sys
from dataclasses import dataclass, field
from pathlib import Path

from lerobot_embodied.args import CliError, parse_config

USAGE = __doc__.split("Usage::", 1)[1].split("``holdout=N``")[0].rstrip()


@dataclass
class DatasetRef:
    """The LeRobotDataset the chunks come from."""

    repo_id: str | None = None
    root: str | None = None


@dataclass
class FitConfig:
    """Options of ``lerobot tokenizer fit`` (the tokenizer's own options come from its constructor)."""

    dataset: DatasetRef = field(default_factory=DatasetRef)
    # uniform, quantile, rvq or fast.
    tokenizer: str | None = None
    # Chunk length H (actions per chunk).
    chunk: int = 16
    # Where the fitted tokenizer is saved.
    out: str | None = None
    # Keep the last N episodes out of fitting (recorded for `report ... heldout=true`).
    holdout: int = 0
    # Episodes to use: a range A:B (end excluded) or a list [0,1,5]; default all.
    episodes: str | None = None
    # Step between chunk starts.
    stride: int = 1
    # The action column.
    action_key: str = "action"


@dataclass
class ReportConfig:
    """Options of ``lerobot tokenizer report TOKENIZER_DIR...``."""

    dataset: DatasetRef = field(default_factory=DatasetRef)
    # Where report.md / report.json / error_vs_tokens.png go.
    out: str | None = None
    # Evaluate on the episodes the tokenizers were fitted without (they must share one holdout=N).
    heldout: bool = False
    # Episodes to use: a range A:B (end excluded) or a list [0,1,5]; default all.
    episodes: str | None = None
    # Step between chunk starts.
    stride: int = 1
    # The gripper's action dimension (its sign flips are counted); null for none.
    gripper_dim: int | None = -1
    # The action column.
    action_key: str = "action"
    # Chunk length H (default: the tokenizers' own).
    chunk: int | None = None
    # Timing repeats of encode/decode.
    repeats: int = 3


def tokenizer_options_class(kind: str) -> type:
    """A dataclass of ``kind``'s constructor options and their defaults (what ``fit`` accepts besides its own)."""
    from lerobot_policy_tok_vla.tokenizers import TOKENIZER_KINDS, tokenizer_class

    if kind not in TOKENIZER_KINDS:
        raise CliError(f"Unknown tokenizer={kind!r}; choose one of {', '.join(TOKENIZER_KINDS)}.")
    params = [
        p for n, p in inspect.signature(tokenizer_class(kind).__init__).parameters.items() if n != "self"
    ]
    return dataclasses.make_dataclass(
        f"{kind.capitalize()}TokenizerOptions",
        [(p.name, type(p.default), field(default=p.default)) for p in params],
    )


def split_fit_tokens(tokens: list[str]) -> tuple[list[str], list[str]]:
    """``fit`` tokens -> (its own options, the tokenizer's options with any ``tokenizer.`` prefix removed)."""
    own = {f.name for f in dataclasses.fields(FitConfig)}
    mine, theirs = [], []
    for tok in tokens:
        body = tok.lstrip("-")
        key = body.split("=", 1)[0]
        if key.startswith("tokenizer."):
            theirs.append(body.removeprefix("tokenizer."))
        elif key.split(".", 1)[0] in own or "=" not in tok:
            mine.append(tok)
        else:
            theirs.append(body)
    return mine, theirs


def parse_episodes(value: str) -> list[int]:
    """``"0:160"`` (a range, end excluded), ``"[0,1,5]"`` or ``"0,1,5"`` -> episode indices."""
    v = value.strip().strip("[]")
    try:
        if ":" in v:
            a, b = v.split(":", 1)
            return list(range(int(a), int(b)))
        return [int(x) for x in v.split(",") if x.strip()]
    except ValueError:
        raise CliError(f"episodes={value!r}: expected a range A:B or a list [0,1,5].") from None


def _require(value: object, key: str, example: str) -> object:
    if value in (None, ""):
        raise CliError(f"Missing {key}=...: e.g. {key}={example}.")
    return value


def _dataset_episode_ids(repo_id: str, root: str | None) -> list[int]:
    from lerobot.datasets.lerobot_dataset import LeRobotDatasetMetadata

    meta = LeRobotDatasetMetadata(repo_id, root=root)
    return [int(i) for i in meta.episodes["episode_index"]]


def cmd_fit(tokens: list[str]) -> int:
    """``fit``: chunks of the dataset's (non-held-out) episodes -> a fitted tokenizer saved in ``out``."""
    from lerobot_policy_tok_vla.tokenizers import TOKENIZER_KINDS, make_tokenizer
    from lerobot_policy_tok_vla.tokenizers.data import load_action_chunks

    own, options = split_fit_tokens(tokens)
    if any("=" not in t and not t.startswith("-") for t in own):
        raise CliError(f"fit takes only key=value options; got {[t for t in own if '=' not in t]}.")
    cfg = parse_config(FitConfig, own, command="tokenizer fit")
    repo_id = _require(cfg.dataset.repo_id, "dataset.repo_id", "local/fetch_push")
    kind = _require(cfg.tokenizer, "tokenizer", "|".join(TOKENIZER_KINDS))
    opts_cls = tokenizer_options_class(kind)
    tok_opts = dataclasses.asdict(parse_config(opts_cls, options, command=f"tokenizer fit tokenizer={kind}"))
    out = Path(_require(cfg.out, "out", "outputs/tokenizers/rvq"))
    root, chunk, stride, holdout, action_key = (
        cfg.dataset.root,
        cfg.chunk,
        cfg.stride,
        cfg.holdout,
        cfg.action_key,
    )
    tok = make_tokenizer(kind, **tok_opts)

    episodes = parse_episodes(cfg.episodes) if cfg.episodes else _dataset_episode_ids(repo_id, root)
    if holdout < 0 or holdout >= len(episodes):
        raise CliError(f"holdout={holdout} must be in [0, {len(episodes) - 1}] ({len(episodes)} episodes).")
    fit_eps, held = (episodes[:-holdout], episodes[-holdout:]) if holdout else (episodes, [])
    data = load_action_chunks(
        repo_id, root, chunk=chunk, stride=stride, episodes=fit_eps, action_key=action_key
    )
    print(f"fit {kind} on {len(data.chunks)} chunks (H={chunk}, A={data.chunks.shape[2]}) from {len(fit_eps)} "
          f"episodes of {repo_id}" + (f"; {len(held)} held out" if held else ""), file=sys.stderr)  # fmt: skip
    tok.fit(data.chunks)
    tok.meta.update(
        dataset={
            "repo_id": repo_id,
            "root": root,
            "action_key": action_key,
            "chunk": chunk,
            "stride": stride,
        },
        fit_episodes=fit_eps,
        heldout_episodes=held,
        n_chunks=len(data.chunks),
        action_names=data.action_names,
    )
    tok.save_pretrained(out)
    print(f"saved {kind} tokenizer (K={tok.tokens_per_chunk:g} tokens/chunk, V={tok.vocab_size}) to {out}")
    return 0


def cmd_report(tokens: list[str]) -> int:
    """``report``: evaluate saved tokenizers side by side on a dataset's chunks; write the report into ``out``."""
    from lerobot_policy_tok_vla.tokenizers import load_tokenizer
    from lerobot_policy_tok_vla.tokenizers.data import load_action_chunks
    from lerobot_policy_tok_vla.tokenizers.report import evaluate_tokenizer, write_report
    from tqdm.auto import tqdm

    dirs = [t for t in tokens if "=" not in t and not t.startswith("-")]
    if not dirs:
        raise CliError(
            "report needs at least one TOKENIZER_DIR (written by `lerobot tokenizer fit ... out=DIR`)."
        )
    cfg = parse_config(ReportConfig, [t for t in tokens if t not in dirs], command="tokenizer report")
    repo_id = _require(cfg.dataset.repo_id, "dataset.repo_id", "local/fetch_push")
    out = Path(_require(cfg.out, "out", "outputs/tokenizer_report"))
    root = cfg.dataset.root
    toks = [load_tokenizer(d) for d in dirs]
    names = []
    for d in dirs:
        n = Path(d).name or str(d)
        names.append(n if n not in names else f"{n}_{len(names)}")
    episodes = None
    if cfg.episodes:
        episodes = parse_episodes(cfg.episodes)
    heldout = cfg.heldout
    if heldout:
        sets = {tuple(t.meta.get("heldout_episodes", [])) for t in toks}
        if len(sets) != 1 or not next(iter(sets)):
            raise CliError(
                "heldout=true needs tokenizers fitted with the same holdout=N (held-out episodes recorded in "
                f"tokenizer_config.json); these have {[t.meta.get('heldout_episodes', []) for t in toks]}. "
                "Use episodes=A:B instead."
            )
        episodes = list(next(iter(sets)))
    horizons = {t.horizon for t in toks if t.kind in ("rvq", "fast")}
    chunk = (
        cfg.chunk if cfg.chunk is not None else (horizons.pop() if len(horizons) == 1 else toks[0].horizon)
    )
    for t, n in zip(toks, names):
        if t.kind in ("rvq", "fast") and t.horizon != chunk:
            raise CliError(
                f"Tokenizer {n} ({t.kind}) was fitted on chunk={t.horizon}, the report uses chunk={chunk}."
            )
    gripper_dim, stride = cfg.gripper_dim, cfg.stride
    data = load_action_chunks(repo_id, root, chunk=chunk, stride=stride, episodes=episodes,
                              action_key=cfg.action_key)  # fmt: skip
    repeats = cfg.repeats
    results = [
        {
            **evaluate_tokenizer(t, data.chunks, name=n, gripper_dim=gripper_dim, repeats=repeats),
            "path": str(d),
        }
        for t, n, d in tqdm(list(zip(toks, names, dirs)), desc="report", leave=False)
    ]
    dataset = {"repo_id": repo_id, "root": root, "chunk": chunk, "stride": stride, "n_chunks": len(data.chunks),
               "episodes": "held-out" if heldout else (cfg.episodes or "all")}  # fmt: skip
    paths = write_report(results, out, dataset=dataset)
    for r in results:
        print(f"{r['name']:>16}  K={r['tokens_per_chunk']:6.1f}  mean abs err={r['mean_abs_error_all']:.3g}  "
              f"max={r['max_abs_error_all']:.3g}")  # fmt: skip
    print(f"wrote {paths['md']}, {paths['json']}, {paths['png']}")
    return 0


COMMANDS = {"fit": cmd_fit, "report": cmd_report}


def main(argv: list[str]) -> int:
    """``lerobot tokenizer <fit|report> key=value ...``; returns the exit status."""
    argv = list(argv)
    if not argv or argv[0] in ("-h", "--help", "help"):
        print("usage:" + USAGE)
        return 0 if argv else 2
    sub, rest = argv[0], argv[1:]
    if sub not in COMMANDS:
        print(
            f"lerobot tokenizer: unknown subcommand {sub!r}; use one of {', '.join(COMMANDS)}.",
            file=sys.stderr,
        )
        return 2
    if any(t in ("-h", "--help") for t in rest):  # the usage, then every key with its default
        from lerobot_embodied.args import config_help

        print("usage:" + USAGE + f"\n\n{sub} options (each key=its default):")
        print(config_help(FitConfig if sub == "fit" else ReportConfig))
        kind = next((t.split("=", 1)[1] for t in rest if t.lstrip("-").startswith("tokenizer=")), None)
        if sub == "fit" and kind:
            print(f"tokenizer={kind} options:")
            print(config_help(tokenizer_options_class(kind)))
        return 0
    try:
        return COMMANDS[sub](rest)
    except (ValueError, FileNotFoundError) as e:  # bad input: say what is wrong, no traceback
        print(f"lerobot tokenizer {sub}: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

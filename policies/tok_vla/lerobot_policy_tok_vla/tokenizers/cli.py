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

import inspect
import sys
from pathlib import Path
from typing import Any

USAGE = __doc__.split("Usage::", 1)[1].split("``holdout=N``")[0].rstrip()

_FIT_KEYS = {"dataset.repo_id", "dataset.root", "tokenizer", "chunk", "out", "holdout", "episodes", "stride",
             "action_key"}  # fmt: skip
_REPORT_KEYS = {"dataset.repo_id", "dataset.root", "out", "heldout", "episodes", "stride", "gripper_dim",
                "action_key", "chunk", "repeats"}  # fmt: skip


class UsageError(ValueError):
    """A command-line argument that cannot be used; the message says what to write instead."""


def parse_kv(tokens: list[str]) -> tuple[list[str], dict[str, str]]:
    """Split tokens into positionals and ``key=value`` options (``--key=value`` accepted too)."""
    pos, opts = [], {}
    for tok in tokens:
        body = tok[2:] if tok.startswith("--") else tok
        if "=" in body:
            key, value = body.split("=", 1)
            if not key:
                raise UsageError(f"Malformed argument {tok!r}: expected key=value.")
            opts[key] = value
        elif tok.startswith("-"):
            raise UsageError(f"Unknown flag {tok!r}: options are key=value (e.g. chunk=16).")
        else:
            pos.append(tok)
    return pos, opts


def _to_bool(key: str, value: str) -> bool:
    v = value.strip().lower()
    if v in ("1", "true", "yes", "on"):
        return True
    if v in ("0", "false", "no", "off"):
        return False
    raise UsageError(f"{key}={value!r}: expected true or false.")


def _to_int(key: str, value: str) -> int:
    try:
        return int(value)
    except ValueError:
        raise UsageError(f"{key}={value!r}: expected an integer.") from None


def tokenizer_options(kind: str, opts: dict[str, str]) -> dict[str, Any]:
    """Cast ``key=value`` strings to the tokenizer constructor's parameter types (from its defaults)."""
    from lerobot_policy_tok_vla.tokenizers import tokenizer_class

    params = {
        n: p for n, p in inspect.signature(tokenizer_class(kind).__init__).parameters.items() if n != "self"
    }
    out: dict[str, Any] = {}
    for key, value in opts.items():
        name = key.removeprefix("tokenizer.")
        if name not in params:
            raise UsageError(
                f"Unknown option {key!r} for tokenizer={kind}; its options are {', '.join(params)} "
                f"(and for fit: {', '.join(sorted(_FIT_KEYS))})."
            )
        default = params[name].default
        if isinstance(default, bool):
            out[name] = _to_bool(key, value)
        elif isinstance(default, int):
            out[name] = _to_int(key, value)
        elif isinstance(default, float):
            try:
                out[name] = float(value)
            except ValueError:
                raise UsageError(f"{key}={value!r}: expected a number.") from None
        else:
            out[name] = value
    return out


def parse_episodes(value: str) -> list[int]:
    """``"0:160"`` (a range, end excluded), ``"[0,1,5]"`` or ``"0,1,5"`` -> episode indices."""
    v = value.strip().strip("[]")
    try:
        if ":" in v:
            a, b = v.split(":", 1)
            return list(range(int(a), int(b)))
        return [int(x) for x in v.split(",") if x.strip()]
    except ValueError:
        raise UsageError(f"episodes={value!r}: expected a range A:B or a list 0,1,5.") from None


def _require(opts: dict[str, str], key: str, example: str) -> str:
    if not opts.get(key):
        raise UsageError(f"Missing {key}=...: e.g. {key}={example}.")
    return opts[key]


def _dataset_episode_ids(repo_id: str, root: str | None) -> list[int]:
    from lerobot.datasets.lerobot_dataset import LeRobotDatasetMetadata

    meta = LeRobotDatasetMetadata(repo_id, root=root)
    return [int(i) for i in meta.episodes["episode_index"]]


def cmd_fit(tokens: list[str]) -> int:
    """``fit``: chunks of the dataset's (non-held-out) episodes -> a fitted tokenizer saved in ``out``."""
    from lerobot_policy_tok_vla.tokenizers import TOKENIZER_KINDS, make_tokenizer
    from lerobot_policy_tok_vla.tokenizers.data import load_action_chunks

    pos, opts = parse_kv(tokens)
    if pos:
        raise UsageError(f"fit takes only key=value options; got {pos}.")
    repo_id = _require(opts, "dataset.repo_id", "local/fetch_push")
    kind = _require(opts, "tokenizer", "|".join(TOKENIZER_KINDS))
    if kind not in TOKENIZER_KINDS:
        raise UsageError(f"Unknown tokenizer={kind!r}; choose one of {', '.join(TOKENIZER_KINDS)}.")
    out = Path(_require(opts, "out", "outputs/tokenizers/rvq"))
    root = opts.get("dataset.root")
    chunk = _to_int("chunk", opts.get("chunk", "16"))
    stride = _to_int("stride", opts.get("stride", "1"))
    holdout = _to_int("holdout", opts.get("holdout", "0"))
    action_key = opts.get("action_key", "action")
    tok_opts = tokenizer_options(kind, {k: v for k, v in opts.items() if k not in _FIT_KEYS})
    tok = make_tokenizer(kind, **tok_opts)

    episodes = parse_episodes(opts["episodes"]) if "episodes" in opts else _dataset_episode_ids(repo_id, root)
    if holdout < 0 or holdout >= len(episodes):
        raise UsageError(f"holdout={holdout} must be in [0, {len(episodes) - 1}] ({len(episodes)} episodes).")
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
    from tqdm.auto import tqdm

    from lerobot_policy_tok_vla.tokenizers import load_tokenizer
    from lerobot_policy_tok_vla.tokenizers.data import load_action_chunks
    from lerobot_policy_tok_vla.tokenizers.report import evaluate_tokenizer, write_report

    dirs, opts = parse_kv(tokens)
    if not dirs:
        raise UsageError(
            "report needs at least one TOKENIZER_DIR (written by `lerobot tokenizer fit ... out=DIR`)."
        )
    unknown = sorted(set(opts) - _REPORT_KEYS)
    if unknown:
        raise UsageError(
            f"Unknown report option(s) {unknown}; report takes {', '.join(sorted(_REPORT_KEYS))}."
        )
    repo_id = _require(opts, "dataset.repo_id", "local/fetch_push")
    out = Path(_require(opts, "out", "outputs/tokenizer_report"))
    root = opts.get("dataset.root")
    toks = [load_tokenizer(d) for d in dirs]
    names = []
    for d in dirs:
        n = Path(d).name or str(d)
        names.append(n if n not in names else f"{n}_{len(names)}")
    episodes = None
    if "episodes" in opts:
        episodes = parse_episodes(opts["episodes"])
    heldout = _to_bool("heldout", opts.get("heldout", "false"))
    if heldout:
        sets = {tuple(t.meta.get("heldout_episodes", [])) for t in toks}
        if len(sets) != 1 or not next(iter(sets)):
            raise UsageError(
                "heldout=true needs tokenizers fitted with the same holdout=N (held-out episodes recorded in "
                f"tokenizer_config.json); these have {[t.meta.get('heldout_episodes', []) for t in toks]}. "
                "Use episodes=A:B instead."
            )
        episodes = list(next(iter(sets)))
    horizons = {t.horizon for t in toks if t.kind in ("rvq", "fast")}
    chunk = (
        _to_int("chunk", opts["chunk"])
        if "chunk" in opts
        else (horizons.pop() if len(horizons) == 1 else toks[0].horizon)
    )
    for t, n in zip(toks, names):
        if t.kind in ("rvq", "fast") and t.horizon != chunk:
            raise UsageError(
                f"Tokenizer {n} ({t.kind}) was fitted on chunk={t.horizon}, the report uses chunk={chunk}."
            )
    gd = opts.get("gripper_dim", "-1")
    gripper_dim = None if gd.lower() in ("none", "") else _to_int("gripper_dim", gd)
    stride = _to_int("stride", opts.get("stride", "1"))
    data = load_action_chunks(repo_id, root, chunk=chunk, stride=stride, episodes=episodes,
                              action_key=opts.get("action_key", "action"))  # fmt: skip
    repeats = _to_int("repeats", opts.get("repeats", "3"))
    results = [
        {
            **evaluate_tokenizer(t, data.chunks, name=n, gripper_dim=gripper_dim, repeats=repeats),
            "path": str(d),
        }
        for t, n, d in tqdm(list(zip(toks, names, dirs)), desc="report", leave=False)
    ]
    dataset = {"repo_id": repo_id, "root": root, "chunk": chunk, "stride": stride, "n_chunks": len(data.chunks),
               "episodes": "held-out" if heldout else (opts.get("episodes") or "all")}  # fmt: skip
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
    if any(t in ("-h", "--help") for t in rest):
        print("usage:" + USAGE)
        return 0
    try:
        return COMMANDS[sub](rest)
    except (ValueError, FileNotFoundError) as e:  # bad input: say what is wrong, no traceback
        print(f"lerobot tokenizer {sub}: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

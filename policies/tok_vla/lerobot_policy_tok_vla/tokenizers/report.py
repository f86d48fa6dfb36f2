"""Reconstruction quality of action tokenizers on a dataset's chunks, and the report (JSON, Markdown, PNG).

``evaluate_tokenizer(tok, chunks)`` measures, in the action's own units: per-dimension mean / max absolute error,
gripper sign flips, the out-of-range rate, tokens per chunk, code usage / perplexity, encode and decode throughput
(action values per second), FAST repairs, and for RVQ the error after each level. ``write_report`` puts several
side by side into ``report.json`` (a list ``tokenizers``), ``report.md`` and ``error_vs_tokens.png``.
"""

from __future__ import annotations

import json
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from lerobot_policy_tok_vla.tokenizers.base import ActionTokenizer, check_chunks


def _batched(fn, items: np.ndarray, batch_size: int) -> list[np.ndarray]:
    return [fn(items[i : i + batch_size]) for i in range(0, len(items), batch_size)]


def _pad_concat(parts: list[np.ndarray], pad: int) -> np.ndarray:
    k = max(p.shape[1] for p in parts)
    return np.concatenate([np.pad(p, ((0, 0), (0, k - p.shape[1])), constant_values=pad) for p in parts])


def gripper_sign_flips(true: np.ndarray, recon: np.ndarray) -> int:
    """Values ``(...)`` whose reconstruction has the opposite sign (true 0 never counts as a flip)."""
    return int(np.count_nonzero(np.sign(true) * np.sign(recon) < 0))


def evaluate_tokenizer(
    tok: ActionTokenizer,
    chunks: Any,
    *,
    name: str | None = None,
    gripper_dim: int | None = -1,
    batch_size: int = 1024,
    repeats: int = 3,
) -> dict[str, Any]:
    """Quality and speed of ``tok`` on ``chunks`` ``(B, H, A)`` (action units).

    Returns:
        A JSON-able dict: ``name``, ``kind``, ``tokens_per_chunk`` (mean over these chunks), ``vocab_size``,
        ``mean_abs_error`` / ``max_abs_error`` / ``rmse`` (lists of A), ``mean_abs_error_all``,
        ``gripper_sign_flips`` (+ rate), ``out_of_range_rate``, ``usage``, ``encode_values_per_s``,
        ``decode_values_per_s``, ``encode_decode_values_per_s``, ``repairs`` (FAST), ``levels`` (RVQ: error and
        tokens per chunk with the first q levels).
    """
    arr = check_chunks(chunks, action_dim=tok.action_dim).astype(np.float32)
    B, H, A = arr.shape  # noqa: N806 (axis letters)
    pad = getattr(tok, "pad_id", -1)

    def encode_all() -> np.ndarray:
        parts = _batched(tok.encode, arr, batch_size)
        return _pad_concat(parts, pad) if pad >= 0 else np.concatenate(parts)

    def best_time(fn) -> tuple[float, Any]:
        best, out = float("inf"), None
        for _ in range(max(1, repeats)):
            t0 = time.perf_counter()
            out = fn()
            best = min(best, time.perf_counter() - t0)
        return best, out

    clipped0, seen0 = tok.n_clipped, tok.n_values_seen
    t_enc, codes = best_time(encode_all)
    repairs0 = getattr(tok, "n_repaired", 0)
    t_dec, recon = best_time(lambda: np.concatenate(_batched(tok.decode, codes, batch_size)))
    repairs = (getattr(tok, "n_repaired", 0) - repairs0) // max(1, repeats)
    tok.n_clipped, tok.n_values_seen = (
        clipped0,
        seen0,
    )  # evaluation does not count towards the tokenizer's totals

    err = np.abs(recon.astype(np.float64) - arr)  # (B, H, A)
    tpc = float(tok.lengths(codes).mean()) if hasattr(tok, "lengths") else float(codes.shape[1])
    res: dict[str, Any] = {
        "name": name or tok.kind,
        "kind": tok.kind,
        "config": tok.config(),
        "n_chunks": int(B),
        "chunk": int(H),
        "action_dim": int(A),
        "tokens_per_chunk": tpc,
        "vocab_size": int(tok.vocab_size),
        "mean_abs_error": err.mean(axis=(0, 1)).tolist(),
        "max_abs_error": err.max(axis=(0, 1)).tolist(),
        "rmse": np.sqrt((err**2).mean(axis=(0, 1))).tolist(),
        "mean_abs_error_all": float(err.mean()),
        "max_abs_error_all": float(err.max()),
        "out_of_range_rate": float(tok.out_of_range(arr).mean()),
        "usage": tok.usage(codes) if not hasattr(tok, "lengths") else tok.usage(codes[codes != pad][None, :]),
        "encode_values_per_s": arr.size / t_enc,
        "decode_values_per_s": arr.size / t_dec,
        "encode_decode_values_per_s": arr.size / (t_enc + t_dec),
    }
    if gripper_dim is not None:
        g = gripper_dim % A
        flips = gripper_sign_flips(arr[..., g], recon[..., g])
        res.update(gripper_dim=g, gripper_sign_flips=flips, gripper_sign_flip_rate=flips / (B * H))
    if hasattr(tok, "n_repaired"):
        res["repairs"] = int(repairs)
    if tok.kind == "rvq":
        levels = []
        for q in range(1, tok.levels + 1):
            rq = np.concatenate(_batched(tok.decode, codes[:, : q * tok.latents], batch_size))
            e = np.abs(rq.astype(np.float64) - arr)
            levels.append({"levels": q, "tokens_per_chunk": q * tok.latents, "mean_abs_error_all": float(e.mean()),
                           "mean_abs_error": e.mean(axis=(0, 1)).tolist()})  # fmt: skip
        res["levels"] = levels
    return res


def _fmt(v: float) -> str:
    return f"{v:.3g}" if abs(v) >= 1e-3 or v == 0 else f"{v:.2e}"


def write_report(
    results: Sequence[dict[str, Any]], out: str | Path, *, dataset: dict[str, Any] | None = None
) -> dict[str, Path]:
    """Write ``report.json``, ``report.md`` and ``error_vs_tokens.png`` into ``out``; returns their paths."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    doc = {"dataset": dataset or {}, "tokenizers": list(results)}
    (out / "report.json").write_text(json.dumps(doc, indent=2) + "\n")

    lines = ["# Action tokenizer report", ""]
    if dataset:
        lines += [", ".join(f"{k}: `{v}`" for k, v in dataset.items()), ""]
    lines += [
        "Errors in the action's own units, per dimension (mean | max absolute). Throughput in action values/s.",
        "",
        "| tokenizer | kind | tokens/chunk | V | mean abs error | max abs error | mean (all) | gripper flips "
        "| out of range | encode/s | decode/s |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in results:
        lines.append(
            f"| {r['name']} | {r['kind']} | {r['tokens_per_chunk']:.1f} | {r['vocab_size']} "
            f"| {' '.join(_fmt(v) for v in r['mean_abs_error'])} | {' '.join(_fmt(v) for v in r['max_abs_error'])} "
            f"| {_fmt(r['mean_abs_error_all'])} | {r.get('gripper_sign_flips', '-')} | {r['out_of_range_rate']:.2%} "
            f"| {r['encode_values_per_s']:.3g} | {r['decode_values_per_s']:.3g} |"
        )
    lines += ["", "Code usage / perplexity:", ""]
    for r in results:
        u = r["usage"]
        usage = u["usage"] if isinstance(u["usage"], list) else [u["usage"]]
        ppl = u["perplexity"] if isinstance(u["perplexity"], list) else [u["perplexity"]]
        extra = f", repairs {r['repairs']}" if "repairs" in r else ""
        lines.append(
            f"- {r['name']}: usage {' '.join(f'{x:.2f}' for x in usage)}; perplexity "
            f"{' '.join(f'{x:.1f}' for x in ppl)}{extra}"
        )
    for r in results:
        if "levels" in r:
            lines += ["", f"{r['name']}: error by RVQ level", "", "| levels | tokens/chunk | mean abs error |",
                      "|---|---|---|"]  # fmt: skip
            lines += [
                f"| {lv['levels']} | {lv['tokens_per_chunk']} | {_fmt(lv['mean_abs_error_all'])} |"
                for lv in r["levels"]
            ]
    (out / "report.md").write_text("\n".join(lines) + "\n")

    fig, ax = plt.subplots(figsize=(6, 4))
    for r in results:
        if "levels" in r:
            xs = [lv["tokens_per_chunk"] for lv in r["levels"]]
            ys = [lv["mean_abs_error_all"] for lv in r["levels"]]
            (_line,) = ax.plot(xs, ys, "o-", label=f"{r['name']} (by level)")
        else:
            ax.plot([r["tokens_per_chunk"]], [r["mean_abs_error_all"]], "s", label=r["name"], markersize=8)
    from matplotlib.ticker import NullFormatter, ScalarFormatter

    ax.set_xscale("log", base=2)
    ax.set_yscale("log")
    ax.xaxis.set_major_formatter(ScalarFormatter())
    ax.xaxis.set_minor_formatter(NullFormatter())
    ax.set_xlabel("tokens per chunk (K)")
    ax.set_ylabel("mean absolute error (action units)")
    ax.set_title("reconstruction error vs tokens per chunk")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "error_vs_tokens.png", dpi=120)
    plt.close(fig)
    return {"json": out / "report.json", "md": out / "report.md", "png": out / "error_vs_tokens.png"}

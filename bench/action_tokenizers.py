"""Benchmark the action tokenizers on recorded FetchPush-v4 expert demos (issue 7's two targets).

Targets:
1. RVQ reaches the reconstruction error (mean absolute error, action units, held-out episodes) of 256-bin
   uniform binning with at most a quarter of its tokens per chunk.
2. Encode + decode >= 1M action values/s on 2 CPU threads for the binning tokenizers, >= 100k for RVQ.

Usage::

    python bench/action_tokenizers.py [--episodes 200] [--holdout 40] [--chunk 16] [--root DIR] [--out DIR] \\
        [--rvq levels=8,latents=2,latent_dim=16,codebook_size=1024,steps=3000] [--write-results]

Records the demos with ``lerobot_embodied.record.record_demos`` (seed 0) unless ``--root`` already holds them,
fits every tokenizer on the first episodes, evaluates on the held-out ones with
``lerobot_policy_tok_vla.tokenizers.report`` (the same code as ``lerobot tokenizer report``), and with
``--write-results`` replaces the ``## tokenizers`` section of ``bench/RESULTS.md`` (other sections kept).
"""

from __future__ import annotations

import argparse
import datetime as dt
import os
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
RESULTS = REPO / "bench" / "RESULTS.md"
SECTION = "## tokenizers"


def record(root: Path, episodes: int) -> None:
    from lerobot_env_embodied import FetchEnv

    from lerobot_embodied.record import RecordDemosConfig, record_demos

    record_demos(RecordDemosConfig(env=FetchEnv(task="FetchPush-v4"), episodes=episodes, repo_id="local/fetch_push",
                                   root=str(root), seed=0))  # fmt: skip


def parse_opts(s: str) -> dict:
    out = {}
    for kv in filter(None, s.split(",")):
        k, v = kv.split("=", 1)
        out[k] = v.lower() == "true" if v.lower() in ("true", "false") else (float(v) if "." in v else int(v))
    return out


def replace_section(text: str, body: str) -> str:
    """``text`` with the ``## tokenizers`` section (up to the next ``## `` heading) replaced by ``body``."""
    lines = text.splitlines()
    if SECTION not in lines:
        return text.rstrip() + "\n\n" + body.rstrip() + "\n"
    i = lines.index(SECTION)
    j = next((k for k in range(i + 1, len(lines)) if lines[k].startswith("## ")), len(lines))
    return (
        "\n".join([*lines[:i], *body.rstrip().splitlines(), *([""] if j < len(lines) else []), *lines[j:]])
        + "\n"
    )


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--episodes", type=int, default=200)
    p.add_argument("--holdout", type=int, default=40)
    p.add_argument("--chunk", type=int, default=16)
    p.add_argument("--root", default=None, help="dataset folder (recorded there if missing)")
    p.add_argument("--out", default="/tmp/lerobot_embodied_bench_tokenizers")
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--rvq", default="levels=8,latents=2,latent_dim=16,codebook_size=1024,steps=3000")
    p.add_argument("--write-results", action="store_true")
    args = p.parse_args(argv)

    import torch

    torch.set_num_threads(args.threads)
    from lerobot_policy_tok_vla.tokenizers import make_tokenizer
    from lerobot_policy_tok_vla.tokenizers.data import load_action_chunks
    from lerobot_policy_tok_vla.tokenizers.report import evaluate_tokenizer, write_report

    out = Path(args.out)
    root = Path(args.root) if args.root else out / f"fetch_push_{args.episodes}"
    if not (root / "meta" / "info.json").is_file():
        t0 = time.time()
        record(root, args.episodes)
        print(f"recorded {args.episodes} episodes in {time.time() - t0:.0f} s", file=sys.stderr)
    fit_eps = list(range(args.episodes - args.holdout))
    held = list(range(args.episodes - args.holdout, args.episodes))
    train = load_action_chunks("local/fetch_push", str(root), chunk=args.chunk, episodes=fit_eps).chunks
    test = load_action_chunks("local/fetch_push", str(root), chunk=args.chunk, episodes=held).chunks

    rvq_opts = {"progress": True, **parse_opts(args.rvq)}
    specs = [
        ("uniform256", "uniform", {"n_bins": 256, "bounds": "minmax"}),
        ("uniform256_q01_q99", "uniform", {"n_bins": 256, "bounds": "q01_q99"}),
        ("quantile256", "quantile", {"n_bins": 256}),
        ("rvq", "rvq", rvq_opts),
        ("fast", "fast", {"scale": 10.0, "vocab_size": 1024}),
    ]
    results, fit_s = [], {}
    for name, kind, opts in specs:
        torch.set_num_threads(1)  # training: 1 thread (2 threads crawl when other processes share the cores)
        t0 = time.perf_counter()
        tok = make_tokenizer(kind, **opts).fit(train)
        fit_s[name] = time.perf_counter() - t0
        torch.set_num_threads(args.threads)  # throughput is measured on --threads threads
        tok.save_pretrained(out / "tokenizers" / name)
        results.append(evaluate_tokenizer(tok, test, name=name, repeats=5))
        r = results[-1]
        print(f"{name:>20} K={r['tokens_per_chunk']:5.1f} mae={r['mean_abs_error_all']:.4g} "
              f"enc+dec={r['encode_decode_values_per_s']:.3g}/s fit={fit_s[name]:.1f}s", file=sys.stderr)  # fmt: skip
    write_report(results, out / "report", dataset={"repo_id": "local/fetch_push", "root": str(root),
                                                   "chunk": args.chunk, "episodes": f"{held[0]}:{held[-1] + 1}"})  # fmt: skip
    by = {r["name"]: r for r in results}
    uni, rvq = by["uniform256"], by["rvq"]
    # smallest RVQ level prefix reaching the uniform error
    reach = next((lv for lv in rvq["levels"] if lv["mean_abs_error_all"] <= uni["mean_abs_error_all"]), None)
    t1 = (
        rvq["mean_abs_error_all"] <= uni["mean_abs_error_all"]
        and rvq["tokens_per_chunk"] <= uni["tokens_per_chunk"] / 4
    )
    t2_bin = min(
        by[n]["encode_decode_values_per_s"] for n in ("uniform256", "uniform256_q01_q99", "quantile256")
    )
    t2_rvq = rvq["encode_decode_values_per_s"]

    cmd = "python bench/action_tokenizers.py " + " ".join(argv if argv is not None else sys.argv[1:])
    now = dt.datetime.now(dt.UTC).strftime("%Y-%m-%d %H:%M UTC")
    lines = [
        SECTION,
        "",
        f"Command: `{cmd.strip()}` ({args.threads} torch threads for throughput, 1 for fitting; CPU: {os.cpu_count()} visible cores, shared; {now}). "
        f"Dataset: {args.episodes} scripted FetchPush-v4 episodes (`record_demos`, seed 0), chunks of H={args.chunk} "
        f"(stride 1, never crossing episodes), A={train.shape[2]}; fitted on episodes 0..{fit_eps[-1]} "
        f"({len(train)} chunks), evaluated on held-out episodes {held[0]}..{held[-1]} ({len(test)} chunks). Errors in "
        "action units (Fetch actions in [-1, 1]; the gripper dimension is constant 0 in FetchPush demos). "
        "Throughput: action values/s through encode then decode, batches of 1024 chunks, best of 5.",
        "",
        "| tokenizer | tokens/chunk K | V | mean abs error (dx dy dz grip) | mean abs error (all) | max abs error (all) "
        "| encode+decode values/s | fit s |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in results:
        lines.append(
            f"| {r['name']} | {r['tokens_per_chunk']:.1f} | {r['vocab_size']} | "
            f"{' '.join(f'{v:.2g}' for v in r['mean_abs_error'])} | {r['mean_abs_error_all']:.4g} | "
            f"{r['max_abs_error_all']:.3g} | {r['encode_decode_values_per_s']:.3g} | {fit_s[r['name']]:.1f} |"
        )
    lines += ["", f"RVQ ({', '.join(f'{k}={v}' for k, v in rvq_opts.items() if k != 'progress')}) by level:", "",
              "| levels | tokens/chunk | mean abs error |", "|---|---|---|"]  # fmt: skip
    lines += [
        f"| {lv['levels']} | {lv['tokens_per_chunk']} | {lv['mean_abs_error_all']:.4g} |"
        for lv in rvq["levels"]
    ]
    lines += [
        "",
        f"- Target 1 (RVQ reaches 256-bin uniform error, mean abs {uni['mean_abs_error_all']:.4g}, with <= "
        f"{uni['tokens_per_chunk'] / 4:.0f} tokens): **{'met' if t1 else 'NOT met'}**; RVQ: "
        f"{rvq['mean_abs_error_all']:.4g} with {rvq['tokens_per_chunk']:.0f} tokens"
        + (
            f" (reached at {reach['tokens_per_chunk']} tokens)."
            if reach
            else f", {rvq['mean_abs_error_all'] / uni['mean_abs_error_all']:.1f}x the uniform error."
        ),
        f"- Target 2 (encode + decode >= 1M values/s binning, >= 100k RVQ): binning min {t2_bin:.3g}/s "
        f"**{'met' if t2_bin >= 1e6 else 'NOT met'}**; RVQ {t2_rvq:.3g}/s **{'met' if t2_rvq >= 1e5 else 'NOT met'}**.",
    ]
    body = "\n".join(lines) + "\n"
    print(body)
    if args.write_results:
        RESULTS.write_text(
            replace_section(RESULTS.read_text() if RESULTS.exists() else "# Benchmark results\n", body)
        )
        print(f"wrote the {SECTION} section of {RESULTS}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())

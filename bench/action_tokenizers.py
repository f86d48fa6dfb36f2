"""Benchmark the action tokenizers on recorded Fetch expert demos (issue 7's two targets).

Targets:
1. RVQ reaches the reconstruction error (mean absolute error, action units, held-out episodes) of 256-bin
   uniform binning with at most a quarter of its tokens per chunk.
2. Encode + decode >= 1M action values/s on 2 CPU threads for the binning tokenizers, >= 100k for RVQ.

Usage::

    python bench/action_tokenizers.py [--task FetchPush-v4] [--episodes 200] [--holdout 40] [--chunk 16] \\
        [--root DIR] [--out DIR] [--rvq levels=16,latents=1,latent_dim=64,codebook_size=1024,steps=1000] \\
        [--write-results]

Records the demos of ``--task`` with ``lerobot_embodied.record.record_demos`` (seed 0) unless ``--root`` already
holds them, fits every tokenizer on the first episodes, evaluates on the held-out ones with
``lerobot_policy_tok_vla.tokenizers.report`` (the same code as ``lerobot tokenizer report``), and measures how
compressible the held-out chunks are at all (:func:`compressibility`: PCA and DCT truncation, jumps, physics
jitter, a predictive-coding bit estimate). With ``--write-results`` it replaces the task's generated block
``tokenizers/<task>`` of ``bench/RESULTS.md`` (``_common.write_results_block``; the rest of the file is kept).
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import os
import re
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import write_results_block  # the bench folder (not a package)

REPO = Path(__file__).resolve().parents[1]
RESULTS = REPO / "bench" / "RESULTS.md"


TASKS = ("FetchPush-v4", "FetchReach-v4", "FetchPickAndPlace-v4")


def repo_id_for(task: str) -> str:
    """``FetchPush-v4`` -> ``local/fetch_push`` (the dataset id the demos are recorded under)."""
    name = re.sub(r"(?<!^)(?=[A-Z])", "_", task.split("-")[0]).lower()
    return f"local/{name}"


def record(root: Path, episodes: int, task: str = "FetchPush-v4") -> None:
    from lerobot_env_embodied import FetchEnv

    from lerobot_embodied.record import RecordDemosConfig, record_demos

    record_demos(RecordDemosConfig(env=FetchEnv(task=task), episodes=episodes, repo_id=repo_id_for(task),
                                   root=str(root), seed=0))  # fmt: skip


def parse_opts(s: str) -> dict:
    out = {}
    for kv in filter(None, s.split(",")):
        k, v = kv.split("=", 1)
        out[k] = v.lower() == "true" if v.lower() in ("true", "false") else (float(v) if "." in v else int(v))
    return out


def _entropy_bits(values: np.ndarray) -> np.ndarray:
    """Self-information ``-log2 p(v)`` of each value under the empirical distribution of ``values``."""
    _, inv, counts = np.unique(values, return_inverse=True, return_counts=True)
    return -np.log2(counts / counts.sum())[inv].reshape(values.shape)


def compressibility(train: np.ndarray, test: np.ndarray, target_mae: float) -> dict:
    """How compressible held-out chunks ``test`` ``(B, H, A)`` are, independent of any tokenizer.

    Measures (all errors are mean absolute error over all A dims, action units, like the tokenizer table):

    - ``constant_dims``: dims that never change (e.g. Fetch's gripper in Reach / Push demos);
    - ``zero_values`` / ``zero_chunks``: fraction of exact zeros, of all-zero chunks (the expert holding still);
    - ``jump_chunks``: fraction of chunks with a step-to-step change > 0.3 in some dim (phase switches);
    - ``jitter``: mean ``|a - median3(a)|`` over nonzero values with no change > 0.1 either side (contact /
      physics jitter: a median of 3 leaves monotone runs unchanged, so this is the isolated wiggle);
    - ``pca``: error of the best ``k``-dim linear code (PCA fitted on ``train``, unquantized) per ``k``;
    - ``dct``: error of keeping the first ``m`` DCT coefficients per dim (a low-pass reconstruction);
    - ``dpcm``: for a uniform quantizer step ``s``, its error and a bit estimate per nonzero chunk of a
      predictive coder (first value, then step-to-step deltas, each at its empirical entropy); the step
      ``dpcm_at_target`` is the largest tried whose error is <= ``target_mae``.
    """
    from scipy.fft import dct, idct

    x = test.astype(np.float64)
    B, _, A = x.shape  # noqa: N806 (axis letters)
    flat = x.reshape(-1, A)
    constant = [int(d) for d in range(A) if np.ptp(flat[:, d]) == 0]
    moving = [d for d in range(A) if d not in constant]
    xm = x[..., moving]
    diff = np.abs(np.diff(xm, axis=1))  # (B, H-1, A')
    med = np.median(np.stack([xm[:, :-2], xm[:, 1:-1], xm[:, 2:]]), axis=0)
    calm = (diff[:, :-1] < 0.1) & (diff[:, 1:] < 0.1) & (np.abs(xm[:, 1:-1]) > 0)
    nonzero_chunk = np.abs(x).max(axis=(1, 2)) > 0
    if not nonzero_chunk.any():  # all chunks zero (a tiny --quick run): report the bits over all of them
        nonzero_chunk[:] = True

    tr = train.reshape(len(train), -1).astype(np.float64)
    te = x.reshape(B, -1)
    mu = tr.mean(0)
    _, _, vh = np.linalg.svd(tr - mu, full_matrices=False)
    pca = {}
    for k in (4, 8, 16, 24, 32, 48):
        v = vh[: min(k, len(vh))]
        pca[k] = float(np.abs(np.clip((te - mu) @ v.T @ v + mu, -1, 1) - te).mean())
    coef = dct(x, axis=1, norm="ortho")
    dct_err = {}
    for m in (2, 4, 8, 12):
        c = coef.copy()
        c[:, m:] = 0
        dct_err[m] = float(np.abs(idct(c, axis=1, norm="ortho") - x).mean())
    dpcm = []
    for step in (0.01, 0.02, 0.03, 0.04, 0.05, 0.06, 0.08):
        q = np.round(xm / step).astype(np.int64)
        bits = np.concatenate([_entropy_bits(q[:, :1]), _entropy_bits(np.diff(q, axis=1))], axis=1).sum(
            (1, 2)
        )
        err = float(np.abs(q * step - xm).sum() / x.size)  # constant dims decode exactly
        dpcm.append({"step": step, "mae": err, "bits_nonzero_chunk_mean": float(bits[nonzero_chunk].mean()),
                     "bits_nonzero_chunk_p90": float(np.percentile(bits[nonzero_chunk], 90))})  # fmt: skip
    ok = [d for d in dpcm if d["mae"] <= target_mae]
    return {
        "constant_dims": constant,
        "zero_values": float((xm == 0).mean()),
        "zero_chunks": float(1 - nonzero_chunk.mean()),
        "jump_chunks": float((diff.max(axis=(1, 2)) > 0.3).mean()) if diff.size else 0.0,
        "jitter": float(np.abs(xm[:, 1:-1] - med)[calm].mean()) if calm.any() else 0.0,
        "pca": pca,
        "dct": dct_err,
        "dpcm": dpcm,
        "dpcm_at_target": ok[-1] if ok else None,
    }


def compressibility_lines(c: dict, target_mae: float, rvq_bits: float, dims: list[str]) -> list[str]:
    """Markdown bullets for :func:`compressibility`'s result."""
    const = ", ".join(dims[d] for d in c["constant_dims"]) or "none"
    at = c["dpcm_at_target"]
    return [
        f"- Constant dims (error 0 for every tokenizer, still counted in the 'all' mean): {const}. Exact zeros: "
        f"{c['zero_values']:.1%} of the other values; all-zero chunks (expert holding still): {c['zero_chunks']:.1%}; "
        f"chunks with a jump > 0.3 between steps: {c['jump_chunks']:.1%}.",
        f"- Physics jitter (mean |a - median3(a)| on nonzero values away from jumps): {c['jitter']:.2g}.",
        "- Unquantized PCA code of k dims (fitted on the training chunks), held-out mean abs error: "
        + ", ".join(f"k={k}: {v:.2g}" for k, v in c["pca"].items())
        + "; low-pass (first m of 16 DCT coefficients per dim): "
        + ", ".join(f"m={m}: {v:.2g}" for m, v in c["dct"].items())
        + ".",
        "- Predictive coder (uniform step s, first value then deltas at their empirical entropy), error and bits per "
        "nonzero chunk (mean / p90): "
        + "; ".join(
            f"s={d['step']}: {d['mae']:.2g}, {d['bits_nonzero_chunk_mean']:.0f} / {d['bits_nonzero_chunk_p90']:.0f}"
            for d in c["dpcm"]
        )
        + (
            f". At the uniform error ({target_mae:.3g}) it needs about {at['bits_nonzero_chunk_mean']:.0f} bits per "
            f"nonzero chunk on average ({at['bits_nonzero_chunk_p90']:.0f} at p90), against {rvq_bits:.0f} bits in "
            "a fixed-rate RVQ code (tokens x log2 codebook size); an estimate, not a bound."
            if at
            else "."
        ),
    ]


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--task", default="FetchPush-v4", choices=TASKS)
    p.add_argument("--episodes", type=int, default=200)
    p.add_argument("--holdout", type=int, default=40)
    p.add_argument("--chunk", type=int, default=16)
    p.add_argument("--root", default=None, help="dataset folder (recorded there if missing)")
    p.add_argument("--out", default="/tmp/lerobot_embodied_bench_tokenizers")
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--rvq", default="levels=16,latents=1,latent_dim=64,codebook_size=1024,steps=1000")
    p.add_argument("--write-results", action="store_true")
    args = p.parse_args(argv)

    import math

    import torch

    torch.set_num_threads(args.threads)
    from lerobot_policy_tok_vla.tokenizers import make_tokenizer
    from lerobot_policy_tok_vla.tokenizers.data import load_action_chunks
    from lerobot_policy_tok_vla.tokenizers.report import evaluate_tokenizer, write_report

    out = Path(args.out)
    repo_id = repo_id_for(args.task)
    root = Path(args.root) if args.root else out / f"{repo_id.split('/')[1]}_{args.episodes}"
    if not (root / "meta" / "info.json").is_file():
        t0 = time.time()
        record(root, args.episodes, args.task)
        print(f"recorded {args.episodes} {args.task} episodes in {time.time() - t0:.0f} s", file=sys.stderr)
    fit_eps = list(range(args.episodes - args.holdout))
    held = list(range(args.episodes - args.holdout, args.episodes))
    train = load_action_chunks(repo_id, str(root), chunk=args.chunk, episodes=fit_eps).chunks
    test = load_action_chunks(repo_id, str(root), chunk=args.chunk, episodes=held).chunks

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
        if name == "rvq":
            rvq_tok = tok
    write_report(results, out / "report", dataset={"repo_id": repo_id, "root": str(root), "task": args.task,
                                                   "chunk": args.chunk, "episodes": f"{held[0]}:{held[-1] + 1}"})  # fmt: skip
    by = {r["name"]: r for r in results}
    uni, rvq = by["uniform256"], by["rvq"]
    comp = compressibility(train, test, uni["mean_abs_error_all"])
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
    moving = [d for d in range(train.shape[2]) if d not in comp["constant_dims"]]

    def mae_moving(r: dict) -> float:
        return sum(r["mean_abs_error"][d] for d in moving) / len(moving)

    dims = ["dx", "dy", "dz", "grip"] if train.shape[2] == 4 else [f"a{d}" for d in range(train.shape[2])]
    cmd = "python bench/action_tokenizers.py " + " ".join(argv if argv is not None else sys.argv[1:])
    now = dt.datetime.now(dt.UTC).strftime("%Y-%m-%d %H:%M UTC")
    rvq_bits = rvq_tok.tokens_per_chunk * math.log2(rvq_tok.codebook_size)
    lines = [
        f"### {args.task}",
        "",
        f"Command: `{cmd.strip()}` ({args.threads} torch threads for throughput, 1 for fitting; CPU: {os.cpu_count()} visible cores, shared; {now}). "
        f"Dataset: {args.episodes} scripted {args.task} episodes (`record_demos`, seed 0), chunks of H={args.chunk} "
        f"(stride 1, never crossing episodes), A={train.shape[2]}; fitted on episodes 0..{fit_eps[-1]} "
        f"({len(train)} chunks), evaluated on held-out episodes {held[0]}..{held[-1]} ({len(test)} chunks). Errors in "
        "action units (Fetch actions in [-1, 1]); 'all' averages every dim, 'moving' leaves out the constant ones. "
        "Throughput: action values/s through encode then decode, batches of 1024 chunks, best of 5.",
        "",
        f"| tokenizer | tokens/chunk K | V | mean abs error ({' '.join(dims)}) | mean abs error (all) "
        "| mean abs error (moving) | max abs error (all) | encode+decode values/s | fit s |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in results:
        lines.append(
            f"| {r['name']} | {r['tokens_per_chunk']:.1f} | {r['vocab_size']} | "
            f"{' '.join(f'{v:.2g}' for v in r['mean_abs_error'])} | {r['mean_abs_error_all']:.4g} | "
            f"{mae_moving(r):.4g} | {r['max_abs_error_all']:.3g} | {r['encode_decode_values_per_s']:.3g} | "
            f"{fit_s[r['name']]:.1f} |"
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
        "",
        "How compressible the held-out chunks are (`compressibility()` in this script, no tokenizer involved):",
        "",
        *compressibility_lines(comp, uni["mean_abs_error_all"], rvq_bits, dims),
    ]
    body = "\n".join(lines) + "\n"
    print(body)
    (out / "report" / "compressibility.json").write_text(json.dumps(comp, indent=2) + "\n")
    if args.write_results:
        command = f"python bench/action_tokenizers.py --task {args.task} --write-results"
        write_results_block(f"tokenizers/{args.task}", command, body, path=RESULTS)
        print(f"wrote the tokenizers/{args.task} block of {RESULTS}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())

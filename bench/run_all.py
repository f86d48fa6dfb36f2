"""``make bench``: run every ``bench/*.py`` and write one table of ratios against references measured in the same run.

    python bench/run_all.py [--quick] [--threads 2] [--work DIR] [--only NAME,NAME] [--write-results]

Each script runs as its own process (``OMP_NUM_THREADS=--threads``, offline) with settings sized so that the whole
run fits in about 30 minutes on 2 CPU cores (``--quick``: a few minutes, plumbing only, numbers meaningless), writes
its numbers as JSON into ``--work``, and its output goes to ``--work/logs/<name>.log``. The table compares each
measurement with its reference from the same process: LeRobot's own ``diffusion`` and ``act``, LeRobot's
``lerobot-train`` data path, gymnasium-robotics' envs, 256-bin uniform binning, behaviour cloning. imitation's
DAgger cannot be installed beside lerobot 0.6.1: ``studies/dagger_imitation.py`` measures it in its own venv
(a study, not run here).

``--write-results`` puts the table, with machine, thread count, load and date, into ``bench/RESULTS.md`` between
the ``run_all`` markers (created under the title the first time); the hand-written history below stays as it is.
A script that fails or runs past its time limit is listed as such, and the run goes on.
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import math
import os
import platform
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import write_results_block  # the bench folder (not a package)

from lerobot_embodied.runenv import RUN_ENV

BENCH = Path(__file__).resolve().parent
RESULTS = BENCH / "RESULTS.md"
#: The generated block of RESULTS.md this script writes (``_common.write_results_block``), and the command in its marker.
BLOCK = "run_all"
COMMAND = "python bench/run_all.py --write-results"
IMITATION_NOTE = (
    "not in make bench: imitation 1.0.1 cannot be installed beside lerobot 0.6.1 (it needs gymnasium 0.29.1 and "
    "huggingface-hub < 1), so `python studies/dagger_imitation.py` runs it in its own venv on the same Fetch tasks "
    '(v2 there) and expert; its numbers are in the dagger section below ("vs imitation\'s DAgger")'
)
#: Scripts of bench/ run_all leaves out on purpose, with the reason (shown in the table's script list). (The
#: comparison with imitation's DAgger, which installs its own venv, is a study: studies/dagger_imitation.py.)
SEPARATE: dict[str, str] = {
    "tok_vla_multitask.py": (
        "not in make bench: one ~20 CPU-minute run (200 demos, 8000 training steps, four 100-episode evaluations); "
        "its rows are bench/tok_vla_multitask.json and docs/notes/tok_vla-state-ablation.md"
    ),
}


@dataclass
class Row:
    """One line of the table: a measurement of ours against its reference from the same run.

    ``ratio`` is oriented so that > 1 means ours is better (faster, fewer tokens, smaller error, higher success).
    """

    bench: str
    measure: str
    ours: str
    reference: str
    ratio: float | None
    note: str = ""


@dataclass
class Bench:
    """A bench script, its arguments (full and quick), a time limit, and how its JSON becomes rows."""

    name: str
    script: str
    args: Callable[[argparse.Namespace, Path], list[str]]
    rows: Callable[[Path], list[Row]]
    timeout_s: int
    summary: str = ""
    results: list[Row] = field(default_factory=list)


# --------------------------------------------------------------------------------------------------------------------
# The scripts: arguments (full / quick) and their JSON -> rows.


def _ratio(ours: float, ref: float) -> float | None:
    return ours / ref if ref and math.isfinite(ours) and math.isfinite(ref) else None


def _env_args(a, w):
    return ["--steps", "300", "--rounds", "1"] if a.quick else ["--steps", "2000", "--rounds", "3"]


def _env_rows(js: Path) -> list[Row]:
    doc = json.loads(js.read_text())
    return [
        Row(
            "env_throughput",
            f"env steps/s, {r['task']}",
            f"{r['suite_steps_per_s']:.0f}",
            f"{r['raw_steps_per_s']:.0f} ({r['baseline']})",
            _ratio(r["suite_steps_per_s"], r["raw_steps_per_s"]),
            "target >= 0.67 (raw/suite <= 1.5)",
        )
        for r in doc["rows"]
    ]


def _rh_args(a, w):
    common = ["--threads", str(a.threads), "--root", str(w / "rh_push"), "--act"]
    if a.quick:
        return [
            *common,
            "--episodes",
            "4",
            "--rh-steps",
            "2",
            "--small-steps",
            "1",
            "--latency-reps",
            "5",
            "--seam-train-steps",
            "0",
            "--skip-default",
        ]
    return [*common, "--episodes", "20"]


def _rh_rows(js: Path) -> list[Row]:
    doc = json.loads(js.read_text())
    train, lat = doc["train"], doc["latency"]
    rh = train["rh_diffusion (defaults)"]
    rows = []
    for label, r in train.items():
        if label.startswith("rh_diffusion"):
            continue
        for kind, what in (("e2e", "end to end"), ("model", "model only")):
            rows.append(
                Row(
                    "rh_diffusion",
                    f"train samples/s {what}, vs {label}",
                    f"{rh[kind]:.1f} ({rh['params'] / 1e6:.2f} M params)",
                    f"{r[kind]:.1f} ({r['params'] / 1e6:.2f} M params, batch {r['batch']})",
                    _ratio(rh[kind], r[kind]),
                )
            )
    rh_lat = lat.get("rh_diffusion (defaults)")
    for label, r in lat.items():
        if label.startswith("rh_diffusion") or rh_lat is None:
            continue
        rows.append(
            Row(
                "rh_diffusion",
                f"batch-1 chunk latency, vs {label}",
                f"{rh_lat['chunk_ms']:.2f} ms (Ta {rh_lat['n_action_steps']})",
                f"{r['chunk_ms']:.2f} ms (Ta {r['n_action_steps']})",
                _ratio(r["chunk_ms"], rh_lat["chunk_ms"]),
                "reference ms / ours ms",
            )
        )
        rows.append(
            Row(
                "rh_diffusion",
                f"amortized control rate, vs {label}",
                f"{rh_lat['rate_hz']:.0f} Hz",
                f"{r['rate_hz']:.0f} Hz",
                _ratio(rh_lat["rate_hz"], r["rate_hz"]),
            )
        )
    if rh_lat is not None:
        rows.append(
            Row(
                "rh_diffusion",
                "batch-1 chunk latency (absolute)",
                f"{rh_lat['chunk_ms']:.2f} ms",
                "-",
                None,
                f"target <= 10 ms at 2 threads ({doc['threads']} here)",
            )
        )
    return rows


def _success_args(a, w):
    common = ["--threads", str(a.threads)]
    if a.quick:
        return [*common, "--budget", "3", "--episodes", "4", "--eval-episodes", "4"]
    return [*common, "--budget", "90", "--episodes", "50", "--eval-episodes", "50"]


def _success_rows(js: Path) -> list[Row]:
    from lerobot_embodied_eval.intervals import proportion_ci

    doc = json.loads(js.read_text())
    pol = doc["policies"]
    rh = pol["rh_diffusion"]
    ref_name = next(k for k in pol if k != "rh_diffusion")
    ref = pol[ref_name]

    def fmt(r):
        ci = proportion_ci(r["successes"], r["trials"])
        floor = (f", floor {doc['floor']}/{r['trials']}, beyond {r['beyond_floor']}/{r['trials'] - doc['floor']}"
                 if "floor" in doc else "")  # fmt: skip
        return f"{r['successes']}/{r['trials']} [{ci.low:.2f}, {ci.high:.2f}]{floor}, {r['steps']} steps"

    return [
        Row(
            "rh_diffusion_success",
            f"FetchPush success after {doc['budget_s']:.0f} s of training, vs {ref_name}",
            fmt(rh),
            fmt(ref),
            _ratio(rh["successes"] / rh["trials"], ref["successes"] / ref["trials"]),
            f"paired by seed, McNemar exact p = {doc['mcnemar_p']:.3g}",
        )
    ]


def _learning_args(a, w):
    common = ["--threads", str(a.threads), "--work", str(w / "learning")]
    if a.quick:
        return [*common, "--quick"]
    return [*common, "--tasks", "FetchPush-v4", "--policies", "rh_diffusion", "mlp", "--budgets", "500", "1500",
            "--episodes", "50", "--eval-episodes", "30"]  # fmt: skip


def _learning_rows(js: Path) -> list[Row]:
    """Per task and policy, its largest budget against the rh_diffusion checkpoint closest in training seconds."""
    from lerobot_embodied_eval.intervals import proportion_ci

    doc = json.loads(js.read_text())

    def fmt(k, n, steps, secs):
        ci = proportion_ci(k, n)
        return f"{k}/{n} [{ci.low:.2f}, {ci.high:.2f}], {steps} steps, {secs:.0f} s"

    rows = []
    for r in doc["rows"]:
        if r["mcnemar_p"] is None or r["steps"] != max(doc["budgets"]):
            continue
        ref = next(x for x in doc["rows"] if x["task"] == r["task"] and x["policy"] == "rh_diffusion"
                   and x["steps"] == r["vs_steps"])  # fmt: skip
        rows.append(
            Row(
                "learning",
                f"{r['task']} success at equal training wall-clock, vs {r['policy']}",
                fmt(ref["successes"], ref["trials"], ref["steps"], ref["train_s"]),
                fmt(r["successes"], r["trials"], r["steps"], r["train_s"]),
                _ratio(ref["successes"] / ref["trials"], r["successes"] / r["trials"]),
                f"floor {r['floor']}/{r['trials']}; paired by seed, McNemar exact p = {r['mcnemar_p']:.3g}",
            )
        )
    return rows


def _data_args(a, w):
    common = ["--threads", str(a.threads)]
    return [*common, "--episodes", "4", "--steps", "2", "6"] if a.quick else [*common, "--episodes", "50"]


def _data_rows(js: Path) -> list[Row]:
    doc = json.loads(js.read_text())
    f, s = doc["fast_data"], doc["lerobot_train"]
    return [
        Row(
            "data",
            f"lerobot train samples/s, rh_diffusion batch {doc['batch']}",
            f"{f['samples_per_s']:.1f} (fast_data)",
            f"{s['samples_per_s']:.1f} (LeRobot lerobot-train)",
            doc["ratio"],
            "target >= 5x",
        )
    ]


def _tok_args(a, w):
    common = ["--threads", str(a.threads), "--out", str(w / "tokenizers")]
    if a.quick:
        return [
            *common,
            "--episodes",
            "12",
            "--holdout",
            "2",
            "--rvq",
            "levels=2,latents=2,latent_dim=8,codebook_size=64,steps=20",
        ]
    return [
        *common,
        "--episodes",
        "100",
        "--holdout",
        "20",
        "--rvq",
        "levels=16,latents=1,latent_dim=64,codebook_size=1024,steps=1000",
    ]


def _tok_rows(js: Path) -> list[Row]:
    toks = {t["name"]: t for t in json.loads(js.read_text())["tokenizers"]}
    uni = toks["uniform256"]
    rows = []
    for name in ("rvq", "fast", "quantile256"):
        t = toks.get(name)
        if t is None:
            continue
        rows.append(
            Row(
                "action_tokenizers",
                f"tokens per chunk, {name} vs 256-bin uniform",
                f"{t['tokens_per_chunk']:.1f}",
                f"{uni['tokens_per_chunk']:.1f}",
                _ratio(uni["tokens_per_chunk"], t["tokens_per_chunk"]),
                "reference / ours",
            )
        )
        rows.append(
            Row(
                "action_tokenizers",
                f"held-out mean abs error, {name} vs 256-bin uniform",
                f"{t['mean_abs_error_all']:.4g}",
                f"{uni['mean_abs_error_all']:.4g}",
                _ratio(uni["mean_abs_error_all"], t["mean_abs_error_all"]),
                "reference / ours",
            )
        )
        rows.append(
            Row(
                "action_tokenizers",
                f"encode+decode values/s, {name} vs 256-bin uniform",
                f"{t['encode_decode_values_per_s']:.3g}",
                f"{uni['encode_decode_values_per_s']:.3g}",
                _ratio(t["encode_decode_values_per_s"], uni["encode_decode_values_per_s"]),
            )
        )
    return rows


def _dagger_args(a, w):
    common = ["--threads", str(a.threads), "--out", str(w / "dagger"), "--task", "FetchPush-v4"]
    if a.quick:
        return [
            *common,
            "--rounds",
            "1",
            "--demo-episodes",
            "2",
            "--episodes-per-round",
            "2",
            "--steps",
            "5",
            "--eval-episodes",
            "2",
            "--n-envs",
            "2",
        ]
    return [
        *common,
        "--rounds",
        "2",
        "--demo-episodes",
        "10",
        "--episodes-per-round",
        "10",
        "--steps",
        "400",
        "--eval-episodes",
        "30",
    ]


def _dagger_rows(js: Path) -> list[Row]:
    doc = json.loads(js.read_text())
    d, b = doc["dagger"][-1], doc["bc"][-1]

    def fmt(r):
        return (
            f"{r['success_rate']:.2f} [{r['ci_low']:.2f}, {r['ci_high']:.2f}] of {r['eval_episodes']}, "
            f"{r['expert_labels_total']} labels"
        )

    overlap = d["ci_low"] <= b["ci_high"] and b["ci_low"] <= d["ci_high"]
    return [
        Row(
            "dagger",
            "FetchPush success at the same expert labels and steps, vs behaviour cloning",
            fmt(d),
            fmt(b),
            _ratio(d["success_rate"], b["success_rate"]),
            "intervals overlap: no difference shown" if overlap else "intervals disjoint",
        ),
        Row("dagger", "vs imitation's DAgger", "-", "-", None, IMITATION_NOTE),
    ]


def _tok_vla_args(a, w):
    threads = ",".join(str(n) for n in sorted({1, a.threads}))
    common = ["--work", str(w / "tok_vla"), "--threads", threads]
    if a.quick:
        return [*common, "--episodes", "2", "--train-steps", "3", "--reps", "3", "--rvq-steps", "20"]
    return common  # its defaults: 10 pixel episodes, 15 train steps, 20 latency reps (~3-6 min)


def _no_args(a, w):
    return []


def _startup_args(a, w):
    return ["--repeats", "1"] if a.quick else ["--repeats", "5"]


def _startup_rows(js: Path) -> list[Row]:
    rows = json.loads(js.read_text())["rows"]
    pairs = (("lerobot info", "import lerobot.policies, lerobot.envs.configs (LeRobot)", "target <= 3 s"),
             ("lerobot stats ci 42 50", "import scipy.stats (SciPy)", "target <= 1 s"))  # fmt: skip
    return [
        Row(
            "startup",
            f"start-up s, `{ours}`",
            f"{rows[ours]['median_s']:.2f}",
            f"{rows[ref]['median_s']:.2f} ({ref})",
            _ratio(rows[ref]["median_s"], rows[ours]["median_s"]),
            note,
        )
        for ours, ref, note in pairs
    ]


def _generic_rows(name: str) -> Callable[[Path], list[Row]]:
    """Rows from a script that writes ``{"rows": [{measure, ours, reference, ratio, note}]}`` (e.g. tok_vla)."""

    def rows(js: Path) -> list[Row]:
        doc = json.loads(js.read_text())
        return [
            Row(name, r["measure"], str(r["ours"]), str(r["reference"]), r.get("ratio"), r.get("note", ""))
            for r in doc.get("rows", [])
        ]

    return rows


def _scale_args(a, w):
    """bench/scale.py trains its own checkpoint (demos + 2000 steps) in ``w/scale``, then 3 evals per round."""
    common = ["--work", str(w / "scale")]
    return (
        [*common, "--episodes", "4", "--rounds", "1"]
        if a.quick
        else [*common, "--episodes", "40", "--rounds", "2"]
    )


BENCHES = [
    Bench("env_throughput", "env_throughput.py", _env_args, _env_rows, 600),
    Bench("rh_diffusion", "rh_diffusion.py", _rh_args, _rh_rows, 900),
    Bench("rh_diffusion_success", "rh_diffusion_success.py", _success_args, _success_rows, 1500),
    Bench("data", "data.py", _data_args, _data_rows, 900),
    Bench("learning", "learning.py", _learning_args, _learning_rows, 1500),
    Bench("action_tokenizers", "action_tokenizers.py", _tok_args, _tok_rows, 900),
    Bench("dagger", "dagger.py", _dagger_args, _dagger_rows, 1500),
    Bench("tok_vla", "tok_vla.py", _tok_vla_args, _generic_rows("tok_vla"), 900),
    Bench("startup", "startup.py", _startup_args, _startup_rows, 600),
    Bench("scale", "scale.py", _scale_args, _generic_rows("scale"), 1800),
]
#: Scripts with no entry above (e.g. a new bench/tok_vla.py) run with their own defaults; when a script accepts
#: ``--json PATH`` its ``{"rows": [{measure, ours, reference, ratio, note}]}`` goes into the table, otherwise only its
#: status does (give it an entry above for sized settings).
GENERIC_TIMEOUT_S = 900


def json_path(bench: Bench, work: Path) -> Path:
    """Where a script's JSON goes; tokenizers and dagger write their own report files there."""
    if bench.name == "action_tokenizers":
        return work / "tokenizers" / "report" / "report.json"
    if bench.name == "dagger":
        return work / "dagger" / "summary.json"
    return work / f"{bench.name}.json"


def benches() -> list[Bench]:
    """Every ``bench/*.py`` but this one: the known scripts, then any other one with generic settings."""
    known = {b.script for b in BENCHES} | {Path(__file__).name} | set(SEPARATE)
    extra = sorted(p for p in BENCH.glob("*.py") if p.name not in known and not p.name.startswith("_"))
    return BENCHES + [
        Bench(p.stem, p.name, _no_args, _generic_rows(p.stem), GENERIC_TIMEOUT_S) for p in extra
    ]


# --------------------------------------------------------------------------------------------------------------------
# Running and writing.


def run_bench(bench: Bench, args: argparse.Namespace, work: Path) -> Bench:
    """Run one script as its own process; fill ``bench.results`` and ``bench.summary``."""
    js = json_path(bench, work)
    argv = bench.args(args, work)
    js.unlink(missing_ok=True)  # never read a previous run's numbers
    # action_tokenizers and dagger write report.json / summary.json themselves.
    own_json = bench.name in ("action_tokenizers", "dagger")
    if not own_json and '"--json"' in (BENCH / bench.script).read_text():
        argv = [*argv, "--json", str(js)]
    cmd = [sys.executable, str(BENCH / bench.script), *argv]
    log = work / "logs" / f"{bench.name}.log"
    log.parent.mkdir(parents=True, exist_ok=True)
    env = {**os.environ, **RUN_ENV, "OMP_NUM_THREADS": str(args.threads)}  # the suite's block, always
    shown = "python bench/" + " ".join([bench.script, *argv]).replace(str(work), "$WORK")
    timeout = bench.timeout_s
    print(f"== {bench.name}: {shown}", flush=True)
    t0 = time.perf_counter()
    try:
        with open(log, "w") as f:
            rc = subprocess.run(cmd, stdout=f, stderr=subprocess.STDOUT, env=env, timeout=timeout).returncode
    except subprocess.TimeoutExpired:
        rc = None
    seconds = time.perf_counter() - t0
    status = "ok" if rc == 0 else (f"timed out after {timeout} s" if rc is None else f"failed (exit {rc})")
    bench.summary = f"`{shown}`: {status}, {seconds:.0f} s"
    if rc == 0 and not js.exists():
        status += " (it writes no JSON: no ratios)"
    elif rc == 0:
        try:
            bench.results = bench.rows(js)
        except (OSError, KeyError, ValueError, StopIteration) as e:
            bench.summary += f"; its JSON could not be read ({type(e).__name__}: {e})"
    if not bench.results:
        bench.results = [Row(bench.name, "-", "-", "-", None, f"{status}; log {log}")]
    print(f"-- {bench.name}: {status} in {seconds:.0f} s (log {log})", flush=True)
    return bench


def _machine() -> str:
    model = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return (
        f"{model}, {platform.machine()}, {os.cpu_count()} visible cores, Python {platform.python_version()}"
    )


def render(done: list[Bench], args: argparse.Namespace, wall: float, load: tuple[float, float]) -> str:
    """The generated Markdown block (``write_results_block`` puts it between the ``run_all`` markers)."""
    import torch

    now = dt.datetime.now(dt.UTC).strftime("%Y-%m-%d %H:%M UTC")
    cmd = "python bench/run_all.py " + " ".join(sys.argv[1:])
    lines = [
        "## All benchmarks, one run"
        + (" (--quick: plumbing check, numbers not meaningful)" if args.quick else ""),
        "",
        f"Command: `{cmd.strip()}`; {now}; {_machine()}; torch {torch.__version__}, {args.threads} torch "
        f"thread(s) per process (OMP_NUM_THREADS={args.threads}); 1-min load average {load[0]:.1f} at the start, "
        f"{load[1]:.1f} at the end (the 2 cores may be shared); {wall / 60:.1f} min in all.",
        "",
        "Ratio: ours over the reference measured in the same run, oriented so that > 1 means ours is better "
        "(faster, fewer tokens, smaller error, higher success).",
        "",
        "| bench | measure | ours | reference (same run) | ratio | note |",
        "|---|---|---|---|---|---|",
    ]
    for b in done:
        for r in b.results:
            ratio = f"{r.ratio:.2f}x" if r.ratio is not None else "-"
            lines.append(f"| {r.bench} | {r.measure} | {r.ours} | {r.reference} | {ratio} | {r.note} |")
    lines += ["", "Scripts (logs and JSON under the work folder):", ""]
    lines += [f"- {b.name}: {b.summary}" for b in done]
    lines += [f"- {Path(name).stem}: not run here, {why}" for name, why in SEPARATE.items()]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    """Run the benches, print the table, and with ``--write-results`` put it into ``bench/RESULTS.md``."""
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument(
        "--quick", action="store_true", help="tiny settings: checks the plumbing in a few minutes"
    )
    ap.add_argument("--threads", type=int, default=2, help="OMP_NUM_THREADS / torch threads of every script")
    ap.add_argument("--work", default="/tmp/lerobot_embodied_bench", help="logs, datasets and JSON")
    ap.add_argument("--only", default="", help="comma-separated bench names (default: all)")
    ap.add_argument("--write-results", action="store_true", help="write the section into bench/RESULTS.md")
    args = ap.parse_args(argv)
    if args.threads < 1:
        ap.error(f"--threads must be >= 1, got {args.threads}.")
    todo = benches()
    if args.only:
        names = [n.strip() for n in args.only.split(",") if n.strip()]
        unknown = sorted(set(names) - {b.name for b in todo})
        if unknown:
            ap.error(f"--only: unknown bench(es) {unknown}; choose from {[b.name for b in todo]}.")
        todo = [b for b in todo if b.name in names]
    work = Path(args.work)
    work.mkdir(parents=True, exist_ok=True)
    load0 = os.getloadavg()[0]
    t0 = time.perf_counter()
    done = [run_bench(b, args, work) for b in todo]
    section = render(done, args, time.perf_counter() - t0, (load0, os.getloadavg()[0]))
    (work / "section.md").write_text(section)
    print("\n" + section)
    if args.write_results:
        write_results_block(BLOCK, COMMAND, section, at_top=True, path=RESULTS)
        print(f"wrote the run_all section of {RESULTS}")
    return 0 if all(b.summary and ": ok," in b.summary for b in done) else 1


if __name__ == "__main__":
    sys.exit(main())

"""Read trial logs (LeRobot ``eval_info.json``, real-robot CSV, ``lerobot compare`` JSONL) and write reports.

Input formats (data contract):

* ``eval_info.json`` written by ``lerobot-eval``: ``per_task[i] = {"task_group", "task_id",
  "metrics": {"successes": [bool] * E, "sum_rewards": [float] * E, ...}}``. Episode ``j`` of every task ran
  with seed ``--seed + j``, so two files made with the same ``--seed`` are paired by episode index. The policy
  name is the file's parent folder unless given as ``NAME=PATH``.
* CSV with header ``policy,trial,success[,block][,task]``: one row per trial, ``success`` in {0, 1, true,
  false}. Rows of different policies that share a ``block`` (same initial state / seed) are paired.
* JSONL from ``lerobot compare``: one object per episode with ``policy``, ``seed``, ``success``
  (and ``return``, ``length``, ``arm``, ``task``); episodes sharing a seed are paired.

Outputs of :func:`write_report`: ``report.json``, ``report.md``, ``forest.png`` (per-arm intervals),
``difference.png`` (difference intervals) and, with a sequential test, ``sequential.png``.
"""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from itertools import combinations
from pathlib import Path

import numpy as np

from .bootstrap import stratified_bootstrap_ci
from .intervals import proportion_ci
from .multiple import benjamini_hochberg, holm
from .two_arm import PairedCounts, compare_independent, compare_paired

_TRUE = {"1", "true", "yes", "y", "success", "t"}
_FALSE = {"0", "false", "no", "n", "failure", "fail", "f"}


@dataclass
class Trials:
    """Outcomes of one policy on one task.

    Attributes:
        policy, task: names.
        success: (E,) 0/1 outcomes.
        keys: (E,) pairing keys (seed / block / episode index) or None when trials cannot be paired.
        returns: (E,) episode returns, or None.
        source: the file it came from.
    """

    policy: str
    task: str
    success: np.ndarray
    keys: list | None = None
    returns: np.ndarray | None = None
    source: str = ""

    @property
    def n(self) -> int:
        return int(self.success.size)

    @property
    def k(self) -> int:
        return int(self.success.sum())


def _parse_success(value: object, where: str) -> int:
    if isinstance(value, bool):
        return int(value)
    if isinstance(value, (int, float)) and value in (0, 1):
        return int(value)
    s = str(value).strip().lower()
    if s in _TRUE:
        return 1
    if s in _FALSE:
        return 0
    raise ValueError(f"{where}: `success` must be 0/1 or true/false. Got {value!r}.")


def load_eval_info(path: str | Path, policy: str | None = None) -> list[Trials]:
    """One :class:`Trials` per task of a ``lerobot-eval`` ``eval_info.json`` (keys = episode index)."""
    path = Path(path)
    with open(path) as f:
        info = json.load(f)
    if "per_task" not in info:
        raise ValueError(
            f"{path} has no `per_task` list: expected an eval_info.json written by lerobot-eval 0.6 "
            "(per_task[i].metrics.successes)."
        )
    name = policy or path.resolve().parent.name
    out = []
    for i, task in enumerate(info["per_task"]):
        metrics = task.get("metrics", {})
        if "successes" not in metrics:
            raise ValueError(f"{path}: per_task[{i}].metrics has no `successes` list.")
        succ = np.array(
            [_parse_success(s, f"{path} per_task[{i}]") for s in metrics["successes"]], dtype=np.int64
        )
        rets = metrics.get("sum_rewards")
        tname = f"{task.get('task_group', 'task')}_{task.get('task_id', i)}"
        out.append(
            Trials(
                policy=name,
                task=tname,
                success=succ,
                keys=list(range(succ.size)),
                returns=np.asarray(rets, dtype=float)
                if rets is not None and len(rets) == succ.size
                else None,
                source=str(path),
            )
        )
    return out


def load_csv(path: str | Path) -> list[Trials]:
    """Trials from a CSV ``policy,trial,success[,block][,task]`` (one :class:`Trials` per policy and task)."""
    path = Path(path)
    with open(path, newline="") as f:
        reader = csv.DictReader(f)
        cols = {c.strip().lower() for c in (reader.fieldnames or [])}
        missing = {"policy", "trial", "success"} - cols
        if missing:
            raise ValueError(
                f"{path}: CSV needs the columns policy,trial,success[,block]; missing {sorted(missing)} "
                f"(found {reader.fieldnames})."
            )
        groups: dict[tuple[str, str], dict[str, list]] = {}
        for line, row in enumerate(reader, start=2):
            row = {k.strip().lower(): (v or "").strip() for k, v in row.items() if k is not None}
            key = (row["policy"], row.get("task") or "default")
            g = groups.setdefault(key, {"success": [], "block": []})
            g["success"].append(_parse_success(row["success"], f"{path}:{line}"))
            g["block"].append(row.get("block") or None)
    out = []
    for (pol, task), g in groups.items():
        blocks = g["block"]
        keys = blocks if all(b is not None for b in blocks) else None
        out.append(Trials(pol, task, np.array(g["success"], dtype=np.int64), keys, None, str(path)))
    return out


def load_jsonl(path: str | Path) -> list[Trials]:
    """Trials from ``lerobot compare``'s ``episodes.jsonl`` (paired by seed)."""
    path = Path(path)
    groups: dict[tuple[str, str], dict[str, list]] = {}
    with open(path) as f:
        for line_no, line in enumerate(f, start=1):
            if not line.strip():
                continue
            rec = json.loads(line)
            key = (str(rec.get("policy", rec.get("arm"))), str(rec.get("task", "default")))
            g = groups.setdefault(key, {"success": [], "seed": [], "return": []})
            g["success"].append(_parse_success(rec["success"], f"{path}:{line_no}"))
            g["seed"].append(rec.get("seed"))
            g["return"].append(float(rec.get("return", math.nan)))
    return [
        Trials(pol, task, np.array(g["success"], dtype=np.int64), g["seed"], np.array(g["return"]), str(path))
        for (pol, task), g in groups.items()
    ]


def load_any(spec: str) -> list[Trials]:
    """Load ``PATH`` or ``NAME=PATH`` by extension: ``.json`` (eval_info), ``.csv``, ``.jsonl``."""
    name, _, p = spec.partition("=") if "=" in spec and not Path(spec).exists() else (None, "", spec)
    path = Path(p)
    if not path.exists():
        raise ValueError(f"No such file: {path}. Pass eval_info.json files, CSVs or episodes.jsonl.")
    suffix = path.suffix.lower()
    if suffix == ".json":
        return load_eval_info(path, policy=name or None)
    if suffix == ".csv":
        trials = load_csv(path)
    elif suffix == ".jsonl":
        trials = load_jsonl(path)
    else:
        raise ValueError(f"Unknown file type {path.suffix!r} for {path}: expected .json, .csv or .jsonl.")
    if name:
        for t in trials:
            t.policy = name if len({x.policy for x in trials}) == 1 else f"{name}:{t.policy}"
    return trials


def _pair(a: Trials, b: Trials) -> PairedCounts | None:
    """The paired table when both arms have unique, identical key sets; else None."""
    if a.keys is None or b.keys is None:
        return None
    if len(set(a.keys)) != len(a.keys) or len(set(b.keys)) != len(b.keys) or set(a.keys) != set(b.keys):
        return None
    bmap = dict(zip(b.keys, b.success.tolist()))
    return PairedCounts.from_outcomes(a.success, [bmap[k] for k in a.keys])


@dataclass
class Analysis:
    """Per-arm intervals and pairwise comparisons with Holm / BH adjustment (see :func:`analyze`)."""

    level: float
    method: str
    arms: list[dict] = field(default_factory=list)
    comparisons: list[dict] = field(default_factory=list)
    sources: list[str] = field(default_factory=list)
    sequential: dict | None = None
    notes: list[str] = field(default_factory=list)
    floors: dict[str, dict] = field(default_factory=dict)
    """task -> ``{"solved": f, "trials": N, "rate": f / N[, "beyond": {policy: successes on the other seeds}]}``:
    seeds that a do-nothing policy solves, where known."""

    def to_dict(self) -> dict:
        return {
            "level": self.level,
            "method": self.method,
            "sources": self.sources,
            "arms": self.arms,
            "comparisons": self.comparisons,
            "sequential": self.sequential,
            "notes": self.notes,
            "floors": self.floors,
        }


def analyze(
    trials: Sequence[Trials],
    *,
    level: float = 0.95,
    method: str = "wilson",
    paired: bool | None = None,
    seed: int | None = 0,
    rng: np.random.Generator | None = None,
) -> Analysis:
    """Intervals for every (policy, task) and every pairwise comparison within a task.

    Args:
        trials: loaded :class:`Trials` (any mix of sources); duplicates of (policy, task) are concatenated
            (their pairing keys are dropped).
        level, method: for every interval.
        paired: None pairs whenever keys match; False forces independent-arm analysis.
        seed, rng: randomness of the percentile bootstrap interval for the mean return (arms with returns);
            ``rng`` wins when given. The default seed 0 makes reports reproducible.

    The primary p-value is McNemar's exact test for paired arms and Boschloo's exact test otherwise; Holm and
    Benjamini-Hochberg adjust the primary p-values across all comparisons in the report.
    """
    merged: dict[tuple[str, str], Trials] = {}
    for t in trials:
        key = (t.policy, t.task)
        if key in merged:
            old = merged[key]
            merged[key] = Trials(
                t.policy, t.task, np.concatenate([old.success, t.success]), None, None, old.source
            )
        else:
            merged[key] = t
    an = Analysis(level=level, method=method, sources=sorted({t.source for t in trials}))
    rng = rng if rng is not None else np.random.default_rng(seed)
    for (pol, task), t in merged.items():
        if t.n == 0:
            an.notes.append(f"{pol} on {task}: no trials, skipped.")
            continue
        ci = proportion_ci(t.k, t.n, method=method, level=level)
        arm = {"policy": pol, "task": task, **ci.to_dict()}
        if t.returns is not None and t.returns.size >= 2 and np.isfinite(t.returns).all():
            boot = stratified_bootstrap_ci(t.returns, statistic="mean", level=level, rng=rng)
            arm.update(return_mean=boot.estimate, return_low=boot.low, return_high=boot.high)
        an.arms.append(arm)
    tasks = list(dict.fromkeys(task for _, task in merged))
    for task in tasks:
        arms = [t for (p, tk), t in merged.items() if tk == task and t.n > 0]
        for a, b in combinations(arms, 2):
            table = _pair(a, b) if paired is not False else None
            if table is not None:
                cmp = compare_paired(table, level=level, method=method).to_dict()
                primary = "mcnemar"
            else:
                cmp = compare_independent(a.k, a.n, b.k, b.n, level=level, method=method).to_dict()
                primary = "boschloo" if "p_boschloo" in cmp else "fisher"  # above the exact-test size cap
            cmp.pop("a")
            cmp.pop("b")
            an.comparisons.append(
                {"task": task, "policy_a": a.policy, "policy_b": b.policy, "primary_test": primary,
                 "p_primary": cmp[f"p_{primary}"], **cmp}
            )  # fmt: skip
    if an.comparisons:
        ps = [c["p_primary"] for c in an.comparisons]
        h_adj, h_rej = holm(ps, alpha=1.0 - level)
        b_adj, b_rej = benjamini_hochberg(ps, alpha=1.0 - level)
        for c, ha, hr, ba, br in zip(an.comparisons, h_adj, h_rej, b_adj, b_rej):
            c.update(p_holm=float(ha), reject_holm=bool(hr), p_bh=float(ba), reject_bh=bool(br))
    return an


def decide(comparison: dict, level: float, sequential: dict | None = None) -> dict:
    """Whether a comparison is significant, by the valid test for the design that ran.

    ``comparison``: one entry of :attr:`Analysis.comparisons`; ``sequential``: the sequential test's state
    (``Analysis.sequential["test"]``, with ``decision``) when the comparison ran as a group-sequential design.
    After early stopping only the sequential decision is valid (the fixed-n p-values ignore the optional
    stopping), so it decides; otherwise the Holm-adjusted primary p-value at ``1 - level`` does.

    Returns ``{"significant": bool, "better": policy name or None, "basis": "sequential" | "fixed_n", "p": float}``
    (``p`` is the Holm-adjusted fixed-n p-value, for reference under a sequential design).
    """
    a, b = comparison["policy_a"], comparison["policy_b"]
    p = float(comparison.get("p_holm", comparison["p_primary"]))
    if sequential is not None:
        decision = sequential.get("decision")
        better = {"a_better": a, "b_better": b}.get(decision)
        return {"significant": better is not None, "better": better, "basis": "sequential", "p": p}
    if p <= 1.0 - level:
        return {
            "significant": True,
            "better": a if comparison["difference"] > 0 else b,
            "basis": "fixed_n",
            "p": p,
        }
    return {"significant": False, "better": None, "basis": "fixed_n", "p": p}


def verdict(comparison: dict, level: float, sequential: dict | None = None) -> str:
    """One sentence: which arm is better, or that the data cannot tell, by :func:`decide`'s valid test.

    ``sequential``: the sequential test's state (``Analysis.sequential["test"]``) when the comparison ran
    sequentially; then its decision decides and the fixed-n p-value is quoted for reference only.
    """
    a, b = comparison["policy_a"], comparison["policy_b"]
    d, lo, hi = comparison["difference"], comparison["difference_low"], comparison["difference_high"]
    dec = decide(comparison, level, sequential)
    p = dec["p"]
    span = f"difference {d:+.3f} [{lo:+.3f}, {hi:+.3f}]"
    if dec["basis"] == "sequential":
        span += (
            f", sequential test: {sequential.get('decision')} after {sequential.get('n_pairs')} pairs "
            f"(fixed-n p={p:.4g} ({comparison['primary_test']}) ignores the early stopping, for reference only)"
        )
    else:
        span += f", p={p:.4g} ({comparison['primary_test']})"
    if dec["significant"]:
        better = dec["better"]
        worse = b if better == a else a
        return f"{better} is better than {worse}: {span}."
    return f"No significant difference between {a} and {b}: {span}."


def _md_table(header: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)


def write_report(
    analysis: Analysis, out_dir: str | Path, *, title: str = "Evaluation report"
) -> dict[str, str]:
    """Write ``report.json``, ``report.md`` and the PNG plots into ``out_dir``; return name -> path."""
    from .plots import forest_plot, sequential_plot

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths: dict[str, str] = {}
    lvl = f"{analysis.level:.0%}"
    if analysis.arms:
        labels = [f"{a['policy']} / {a['task']}" for a in analysis.arms]
        paths["forest"] = forest_plot(
            labels, [a["estimate"] for a in analysis.arms], [a["low"] for a in analysis.arms],
            [a["high"] for a in analysis.arms], out / "forest.png",
            title=f"Success rate, {lvl} {analysis.method} intervals",
            floors=[analysis.floors.get(a["task"], {}).get("rate") for a in analysis.arms],
        )  # fmt: skip
    if analysis.comparisons:
        cs = analysis.comparisons
        paths["difference"] = forest_plot(
            [f"{c['policy_a']} - {c['policy_b']} / {c['task']}" for c in cs], [c["difference"] for c in cs],
            [c["difference_low"] for c in cs], [c["difference_high"] for c in cs], out / "difference.png",
            title=f"Difference in success rate, {lvl} intervals", xlabel="p_a - p_b", reference=0.0,
        )  # fmt: skip
    if analysis.sequential is not None:
        paths["sequential"] = sequential_plot(
            analysis.sequential["test"], analysis.sequential["design"], out / "sequential.png"
        )
    md = [f"# {title}", ""]
    if analysis.sources:
        md += ["Sources: " + ", ".join(f"`{s}`" for s in analysis.sources), ""]
    md += [f"## Success rates ({lvl} {analysis.method} intervals)", ""]
    md.append(
        _md_table(
            ["policy", "task", "successes / trials", "rate", "interval", "mean return [bootstrap]"],
            [[a["policy"], a["task"], f"{a['successes']} / {a['trials']}", f"{a['estimate']:.3f}",
              f"[{a['low']:.3f}, {a['high']:.3f}]",
              f"{a['return_mean']:.2f} [{a['return_low']:.2f}, {a['return_high']:.2f}]" if "return_mean" in a else "-"]
             for a in analysis.arms],
        )
    )  # fmt: skip
    for task, fl in analysis.floors.items():
        beyond = ", ".join(
            f"{pol} {k}/{fl['trials'] - fl['solved']}" for pol, k in fl.get("beyond", {}).items()
        )
        md += ["", f"Do-nothing floor ({task}): {fl['solved']} / {fl['trials']} of these seeds start solved, so a "
               f"policy that never moves scores {fl['rate']:.3f}." + (f" Successes beyond it: {beyond}." if beyond else "")]  # fmt: skip
    if analysis.comparisons:
        md += ["", "## Comparisons", ""]
        md.append(
            _md_table(
                ["task", "A - B", "design", "difference", "interval", "test", "p", "p (Holm)", "p (BH)"],
                [[c["task"], f"{c['policy_a']} - {c['policy_b']}", c["design"], f"{c['difference']:+.3f}",
                  f"[{c['difference_low']:+.3f}, {c['difference_high']:+.3f}]", c["primary_test"],
                  f"{c['p_primary']:.4g}", f"{c['p_holm']:.4g}", f"{c['p_bh']:.4g}"] for c in analysis.comparisons],
            )
        )  # fmt: skip
        seq_test = analysis.sequential["test"] if analysis.sequential is not None else None
        md += ["", "### Verdicts", ""] + [
            f"- {verdict(c, analysis.level, seq_test if len(analysis.comparisons) == 1 else None)}"
            for c in analysis.comparisons
        ]
        md += ["", "All p-values of each comparison:", ""]
        for c in analysis.comparisons:
            ps = ", ".join(
                f"{k[2:]}={v:.4g}" for k, v in c.items() if k.startswith("p_") and k != "p_primary"
            )
            md.append(f"- {c['policy_a']} vs {c['policy_b']} ({c['task']}): {ps}")
    if analysis.sequential is not None:
        s = analysis.sequential
        t, d = s["test"], s["design"]
        md += [
            "", "## Sequential test", "",
            f"Decision: **{t['decision']}** after {t['n_pairs']} pairs ({t['discordant']} discordant, "
            f"S = {t['s']:+d}). Design: at most {d['max_discordant']} discordant pairs, two-sided alpha "
            f"{d['alpha']:g} ({d['spending']} spending, exact level {d['exact_type1']:.4f}), power "
            f"{d['achieved_power']:.2f} against P(A wins | discordant) = {d['theta1']:.3f}.",
        ]  # fmt: skip
    for key, p in paths.items():
        md += ["", f"![{key}]({Path(p).name})"]
    if analysis.notes:
        md += ["", "## Notes", ""] + [f"- {n}" for n in analysis.notes]
    (out / "report.md").write_text("\n".join(md) + "\n")
    with open(out / "report.json", "w") as f:
        json.dump(analysis.to_dict(), f, indent=2)
    paths["markdown"] = str(out / "report.md")
    paths["json"] = str(out / "report.json")
    return paths

"""Reading the steps' results (compare's report, lerobot-eval's eval_info, the floor) and writing ``report.md``."""

from __future__ import annotations

import json
import os
import time
from dataclasses import asdict
from pathlib import Path

from lerobot_embodied_eval.intervals import wilson_bounds

from lerobot_embodied.durable import atomic_write_text

from .config import DemoConfig
from .steps import Step, step_env


def eval_successes(eval_info: Path) -> list[bool]:
    """Per-episode successes of a lerobot-eval ``eval_info.json`` (the first task)."""
    info = json.loads(eval_info.read_text())
    return [bool(s) for s in info["per_task"][0]["metrics"]["successes"]]


#: The demo's stated equivalence margin: DAgger and BC count as equivalent only when TOST (two one-sided tests at
#: 5%, the 90% Newcombe paired interval inside +-margin) shows the success-rate difference within 0.10.
EQUIVALENCE_MARGIN = 0.10


def unresolved_text(summary: dict) -> str:
    """What a comparison without a significant difference shows: equivalence (TOST within the margin), or that the
    difference is not resolved at this budget, with its interval (never "no difference": nothing showed that)."""
    eq = summary.get("equivalence")
    lo, hi = summary["difference_low"], summary["difference_high"]
    if eq and eq["equivalent"]:
        return (
            f"Equivalent within +-{eq['margin']:.2f} (TOST: 90% interval [{eq['low']:+.2f}, {eq['high']:+.2f}] inside "
            "the margin)"
        )
    tost = (
        f"; equivalence within +-{eq['margin']:.2f} not shown either (TOST 90% interval [{eq['low']:+.2f}, "
        f"{eq['high']:+.2f}])"
        if eq
        else ""
    )
    return f"Not resolved at this budget (difference [{lo:+.2f}, {hi:+.2f}]{tost})"


def compare_summary(report_json: Path, names: dict[str, str]) -> dict:
    """The arms, the paired comparison and the sequential decision of ``lerobot compare``'s ``report.json``.

    ``names`` maps the policy paths the comparison used to short names (``bc``, ``dagger``).
    """
    from lerobot_embodied_eval import report as report_mod

    rep = json.loads(report_json.read_text())
    arms = {names.get(a["policy"], a["policy"]): a for a in rep["arms"]}
    cmp = rep["comparisons"][0]
    out = {
        "arms": {
            k: {
                "successes": a["successes"],
                "trials": a["trials"],
                "estimate": a["estimate"],
                "low": a["low"],
                "high": a["high"],
            }
            for k, a in arms.items()
        },
        "policy_a": names.get(cmp["policy_a"], cmp["policy_a"]),
        "policy_b": names.get(cmp["policy_b"], cmp["policy_b"]),
        "difference": cmp["difference"],
        "difference_low": cmp["difference_low"],
        "difference_high": cmp["difference_high"],
        "primary_test": cmp["primary_test"],
        "level": rep["level"],
        "sequential": None,
    }
    counts = cmp.get("paired_counts")
    out["equivalence"] = None
    if counts:  # TOST: is the difference shown to lie within +-EQUIVALENCE_MARGIN?
        from lerobot_embodied_eval.replicates import tost_paired_counts
        from lerobot_embodied_eval.two_arm import PairedCounts

        table = PairedCounts(**{k: int(counts[k]) for k in ("both", "a_only", "b_only", "neither")})
        out["equivalence"] = tost_paired_counts(
            table, margin=EQUIVALENCE_MARGIN, alpha=1 - rep["level"]
        ).to_dict()
    seq = rep.get("sequential")
    # The valid test for the design that ran: the sequential decision after early stopping, else fixed-n Holm.
    dec = report_mod.decide(cmp, rep["level"], seq.get("test", {}) if seq else None)
    out["p"] = dec["p"]
    out["significant"] = dec["significant"]
    out["better"] = names.get(dec["better"], dec["better"]) if dec["better"] is not None else None
    out["basis"] = dec["basis"]
    if seq:
        test = seq.get("test", {})
        out["sequential"] = {
            "decision": test.get("decision"),
            "n_pairs": test.get("n_pairs"),
            "s": test.get("s"),
            "discordant": test.get("discordant"),
        }
    return out


def better_arm(summary: dict) -> str:
    """The arm with the higher success estimate in the comparison (DAgger on a tie: it saw the learner's states)."""
    arms = summary["arms"]
    return "bc" if arms["bc"]["estimate"] > arms["dagger"]["estimate"] else "dagger"


def floor_seeds(task: str, seeds: list[int]) -> list[int]:
    """The seeds of ``seeds`` a policy that never moves solves on Fetch ``task``: the suite's do-nothing floor.

    The same floor ``lerobot eval`` and ``lerobot compare`` state (:func:`lerobot_env_embodied.do_nothing_floor`:
    zero actions for the whole episode, success at any step as lerobot-eval counts it), so the demo's report and
    the comparison's report beside it read every success rate against the same seeds.
    """
    from lerobot_env_embodied import FetchEnv, do_nothing_floor

    solved = do_nothing_floor(FetchEnv(task=task), seeds)
    return [s for s, ok in zip(seeds, solved) if ok]


def successes_beyond(episodes_jsonl: Path, solved: list[int]) -> dict[str, int]:
    """Per arm (``a``, ``b``), successes of ``lerobot compare`` on seeds that did not start solved."""
    floor = set(solved)
    out = {"a": 0, "b": 0}
    for line in episodes_jsonl.read_text().splitlines():
        if line.strip():
            rec = json.loads(line)
            if rec["success"] and int(rec["seed"]) not in floor:
                out[rec["arm"]] += 1
    return out


def verdict_lines(
    cfg: DemoConfig,
    summary: dict,
    best: str,
    hub_eval: tuple[int, int],
    labels: dict[str, int],
    floor: dict | None = None,
) -> list[str]:
    """The three-line verdict: the two arms, what the tests say, and the reloaded policy.

    ``labels`` holds the expert labels each arm trained on (``{"bc": frames, "dagger": expert_labels_total}``);
    ``floor`` (optional) ``{"solved": n seeds that start solved, "beyond": {"dagger": k, "bc": k}}``.
    """
    label = {"bc": "BC", "dagger": "DAgger"}
    arms = summary["arms"]

    def arm(name: str) -> str:
        a = arms[name]
        return f"{label[name]} {a['successes']}/{a['trials']} = {a['estimate']:.2f} [{a['low']:.2f}, {a['high']:.2f}]"

    budget = (
        f"{labels['bc']} expert labels each"
        if labels["bc"] == labels["dagger"]
        else (f"{labels['dagger']} (DAgger) / {labels['bc']} (BC) expert labels")
    )
    line1 = f"{cfg.task}, rh_diffusion, {budget}: {arm('dagger')} vs {arm('bc')} (95% Wilson, paired seeds)"
    if floor is not None:
        n = arms["bc"]["trials"]
        beyond = floor["beyond"]
        line1 += (
            f"; {floor['solved']}/{n} seeds start solved (not moving scores {floor['solved'] / n:.2f}), successes "
            f"beyond them: DAgger {beyond['dagger']}, BC {beyond['bc']}"
        )
    line1 += "."
    d = summary["difference"]
    dname = f"{label[summary['policy_a']]} - {label[summary['policy_b']]}"
    stats = (
        f"{dname} = {d:+.2f} [{summary['difference_low']:+.2f}, {summary['difference_high']:+.2f}], "
        f"exact {summary['primary_test']} p = {summary['p']:.3g}"
    )
    if summary.get("basis") == "sequential":  # the sequential decision decides; fixed-n p for reference
        stats += " (fixed-n, ignores the early stopping: reference only)"
    seq = summary["sequential"]
    seq_txt = ""
    if seq:
        decision = {
            "a_better": f"{label[summary['policy_a']]} better",
            "b_better": f"{label[summary['policy_b']]} better",
            "futility": "stopped for futility",
            "no_difference": "stopped at its budget without a rejection",
            "continue": "undecided",
        }.get(seq["decision"], str(seq["decision"]))
        seq_txt = (
            f"; sequential test: {decision} after {seq['n_pairs']} pairs ({seq['discordant']} discordant)"
        )
    if summary["significant"]:
        winner = label[summary.get("better") or (summary["policy_a"] if d > 0 else summary["policy_b"])]
        line2 = f"{winner} is significantly better: {stats}{seq_txt}."
    else:
        line2 = f"{unresolved_text(summary)}: {stats}{seq_txt}."
    k, n = hub_eval
    lo, hi = wilson_bounds(k, n)
    a, b = arms["dagger"]["estimate"], arms["bc"]["estimate"]
    why = (
        "significantly better"
        if summary["significant"]
        else "higher point estimate, not significant"
        if a != b
        else "equal point estimates: DAgger kept"
    )
    line3 = (
        f"Pushed {label[best]} ({why}) as {cfg.hub_id}; reloaded by id in a fresh process: "
        f"{k}/{n} = {k / n:.2f} [{lo:.2f}, {hi:.2f}] on held-out seeds"
    )
    if floor is not None and "hub_eval" in floor:
        hf = floor["hub_eval"]
        line3 += f" ({hf['solved']} of them start solved; successes beyond them: {hf['beyond']})"
    line3 += "."
    return [line1, line2, line3]


def newcomer_paragraph(cfg: DemoConfig, summary: dict, best: str, hub_eval: tuple[int, int],
                       floor: dict | None) -> str:  # fmt: skip
    """One paragraph a newcomer reads in 30 seconds: what ran, what each policy did, what the valid test says."""
    label = {"bc": "behaviour cloning (BC)", "dagger": "DAgger"}
    arms = summary["arms"]
    n = arms["bc"]["trials"]
    solved = (
        f", {floor['solved']} of which start solved (a policy that never moves scores {floor['solved']}/{n})"
        if floor
        else ""
    )
    if summary["significant"]:
        winner = summary.get("better") or (
            summary["policy_a"] if summary["difference"] > 0 else summary["policy_b"]
        )
        test = (
            f"the valid test ({summary.get('basis') or 'fixed-n'}) finds {label[winner]} significantly better"
        )
    else:
        eq = summary.get("equivalence")
        test = f"the valid test ({summary.get('basis') or 'fixed-n'}) " + (
            f"finds them equivalent within +-{eq['margin']:.2f} (TOST)"
            if eq and eq["equivalent"]
            else f"does not resolve a difference at this budget (DAgger - BC in [{summary['difference_low']:+.2f}, "
            f"{summary['difference_high']:+.2f}])"
        )
    k, m = hub_eval
    return (
        f"The suite's scripted expert demonstrated {cfg.task}; rh_diffusion trained on {cfg.bc_episodes} of its "
        f"demonstrations (BC) succeeded on {arms['bc']['successes']}/{n} comparison seeds{solved}. DAgger, given "
        f"the same number of expert labels, succeeded on {arms['dagger']['successes']}/{n}: {test}. The better "
        f"one ({label[best]}) went to your local Hub cache as `{cfg.hub_id}`, and reloaded by that id in a fresh "
        f"process it solved {k}/{m} seeds no step had seen; `lerobot hub rm {cfg.hub_id}` removes it."
    )


def expert_labels(bc_data: Path, dagger_dir: Path) -> dict[str, int]:
    """Expert labels each arm trained on: BC's dataset frames and DAgger's ``expert_labels_total`` at the end."""
    from lerobot_embodied.dagger.runfile import read_rounds

    frames = json.loads((bc_data / "meta" / "info.json").read_text())["total_frames"]
    return {"bc": int(frames), "dagger": int(read_rounds(dagger_dir)[-1]["expert_labels_total"])}


def learning_curve(out: Path, dagger_dir: Path, bc: dict, bc_labels: int) -> Path:
    """``out/learning_curve.png``: DAgger's per-round success against expert labels, BC at its budget beside it."""
    from lerobot_embodied.dagger.plots import plot_learning_curve
    from lerobot_embodied.dagger.runfile import read_rounds

    records = read_rounds(dagger_dir)
    last = records[-1]
    floor = last["floor"] / last["eval_episodes"] if last.get("floor") is not None else None
    baseline = [
        {
            "round": 0,
            "expert_labels_total": bc_labels,
            "success_rate": bc["estimate"],
            "ci_low": bc["low"],
            "ci_high": bc["high"],
        }
    ]
    path = out / "learning_curve.png"
    plot_learning_curve(
        records,
        path,
        title="DAgger vs BC: success against expert labels (95% Wilson)",
        baseline=baseline,
        baseline_label="behaviour cloning (comparison seeds)",
        floor=floor,
    )
    return path


def write_report(
    out: Path,
    cfg: DemoConfig,
    steps: list[Step],
    summary: dict,
    best: str,
    hub_eval: tuple[int, int],
    labels: dict[str, int],
    verdict: list[str],
    wall: float,
    load: dict[str, float],
    plots: dict[str, Path],
) -> Path:
    """``out/report.md``: the verdict, the numbers, the plots and every command with its wall time."""
    from lerobot_embodied.dagger.runfile import read_rounds

    def rel(p: Path | str) -> str:
        return os.path.relpath(p, out)

    floor = summary.get("floor")
    lines = [
        "# lerobot demo",
        "",
        newcomer_paragraph(cfg, summary, best, hub_eval, floor),
        "",
        "## Verdict",
        "",
    ]
    lines += [f"- {v}" for v in verdict]
    lines += [
        "",
        f"Total wall time {wall / 60:.1f} min ({wall:.0f} s) on {os.cpu_count()} visible cores, "
        f"OMP_NUM_THREADS={step_env()['OMP_NUM_THREADS']}, 1-min load average {load['mean']:.1f} on average "
        f"(max {load['max']:.1f}) while it ran: with a load above the core count the steps share the CPU with "
        f"other work; {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}.",
        "",
    ]
    lines += [
        "## Settings",
        "",
        "```json",
        json.dumps(asdict(cfg), indent=1),
        "```",
        "",
        f"Expert labels: BC {labels['bc']}, DAgger {labels['dagger']} ({cfg.bc_episodes} episodes each); "
        f"{cfg.bc_steps} training steps each (batch "
        f"{cfg.batch_size}): BC on {cfg.bc_episodes} expert demonstrations from scratch; DAgger on {cfg.demos} "
        f"demonstrations then {cfg.rounds} round(s) of {cfg.episodes_per_round} expert-labelled mixture "
        f"episodes, {cfg.steps_per_round} warm-started steps per round.",
        "",
    ]
    lines += [
        "## DAgger rounds (learner alone, its own evaluation seeds)",
        "",
        "| round | beta | expert labels | success [95% Wilson] | episodes |",
        "|---|---|---|---|---|",
    ]
    for r in read_rounds(out / "dagger"):
        lines.append(
            f"| {r['round']} | {r['beta']:.2f} | {r['expert_labels_total']} | {r['success_rate']:.2f} "
            f"[{r['ci_low']:.2f}, {r['ci_high']:.2f}] | {r['eval_episodes']} |"
        )
    lines += [
        "",
        f"![learning curve]({rel(plots['learning_curve'])})",
        "",
        "## Comparison (`lerobot compare`, paired seeds, randomized order)",
        "",
        "| policy | successes | rate [95% Wilson] |",
        "|---|---|---|",
    ]
    for name, a in summary["arms"].items():
        lines.append(
            f"| {name} | {a['successes']}/{a['trials']} | {a['estimate']:.2f} [{a['low']:.2f}, "
            f"{a['high']:.2f}] |"
        )
    lines += [
        "",
        f"Full statistics: [{rel(out / 'compare' / 'report.md')}]({rel(out / 'compare' / 'report.md')}).",
        "",
        *(
            [
                f"{summary['floor']['solved']} of the {summary['floor']['n_seeds']} comparison seeds start solved (the "
                "block already within the goal threshold), so a policy that never moves scores "
                f"{summary['floor']['solved']}/{summary['floor']['n_seeds']}. Successes on the other seeds: DAgger "
                f"{summary['floor']['beyond']['dagger']}, BC {summary['floor']['beyond']['bc']}."
            ]
            if summary.get("floor")
            else []
        ),
        "",
        f"![forest plot]({rel(plots['forest'])})",
        "",
    ]
    k, n = hub_eval
    lo, hi = wilson_bounds(k, n)
    lines += [
        "## The pushed policy",
        "",
        f"`{cfg.hub_id}` ({best}) from the local Hub cache, evaluated by `lerobot eval` in a fresh process: "
        f"{k}/{n} = {k / n:.2f} [{lo:.2f}, {hi:.2f}]"
        + (
            f" ({summary['floor']['hub_eval']['solved']} of its seeds start solved; successes beyond them: "
            f"{summary['floor']['hub_eval']['beyond']})"
            if "hub_eval" in summary.get("floor", {})
            else ""
        )
        + ". Rerun recording of one episode: "
        f"`{rel(out / 'rollout.rrd')}` (`rerun {out / 'rollout.rrd'}`, or in a browser: "
        f"`lerobot view rrd={out / 'rollout.rrd'} web=true`): the camera, and per action dimension the executed "
        "action, the expert's label and the planned chunks ahead of it.",
        "",
    ]
    lines += ["## Commands (each run as its own process)", "",
              "| step | starts at s | wall s | CPU s | 1-min load mean (max) | command |", "|---|---|---|---|---|---|"]  # fmt: skip
    for s in steps:
        ld = f"{s.load['mean']:.1f} ({s.load['max']:.1f})" if s.load else "-"
        lines.append(
            f"| {s.name} | {s.started:.0f} | {s.seconds:.1f} | {s.cpu_seconds:.0f} | {ld} | `{s.command}` |"
        )
    cpu = sum(s.cpu_seconds for s in steps)
    both = [s for s in steps if s.name in ("train BC", "DAgger")]
    if len(both) == 2:
        span = max(s.started + s.seconds for s in both) - min(s.started for s in both)
        lines += ["", f"BC's training and DAgger ran at the same time (one torch thread each): "
                  f"{sum(s.cpu_seconds for s in both):.0f} CPU-s in {span:.0f} s of wall time = "
                  f"{sum(s.cpu_seconds for s in both) / max(span, 1e-9):.2f} cores busy; the whole demo "
                  f"{cpu:.0f} CPU-s in {wall:.0f} s = {cpu / max(wall, 1e-9):.2f} cores."]  # fmt: skip
    lines += ["", "Logs: `logs/`."]
    path = out / "report.md"
    atomic_write_text(path, "\n".join(lines) + "\n")
    return path

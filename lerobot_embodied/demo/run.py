"""``lerobot demo``: the main job end to end on the embedded default task, as the commands a user would type.

Usage::

    lerobot demo [out=demo_out] [seed=0] [tiny=true] [overwrite=true] [hub_id=demo/fetch_push_rh_diffusion]
                 [demos=10] [rounds=2] [episodes_per_round=15] [steps_per_round=700] [trials=80]
                 [eval_episodes=50] [dagger_eval_episodes=20] [task=FetchPush-v4]

Steps 1-6 each run, as a subprocess, the ``lerobot`` command a user would type (``report.md`` lists them):

1. ``lerobot record-demos``: the scripted expert's FetchPush demonstrations for behaviour cloning (as many episodes
   as DAgger's final aggregate holds, so both arms spend the same number of expert labels);
2. ``lerobot train policy=rh_diffusion``: behaviour cloning, ``(rounds + 1) * steps_per_round`` steps;
3. ``lerobot dagger``: ``demos`` expert demonstrations, then ``rounds`` mixture rounds of ``episodes_per_round``
   episodes labelled by the expert, ``steps_per_round`` warm-started steps each (the same total steps as BC);
4. ``lerobot compare``: the two on the same seeds in a randomized interleaved order, exact McNemar test, Wilson
   intervals and the sequential test (it may stop early);
5. ``lerobot push``: the better one (by the comparison's point estimate; the verdict says whether that is
   significant) to the Hub-style local cache as ``hub_id``;
6. ``lerobot eval policy.path=<hub_id> ... rerun=...``: loaded back by its id in a fresh process, evaluated on seeds
   neither training nor the comparison used, and one of its episodes written as a Rerun recording;
7. ``out/report.md`` (and ``out/demo.json``): the commands with their wall times, the DAgger learning curve against
   expert labels (BC at its label budget beside it), the forest plot of the comparison's intervals, and the
   three-line verdict, which also states the floor: how many evaluation seeds start solved (a policy that never
   moves succeeds on exactly those) and how many successes each arm has beyond them.

``tiny=true`` shrinks every setting for a smoke test (about a minute of compute after the imports); explicit options
win over it. Exit status: 0 done, 2 a usage error, 1 a step that failed (its log is in ``out/logs``).
"""

from __future__ import annotations

import json
import os
import shlex
import shutil
import subprocess
import sys
import threading
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

from lerobot_embodied.args import CliError, given_keys, parse_config
from lerobot_embodied.durable import mark_run, safe_remove_output

#: The embedded default task every step runs on.
DEFAULT_TASK = "FetchPush-v4"

#: Settings of ``tiny=true`` (explicit options override them).
TINY = {
    "demos": 2,
    "rounds": 1,
    "episodes_per_round": 2,
    "steps_per_round": 20,
    "trials": 4,
    "eval_episodes": 4,
    "dagger_eval_episodes": 2,
}


@dataclass(kw_only=True)
class DemoConfig:
    """Options of ``lerobot demo`` (``key=value``)."""

    # Output folder (must be empty or absent unless overwrite=true).
    out: str = "demo_out"
    # Seed of every step: demos, training, DAgger, comparison order.
    seed: int = 0
    # Shrink every setting to a smoke test (explicit options win).
    tiny: bool = False
    # Delete an existing, non-empty `out` first (only one an earlier `lerobot demo` wrote: it carries a marker).
    overwrite: bool = False
    # The Fetch task.
    task: str = DEFAULT_TASK
    # DAgger's round-0 expert demonstrations.
    demos: int = 10
    # DAgger mixture rounds after round 0.
    rounds: int = 2
    # Episodes rolled out (and expert-labelled) per DAgger round.
    episodes_per_round: int = 15
    # Training steps per DAgger round (BC trains (rounds + 1) * this from scratch).
    steps_per_round: int = 700
    # Paired comparison blocks (each: one episode per policy on the same seed).
    trials: int = 80
    # Episodes of the fresh-process evaluation of the pushed policy.
    eval_episodes: int = 50
    # Episodes of DAgger's per-round evaluation (the learning curve).
    dagger_eval_episodes: int = 20
    # Where the better policy goes in the local Hub cache ($HF_HOME/hub).
    hub_id: str = "demo/fetch_push_rh_diffusion"
    # Training batch size (both arms).
    batch_size: int = 64

    @property
    def bc_episodes(self) -> int:
        """BC's demonstrations: as many episodes as DAgger's aggregate holds (equal expert labels)."""
        return self.demos + self.rounds * self.episodes_per_round

    @property
    def bc_steps(self) -> int:
        """BC's training steps: DAgger's total over its rounds."""
        return (self.rounds + 1) * self.steps_per_round


def parse_demo_args(tokens: list[str]) -> DemoConfig:
    """``key=value`` tokens -> :class:`DemoConfig`; raises :class:`CliError` naming the bad token and the fix.

    ``tiny=true`` starts from :data:`TINY`'s settings; options given explicitly override them.
    """
    cfg = parse_config(DemoConfig, tokens, command="demo")
    if cfg.tiny:
        explicit = {key: getattr(cfg, key) for key in given_keys(tokens)}
        cfg = DemoConfig(**{**TINY, **explicit})
    _validate(cfg)
    return cfg


def _validate(cfg: DemoConfig) -> None:
    from lerobot_embodied.hub import validate_repo_id

    minimum = {
        "demos": 1,
        "rounds": 1,
        "episodes_per_round": 1,
        "steps_per_round": 1,
        "trials": 1,
        "eval_episodes": 1,
        "dagger_eval_episodes": 1,
        "batch_size": 1,
        "seed": 0,
    }
    for name, low in minimum.items():
        if getattr(cfg, name) < low:
            raise CliError(f"{name} must be >= {low}, got {getattr(cfg, name)}.")
    validate_repo_id(cfg.hub_id)  # HubError (a CliError) names the bad id and an example
    # The fetch config's own check names the valid tasks; importing just the env package keeps this process light
    # (register_plugins would import every policy plugin, transformers included).
    from lerobot_env_embodied import FetchEnv

    try:
        FetchEnv(task=cfg.task)
    except ValueError as e:
        raise CliError(f"task={cfg.task!r}: {e}") from None


# --------------------------------------------------------------------------------------------------------------------
# Running the steps.


@dataclass
class Step:
    """One command of the demo: what ran, for how long, with which exit status, and where its log is."""

    name: str
    argv: list[str]
    log: str
    seconds: float = 0.0
    returncode: int | None = None
    outputs: dict[str, str] = field(default_factory=dict)

    @property
    def command(self) -> str:
        """The command line as a user types it (``lerobot ...``)."""
        return shlex.join(["lerobot", *self.argv])


class StepFailedError(RuntimeError):
    """A step's command exited non-zero; the message names the step and its log."""


def _lerobot_executable() -> list[str]:
    """The ``lerobot`` command of this interpreter's environment (falls back to ``python -m``)."""
    exe = Path(sys.executable).with_name("lerobot")
    if exe.exists():
        return [str(exe)]
    found = shutil.which("lerobot")
    return [found] if found else [sys.executable, "-m", "lerobot_embodied.cli"]


def _child_env() -> dict[str, str]:
    """The environment of every step: :data:`lerobot_embodied.runenv.RUN_ENV` unless the caller set otherwise."""
    from lerobot_embodied.runenv import child_env

    return child_env(PYTHONUNBUFFERED="1")


def _watch_lines(path: Path, total: int, desc: str, stop: threading.Event) -> None:
    """A progress bar over the lines of a growing JSONL file (for steps that print none of their own)."""
    from tqdm import tqdm

    def count() -> int:
        if not path.exists():
            return 0
        with path.open() as f:
            return sum(1 for _ in f)

    with tqdm(total=total, desc=desc, unit="ep", mininterval=1.0) as bar:
        while not stop.wait(1.0):
            bar.update(max(0, count() - bar.n))
        bar.update(max(0, count() - bar.n))


class LoadSampler:
    """Samples the 1-min load average every ``every`` seconds in a thread (the demo shares the CPU with others)."""

    def __init__(self, every: float = 5.0):
        self.samples = [os.getloadavg()[0]]
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, args=(every,), daemon=True)
        self._thread.start()

    def _run(self, every: float) -> None:
        while not self._stop.wait(every):
            self.samples.append(os.getloadavg()[0])

    def stop(self) -> dict[str, float]:
        """Stop sampling; returns ``{"mean", "max", "end"}`` of the 1-min load average."""
        self._stop.set()
        self._thread.join()
        self.samples.append(os.getloadavg()[0])
        return {
            "mean": sum(self.samples) / len(self.samples),
            "max": max(self.samples),
            "end": self.samples[-1],
        }


def run_step(
    step: Step, *, index: int, total: int, t0: float, watch: tuple[Path, int, str] | None = None
) -> Step:
    """Run ``lerobot *step.argv`` in a fresh process, echoing its output (and progress bars) and logging it."""
    elapsed = time.perf_counter() - t0
    print(f"\n== [{index}/{total}] {step.name}  (t+{elapsed:.0f}s)\n$ {step.command}", flush=True)
    Path(step.log).parent.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    stop = threading.Event()
    watcher = None
    if watch is not None:
        watcher = threading.Thread(target=_watch_lines, args=(*watch, stop), daemon=True)
        watcher.start()
    with open(step.log, "wb") as log:
        proc = subprocess.Popen(
            [*_lerobot_executable(), *step.argv],
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            env=_child_env(),
        )
        assert proc.stdout is not None
        while chunk := proc.stdout.read1(4096):
            log.write(chunk)
            if watch is None:  # a watched step's own output would tear the bar: it goes to the log only
                sys.stdout.buffer.write(chunk)
                sys.stdout.buffer.flush()
        step.returncode = proc.wait()
    stop.set()
    if watcher is not None:
        watcher.join()
        tail = Path(step.log).read_text(errors="replace").splitlines()[-8:]
        print(
            "\n".join(line for line in tail if "\r" not in line and "%|" not in line and line.strip()),
            flush=True,
        )
    step.seconds = time.perf_counter() - start
    print(f"-- {step.name}: exit {step.returncode} in {step.seconds:.1f}s (log {step.log})", flush=True)
    if step.returncode != 0:
        raise StepFailedError(f"step {step.name!r} failed with exit {step.returncode}; see {step.log}.")
    return step


# --------------------------------------------------------------------------------------------------------------------
# Reading results.


def _wilson(k: int, n: int) -> tuple[float, float]:
    from lerobot_embodied_eval.intervals import proportion_ci

    ci = proportion_ci(k, n, method="wilson")
    return ci.low, ci.high


def eval_successes(eval_info: Path) -> list[bool]:
    """Per-episode successes of a lerobot-eval ``eval_info.json`` (the first task)."""
    info = json.loads(eval_info.read_text())
    return [bool(s) for s in info["per_task"][0]["metrics"]["successes"]]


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


def solved_at_reset(task: str, seeds: list[int]) -> list[int]:
    """The seeds whose FetchPush-style episode starts solved (object within the goal threshold).

    A policy that never moves the object succeeds exactly on these, so they are the floor any success rate must be
    read against. Checked with one zero action after ``reset(seed)`` (the object does not move without contact).
    """
    import gymnasium as gym
    import numpy as np
    from lerobot_env_embodied import FetchEnv

    cfg = FetchEnv(task=task)
    env = gym.make(cfg.gym_id, disable_env_checker=True, **cfg.gym_kwargs)
    solved = []
    try:
        zero = np.zeros(env.action_space.shape, dtype=np.float32)  # (A,)
        for seed in seeds:
            env.reset(seed=seed)
            info = env.step(zero)[4]
            if info.get("is_success"):
                solved.append(seed)
    finally:
        env.close()
    return solved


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
            "no_difference": "no difference",
            "continue": "undecided",
        }.get(seq["decision"], str(seq["decision"]))
        seq_txt = (
            f"; sequential test: {decision} after {seq['n_pairs']} pairs ({seq['discordant']} discordant)"
        )
    if summary["significant"]:
        winner = label[summary.get("better") or (summary["policy_a"] if d > 0 else summary["policy_b"])]
        line2 = f"{winner} is significantly better: {stats}{seq_txt}."
    else:
        line2 = f"No significant difference at the 5% level: {stats}{seq_txt}."
    k, n = hub_eval
    lo, hi = _wilson(k, n)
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
        test = f"the valid test ({summary.get('basis') or 'fixed-n'}) finds no significant difference"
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
    from lerobot_embodied.dagger.loop import read_rounds

    frames = json.loads((bc_data / "meta" / "info.json").read_text())["total_frames"]
    return {"bc": int(frames), "dagger": int(read_rounds(dagger_dir)[-1]["expert_labels_total"])}


# --------------------------------------------------------------------------------------------------------------------
# The report.


def learning_curve(out: Path, dagger_dir: Path, bc: dict, bc_labels: int) -> Path:
    """``out/learning_curve.png``: DAgger's per-round success against expert labels, BC at its budget beside it."""
    from lerobot_embodied.dagger.loop import read_rounds
    from lerobot_embodied.dagger.plots import plot_learning_curve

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
    from lerobot_embodied.dagger.loop import read_rounds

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
        f"OMP_NUM_THREADS={_child_env()['OMP_NUM_THREADS']}, 1-min load average {load['mean']:.1f} on average "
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
    lo, hi = _wilson(k, n)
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
    lines += ["## Commands (each run as its own process)", "", "| step | wall s | command |", "|---|---|---|"]
    for s in steps:
        lines.append(f"| {s.name} | {s.seconds:.1f} | `{s.command}` |")
    lines += ["", "Logs: `logs/`."]
    path = out / "report.md"
    path.write_text("\n".join(lines) + "\n")
    return path


# --------------------------------------------------------------------------------------------------------------------
# The demo.


def run_demo(cfg: DemoConfig, *, t0: float | None = None) -> dict:
    """Run every step of the demo (see the module docstring); returns the ``out/demo.json`` summary."""
    out = Path(cfg.out)
    if out.exists() and any(out.iterdir()):
        if not cfg.overwrite:
            raise CliError(
                f"{out} exists and is not empty; pass overwrite=true to replace it or out=NEW_DIR."
            )
        safe_remove_output(out, "run")  # only a folder an earlier `lerobot demo` marked as its own
    mark_run(out, "demo")
    # Wall time counts from here (main: from the command's start).
    t0 = time.perf_counter() if t0 is None else t0
    sampler = LoadSampler()
    task, seed = cfg.task, cfg.seed
    bc_data, bc_dir, dagger_dir = out / "data" / "bc_demos", out / "bc", out / "dagger"
    bc_model = bc_dir / "checkpoints" / "last" / "pretrained_model"
    dagger_model = dagger_dir / "checkpoints" / f"round_{cfg.rounds}" / "pretrained_model"
    logs = out / "logs"
    eval_seed = (
        100_000 + seed
    )  # disjoint from demos (seed + j), DAgger (seed + 1e5 i + j, eval 1e6 + seed), compare

    def step(name: str, *argv: str) -> Step:
        return Step(name=name, argv=list(argv), log=str(logs / f"{name.replace(' ', '_')}.log"))

    plan = [
        step(
            "record demos",
            "record-demos",
            "env=fetch",
            f"env.task={task}",
            f"episodes={cfg.bc_episodes}",
            "repo_id=local/demo_bc",
            f"root={bc_data}",
            f"seed={seed}",
        ),
        step(
            "train BC",
            "train",
            "policy=rh_diffusion",
            "dataset.repo_id=local/demo_bc",
            f"dataset.root={bc_data}",
            f"steps={cfg.bc_steps}",
            f"batch_size={cfg.batch_size}",
            "num_workers=0",
            f"log_freq={max(1, cfg.bc_steps // 5)}",
            f"save_freq={cfg.bc_steps}",
            f"seed={seed}",
            "policy.device=cpu",
            f"output_dir={bc_dir}",
        ),
        step(
            "DAgger",
            "dagger",
            "env=fetch",
            f"env.task={task}",
            "policy.learner.type=rh_diffusion",
            f"rounds={cfg.rounds}",
            f"demo_episodes={cfg.demos}",
            f"episodes_per_round={cfg.episodes_per_round}",
            "beta=exp:0.5",
            f"steps_per_round={cfg.steps_per_round}",
            # Warm-started, so DAgger's final learner has trained as many steps as BC within the demo's time budget
            # (`lerobot dagger` itself retrains from scratch by default; see bench/RESULTS.md, dagger).
            "warm_start=true",
            f"batch_size={cfg.batch_size}",
            f"eval_episodes={cfg.dagger_eval_episodes}",
            f"n_envs={min(10, cfg.dagger_eval_episodes)}",
            "repo_id=local/demo_dagger",
            f"out={dagger_dir}",
            f"seed={seed}",
        ),
        step(
            "compare",
            "compare",
            f"policy_a={dagger_model}",
            f"policy_b={bc_model}",
            "name_a=dagger",
            "name_b=bc",
            "env=fetch",
            f"env.task={task}",
            f"trials={cfg.trials}",
            "sequential=true",
            f"seed={1000 + seed}",
            f"out={out / 'compare'}",
            "device=cpu",
        ),
    ]
    total = len(plan) + 2
    steps: list[Step] = []
    for i, s in enumerate(plan, 1):
        watch = (
            (out / "compare" / "episodes.jsonl", 2 * cfg.trials, "compare episodes")
            if s.name == "compare"
            else None
        )
        steps.append(run_step(s, index=i, total=total, t0=t0, watch=watch))

    # lerobot compare names its arms name_a / name_b in the report (full paths in episodes.jsonl).
    names = {"dagger": "dagger", "bc": "bc", str(dagger_model): "dagger", str(bc_model): "bc"}
    summary = compare_summary(out / "compare" / "report.json", names)
    best = better_arm(summary)
    best_model = dagger_model if best == "dagger" else bc_model
    episodes = out / "compare" / "episodes.jsonl"
    compare_seeds = sorted(
        {int(json.loads(x)["seed"]) for x in episodes.read_text().splitlines() if x.strip()}
    )
    solved = solved_at_reset(task, compare_seeds)
    beyond = successes_beyond(episodes, solved)
    floor = {
        "solved": len(solved),
        "n_seeds": len(compare_seeds),
        "seeds": solved,
        "beyond": {"dagger": beyond["a"], "bc": beyond["b"]},
    }
    summary["floor"] = floor
    steps.append(
        run_step(
            step("push", "push", str(best_model), cfg.hub_id, "--message", f"lerobot demo: {best} on {task}"),
            index=len(steps) + 1,
            total=total,
            t0=t0,
        )
    )
    steps.append(
        run_step(
            step(
                "eval from hub",
                "eval",
                f"policy.path={cfg.hub_id}",
                "env=fetch",
                f"env.task={task}",
                f"eval.n_episodes={cfg.eval_episodes}",
                f"eval.batch_size={min(10, cfg.eval_episodes)}",
                f"seed={eval_seed}",
                f"output_dir={out / 'hub_eval'}",
                "policy.device=cpu",
                f"rerun={out / 'rollout.rrd'}",
                f"rerun.seed={eval_seed}",
            ),
            index=len(steps) + 1,
            total=total,
            t0=t0,
        )
    )
    successes = eval_successes(out / "hub_eval" / "eval_info.json")
    hub_eval = (sum(successes), len(successes))
    # lerobot-eval resets episode j with seed + j (batches of eval.batch_size consecutive seeds).
    hub_solved = set(solved_at_reset(task, [eval_seed + j for j in range(len(successes))]))
    floor["hub_eval"] = {
        "solved": len(hub_solved),
        "beyond": sum(ok for j, ok in enumerate(successes) if eval_seed + j not in hub_solved),
    }

    labels = expert_labels(bc_data, dagger_dir)
    plots = {
        "learning_curve": learning_curve(out, dagger_dir, summary["arms"]["bc"], labels["bc"]),
        "forest": out / "compare" / "forest.png",
    }
    verdict = verdict_lines(cfg, summary, best, hub_eval, labels, floor)
    wall = time.perf_counter() - t0
    load = sampler.stop()
    report = write_report(out, cfg, steps, summary, best, hub_eval, labels, verdict, wall, load, plots)
    result = {
        "config": asdict(cfg),
        "wall_seconds": wall,
        "load_average": load,
        "steps": [{"name": s.name, "command": s.command, "seconds": s.seconds, "log": s.log} for s in steps],
        "compare": summary,
        "best": best,
        "hub_id": cfg.hub_id,
        "hub_eval": {"successes": hub_eval[0], "episodes": hub_eval[1]},
        "expert_labels": labels,
        "solved_at_reset": floor,
        "verdict": verdict,
        "paths": {
            "report": str(report),
            "dataset_bc": str(bc_data),
            "bc_model": str(bc_model),
            "dagger": str(dagger_dir),
            "dagger_model": str(dagger_model),
            "compare": str(out / "compare"),
            "hub_eval": str(out / "hub_eval"),
            "rerun": str(out / "rollout.rrd"),
            "learning_curve": str(plots["learning_curve"]),
            "forest": str(plots["forest"]),
        },
    }
    (out / "demo.json").write_text(json.dumps(result, indent=2))
    return result


def main(tokens: list[str]) -> int:
    """Entry point of ``lerobot demo``; returns the exit status (0 done, 1 a failed step, 2 a usage error)."""
    if any(t in ("-h", "--help") for t in tokens):
        print(__doc__)
        return 0
    t0 = time.perf_counter()
    cfg = parse_demo_args(list(tokens))  # CliError -> exit 2 through the front door
    try:
        res = run_demo(cfg, t0=t0)
    except StepFailedError as e:
        print(f"lerobot demo: {e}", file=sys.stderr)
        return 1
    p = res["paths"]
    load = res["load_average"]
    print(
        f"\n== done in {res['wall_seconds'] / 60:.1f} min (1-min load average {load['mean']:.1f}, max {load['max']:.1f})"
    )
    print(f"report        {p['report']}")
    print(f"BC dataset    {p['dataset_bc']}")
    print(f"BC policy     {p['bc_model']}")
    print(f"DAgger run    {p['dagger']} (rounds.json, dataset/, checkpoints/)")
    print(f"comparison    {p['compare']} (report.md, episodes.jsonl, forest.png)")
    print(
        f"Hub cache     {res['hub_id']} (lerobot hub ls {res['hub_id']}; lerobot hub rm {res['hub_id']} removes it)"
    )
    print(f"fresh eval    {p['hub_eval']}/eval_info.json (videos/ holds MP4s of its first episodes)")
    print(
        f"Rerun         {p['rerun']} (rerun {p['rerun']}; in a browser: lerobot view rrd={p['rerun']} web=true)"
    )
    print(f"plots         {p['learning_curve']}, {p['forest']}")
    print("\n".join(["", "verdict:", *res["verdict"]]))
    return 0

"""``lerobot compare``: a blocked, paired, seeded A/B evaluation of two LeRobot policies on a registered env.

    lerobot compare policy_a=PATH_OR_ID policy_b=PATH_OR_ID env=fetch env.task=FetchPush-v4 trials=100
                    [sequential=true] [out=DIR] [seed=1000] [device=cpu] [level=0.95] [alpha=0.05] [power=0.8]
                    [max_discordant=N] [fail_if_worse=true | --fail-if-worse] [name_a=NAME] [name_b=NAME]
                    [backend=serial|ray workers=N ray_address=HOST:PORT] [env.<field>=VALUE ...]

Protocol:

* Block ``i`` (``i = 0..trials-1``) uses env seed ``seed + i`` for **both** policies (the same initial state), so
  outcomes are paired; within each block the order of the two arms is drawn at random (``numpy`` generator
  seeded with ``seed``), so drifts in time (thermal, wear, other load) cannot favour one arm.
  ``lerobot.utils.random_utils.set_seed(seed + i)`` runs before each episode, so a stochastic policy's own
  sampling is reproducible too.
* Each finished episode is appended to ``out/episodes.jsonl`` at once (``{"block", "seed", "arm", "policy",
  "task", "success", "return", "length", "actions_sha1", "order"}``) and flushed; a rerun with the same ``out`` skips the episodes already
  there (resume) after checking ``out/compare_config.json`` describes the same comparison.
* ``backend=ray workers=N`` runs the episodes on Ray workers (:mod:`lerobot_embodied.rollouts.ray_backend`); each
  episode's record is the one the serial run writes (the same seed and ``set_seed``), they arrive in completion
  order, and this process stays the only writer of ``episodes.jsonl``.
* ``sequential=true`` feeds each completed pair to :class:`~lerobot_embodied_eval.sequential.SequentialTest`
  (at most ``max_discordant`` discordant pairs, default ``trials``) in block order, on the completed prefix of
  the blocks (with Ray a block that finished early waits for those before it), and stops as soon as it decides.
* Reports and plots name the arms ``name_a``/``name_b`` when given, else by the checkpoint's policy type and
  path (:func:`arm_label`).
* The report (``report.md``, ``report.json``, ``forest.png``, ``difference.png``, ``sequential.png``) analyses the
  complete pairs; the exit code is 1 with ``fail_if_worse`` when policy_a is significantly worse than policy_b.

Policies load with LeRobot's own ``PreTrainedConfig.from_pretrained`` + ``make_policy`` +
``make_pre_post_processors`` from a ``pretrained_model`` directory written by ``lerobot-train`` or a Hub id;
the env from its registered ``EnvConfig`` type (installed plugins are imported first). lerobot and torch are
imported only inside :func:`compare_main`.
"""

from __future__ import annotations

import json
import math
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from lerobot_embodied_eval import report as report_mod
from lerobot_embodied_eval.identity import describe_differences, differing_keys
from lerobot_embodied_eval.sequential import A_BETTER, B_BETTER, SequentialDesign, SequentialTest

ARMS = ("a", "b")
_TRUE = {"1", "true", "yes", "on"}
_FALSE = {"0", "false", "no", "off"}


class CompareError(ValueError):
    """A ``lerobot compare`` argument or state problem; the message says what to do."""


@dataclass
class CompareArgs:
    """Parsed ``key=value`` options of ``lerobot compare`` (see the module docstring)."""

    policy_a: str
    policy_b: str
    env: str
    env_kwargs: dict
    trials: int = 100
    sequential: bool = False
    out: str | None = None
    seed: int = 1000
    device: str | None = None
    level: float = 0.95
    alpha: float = 0.05
    power: float = 0.8
    max_discordant: int | None = None
    fail_if_worse: bool = False
    name_a: str | None = None
    name_b: str | None = None

    def identity(self) -> dict:
        """What must match for a resume: the arms, env, seeds and trial budget."""
        return {
            "policy_a": self.policy_a,
            "policy_b": self.policy_b,
            "env": self.env,
            "env_kwargs": self.env_kwargs,
            "seed": self.seed,
            "trials": self.trials,
        }


def _literal(value: str):
    v = value.strip()
    if v.lower() in ("true", "false"):
        return v.lower() == "true"
    if v.lower() in ("none", "null"):
        return None
    try:
        return json.loads(v)
    except json.JSONDecodeError:
        return v


def _bool(key: str, value: str) -> bool:
    v = value.strip().lower()
    if v in _TRUE:
        return True
    if v in _FALSE:
        return False
    raise CompareError(f"`{key}` must be true or false. Got {value!r}.")


def parse_args(argv: list[str]) -> CompareArgs:
    """Parse the raw ``key=value`` tokens (plus ``--fail-if-worse``) into :class:`CompareArgs`."""
    opts: dict[str, str] = {}
    env_kwargs: dict = {}
    fail = False
    for tok in argv:
        if tok in ("--fail-if-worse", "--fail_if_worse"):
            fail = True
            continue
        if tok in ("-h", "--help"):
            raise CompareError(__doc__.split("Protocol:")[0].strip())
        key, eq, value = tok.partition("=")
        key = key.lstrip("-")
        if not eq or not key:
            raise CompareError(
                f"Expected key=value, got {tok!r}. Example: lerobot compare policy_a=DIR policy_b=DIR env=fetch "
                "env.task=FetchPush-v4 trials=100"
            )
        if key.startswith("env."):
            node = env_kwargs
            parts = key.split(".")[1:]
            for p in parts[:-1]:
                node = node.setdefault(p, {})
            node[parts[-1]] = _literal(value)
        else:
            opts[key] = value
    known = {"policy_a", "policy_b", "env", "trials", "sequential", "out", "seed", "device", "level", "alpha",
             "power", "max_discordant", "fail_if_worse", "name_a", "name_b"}  # fmt: skip
    unknown = sorted(set(opts) - known)
    if unknown:
        raise CompareError(f"Unknown option(s) {unknown}. Valid: {sorted(known)} and env.<field>=VALUE.")
    for req in ("policy_a", "policy_b", "env"):
        if not opts.get(req):
            raise CompareError(
                f"Missing `{req}=...`. Example: policy_a=outputs/a/checkpoints/last/pretrained_model"
            )

    def num(key, cast, default):
        if key not in opts:
            return default
        try:
            return cast(opts[key])
        except ValueError:
            raise CompareError(f"`{key}` must be a {cast.__name__}. Got {opts[key]!r}.") from None

    args = CompareArgs(
        policy_a=opts["policy_a"],
        policy_b=opts["policy_b"],
        env=opts["env"],
        env_kwargs=env_kwargs,
        trials=num("trials", int, 100),
        sequential=_bool("sequential", opts["sequential"]) if "sequential" in opts else False,
        out=opts.get("out"),
        seed=num("seed", int, 1000),
        device=opts.get("device"),
        name_a=opts.get("name_a") or None,
        name_b=opts.get("name_b") or None,
        level=num("level", float, 0.95),
        alpha=num("alpha", float, 0.05),
        power=num("power", float, 0.8),
        max_discordant=num("max_discordant", int, None),
        fail_if_worse=fail
        or (_bool("fail_if_worse", opts["fail_if_worse"]) if "fail_if_worse" in opts else False),
    )
    if args.trials < 1:
        raise CompareError(f"`trials` must be >= 1 (episodes per policy). Got {args.trials}.")
    if args.seed < 0:
        raise CompareError(
            f"`seed` must be >= 0 (the first env seed; block i runs seed + i). Got {args.seed}."
        )
    if args.sequential and (args.max_discordant or 0) > SEQUENTIAL_MAX_LOOKS:
        raise CompareError(
            f"`max_discordant` must be <= {SEQUENTIAL_MAX_LOOKS} with sequential=true (the design's cost grows as "
            f"its square). Got {args.max_discordant}."
        )
    for key in ("level", "alpha", "power"):
        if not 0 < getattr(args, key) < 1:
            raise CompareError(f"`{key}` must be in (0, 1). Got {getattr(args, key)}.")
    if args.max_discordant is not None and args.max_discordant < 1:
        raise CompareError(f"`max_discordant` must be >= 1. Got {args.max_discordant}.")
    return args


def schedule(trials: int, seed: int) -> list[tuple[int, int, str]]:
    """Blocked, randomized interleaving: ``[(block, env_seed, arm), ...]``, both arms once per block.

    Data contract: returns ``2 * trials`` entries; block ``i`` uses env seed ``seed + i``; the arm order within
    each block comes from ``numpy.random.default_rng(seed)`` (deterministic per seed).
    """
    rng = np.random.default_rng(seed)
    out = []
    for i in range(trials):
        first = ARMS[int(rng.integers(2))]
        second = "b" if first == "a" else "a"
        out += [(i, seed + i, first), (i, seed + i, second)]
    return out


def read_episodes(path: Path) -> list[dict]:
    """Records already in ``episodes.jsonl``; a truncated last line (interrupted write) is dropped."""
    if not path.exists():
        return []
    records = []
    with open(path) as f:
        for line in f:
            line = line.strip()
            if not line:
                continue
            try:
                records.append(json.loads(line))
            except json.JSONDecodeError:
                break
    return records


def _complete_pairs(records: list[dict]) -> dict[int, dict[str, dict]]:
    blocks: dict[int, dict[str, dict]] = {}
    for r in records:
        blocks.setdefault(int(r["block"]), {})[r["arm"]] = r
    return {b: arms for b, arms in sorted(blocks.items()) if set(arms) == set(ARMS)}


#: Most looks (M, discordant pairs) of a sequential design: building one solves its boundaries by bisection at a cost
#: that grows as M^2 (M = 1000: about 10 s on one core). ``trials`` above it, with no ``max_discordant``, designs for M =
#: SEQUENTIAL_MAX_LOOKS (said in the output); an explicit ``max_discordant`` above it is refused.
SEQUENTIAL_MAX_LOOKS = 1000


def make_design(args: CompareArgs, *, log=print) -> SequentialDesign:
    """The sequential design for this comparison (M = ``max_discordant`` or ``trials``, at most
    :data:`SEQUENTIAL_MAX_LOOKS`); says when M was capped and that the design is being built."""
    m = args.max_discordant or args.trials
    if m > SEQUENTIAL_MAX_LOOKS:
        log(f"sequential design capped at M={SEQUENTIAL_MAX_LOOKS} discordant pairs (trials={m}); "
            "pass max_discordant=N (at most that) to choose it")  # fmt: skip
        m = SEQUENTIAL_MAX_LOOKS
    if m > 100:
        log(
            f"building the sequential design for M={m} discordant pairs (about {max(1, m * m // 100_000)} s)..."
        )
    return SequentialDesign.create(m, alpha=args.alpha, power=args.power)


def replay_sequential(design: SequentialDesign, records: list[dict], trials: int) -> SequentialTest:
    """Feed the complete pairs, in block order, to a fresh test (used on resume and for the report).

    Only the completed prefix of the blocks counts: a run whose episodes finished out of order (``backend=ray``)
    can leave a gap, and the test decides on blocks 0, 1, 2, ... as the serial run sees them.
    """
    test = SequentialTest(design, max_pairs=trials)
    for block, arms in _complete_pairs(records).items():
        if test.stopped or block != test.n_pairs:
            break
        test.update(int(bool(arms["a"]["success"])), int(bool(arms["b"]["success"])))
    return test


def arm_label(spec: str, name: str | None = None) -> str:
    """The name an arm goes by in reports and plots: ``name`` when the user gave one (``name_a=``/``name_b=``),
    else the checkpoint's policy type (``config.json``'s ``type``) and its path, the path shortened from the left
    to 48 characters."""
    if name:
        return name
    path = spec if len(spec) <= 48 else "..." + spec[-45:]
    try:
        ptype = json.loads((Path(spec) / "config.json").read_text()).get("type")
    except (OSError, ValueError, AttributeError):
        ptype = None
    return f"{ptype} {path}" if ptype else path


def arm_labels(args: CompareArgs) -> tuple[str, str]:
    """``(label of policy_a, label of policy_b)`` by :func:`arm_label`, made distinct when they coincide."""
    a, b = arm_label(args.policy_a, args.name_a), arm_label(args.policy_b, args.name_b)
    return (a, b) if a != b else (f"{a} (a)", f"{b} (b)")


def analyse_records(
    records: list[dict], args: CompareArgs, test: SequentialTest | None
) -> report_mod.Analysis:
    """Analysis of the complete pairs (paired by seed) plus the sequential state, ready for the report."""
    pairs = _complete_pairs(records)
    if test is not None and test.stopped:
        pairs = dict(list(pairs.items())[: test.n_pairs])
    trials = []
    for arm, name in zip(("a", "b"), arm_labels(args)):
        recs = [p[arm] for p in pairs.values()]
        trials.append(
            report_mod.Trials(
                policy=name,
                task=str(args.env_kwargs.get("task", args.env)),
                success=np.array([int(bool(r["success"])) for r in recs], dtype=np.int64),
                keys=[r["seed"] for r in recs],
                returns=np.array([float(r.get("return", math.nan)) for r in recs]),
                source=str(Path(args.out or ".") / "episodes.jsonl"),
            )
        )
    an = report_mod.analyze(trials, level=args.level) if pairs else report_mod.Analysis(args.level, "wilson")
    an.notes.append(
        f"policy_a = {args.policy_a}; policy_b = {args.policy_b}; env = {args.env} {args.env_kwargs}."
    )
    an.notes.append(
        f"Paired design: block i ran both policies on env seed {args.seed} + i, arm order randomized per block."
    )
    if test is not None:
        an.sequential = {"test": test.to_dict(), "design": test.design.to_dict()}
        eff = test.design.efficacy
        if all(eff[d] > d for d in range(len(eff))):
            an.notes.append(
                f"With at most {test.design.max_discordant} discordant pairs no outcome can reach significance at "
                f"alpha={test.design.alpha:g}; raise trials= (or max_discordant=)."
            )
        an.notes.append(
            "The sequential test's decision is the valid one under early stopping; the fixed-n p-values above "
            "ignore the optional stopping and are shown for reference."
        )
    return an


def a_is_worse(an: report_mod.Analysis, test: SequentialTest | None, alpha: float) -> bool:
    """True when policy_a is significantly worse (sequential decision, else the primary fixed-n test at alpha)."""
    if test is not None:
        return test.decision == B_BETTER
    if not an.comparisons:
        return False
    c = an.comparisons[0]
    return c["p_primary"] <= alpha and c["difference"] < 0


# ----------------------------------------------------------------------------------------------------------------
# LeRobot side (lazy imports)


def _load_policy(spec: str, env_cfg, device: str | None):
    from lerobot_embodied.loading import load_policy

    try:
        return load_policy(spec, env_cfg, device=device)
    except Exception as e:  # a missing dir, a Hub id not in the offline cache, a bad config.json
        raise CompareError(
            f"Cannot load policy {spec!r}: {e}. Pass a `pretrained_model` directory written by lerobot-train "
            "(outputs/.../checkpoints/<step>/pretrained_model) or a Hub id available offline."
        ) from e


def _env_config(args: CompareArgs):
    """The ``EnvConfig`` of ``env=`` / ``env.*`` (installed plugins imported first); CompareError names a bad one."""
    from lerobot.envs.configs import EnvConfig
    from lerobot.utils.import_utils import register_third_party_plugins

    register_third_party_plugins()
    try:
        cls = EnvConfig.get_choice_class(args.env)
    except Exception:
        known = sorted(EnvConfig.get_known_choices())
        raise CompareError(
            f"Unknown env type {args.env!r}. Registered: {', '.join(known)}. Is its plugin installed?"
        ) from None
    try:
        env_cfg = cls(**args.env_kwargs)
    except TypeError as e:
        raise CompareError(f"Bad env.* option for env={args.env}: {e}") from e
    return env_cfg


def _make_env(args: CompareArgs):
    from lerobot_embodied.rollouts.episodes import make_rollout_env

    env_cfg = _env_config(args)
    return env_cfg, make_rollout_env(env_cfg)


def run_episode(env, bundle: dict, seed: int) -> dict:
    """One episode: :func:`lerobot_embodied.rollouts.episodes.run_episode`, the function every backend runs
    (``success``, ``return``, ``length``, ``actions_sha1``)."""
    from lerobot_embodied.rollouts.episodes import run_episode as episode

    return episode(env, bundle, seed)


def _atomic_write_json(path: Path, obj) -> None:
    """Write ``obj`` as JSON through a hidden sibling and a rename (a crash leaves no torn file)."""
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(json.dumps(obj, indent=2))
    os.replace(tmp, path)


def _ray_stream(args: CompareArgs, backend, done_keys: set):
    """``backend=ray``: a generator of ``(order, block, seed, arm, result)`` for the schedule's episodes not in
    ``done_keys``, in completion order, and the function that stops the workers."""
    from lerobot_embodied.rollouts.backends import open_backend
    from lerobot_embodied.rollouts.episodes import EpisodeTask

    env_cfg = _env_config(args)
    pool = open_backend(backend, env_cfg, device=args.device)
    try:
        for spec in (args.policy_a, args.policy_b):
            try:
                pool.prepare([spec])
            except Exception as e:
                raise CompareError(
                    f"Cannot load policy {spec!r} on the Ray workers: {e}. Pass a `pretrained_model` directory "
                    "written by lerobot-train or a Hub id in the workers' cache."
                ) from e
    except BaseException:
        pool.close()
        raise
    spec_of = {"a": args.policy_a, "b": args.policy_b}
    tasks = [EpisodeTask(key=f"block={block}/arm={arm}", seed=seed, policy=spec_of[arm],
                         options={"order": order, "block": block, "arm": arm})
             for order, (block, seed, arm) in enumerate(schedule(args.trials, args.seed))
             if (block, arm) not in done_keys]  # fmt: skip
    results = pool.map(tasks)

    def stream():
        try:
            for t, res in results:
                yield t.options["order"], t.options["block"], t.seed, t.options["arm"], res
        finally:
            results.close()

    return stream(), pool.close


def run_compare(
    args: CompareArgs, *, log=print, backend=None
) -> tuple[report_mod.Analysis, SequentialTest | None, Path]:
    """Run (or resume) the comparison and write the report; returns the analysis, the test and ``out``.

    ``backend``: a :class:`lerobot_embodied.rollouts.backends.BackendOptions`; ``backend=ray`` runs the episodes on
    Ray workers (None or serial: in this process, in schedule order).
    """
    out = Path(args.out or f"outputs/compare/{time.strftime('%Y%m%d_%H%M%S')}")
    out.mkdir(parents=True, exist_ok=True)
    cfg_path = out / "compare_config.json"
    identity = {"identity": args.identity(), "sequential": args.sequential}
    if cfg_path.exists():
        old = json.loads(cfg_path.read_text())
        recorded = old.get("identity") or {}
        if differing_keys(recorded, args.identity()):
            raise CompareError(
                f"{out} holds a different comparison ({describe_differences(recorded, args.identity())}); "
                "pass a new out=DIR or the recorded values."
            )
    ep_path = out / "episodes.jsonl"
    records = read_episodes(ep_path)
    if ep_path.exists():  # drop a torn last line (interrupted write) so appends start on a fresh line
        clean = "".join(json.dumps(r) + "\n" for r in records)
        if ep_path.read_text() != clean:
            tmp = ep_path.with_suffix(".jsonl.tmp")
            tmp.write_text(clean)
            os.replace(tmp, ep_path)
    done_keys = {(int(r["block"]), r["arm"]) for r in records}
    design = make_design(args, log=log) if args.sequential else None
    test = replay_sequential(design, records, args.trials) if design else None
    if records:
        log(f"resuming: {len(records)} episodes already in {ep_path}")

    task = str(args.env_kwargs.get("task", args.env))
    todo = [s for s in schedule(args.trials, args.seed) if (s[0], s[2]) not in done_keys]
    if todo and not (test is not None and test.stopped):
        if backend is not None and backend.is_ray:  # episodes on Ray workers, results in completion order
            stream, close = _ray_stream(args, backend, done_keys)
        else:
            env_cfg, env = _make_env(args)
            close = env.close
            try:
                bundles = {arm: _load_policy(spec, env_cfg, args.device)
                           for arm, spec in (("a", args.policy_a), ("b", args.policy_b))}  # fmt: skip
            except BaseException:
                env.close()
                raise
            stream = ((order, block, seed, arm, run_episode(env, bundles[arm], seed))
                      for order, (block, seed, arm) in enumerate(schedule(args.trials, args.seed))
                      if (block, arm) not in done_keys)  # fmt: skip
        try:
            if not cfg_path.exists():  # only now: a typo in env or a policy must not claim the folder
                _atomic_write_json(cfg_path, identity)
            blocks: dict[int, dict[str, dict]] = {}  # block -> arm -> record, the pairs so far
            for r in records:
                blocks.setdefault(int(r["block"]), {})[r["arm"]] = r
            with open(ep_path, "a") as f:
                for order, block, seed, arm, res in stream:
                    rec = {"block": block, "seed": seed, "arm": arm,
                           "policy": args.policy_a if arm == "a" else args.policy_b, "task": task,
                           "order": order, **res}  # fmt: skip
                    f.write(json.dumps(rec) + "\n")
                    f.flush()
                    os.fsync(f.fileno())
                    records.append(rec)
                    done_keys.add((block, arm))
                    blocks.setdefault(block, {})[arm] = rec
                    if test is None:
                        continue
                    # The test decides on the completed prefix of the randomized order (blocks 0, 1, ...), as the
                    # serial run does; a block finished early (out of order) waits for those before it.
                    while not test.stopped and len(blocks.get(test.n_pairs, {})) == len(ARMS):
                        pair = blocks[test.n_pairs]
                        test.update(int(pair["a"]["success"]), int(pair["b"]["success"]))
                    if test.stopped:
                        log(f"sequential test stopped after {test.n_pairs} pairs: {test.decision}")
                        break
        finally:
            stream.close()
            close()
    if not cfg_path.exists():
        _atomic_write_json(cfg_path, identity)
    if test is not None and not test.stopped and len(_complete_pairs(records)) >= args.trials:
        test.finish()
    an = analyse_records(records, args, test)
    _add_floor(an, args, records, test)
    report_mod.write_report(
        an, out, title=f"lerobot compare: {args.env} {args.env_kwargs.get('task', '')}".strip()
    )
    return an, test, out


def _add_floor(an, args, records: list[dict], test) -> None:
    """Put the do-nothing floor of the analysed pairs' seeds into ``an.floors`` (the suite's env types only).

    ``{"solved": f, "trials": N, "rate": f / N, "beyond": {arm name: successes on the seeds the floor misses}}``,
    over the same pairs as :func:`analyse_records` (those before an early stop).
    """
    from lerobot.envs.configs import EnvConfig
    from lerobot_env_embodied import do_nothing_floor

    from lerobot_embodied.floors import SUITE_ENV_TYPES

    pairs = _complete_pairs(records)
    if test is not None and test.stopped:
        pairs = dict(list(pairs.items())[: test.n_pairs])
    if args.env not in SUITE_ENV_TYPES or not pairs:
        return
    seeds = [int(p["a"]["seed"]) for p in pairs.values()]
    solved = do_nothing_floor(EnvConfig.get_choice_class(args.env)(**args.env_kwargs), seeds)
    beyond = {
        name: sum(1 for p, z in zip(pairs.values(), solved) if p[arm]["success"] and not z)
        for arm, name in zip(("a", "b"), arm_labels(args))
    }
    n, f = len(seeds), sum(solved)
    task = str(args.env_kwargs.get("task", args.env))
    an.floors[task] = {"solved": f, "trials": n, "rate": f / n, "beyond": beyond}


def compare_main(argv: list[str]) -> int:
    """Entry point for ``lerobot compare``; ``argv`` are the raw ``key=value`` tokens after ``compare``.

    Returns 0 on success, 1 with ``fail_if_worse`` when policy_a is significantly worse, 2 on bad input.
    """
    from lerobot_embodied.rollouts.backends import BackendError, split_backend_args

    try:
        argv, backend = split_backend_args(list(argv))  # backend=ray workers=N ray_address=... (rollouts)
        args = parse_args(argv)
        an, test, out = run_compare(args, backend=backend)
    except (CompareError, BackendError) as e:
        print(f"lerobot compare: error: {e}", file=sys.stderr)
        return 2
    if test is not None:
        pairs = test.n_pairs
        word = {A_BETTER: "policy_a is better", B_BETTER: "policy_b is better"}.get(
            test.decision, test.decision
        )
        print(f"sequential verdict after {pairs} pairs: {word} (S={test.s:+d}, {test.discordant} discordant)")
    for c in an.comparisons:  # the sequential decision is the valid one when the test ran
        print(report_mod.verdict(c, an.level, test.to_dict() if test is not None else None))
    for task, fl in an.floors.items():
        beyond = ", ".join(f"{pol} {k}/{fl['trials'] - fl['solved']}" for pol, k in fl["beyond"].items())
        print(f"do-nothing floor ({task}): {fl['solved']}/{fl['trials']} of the paired seeds start solved; "
              f"successes beyond it: {beyond}")  # fmt: skip
    print(f"report: {out / 'report.md'}")
    if args.fail_if_worse and a_is_worse(an, test, args.alpha):
        print("policy_a is significantly worse than policy_b (--fail-if-worse)", file=sys.stderr)
        return 1
    return 0

"""``lerobot compare``: a blocked, paired, seeded A/B evaluation of two LeRobot policies on a registered env.

    lerobot compare policy_a=PATH_OR_ID policy_b=PATH_OR_ID env=fetch env.task=FetchPush-v4 trials=100
                    [sequential=true] [out=DIR] [seed=1000] [device=cpu] [level=0.95] [alpha=0.05] [power=0.8]
                    [max_discordant=N] [fail_if_worse=true | --fail-if-worse] [name_a=NAME] [name_b=NAME]
                    [batch_size=10] [backend=serial|ray workers=N ray_address=HOST:PORT] [env.<field>=VALUE ...]

Protocol:

* Block ``i`` (``i = 0..trials-1``) uses env seed ``seed + i`` for **both** policies (the same initial state), so
  outcomes are paired; within each block the order of the two arms is drawn at random (``numpy`` generator
  seeded with ``seed``), so drifts in time (thermal, wear, other load) cannot favour one arm.
  ``lerobot.utils.random_utils.set_seed(seed + i)`` runs before each episode, so a stochastic policy's own
  sampling is reproducible too.
* Each finished episode is appended to ``out/episodes.jsonl`` at once (``{"block", "seed", "arm", "policy",
  "task", "success", "return", "length", "actions_sha1", "order"}``) and flushed; a rerun with the same ``out`` skips the episodes already
  there (resume) after checking ``out/compare_config.json`` describes the same comparison.
* ``batch_size=N`` (default 10) runs each arm's episodes N blocks at a time over one N-env vector env (LeRobot's
  ``rollout``, one policy call per step for the N envs), for policies whose batch rows are exactly their batch-1
  episodes (:func:`lerobot_embodied.rollouts.episodes.supports_batched_episodes`: rh_diffusion on state
  observations); other policies run one episode at a time. The records are the serial run's, bit for bit
  (``actions_sha1`` included), and are written in the schedule's order, so ``episodes.jsonl``, the sequential
  decision and the report are those of ``batch_size=1``; a sequential stop inside a batch drops that batch's
  episodes after the stop, as the serial run never runs them.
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
the env from its registered ``EnvConfig`` type (installed plugins are imported first), parsed by draccus as
lerobot-eval parses ``env.*``. torch and the policies are imported only when episodes run.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from lerobot.envs.configs import EnvConfig
from lerobot_embodied_eval import report as report_mod
from lerobot_embodied_eval.identity import describe_differences, differing_keys
from lerobot_embodied_eval.sequential import B_BETTER, SequentialDesign, SequentialTest

from lerobot_embodied.args import CliError
from lerobot_embodied.durable import EpisodeLog

ARMS = ("a", "b")


@dataclass
class CompareArgs:
    """Options of ``lerobot compare`` (see the module docstring), parsed by :func:`parse_args`."""

    # The two arms: a `pretrained_model` folder written by lerobot-train, or a Hub(-cache) id.
    policy_a: str | None = None
    policy_b: str | None = None
    # The env (a registered type, `env=fetch`; its keys as env.<key>=VALUE).
    env: EnvConfig | None = None
    # Paired blocks: each runs one episode of both arms on env seed `seed + block`.
    trials: int = 100
    # Stop as soon as the sequential test decides (at most max_discordant discordant pairs).
    sequential: bool = False
    # Output folder (episodes.jsonl, report.md/json, plots); default outputs/compare/<time>.
    out: str | None = None
    # The first env seed; also seeds the arm order within each block.
    seed: int = 1000
    # torch device of both policies (default: what the checkpoints say).
    device: str | None = None
    # Confidence level of the intervals.
    level: float = 0.95
    # Significance level of the tests.
    alpha: float = 0.05
    # Power the sequential design is planned for.
    power: float = 0.8
    # The sequential design's cap on discordant pairs (default: trials).
    max_discordant: int | None = None
    # Exit status 1 when policy_a is significantly worse than policy_b (also written --fail-if-worse).
    fail_if_worse: bool = False
    # Names of the arms in reports and plots (default: policy type and path).
    name_a: str | None = None
    name_b: str | None = None
    # Blocks run at once per arm over a vector env (records equal to batch_size=1's; 1: one episode at a time).
    batch_size: int = 10

    @property
    def env_type(self) -> str:
        """The env's registered type name (``fetch``)."""
        return self.env.type

    @property
    def env_kwargs(self) -> dict:
        """The env settings that differ from its type's defaults, nested as given (``{"task": ..., ...}``)."""
        import draccus

        return _dict_diff(draccus.encode(self.env), draccus.encode(type(self.env)()))

    @property
    def task(self) -> str:
        """The env's task name, or its type when it has none."""
        return str(getattr(self.env, "task", None) or self.env_type)

    def identity(self) -> dict:
        """What must match for a resume: the arms, env, seeds and trial budget."""
        return {
            "policy_a": self.policy_a,
            "policy_b": self.policy_b,
            "env": self.env_type,
            "env_kwargs": self.env_kwargs,
            "seed": self.seed,
            "trials": self.trials,
        }


def _dict_diff(value: dict, default: dict) -> dict:
    """The entries of ``value`` that differ from ``default``, recursing into nested dicts."""
    out = {}
    for key, v in value.items():
        d = default.get(key)
        if isinstance(v, dict) and isinstance(d, dict):
            sub = _dict_diff(v, d)
            if sub:
                out[key] = sub
        elif v != d:
            out[key] = v
    return out


def parse_args(argv: list[str]) -> CompareArgs:
    """Parse the raw ``key=value`` tokens (plus ``--fail-if-worse``) into :class:`CompareArgs`.

    Raises:
        CliError: a malformed or unknown option, a missing arm or env, or a value out of range.
        SystemExit: for ``--help`` (every key with its default).
    """
    from lerobot_embodied.args import parse_config
    from lerobot_embodied.plugins import register_plugins, validate_choice

    tokens = ["fail_if_worse=true" if t in ("--fail-if-worse", "--fail_if_worse") else t for t in argv]
    register_plugins()
    for tok in tokens:
        if tok.lstrip("-").startswith("env=") or tok.startswith("--env.type="):
            validate_choice("env", tok.split("=", 1)[1])
    args = parse_config(CompareArgs, tokens, command="compare", choice_keys=frozenset({"env"}))
    for req in ("policy_a", "policy_b", "env"):
        if not getattr(args, req):
            example = (
                "env=fetch env.task=FetchPush-v4"
                if req == "env"
                else f"{req}=outputs/a/checkpoints/last/pretrained_model"
            )
            raise CliError(f"Missing `{req}=...`. Example: {example}")
    if args.trials < 1:
        raise CliError(f"`trials` must be >= 1 (episodes per policy). Got {args.trials}.")
    if args.batch_size < 1:
        raise CliError(
            f"`batch_size` must be >= 1 (envs stepped together; 1: one episode at a time). Got {args.batch_size}."
        )
    if args.seed < 0:
        raise CliError(f"`seed` must be >= 0 (the first env seed; block i runs seed + i). Got {args.seed}.")
    if args.sequential and (args.max_discordant or 0) > SEQUENTIAL_MAX_LOOKS:
        raise CliError(
            f"`max_discordant` must be <= {SEQUENTIAL_MAX_LOOKS} with sequential=true (the design's cost grows as "
            f"its square). Got {args.max_discordant}."
        )
    for key in ("level", "alpha", "power"):
        if not 0 < getattr(args, key) < 1:
            raise CliError(f"`{key}` must be in (0, 1). Got {getattr(args, key)}.")
    if args.max_discordant is not None and args.max_discordant < 1:
        raise CliError(f"`max_discordant` must be >= 1. Got {args.max_discordant}.")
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
                task=args.task,
                success=np.array([int(bool(r["success"])) for r in recs], dtype=np.int64),
                keys=[r["seed"] for r in recs],
                returns=np.array([float(r.get("return", math.nan)) for r in recs]),
                source=str(Path(args.out or ".") / "episodes.jsonl"),
            )
        )
    an = report_mod.analyze(trials, level=args.level) if pairs else report_mod.Analysis(args.level, "wilson")
    an.notes.append(
        f"policy_a = {args.policy_a}; policy_b = {args.policy_b}; env = {args.env_type} {args.env_kwargs}."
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
        raise CliError(
            f"Cannot load policy {spec!r}: {e}. Pass a `pretrained_model` directory written by lerobot-train "
            "(outputs/.../checkpoints/<step>/pretrained_model) or a Hub id available offline."
        ) from e


def _make_env(args: CompareArgs):
    """``(env_cfg, env)``: one env of ``args.env`` (the rollouts' own env factory, LeRobot's ``make_env``)."""
    from lerobot_embodied.rollouts.episodes import make_rollout_env

    return args.env, make_rollout_env(args.env)


def run_episode(env, bundle: dict, seed: int) -> dict:
    """One episode: :func:`lerobot_embodied.rollouts.episodes.run_episode`, the function every backend runs
    (``success``, ``return``, ``length``, ``actions_sha1``)."""
    from lerobot_embodied.rollouts.episodes import run_episode as episode

    return episode(env, bundle, seed)


def _can_batch(bundle) -> bool:
    """Whether the loaded arm runs exact batched episodes (a LoadedPolicy of a row-seeded policy)."""
    from lerobot_embodied.rollouts.episodes import supports_batched_episodes

    policy = getattr(bundle, "policy", None)
    return policy is not None and supports_batched_episodes(policy)


def _local_stream(args: CompareArgs, env, bundles: dict, done_keys: set, *, log=print):
    """``(order, block, seed, arm, result)`` of the schedule's episodes not in ``done_keys``, in schedule order, run
    in this process: ``batch_size`` blocks at a time per arm over an ``n``-env vector env where the arm can
    (:func:`_can_batch`), else one episode at a time on ``env``; the batched envs are closed when it ends."""
    from lerobot_embodied.rollouts.episodes import make_rollout_env, run_episodes

    todo = [(order, block, seed, arm) for order, (block, seed, arm) in enumerate(schedule(args.trials, args.seed))
            if (block, arm) not in done_keys]  # fmt: skip
    n = args.batch_size
    batched = {arm: n > 1 and _can_batch(bundles[arm]) for arm in ARMS}
    if n > 1:
        serial = [arm for arm in ARMS if not batched[arm]]
        log(f"batched episodes: {n} envs at a time" + (
            f"; policy_{'/'.join(serial)} one at a time (its batch rows are not its serial episodes)" if serial else ""))  # fmt: skip
    if not any(batched.values()):  # today's serial run: one episode at a time, in the schedule's order
        for order, block, seed, arm in todo:
            yield order, block, seed, arm, run_episode(env, bundles[arm], seed)
        return
    envs: dict[int, object] = {}  # sub-envs -> vector env

    def env_of(k: int):
        if k not in envs:
            envs[k] = make_rollout_env(args.env, n_envs=k)
        return envs[k]

    try:
        first = todo[0][1] if todo else 0
        chunks: dict[int, list] = {}
        for item in todo:
            chunks.setdefault((item[1] - first) // n, []).append(item)
        for chunk in chunks.values():
            results = {}
            for arm in ARMS:
                items = [it for it in chunk if it[3] == arm]
                if not items:
                    continue
                if batched[arm]:
                    recs = run_episodes(env_of(len(items)), bundles[arm], [it[2] for it in items])
                else:
                    recs = [run_episode(env, bundles[arm], it[2]) for it in items]
                results.update({(it[1], arm): r for it, r in zip(items, recs, strict=True)})
            for order, block, seed, arm in chunk:  # the schedule's order, as the serial run writes them
                yield order, block, seed, arm, results[(block, arm)]
    finally:
        for e in envs.values():
            e.close()


def _ray_stream(args: CompareArgs, backend, done_keys: set):
    """``backend=ray``: a generator of ``(order, block, seed, arm, result)`` for the schedule's episodes not in
    ``done_keys``, in completion order, and the function that stops the workers."""
    from lerobot_embodied.rollouts.backends import open_backend
    from lerobot_embodied.rollouts.episodes import EpisodeTask

    env_cfg = args.env
    pool = open_backend(backend, env_cfg, device=args.device)
    try:
        for spec in (args.policy_a, args.policy_b):
            try:
                pool.prepare([spec])
            except Exception as e:
                raise CliError(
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
    from lerobot_embodied.durable import check_output_folder

    out = Path(args.out or f"outputs/compare/{time.strftime('%Y%m%d_%H%M%S')}")
    check_output_folder(out, "compare", hint="out=NEW_DIR")  # never over a user's report.md
    out.mkdir(parents=True, exist_ok=True)
    episode_log = EpisodeLog(out, "compare_config.json", command="compare")
    identity = {"identity": args.identity(), "sequential": args.sequential}

    def refuse(old: dict) -> CliError | None:
        recorded = old.get("identity") or {}
        if differing_keys(recorded, args.identity()):
            return CliError(
                f"{out} holds a different comparison ({describe_differences(recorded, args.identity())}); "
                "pass a new out=DIR or the recorded values."
            )
        return None

    episode_log.check_identity(refuse)
    ep_path = episode_log.path
    records = episode_log.repair()
    done_keys = {(int(r["block"]), r["arm"]) for r in records}
    design = make_design(args, log=log) if args.sequential else None
    test = replay_sequential(design, records, args.trials) if design else None
    if records:
        log(f"resuming: {len(records)} episodes already in {ep_path}")

    task = args.task
    todo = [s for s in schedule(args.trials, args.seed) if (s[0], s[2]) not in done_keys]
    floor_job = None  # the floor's zero-action episodes on another core while the arms' episodes run here
    from lerobot_embodied.floors import SUITE_ENV_TYPES, floor_in_background

    if args.env_type in SUITE_ENV_TYPES and todo and not (test is not None and test.stopped):
        floor_job = floor_in_background(args.env, [args.seed + i for i in range(args.trials)])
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
            stream = _local_stream(args, env, bundles, done_keys, log=log)
        try:
            episode_log.claim(identity)  # only now: a typo in env or a policy must not claim the folder
            blocks: dict[int, dict[str, dict]] = {}  # block -> arm -> record, the pairs so far
            for r in records:
                blocks.setdefault(int(r["block"]), {})[r["arm"]] = r
            with episode_log.appender() as append:
                for order, block, seed, arm, res in stream:
                    rec = {"block": block, "seed": seed, "arm": arm,
                           "policy": args.policy_a if arm == "a" else args.policy_b, "task": task,
                           "order": order, **res}  # fmt: skip
                    append(rec)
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
    episode_log.claim(identity)
    if test is not None and not test.stopped and len(_complete_pairs(records)) >= args.trials:
        test.finish()
    an = analyse_records(records, args, test)
    _add_floor(an, args, records, test, known=floor_job() if floor_job is not None else None)
    report_mod.write_report(
        an, out, title=f"lerobot compare: {args.env_type} {getattr(args.env, 'task', '')}".strip()
    )
    return an, test, out


def _add_floor(an, args, records: list[dict], test, known: list[bool] | None = None) -> None:
    """Put the do-nothing floor of the analysed pairs' seeds into ``an.floors`` (the suite's env types only);
    ``known``: the floor of seeds ``seed .. seed + trials - 1`` when already stepped.

    ``{"solved": f, "trials": N, "rate": f / N, "beyond": {arm name: successes on the seeds the floor misses},
    "seeds": [the seeds that start solved]}``,
    over the same pairs as :func:`analyse_records` (those before an early stop).
    """
    from lerobot_env_embodied import do_nothing_floor

    from lerobot_embodied.floors import SUITE_ENV_TYPES

    pairs = _complete_pairs(records)
    if test is not None and test.stopped:
        pairs = dict(list(pairs.items())[: test.n_pairs])
    if args.env_type not in SUITE_ENV_TYPES or not pairs:
        return
    seeds = [int(p["a"]["seed"]) for p in pairs.values()]
    if (
        known is not None
        and len(known) == args.trials
        and all(0 <= s - args.seed < args.trials for s in seeds)
    ):
        solved = [known[s - args.seed] for s in seeds]  # stepped while the episodes ran (floor_in_background)
    else:
        solved = do_nothing_floor(args.env, seeds)
    beyond = {
        name: sum(1 for p, z in zip(pairs.values(), solved) if p[arm]["success"] and not z)
        for arm, name in zip(("a", "b"), arm_labels(args))
    }
    n, f = len(seeds), sum(solved)
    task = args.task
    an.floors[task] = {"solved": f, "trials": n, "rate": f / n, "beyond": beyond,
                       "seeds": [s for s, z in zip(seeds, solved) if z]}  # fmt: skip

"""Batched mixture rollouts: N envs in lockstep, the expert labelling every visited state, a learner acting.

Shapes: ``N`` envs in a batch, ``A`` action dim, ``T`` steps of an episode.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .aggregate import EXPERT_LABELER, EXPERT_PLAN
from .mixing import ExpertError, check_expert_action, mix_actions, query_experts


@dataclass
class EpisodeResult:
    """One finished episode: its frames (dataset rows, when recorded) and its accounting."""

    seed: int
    success: bool
    length: int
    expert_labels: int  # frames whose `action` label came from the expert (and were kept)
    expert_executed: int  # frames where the executed action was the expert's
    # Expert answers the kept labels cost: one per label, or H per label with an expert plan (plan_horizon=H; row 0
    # of the plan is the label itself, rows 1..H-1 are the expert's rollout on the restored simulator copy).
    expert_queries: int = 0
    takeovers: int = 0  # HG-DAgger: learner -> expert switches; risk-gated: expert requests granted
    # Recorded frames as contiguous segments: one per episode for DAgger; one per takeover for HG-DAgger
    # (only takeover frames are labelled, and each segment is written as its own dataset episode).
    segments: list[list[dict]] = field(default_factory=list)

    @property
    def frames(self) -> list[dict]:
        """All recorded frames, in order."""
        return [f for seg in self.segments for f in seg]


@dataclass
class Gate:
    """Who decides when the expert acts.

    Attributes:
        kind: ``beta`` (DAgger: a coin with probability beta each step, every visited state labelled),
            ``hg`` (HG-DAgger: the expert takes over while ``||a_expert - a_learner||_2 > threshold`` and only
            takeover frames are kept as labels) or ``risk`` (risk-gated: the learner asks for the expert when the
            disagreement of its sampled chunks, :func:`learner_disagreement`, exceeds ``threshold``; the expert then
            acts and labels for ``hold`` steps; at most ``budget`` labels per round).
        threshold: HG-DAgger's deviation threshold (action units) or the risk threshold (normalized action std).
        samples: risk: chunks sampled per step to measure disagreement.
        hold: risk: steps the expert keeps control once asked (one learner chunk is natural).
        budget: risk: most expert labels in the round (None: unlimited); shared by every batch of the round.
        spent: risk: labels granted so far this round (updated in place).
        teleop: human: a :class:`~lerobot_embodied.dagger.teleop.TeleopExpert`; ``kind="human"`` is HG-DAgger with a
            person: they take over while their teleoperator reports an intervention, only those frames are kept.
        always: human: the person drives every step (their demonstrations; no learner needed).
        fps: human: pace the steps at this rate so a person can react (None: as fast as possible).
        chunk: beta: steps one coin decides (1: a coin per step; the learner's n_action_steps: per executed chunk,
            the coins drawn at steps 0, chunk, 2 * chunk, ... where the learner plans a new chunk).
    """

    kind: str = "beta"
    threshold: float = 0.5
    samples: int = 8
    hold: int = 8
    budget: int | None = None
    spent: int = 0
    teleop: Any = None
    always: bool = False
    fps: float | None = None
    chunk: int = 1

    def grant(self, want: bool) -> int:
        """Risk gate: how many steps the expert takes over for a request (0 when not wanted or out of budget)."""
        if not want:
            return 0
        left = self.hold if self.budget is None else min(self.hold, self.budget - self.spent)
        left = max(0, left)
        self.spent += left
        return left


@dataclass
class StudentView:
    """What the learner (the student) sees of a raw env observation; the expert (the teacher) always acts on the
    simulator's true state through ``expert_action()``.

    Attributes:
        drop_env_state: hide ``environment_state`` (object and goal poses): the student sees only the robot's own
            state and, with ``obs_type=pixels_agent_pos``, the camera.
        state_noise: standard deviation of Gaussian noise added to ``agent_pos`` (state units), as a real robot's
            sensing would; 0 = exact.
        rngs: one generator per env slot for the noise (``rngs[n]`` for env ``n``); needed when ``state_noise > 0``.
    """

    drop_env_state: bool = False
    state_noise: float = 0.0
    rngs: list[np.random.Generator] | None = None

    def __call__(self, n: int, obs: dict) -> dict:
        """The student's view of env ``n``'s observation ``obs`` (a new dict; ``obs`` is not modified)."""
        seen = {k: v for k, v in obs.items() if not (self.drop_env_state and k == "environment_state")}
        if self.state_noise > 0:
            pos = np.asarray(obs["agent_pos"], dtype=np.float32)  # (Ds,)
            noise = self.rngs[n].normal(0.0, self.state_noise, size=pos.shape)
            seen["agent_pos"] = (pos + noise).astype(np.float32)
        return seen


def load_learner(path: str, env_cfg, *, device: str = "cpu"):
    """Load a saved policy (any type; ``dagger`` too) and its processors for rollouts from ``path``.

    Returns:
        a :class:`lerobot_embodied.loading.LoadedPolicy` (``bundle["policy"]``, ``["pre"]``, ``["post"]``,
        ``["env_pre"]``, ``["env_post"]``).
    """
    from lerobot_embodied.loading import load_policy

    return load_policy(path, env_cfg, device=device)


def _learner_actions(bundle: dict, raw_obs: list[dict], task: str, history: list | None = None) -> np.ndarray:
    """(N, A) learner actions for N raw env observations, through LeRobot's eval pipeline order.

    ``history``, when given, receives the preprocessed (normalized) observation of this step (for
    :func:`learner_disagreement`).
    """
    import torch
    from lerobot.envs.utils import preprocess_observation
    from lerobot.utils.constants import ACTION

    stacked = {k: np.stack([o[k] for o in raw_obs]) for k in raw_obs[0]}
    obs = preprocess_observation(stacked)
    obs["task"] = [task] * len(raw_obs)
    obs = bundle["env_pre"](obs)
    obs = bundle["pre"](obs)
    if history is not None:
        history.append({k: v for k, v in obs.items() if k.startswith("observation.") and torch.is_tensor(v)})
    with torch.inference_mode():
        action = bundle["policy"].select_action(obs)  # (N, A)
    action = bundle["post"](action)
    action = bundle["env_post"]({ACTION: action})[ACTION]
    return action.to("cpu").numpy().astype(np.float32)


def learner_disagreement(bundle: dict, history: list[dict], samples: int, generator) -> np.ndarray:
    """(N,) disagreement of the learner at the current step: the std across ``samples`` sampled chunks, averaged
    over the chunk's steps and action dims, in normalized action units (std units of the dataset's actions).

    Args:
        bundle: a :func:`load_learner` bundle whose policy's ``predict_action_chunk`` takes (N, To, ...) histories
            and a ``generator`` (``rh_diffusion``, bare or inside ``dagger``).
        history: the preprocessed observations of the episode so far (dicts of (N, ...) tensors), latest last;
            the last To are used, the first repeated at the episode start.
        samples: K chunks per env.
        generator: CPU ``torch.Generator`` for the sampling noise.
    """
    import torch

    policy = bundle["policy"]
    cfg = getattr(policy.config, "learner", None) or policy.config
    to = int(cfg.n_obs_steps)
    steps = ([history[0]] * max(0, to - len(history)) + history)[-to:]
    hist = {k: torch.stack([h[k] for h in steps], dim=1) for k in steps[-1]}  # (N, To, ...)
    n = next(iter(hist.values())).shape[0]
    rep = {k: v.repeat_interleave(samples, dim=0) for k, v in hist.items()}  # (N*K, To, ...)
    with torch.inference_mode():
        chunks = policy.predict_action_chunk(rep, generator=generator)  # (N*K, H, A)
    chunks = chunks.reshape(n, samples, *chunks.shape[1:]).float()  # (N, K, H, A)
    return chunks.std(dim=1).mean(dim=(1, 2)).cpu().numpy()  # (N,)


def run_batch(
    envs: list,
    seeds: list[int],
    *,
    env_cfg,
    learner: dict | None,
    beta: float,
    rngs: list[np.random.Generator],
    gate: Gate | None = None,
    record: dict | None = None,
    features: dict[str, dict] | None = None,
    view: StudentView | None = None,
    plan_horizon: int = 0,
) -> tuple[list[EpisodeResult], dict[str, float]]:
    """Roll out ``len(seeds)`` episodes at once (env n reset with ``seeds[n]``).

    Args:
        envs: at least ``len(seeds)`` gym envs of ``env_cfg`` (each with ``expert_action()``).
        seeds: the episodes' reset seeds.
        env_cfg: the LeRobot env config (features / features_map for dataset rows).
        learner: a :func:`load_learner` bundle, or None (pure expert: ``beta`` must be 1).
        beta: probability of executing the expert's action (``gate.kind == "beta"``).
        rngs: one generator per episode; episode n draws exactly one coin per step (per ``gate.chunk`` steps)
            from ``rngs[n]``.
        gate: :class:`Gate`; default beta mixing.
        record: when not None, the provenance to stamp on every kept frame: ``{"round": int, "beta": float}``;
            the frames are returned in :attr:`EpisodeResult.frames`.
        features: dataset features (needed with ``record``).
        view: what the learner sees and the dataset stores (:class:`StudentView`; default the raw observation).
            The expert's labels come from the true simulator state either way (teacher-student).
        plan_horizon: H > 0: every kept frame also stores the expert's own H-step plan from that state as
            ``expert_plan`` (H, A) (``env.expert_plan(H)``: rolled out on a copy of the simulator state, restored
            exactly before the env steps on), and costs H expert queries (:attr:`EpisodeResult.expert_queries`);
            0 (default): no plan, one query per label.

    Returns:
        (episode results in seed order, timing ``{"expert_s", "learner_s", "env_s"}``).

    Raises:
        ExpertError: the expert raised or answered a wrong-shaped / non-finite action.
    """
    from lerobot.utils.constants import ACTION

    from lerobot_embodied.record import frame_from_obs, task_string

    gate = gate or Gate()
    pure_expert = (gate.kind == "beta" and beta == 1.0) or (gate.kind == "human" and gate.always)
    if learner is None and not pure_expert:
        raise ValueError("a rollout without a learner needs beta=1 (pure expert demonstrations).")
    n = len(seeds)
    envs = envs[:n]
    action_dim = int(env_cfg.features[ACTION].shape[0])
    if gate.kind == "human":
        if n != 1:
            raise ValueError(f"a person drives one env at a time: use n_envs=1 (got {n} envs in a batch).")
        if plan_horizon:
            raise ValueError(
                "a person cannot plan from a copy of the simulator: use plan_horizon=0 with a teleoperator."
            )
        experts = [gate.teleop.action]
    else:
        experts = [e.get_wrapper_attr("expert_action") for e in envs]
    planners = [e.get_wrapper_attr("expert_plan") for e in envs] if plan_horizon else []
    labeler = (record or {}).get("labeler", EXPERT_LABELER)
    task = task_string(envs[0])
    obs = [e.reset(seed=int(s))[0] for e, s in zip(envs, seeds)]
    if learner is not None:
        learner["policy"].reset()
    active = np.ones(n, dtype=bool)
    results = [
        EpisodeResult(seed=int(s), success=False, length=0, expert_labels=0, expert_executed=0) for s in seeds
    ]
    in_takeover = np.zeros(n, dtype=bool)
    timing = {"expert_s": 0.0, "learner_s": 0.0, "env_s": 0.0, "human_s": 0.0}
    history: list[dict] | None = [] if gate.kind == "risk" else None
    hold = np.zeros(n, dtype=int)  # risk: expert steps left of a granted request
    generator = None
    if gate.kind == "risk":
        import torch

        generator = torch.Generator().manual_seed(int(seeds[0]) * 7919 + 17)
    step = 0
    coin = np.zeros(n, dtype=bool)  # beta: the current coins (redrawn every gate.chunk steps)
    while active.any():
        t0 = time.perf_counter()
        idx = np.flatnonzero(active)
        labels = np.zeros((n, action_dim), dtype=np.float32)
        labels[idx] = query_experts(
            [experts[i] for i in idx],
            action_dim=action_dim,
            where=lambda k, idx=idx, step=step: f"episode seed {seeds[idx[k]]}, step {step}",
        )
        t1 = time.perf_counter()
        timing["expert_s"] += t1 - t0
        need_learner = learner is not None and not pure_expert
        seen = [view(k, o) for k, o in enumerate(obs)] if view is not None else obs  # the student's view
        # The learner sees every env (finished ones repeat their last observation) so its batch stays (N, ...).
        acts = _learner_actions(learner, seen, task, history) if need_learner else labels.copy()
        if gate.kind == "risk":
            risk = learner_disagreement(learner, history, gate.samples, generator)  # (N,)
            for i in idx:
                if hold[i] == 0:
                    hold[i] = gate.grant(bool(risk[i] > gate.threshold))
                    results[i].takeovers += int(hold[i] > 0)  # requests granted
        t2 = time.perf_counter()
        timing["learner_s"] += t2 - t1
        if gate.kind == "human":
            from_expert = np.array([gate.always or gate.teleop.intervening()])  # (1,)
            executed = np.where(from_expert[:, None], labels, acts).astype(np.float32)
            keep = from_expert
        elif gate.kind == "risk":
            from_expert = hold > 0
            hold = np.maximum(hold - 1, 0)
            executed = np.where(from_expert[:, None], labels, acts).astype(np.float32)
            keep = from_expert
        elif gate.kind == "hg":
            deviation = np.linalg.norm(labels - acts, axis=1)  # (N,)
            from_expert = deviation > gate.threshold
            executed = np.where(from_expert[:, None], labels, acts).astype(np.float32)
            keep = from_expert
        else:
            if step % max(1, gate.chunk) == 0:  # a new coin per env: every step, or where a new chunk starts
                _, coin = mix_actions(labels, acts, beta, rng=rngs)
            from_expert = coin
            executed = np.where(from_expert[:, None], labels, acts).astype(np.float32)
            keep = np.ones(n, dtype=bool)
        for i in idx:
            res = results[i]
            frame = None
            if record is not None and keep[i]:
                frame = frame_from_obs(seen[i], env_cfg, features)
            plan = None
            if plan_horizon and keep[i]:  # the expert's own H steps from s_t, before the env leaves s_t
                tp = time.perf_counter()
                plan = _query_plan(
                    planners[i], plan_horizon, action_dim, f"episode seed {seeds[i]}, step {step}"
                )
                timing["expert_s"] += time.perf_counter() - tp
            gated = gate.kind in ("hg", "risk", "human")
            if gate.kind in ("hg", "human") and from_expert[i] and not in_takeover[i]:
                res.takeovers += 1
            if frame is not None and (not res.segments or (gated and not in_takeover[i])):
                res.segments.append([])  # a new episode, or a new takeover
            in_takeover[i] = from_expert[i]
            obs_i, reward, terminated, truncated, info = envs[i].step(executed[i])
            step_success = bool(info.get("is_success", False))
            done = bool(terminated or truncated)
            res.success = res.success or step_success
            res.length += 1
            res.expert_executed += int(from_expert[i])
            if keep[i]:
                res.expert_labels += 1
                res.expert_queries += plan_horizon or 1
            if frame is not None:
                frame.update(
                    {
                        ACTION: labels[i],
                        "executed_action": executed[i],
                        "next.reward": np.array([reward], dtype=np.float32),
                        "next.success": np.array([step_success]),
                        "next.done": np.array([done]),
                        "episode_seed": np.array([res.seed], dtype=np.int64),
                        "task": task,
                        "round": np.array([record["round"]], dtype=np.int64),
                        "beta": np.array([record["beta"]], dtype=np.float32),
                        "labeler": labeler,
                        "intervention": np.array([bool(from_expert[i])]),
                    }
                )
                if plan is not None:
                    frame[EXPERT_PLAN] = plan
                res.segments[-1].append(frame)
            obs[i] = obs_i
            if done:
                active[i] = False
        timing["env_s"] += time.perf_counter() - t2
        if gate.kind == "human":
            if gate.fps:  # real time, so the person sees and reacts at the env's rate
                time.sleep(max(0.0, 1.0 / gate.fps - (time.perf_counter() - t0)))
            if from_expert[0]:
                timing["human_s"] += time.perf_counter() - t0
        step += 1
    return results, timing


def _query_plan(planner, horizon: int, action_dim: int, where: str) -> np.ndarray:
    """One env's checked ``expert_plan(horizon)``: a finite (H, A) float32 array.

    Raises:
        ExpertError: the planner raised, or answered a wrong shape or non-finite values (naming ``where``).
    """
    try:
        plan = np.asarray(planner(horizon), dtype=np.float32)
    except Exception as e:
        raise ExpertError(
            f"expert_plan({horizon}) raised {type(e).__name__}: {e} at {where}. The round stopped; every completed "
            f"episode is in the dataset. Fix the env's expert_plan() and rerun with resume=true."
        ) from e
    if plan.shape != (horizon, action_dim):
        raise ExpertError(
            f"expert_plan({horizon}) returned shape {plan.shape} at {where}; expected ({horizon}, {action_dim}) "
            "(horizon, action dim). Fix the env's expert_plan() and rerun with resume=true."
        )
    for row in plan:
        check_expert_action(row, action_dim=action_dim, where=f"{where} (expert_plan)")
    return plan

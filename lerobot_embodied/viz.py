"""Episodes and rollouts in Rerun: ``lerobot view`` and ``lerobot eval ... rerun=out.rrd``.

Entity layout (one timeline ``frame`` in steps, one ``time`` in seconds)::

    observation.image[s.<cam>]         camera frames (Hi, Wi, 3)
    observation/state/<name>           proprioceptive state, one scalar series per dimension
    observation/environment_state/...  environment state
    action/<name>                      the recorded label (datasets) or the executed action (rollouts)
    executed_action/<name>             the executed action when it differs from the label (noisy demos, DAgger)
    camera                             a rollout's rendered frame (Hi, Wi, 3) when the policy sees no camera
    policy/plan/<name>/chunk_<t>       a rollout's planned chunk whose first action is for step t, drawn ahead of
                                       the executed action (any policy with ``planned_actions()``, act, diffusion)
    policy/plan/tokens                 the action tokens decoded for each plan (TextLog at its step t; tok_vla)
    expert/action/<name>               a rollout's expert label at each step (envs with ``expert_action()``: what
                                       the suite's expert would do in the state the policy reached)
    success, reward                    scalars
    task                               the task text (TextDocument at frame 0, TextLog when it changes)

Without a viewer, ``save=PATH`` writes an ``.rrd`` file (``rerun rrd verify PATH`` checks it); ``spawn=true`` opens
the viewer instead (needs the ``rerun`` binary); ``lerobot view rrd=PATH web=true`` serves a saved recording in
Rerun's web viewer (Rerun's own ``rerun --serve-web PATH``). A rollout's recording carries a blueprint: the camera
beside one plot per action dimension that holds the executed action, the expert's label and the planned chunks.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lerobot_embodied.args import CliError

_TIMELINE = "frame"


#: The first bytes of a Rerun recording (``.rrd``): a file that starts otherwise is not the suite's to replace.
RRD_MAGIC = b"RRF2"


def check_rrd_target(save: str | Path) -> None:
    """Refuse to write a recording over anything but a missing file or an earlier Rerun recording.

    Raises:
        CliError: ``save`` is a folder, a symlink, or a file that is not an ``.rrd`` (one line naming it).
    """
    path = Path(save)
    reason = None
    if path.is_symlink():
        reason = "it is a symlink"
    elif path.is_dir():
        reason = "it is a folder"
    elif path.exists():
        with path.open("rb") as f:
            if f.read(len(RRD_MAGIC)) != RRD_MAGIC:
                reason = "it is a file that is not a Rerun recording"
    if reason is not None:
        raise CliError(
            f"refusing to write a recording over {str(path)!r}: {reason}; give a new PATH.rrd (an earlier "
            "recording at that path is replaced, nothing else is)."
        )


def _stream(app_id: str, save: str | Path | None, spawn: bool):
    """A rerun RecordingStream writing to ``save`` (an .rrd, see :func:`check_rrd_target`) or to a spawned viewer."""
    import rerun as rr

    if save is None and not spawn:
        raise CliError("Give save=PATH.rrd (no viewer needed) or spawn=true (opens the Rerun viewer).")
    if save is not None:
        check_rrd_target(save)
    rec = rr.RecordingStream(app_id)
    if save is not None:
        Path(save).parent.mkdir(parents=True, exist_ok=True)
        rec.save(str(save))
    else:
        rec.spawn()
    return rec


def _names(n: int, names: list[str] | None) -> list[str]:
    return list(names) if names and len(names) == n else [f"{i}" for i in range(n)]


def log_vector(rec, entity: str, values, names: list[str] | None = None) -> None:
    """Log a (D,) vector as D scalar series ``entity/<name>``."""
    import rerun as rr

    values = np.asarray(values, dtype=np.float64).reshape(-1)
    for name, v in zip(_names(len(values), names), values):
        rec.log(f"{entity}/{name}", rr.Scalars(float(v)))


def log_image(rec, entity: str, image) -> None:
    """Log an image given as (Hi, Wi, 3) uint8 or (3, Hi, Wi) float in [0, 1]."""
    import rerun as rr

    img = np.asarray(image)
    if img.ndim == 3 and img.shape[0] in (1, 3) and img.shape[-1] not in (1, 3):
        img = np.transpose(img, (1, 2, 0))
    if img.dtype != np.uint8:
        img = (np.clip(img, 0.0, 1.0) * 255).round().astype(np.uint8)
    rec.log(entity, rr.Image(img))


def set_frame(rec, frame: int, fps: float) -> None:
    """Move the recording's clocks to step ``frame`` (and ``frame / fps`` seconds)."""
    rec.set_time(_TIMELINE, sequence=int(frame))
    rec.set_time("time", duration=float(frame) / float(fps))


def log_task(rec, task: str, previous: str | None) -> str:
    """Log the task text when it changes; returns the current task."""
    import rerun as rr

    if task and task != previous:
        if previous is None:
            rec.log("task", rr.TextDocument(task))
        rec.log("task_log", rr.TextLog(task))
    return task


def view_dataset(
    repo_id: str,
    root: str | Path | None,
    episode: int,
    *,
    save: str | Path | None = None,
    spawn: bool = False,
) -> Path | None:
    """Log one LeRobotDataset episode (cameras, state, env state, action, executed action, task) to Rerun.

    Returns:
        The .rrd path when ``save`` is given, else None.

    Raises:
        CliError: when the episode index is out of range (the message gives the valid range).
    """
    from lerobot.datasets.dataset_metadata import LeRobotDatasetMetadata
    from lerobot.datasets.lerobot_dataset import LeRobotDataset
    from tqdm import tqdm

    n_eps = LeRobotDatasetMetadata(repo_id, root=root).total_episodes
    if not 0 <= episode < n_eps:
        raise CliError(f"episode={episode} is out of range: {repo_id} has episodes 0..{n_eps - 1}.")
    ds = LeRobotDataset(repo_id, root=root, episodes=[episode])
    rec = _stream(f"{repo_id}/episode_{episode}", save, spawn)
    features = ds.meta.features
    vector_keys = [
        k
        for k, ft in features.items()
        if ft["dtype"] in ("float32", "float64")
        and (k.startswith("observation.") or k in ("action", "executed_action"))
        and k not in ds.meta.camera_keys
    ]
    task = None
    for i in tqdm(range(len(ds)), desc=f"view episode {episode}", unit="frame"):
        item = ds[i]
        set_frame(rec, int(item["frame_index"]), ds.fps)
        for cam in ds.meta.camera_keys:
            log_image(rec, cam, item[cam].numpy())
        for key in vector_keys:
            entity = key.replace("observation.", "observation/", 1)
            log_vector(rec, entity, item[key].numpy(), features[key].get("names"))
        for key, entity in (("next.success", "success"), ("next.reward", "reward")):
            if key in item:
                log_vector(rec, entity, np.asarray(item[key], dtype=np.float64).reshape(-1)[:1], ["value"])
        task = log_task(rec, item.get("task", ""), task)
    rec.flush()
    if save is not None:
        rec.disconnect()
        return Path(save)
    return None


def planned_chunk(policy) -> np.ndarray | None:
    """The actions a policy has planned but not yet executed, (H', A) in the space of its ``select_action``
    outputs (before the postprocessor), batch row 0, or None.

    Reads the chunk the policy keeps between ``select_action`` calls: ``planned_actions()`` -> (B, H', A) or None
    when the policy offers it (rh_diffusion, tok_vla, dagger delegating to its learner), else LeRobot's queues
    (``_action_queue`` for act, ``_queues["action"]`` for diffusion).
    """
    import torch

    if hasattr(policy, "planned_actions"):
        chunk = policy.planned_actions()
        return None if chunk is None else torch.as_tensor(chunk)[0].detach().cpu().numpy()
    queue = getattr(policy, "_action_queue", None)
    if queue is None and isinstance(getattr(policy, "_queues", None), dict):
        queue = policy._queues.get("action")
    if not queue:
        return None
    return torch.stack([torch.as_tensor(a)[0] for a in queue]).detach().cpu().numpy()


def planned_tokens(policy) -> np.ndarray | None:
    """The action tokens (K,) int64 of the policy's current plan, batch row 0, or None.

    From ``planned_tokens()`` -> (B, K) or None when the policy offers it (tok_vla, dagger around tok_vla).
    """
    import torch

    tokens = policy.planned_tokens() if hasattr(policy, "planned_tokens") else None
    return None if tokens is None else torch.as_tensor(tokens)[0].detach().cpu().numpy()


#: Line colours of a rollout's action plots: the executed action, the expert's label, the planned chunks.
EXECUTED_RGB, EXPERT_RGB, PLAN_RGB = (230, 120, 20), (40, 170, 80), (150, 150, 170)


def rollout_blueprint(cameras: list[str], action_dim: int):
    """The recording's default layout: cameras and the outcome on the left, one plot per action dimension.

    Each action plot ``a[i]`` overlays the executed action (``action/i``), the expert's label (``expert/action/i``)
    and every planned chunk of that dimension (``policy/plan/i/**``), so a plan is seen ahead of what was executed.

    Args:
        cameras: image entities (``["camera"]``, ``["observation.image"]``, ...); none gives a plots-only layout.
        action_dim: A, the number of action dimensions.
    """
    import rerun.blueprint as rrb

    left = [rrb.Spatial2DView(origin=f"/{c}", name=c) for c in cameras]
    left.append(
        rrb.TimeSeriesView(origin="/", contents=["/success/**", "/reward/**"], name="success, reward")
    )
    plots = [
        rrb.TimeSeriesView(
            origin="/",
            contents=[f"/action/{i}", f"/expert/action/{i}", f"/policy/plan/{i}/**"],
            name=f"a[{i}]: executed (orange), expert (green), plans (grey)",
            plot_legend=rrb.PlotLegend(visible=False),  # one entry per planned chunk would bury the plot
        )
        for i in range(action_dim)
    ]
    state = rrb.TimeSeriesView(origin="/observation", name="observation")
    return rrb.Blueprint(
        rrb.Horizontal(rrb.Vertical(*left), rrb.Grid(*plots, state), column_shares=[1, 2]),
        collapse_panels=True,
    )


@dataclass
class RolloutRecord:
    """What one logged rollout produced (for the caller's summary)."""

    path: Path | None
    steps: int
    success: bool
    plans: int


def record_rollout(policy_path: str, env_cfg, *, seed: int, save: str | Path | None, spawn: bool = False):
    """Roll out a pretrained policy for one seeded episode and log it to Rerun.

    Logs camera, state, environment state, the executed action, the policy's planned chunk (when it keeps
    one) as series ahead of the executed action, and the expert's label in every visited state (when the env has
    ``expert_action()``). Uses LeRobot's own ``rollout`` and its ``predicted_latents_callback`` hook, which runs
    after ``select_action`` and before the env steps, so the expert is asked in the state the action is for.
    """
    import rerun as rr
    import torch
    from lerobot.envs.factory import make_env
    from lerobot.scripts.lerobot_eval import rollout

    from lerobot_embodied.loading import load_policy

    if save is not None:
        check_rrd_target(save)  # before the rollout, not after it
    loaded = load_policy(policy_path, env_cfg, device="cpu")
    policy, pre, post, env_pre, env_post = (
        loaded.policy,
        loaded.pre,
        loaded.post,
        loaded.env_pre,
        loaded.env_post,
    )
    envs = make_env(env_cfg, n_envs=1, use_async_envs=False)
    vec_env = next(iter(next(iter(envs.values())).values()))

    try:
        expert = vec_env.envs[0].get_wrapper_attr("expert_action")
    except AttributeError:
        expert = None
    # A state-only policy's rollout still shows the scene: the env's rendered frame at every step (a viewing aid;
    # the policy never sees it).
    render = None if policy.config.image_features else getattr(vec_env.envs[0], "render", None)
    frames: list[np.ndarray] = []  # (Hi, Wi, 3) uint8 at step t
    labels: list[np.ndarray] = []  # (A,) the expert's label at step t
    plans: list[tuple[int, np.ndarray]] = []
    tokens: list[tuple[int, np.ndarray]] = []  # (first step of the plan, its K action tokens)
    state = {"t": 0, "prev": 0}

    def on_action(pol) -> None:
        # Called by LeRobot's rollout after every select_action at step t. The queue shrinks by one per step and
        # grows back when a new chunk is planned; the planned remainder covers steps t+1, t+2, ...
        t = state["t"]
        state["t"] += 1
        if expert is not None:
            labels.append(np.asarray(expert(), dtype=np.float32))
        frame = None if render is None else render()
        if isinstance(frame, np.ndarray) and frame.ndim == 3:  # an env without rgb_array rendering gives None
            frames.append(frame)
        chunk = planned_chunk(pol)
        n = 0 if chunk is None else len(chunk)
        if n > 0 and n >= state["prev"]:
            plans.append((t + 1, post(torch.as_tensor(chunk)).detach().cpu().numpy()))  # (H', A) unnormalized
            codes = planned_tokens(pol)
            if codes is not None:
                tokens.append((t + 1, codes))  # (K,)
        state["prev"] = n

    with torch.no_grad():
        data = rollout(vec_env, policy, env_pre, env_post, pre, post, seeds=[seed], return_observations=True,
                       predicted_latents_callback=on_action)  # fmt: skip
    vec_env.close()
    done = data["done"][0].numpy()
    steps = int(np.argmax(done) + 1) if done.any() else len(done)
    rec = _stream(f"rollout/{policy.config.type}/{env_cfg.type}/{env_cfg.task}/seed_{seed}", save, spawn)
    obs = data["observation"]
    fps = env_cfg.fps
    action_dim = int(data["action"].shape[-1])
    cameras = [k for k, v in obs.items() if isinstance(v, torch.Tensor) and v.ndim == 5]
    rec.send_blueprint(rollout_blueprint(cameras or (["camera"] if frames else []), action_dim))
    for i in _names(action_dim, None):  # line styles the blueprint's plot names refer to
        rec.log(
            f"action/{i}",
            rr.SeriesLines(colors=[EXECUTED_RGB], widths=[2.5], names=["executed"]),
            static=True,
        )
        rec.log(f"expert/action/{i}", rr.SeriesLines(colors=[EXPERT_RGB], widths=[1.5], names=["expert"]),
                static=True)  # fmt: skip
    for t in range(steps):
        set_frame(rec, t, fps)
        if t < len(frames):
            log_image(rec, "camera", frames[t])
        for key, value in obs.items():
            if not isinstance(value, torch.Tensor):
                continue
            if value.ndim == 5:  # (B, T+1, C, Hi, Wi)
                log_image(rec, key, value[0, t].numpy())
            elif value.ndim == 3:
                log_vector(rec, key.replace("observation.", "observation/", 1), value[0, t].numpy())
        log_vector(rec, "action", data["action"][0, t].numpy())
        if t < len(labels):
            log_vector(rec, "expert/action", labels[t])
        log_vector(rec, "reward", [float(data["reward"][0, t])], ["value"])
        log_vector(rec, "success", [float(data["success"][0, t])], ["value"])
    for t0, actions in plans:
        for k, a in enumerate(actions):  # actions: (H', A)
            if t0 + k >= steps:
                break
            set_frame(rec, t0 + k, fps)
            for name, v in zip(_names(len(a), None), np.asarray(a, dtype=np.float64)):
                entity = f"policy/plan/{name}/chunk_{t0:04d}"
                if k == 0:
                    rec.log(
                        entity, rr.SeriesLines(colors=[PLAN_RGB], widths=[1.0], names=["plan"]), static=True
                    )
                rec.log(entity, rr.Scalars(float(v)))
    for t0, codes in tokens:
        if t0 < steps:
            set_frame(rec, t0, fps)
            rec.log(
                "policy/plan/tokens",
                rr.TextLog(f"chunk_{t0:04d} K={len(codes)}: {' '.join(map(str, codes))}"),
            )
    rec.flush()
    if save is not None:
        rec.disconnect()
    success = bool(data["success"][0, :steps].any())
    return RolloutRecord(Path(save) if save else None, steps, success, len(plans))


def _free_port() -> int:
    import socket

    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


def port_in_use(port: int) -> bool:
    """Whether another program listens on TCP ``port`` (any address): binding it fails."""
    import socket

    with socket.socket() as sock:
        sock.setsockopt(
            socket.SOL_SOCKET, socket.SO_REUSEADDR, 1
        )  # a closed connection's TIME_WAIT is not busy
        try:
            sock.bind(("0.0.0.0", port))
        except OSError:
            return True
    return False


#: What Rerun's own web-viewer page holds (rerun-sdk's bundled index.html): the readiness probe's proof that the
#: server answering on the port is Rerun's, not another program's.
RERUN_PAGE_MARK = "<title>Rerun Viewer</title>"


@dataclass
class WebViewer:
    """A running ``rerun --serve-web`` process and the URL that opens its recording."""

    process: object  # subprocess.Popen
    url: str

    def stop(self) -> None:
        """Terminate the server and the ``rerun`` binary it runs (its own process group; idempotent)."""
        import contextlib
        import os
        import signal
        import subprocess

        with contextlib.suppress(ProcessLookupError):
            os.killpg(self.process.pid, signal.SIGTERM)
        with contextlib.suppress(subprocess.TimeoutExpired):
            self.process.wait(timeout=10)
        with contextlib.suppress(ProcessLookupError):  # whatever of the group is left (the binary may linger)
            os.killpg(self.process.pid, signal.SIGKILL)
        self.process.wait()


def serve_web(
    rrd: str | Path, *, web_port: int = 9090, grpc_port: int = 9876, timeout: float = 60.0
) -> WebViewer:
    """Serve a saved recording in Rerun's web viewer: Rerun's own ``rerun --serve-web PATH`` (rerun-sdk's CLI).

    Returns once the HTTP server answers with Rerun's own page (:data:`RERUN_PAGE_MARK`). A port of 0 picks a free
    one; a port another program listens on is refused before anything starts.

    Raises:
        CliError: the file is missing, a port is in use, or Rerun's server did not come up within ``timeout``
            seconds (its log is named).
    """
    import contextlib
    import subprocess
    import sys
    import tempfile
    import time
    import urllib.parse
    import urllib.request

    rrd = Path(rrd)
    if not rrd.is_file():
        raise CliError(
            f"rrd={rrd} is not a file; give a recording saved by `lerobot eval ... rerun=PATH.rrd`."
        )
    for key, port in (("web_port", web_port), ("grpc_port", grpc_port)):
        if port and port_in_use(port):
            raise CliError(
                f"{key}={port} is in use by another program; give another {key}=N, or {key}=0 for a free one."
            )
    web_port, grpc_port = web_port or _free_port(), grpc_port or _free_port()
    log = Path(tempfile.mkstemp(prefix="rerun_web_", suffix=".log")[1])
    cmd = [sys.executable, "-m", "rerun", "--serve-web", str(rrd), "--web-viewer-port", str(web_port),
           "--port", str(grpc_port)]  # fmt: skip
    # Its own session: `python -m rerun` runs the `rerun` binary as a child, and stop() ends the whole group.
    proc = subprocess.Popen(cmd, stdout=log.open("w"), stderr=subprocess.STDOUT, start_new_session=True)
    grpc = urllib.parse.quote(f"rerun+http://127.0.0.1:{grpc_port}/proxy", safe="")
    viewer = WebViewer(proc, f"http://127.0.0.1:{web_port}/?url={grpc}")
    deadline = time.monotonic() + timeout
    answer = "nothing answers on it"
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise CliError(f"`{' '.join(cmd)}` exited with status {proc.returncode}; see {log}.")
        try:
            with urllib.request.urlopen(f"http://127.0.0.1:{web_port}/", timeout=2) as page:
                if RERUN_PAGE_MARK in page.read().decode("utf-8", "replace"):
                    return viewer
            answer = "another program answers on it"  # took the port after the check: rerun will exit
        except OSError:
            answer = "nothing answers on it"
        # wait on rerun's exit, a quarter second at most, before asking the port again
        with contextlib.suppress(subprocess.TimeoutExpired):
            proc.wait(timeout=0.25)
    viewer.stop()
    raise CliError(
        f"Rerun's web viewer did not come up on web_port={web_port} within {timeout:.0f} s ({answer}); see {log}."
    )

"""The do-nothing floor beside ``lerobot eval``'s success: ``success k/N [Wilson], floor f/N, beyond k'/(N-f)``.

After LeRobot's ``lerobot-eval`` writes ``eval_info.json``, :func:`eval_floor_line` steps the suite env with zero
actions on the same seeds (episode ``j`` ran with ``seed + j``, :func:`lerobot_env_embodied.do_nothing_floor`) and
says how many of the successes a policy that never moves would also have had.
"""

from __future__ import annotations

import json
import time
from collections.abc import Sequence
from pathlib import Path

SUITE_ENV_TYPES = (
    "fetch",
    "obstacle",
    "embodied_metaworld",
)  # env types with a known do-nothing floor (ours)


def floor_summary(successes: Sequence[bool], floor: Sequence[bool]) -> str:
    """One line from paired (N,) outcomes: the policy's successes and the floor's, on the same seeds.

    ``success k/N = r [lo, hi] (95% Wilson); do-nothing floor f/N of those seeds; beyond the floor k'/(N-f)``.
    """
    from lerobot_embodied_eval.intervals import proportion_ci

    if len(successes) != len(floor) or not successes:
        raise ValueError(
            f"successes and floor must be paired and non-empty: got {len(successes)}, {len(floor)}."
        )
    n, k, f = len(successes), sum(map(bool, successes)), sum(map(bool, floor))
    beyond = sum(1 for s, z in zip(successes, floor, strict=True) if s and not z)
    ci = proportion_ci(k, n)
    return (
        f"success {k}/{n} = {k / n:.2f} [{ci.low:.2f}, {ci.high:.2f}] (95% Wilson); do-nothing floor {f}/{n} of "
        f"those seeds; beyond the floor {beyond}/{n - f}"
    )


def find_eval_info(output_dir: str | None, since: float) -> Path | None:
    """``output_dir/eval_info.json``, else the newest ``outputs/eval/**/eval_info.json`` written after ``since``."""
    if output_dir:
        path = Path(output_dir) / "eval_info.json"
        return path if path.is_file() else None
    found = [p for p in Path("outputs/eval").glob("**/eval_info.json") if p.stat().st_mtime >= since]
    return max(found, key=lambda p: p.stat().st_mtime) if found else None


#: Written beside ``eval_info.json`` by ``lerobot eval`` (suite envs): ``{"seeds": [...], "solved": [...]}``.
FLOOR_FILE = "floor.json"


def eval_floor_line(
    eval_info: Path, env_cfg, seed: int, floor: Sequence[bool] | None = None, save: bool = False
) -> str:
    """The floor line for the first task of a ``lerobot-eval`` ``eval_info.json`` run with ``--seed=seed``
    (``floor``: the do-nothing floor of those seeds when already known, e.g. from :func:`floor_in_background`;
    ``save``: also write it to :data:`FLOOR_FILE` beside ``eval_info.json``)."""
    from lerobot_env_embodied import do_nothing_floor

    successes = [bool(s) for s in json.loads(eval_info.read_text())["per_task"][0]["metrics"]["successes"]]
    seeds = [seed + j for j in range(len(successes))]
    if floor is None or len(floor) != len(seeds):
        floor = do_nothing_floor(env_cfg, seeds)
    if save:
        from lerobot_embodied.durable import atomic_write_json

        atomic_write_json(eval_info.parent / FLOOR_FILE, {"seeds": seeds, "solved": [bool(z) for z in floor]})
    return floor_summary(successes, floor)


def floor_in_background(env_cfg, seeds: Sequence[int]):
    """Start :func:`lerobot_env_embodied.do_nothing_floor` of ``seeds`` in a forked process, so its zero-action
    episodes (~0.2 CPU-s each on FetchPush, as much as a batched policy episode) run on another core while
    lerobot-eval's rollouts run here; returns a function that waits for the (N,) floor (None if the child failed:
    the caller then steps it itself). Where ``fork`` is not available it returns the floor computed at once."""
    import multiprocessing as mp

    from lerobot_env_embodied import do_nothing_floor

    seeds = [int(s) for s in seeds]
    if "fork" not in mp.get_all_start_methods():
        floor = do_nothing_floor(env_cfg, seeds)
        return lambda: floor
    ctx = mp.get_context("fork")
    receive, send = ctx.Pipe(duplex=False)

    def work() -> None:
        try:
            send.send(do_nothing_floor(env_cfg, seeds))
        except BaseException:  # the parent steps the floor itself
            send.send(None)

    proc = ctx.Process(target=work, daemon=True)
    proc.start()
    send.close()

    def result() -> list[bool] | None:
        try:
            floor = receive.recv()
        except EOFError:  # the child died without an answer
            floor = None
        proc.join()
        return floor

    return result


def now() -> float:
    """Wall-clock time, a little early (file systems keep mtimes coarser than time.time())."""
    return time.time() - 2.0

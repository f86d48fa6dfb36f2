"""Ray rollouts under faults, and ``lerobot compare backend=ray`` against the serial run (slow: Ray restarts a
worker process, which imports torch and LeRobot again)."""

import os
import signal
from pathlib import Path

import pytest
from lerobot_env_embodied import FetchEnv
from rollout_helpers import save_tiny_rh_diffusion

from lerobot_embodied.commands.compare import compare_main
from lerobot_embodied.durable import read_log
from lerobot_embodied.rollouts.episodes import SerialRollouts
from lerobot_embodied.rollouts.evaluate import eval_tasks
from lerobot_embodied.rollouts.ray_backend import RayRollouts

pytestmark = pytest.mark.slow


def test_a_worker_killed_mid_episode_has_its_episode_retried_and_counted_once(tmp_path):
    env_cfg = FetchEnv(task="FetchReach-v4")
    # 40 denoising steps per plan: an episode takes about a second, so a kill lands inside one.
    ckpt = save_tiny_rh_diffusion(tmp_path / "pretrained_model", env_cfg, num_inference_steps=40)
    tasks = eval_tasks(ckpt, seed=100, n_episodes=6)
    with SerialRollouts(env_cfg) as serial:
        expected = {t.key: r for t, r in serial.map(tasks)}
    pool = RayRollouts(env_cfg, workers=2)
    try:
        # at the driver's priority, not Ray's default niceness 15 (starved on a busy host)
        assert [os.getpriority(os.PRIO_PROCESS, p) for p in pool.worker_pids()] == [0, 0]
        got, killed = {}, None
        for i, (task, rec) in enumerate(pool.map(tasks)):
            assert task.key not in got  # each key once
            got[task.key] = rec
            if i == 1:  # both workers have just been handed their second episode: kill one inside it
                killed = pool.ran_by[next(iter(got))]
                os.kill(killed, signal.SIGKILL)
        assert got == expected  # every seed exactly once, each record the serial run's
        assert pool.retried  # the killed worker's episode ran again, on its restarted process
        after = [pool.ran_by[k] for k in pool.retried]
        assert killed not in after and killed not in pool.worker_pids()
    finally:
        pool.close()


def test_compare_on_ray_writes_the_serial_records(reach_checkpoint, tmp_path):
    """Arm a a checkpoint folder (shipped to the workers), arm b a Hub-style cache id (resolved by each worker)."""
    from lerobot_embodied import hub

    env_cfg = FetchEnv(task="FetchReach-v4")
    other = save_tiny_rh_diffusion(tmp_path / "b" / "pretrained_model", env_cfg, num_inference_steps=2)
    files = {f.name: f for f in Path(other).iterdir() if f.is_file()}
    # into $HF_HOME (the test's own cache), which the local workers inherit
    hub.push_folder(files, "rollouts-test/tiny_b")
    base = [f"policy_a={reach_checkpoint}", "policy_b=rollouts-test/tiny_b", "env=fetch",
            "env.task=FetchReach-v4", "trials=3", "seed=40"]  # fmt: skip
    assert compare_main([*base, f"out={tmp_path / 'serial'}"]) == 0
    assert compare_main([*base, "backend=ray", "workers=2", f"out={tmp_path / 'ray'}"]) == 0
    serial = {(r["block"], r["arm"]): r for r in read_log(tmp_path / "serial" / "episodes.jsonl")}
    ray = {(r["block"], r["arm"]): r for r in read_log(tmp_path / "ray" / "episodes.jsonl")}
    assert len(serial) == 6 and ray == serial

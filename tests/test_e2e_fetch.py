"""End to end on the fetch task: record expert demos, train LeRobot's own policies on them, evaluate.

Covers ``lerobot record-demos`` (dataset features, episode count, seeds, DART-style noise), native
``lerobot-train --env.type=fetch`` (with in-training evaluation) and ``lerobot-eval --env.type=fetch`` found by plugin
discovery alone, and the front door's ``lerobot train`` / ``lerobot eval``.
"""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from rerun_readback import rrd_rows

BIN = Path(sys.executable).parent
# Our own policy through LeRobot's native scripts (issue 18 item 10: rh_diffusion through lerobot-eval in the
# default tier); LeRobot's own policies on our env are covered by the ACT tests below.
TINY_RH_DIFFUSION = [
    "--policy.type=rh_diffusion",
    "--policy.down_dims=[16,32]",
    "--policy.state_encoder_dim=16",
    "--policy.diffusion_step_embed_dim=16",
    "--policy.num_inference_steps=2",
    "--policy.device=cpu",
]


def _run(cmd: list[str], cwd: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    proc = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, (
        f"{' '.join(cmd)}\nSTDOUT\n{proc.stdout[-4000:]}\nSTDERR\n{proc.stderr[-4000:]}"
    )
    return proc


@pytest.fixture(scope="module")
def push_demos(recorded_demos):
    d = recorded_demos("FetchPush-v4", 3, 7, repo_id="local/fetch_push")
    return d.root, d.summary


def test_recorded_dataset_loads_with_features_episodes_and_seeds(push_demos):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    root, summary = push_demos
    ds = LeRobotDataset("local/fetch_push", root=root)
    assert ds.num_episodes == 3 and summary["episodes"] == 3
    assert ds.num_frames == summary["frames"]
    for key in (
        "observation.state",
        "observation.environment_state",
        "action",
        "executed_action",
        "episode_seed",
    ):
        assert key in ds.features, key
    assert ds.features["action"]["shape"] == (4,)
    item = ds[0]
    assert item["task"] == "push the block to the red target"
    seeds = sorted({int(np.asarray(s).reshape(-1)[0]) for s in ds.hf_dataset["episode_seed"]})
    assert seeds == [7, 8, 9]
    # Without noise the executed action is the label.
    assert np.allclose(np.stack(ds.hf_dataset["action"]), np.stack(ds.hf_dataset["executed_action"]))


def test_action_noise_is_injected_into_execution_only_and_reproducible(tmp_path):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset
    from lerobot.envs.configs import EnvConfig

    from lerobot_embodied.record import RecordDemosConfig, record_demos

    env_cfg = EnvConfig.get_choice_class("fetch")(task="FetchReach-v4")
    actions = []
    for name in ("a", "b"):
        cfg = RecordDemosConfig(
            env=env_cfg,
            episodes=1,
            repo_id=f"local/{name}",
            root=str(tmp_path / name),
            seed=3,
            action_noise=0.1,
        )
        root, _ = record_demos(cfg)
        ds = LeRobotDataset(f"local/{name}", root=root)
        label = np.stack(ds.hf_dataset["action"])
        executed = np.stack(ds.hf_dataset["executed_action"])
        assert not np.allclose(label, executed)
        assert np.abs(executed - label).max() < 1.0
        actions.append(executed)
    np.testing.assert_array_equal(actions[0], actions[1])


def test_existing_root_is_refused_and_kept(push_demos):
    from lerobot.envs.configs import EnvConfig

    from lerobot_embodied.args import CliError
    from lerobot_embodied.record import RecordDemosConfig, record_demos

    root, _ = push_demos
    before = sorted(p.name for p in root.rglob("*"))
    env_cfg = EnvConfig.get_choice_class("fetch")(task="FetchPush-v4")
    with pytest.raises(CliError, match="already exists"):
        record_demos(RecordDemosConfig(env=env_cfg, episodes=1, repo_id="local/fetch_push", root=str(root)))
    assert sorted(p.name for p in root.rglob("*")) == before


def test_pixel_observations_are_recorded(tmp_path):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from lerobot_embodied.cli import main

    root = tmp_path / "reach_px"
    rc = main(
        [
            "record-demos",
            "env=fetch",
            "env.task=FetchReach-v4",
            "obs_type=pixels_agent_pos",
            "env.observation_height=48",
            "env.observation_width=48",
            "episodes=1",
            "repo_id=local/reach_px",
            f"root={root}",
        ]
    )
    assert rc == 0
    ds = LeRobotDataset("local/reach_px", root=root)
    assert ds.features["observation.image"]["shape"] == (48, 48, 3)
    assert ds[0]["observation.image"].shape == (3, 48, 48)


def test_native_lerobot_train_and_eval_with_env_type_fetch(push_demos, tmp_path):
    root, _ = push_demos
    out = tmp_path / "train"
    _run(
        [
            str(BIN / "lerobot-train"),
            *TINY_RH_DIFFUSION,
            "--dataset.repo_id=local/fetch_push",
            f"--dataset.root={root}",
            "--env.type=fetch",
            "--env.task=FetchPush-v4",
            "--env_eval_freq=2",
            "--eval.n_episodes=1",
            "--eval.batch_size=1",
            "--eval.use_async_envs=false",
            "--steps=2",
            "--batch_size=4",
            "--save_freq=2",
            "--num_workers=0",
            f"--output_dir={out}",
            "--policy.push_to_hub=false",
            "--wandb.enable=false",
        ],
        cwd=tmp_path,
    )
    ckpt = out / "checkpoints" / "000002" / "pretrained_model"
    assert (ckpt / "model.safetensors").exists() and (ckpt / "config.json").exists()
    eval_dir = tmp_path / "eval"
    _run(
        [
            str(BIN / "lerobot-eval"),
            f"--policy.path={ckpt}",
            "--env.type=fetch",
            "--env.task=FetchPush-v4",
            "--eval.n_episodes=2",
            "--eval.batch_size=1",
            "--eval.use_async_envs=false",
            f"--output_dir={eval_dir}",
        ],
        cwd=tmp_path,
    )
    info = json.loads((eval_dir / "eval_info.json").read_text())
    per_episode = info["per_task"][0]["metrics"]["successes"]
    assert len(per_episode) == 2


@pytest.fixture(scope="module")
def act_checkpoint(recorded_demos, tiny_checkpoint):
    """A tiny ACT trained 2 steps through the front door (`lerobot train`)."""
    demos = recorded_demos("FetchPush-v4", 3, 7, repo_id="local/fetch_push")
    return tiny_checkpoint(demos, ["policy=act", "policy.dim_model=32", "policy.n_heads=2",
                                   "policy.dim_feedforward=64", "policy.n_encoder_layers=1",
                                   "policy.n_decoder_layers=1", "policy.chunk_size=4", "policy.n_action_steps=4",
                                   "policy.use_vae=false", "policy.device=cpu", "batch_size=4", "num_workers=0"],
                           2).out  # fmt: skip


def test_front_door_train_then_eval(act_checkpoint, tmp_path):
    """``lerobot eval`` prints the floor line the README promises, computed on the seeds lerobot-eval really ran:
    seeds 1008, 1009 in one 2-env batch; 1009 starts solved, so the 2-step ACT succeeds there and (untrained)
    not on 1008; a floor taken on shifted seeds (1009, 1010) would count that success as beyond the floor."""
    from eval_checks import check_fetch_metrics, metrics
    from lerobot_env_embodied import FetchEnv, do_nothing_floor

    ckpt = act_checkpoint / "checkpoints" / "000002" / "pretrained_model"
    eval_dir = tmp_path / "act_eval"
    proc = _run(
        [str(BIN / "lerobot"), "eval", f"policy.path={ckpt}", "env=fetch", "env.task=FetchPush-v4",
         "eval.n_episodes=2", "eval.batch_size=2", "seed=1008", f"output_dir={eval_dir}"],
        cwd=tmp_path,
    )  # fmt: skip
    m = metrics(eval_dir)
    check_fetch_metrics(m, n=2)
    assert do_nothing_floor(FetchEnv(task="FetchPush-v4"), [1008, 1009]) == [False, True]
    assert m["successes"] == [False, True], proc.stdout[-2000:]
    assert proc.stdout.strip().splitlines()[-1] == (
        "success 1/2 = 0.50 [0.09, 0.91] (95% Wilson); do-nothing floor 1/2 of those seeds; beyond the floor 0/1"
    )


def test_pushed_policy_loads_offline_by_id_evaluates_and_keeps_old_revisions(act_checkpoint, tmp_path):
    hf_home = tmp_path / "hf_home"
    env = {**os.environ, "HF_HOME": str(hf_home), "HF_HUB_OFFLINE": "1"}
    env.pop("HF_HUB_CACHE", None)

    def run(cmd):
        proc = subprocess.run(cmd, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600)
        assert proc.returncode == 0, f"{cmd}\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}"
        return proc.stdout

    out1 = run([str(BIN / "lerobot"), "push", str(act_checkpoint), "local/fetch_push_act", "-m", "first"])
    commit1 = out1.split("revision ")[1].split()[0]
    snap = hf_home / "hub" / "models--local--fetch_push_act" / "snapshots" / commit1
    names = {p.name for p in snap.iterdir()}
    assert {"config.json", "model.safetensors", "train_config.json", "README.md"} <= names
    assert any(n.startswith("policy_preprocessor") for n in names)
    card = (snap / "README.md").read_text()
    assert "library_name: lerobot" in card and "local/fetch_push" in card

    # A fresh process loads it by id, offline, with LeRobot's own loaders.
    code = (
        "from lerobot.policies.act.modeling_act import ACTPolicy\n"
        "from lerobot.policies.factory import make_pre_post_processors\n"
        "p = ACTPolicy.from_pretrained('local/fetch_push_act')\n"
        "pre, post = make_pre_post_processors(p.config, pretrained_path='local/fetch_push_act')\n"
        "print('loaded', type(p).__name__, len(pre.steps))\n"
    )
    assert "loaded ACTPolicy" in run([sys.executable, "-c", code])

    eval_dir = tmp_path / "eval"
    run([str(BIN / "lerobot-eval"), "--policy.path=local/fetch_push_act", "--env.type=fetch",
         "--env.task=FetchPush-v4", "--eval.n_episodes=1", "--eval.batch_size=1", "--eval.use_async_envs=false",
         f"--output_dir={eval_dir}"])  # fmt: skip
    assert (eval_dir / "eval_info.json").exists()

    out2 = run([str(BIN / "lerobot"), "push", str(act_checkpoint), "local/fetch_push_act", "-m", "second",
                "--eval-info", str(eval_dir / "eval_info.json")])  # fmt: skip
    commit2 = out2.split("revision ")[1].split()[0]
    assert commit2 != commit1
    listing = run([str(BIN / "lerobot"), "hub", "ls", "local/fetch_push_act"])
    assert commit1 in listing and commit2 in listing
    pulled = run([str(BIN / "lerobot"), "pull", "local/fetch_push_act", "--revision", commit1]).strip()
    assert pulled.endswith(commit1)
    card2 = (
        hf_home / "hub" / "models--local--fetch_push_act" / "snapshots" / commit2 / "README.md"
    ).read_text()
    assert "## Evaluation" in card2 and "Wilson" in card2


def test_view_dataset_episode_in_rerun(tmp_path):
    from lerobot_embodied.cli import main

    root = tmp_path / "reach_px"
    assert main(["record-demos", "env=fetch", "env.task=FetchReach-v4", "obs_type=pixels_agent_pos",
                 "env.observation_height=32", "env.observation_width=32", "episodes=2", "repo_id=local/reach_px",
                 f"root={root}", "action_noise=0.05"]) == 0  # fmt: skip
    rrd = tmp_path / "ep1.rrd"
    assert (
        main(["view", "dataset.repo_id=local/reach_px", f"dataset.root={root}", "episode=1", f"save={rrd}"])
        == 0
    )
    rows = rrd_rows(rrd)
    assert rows["/observation.image"] == 50
    assert (
        rows["/observation/state/gripper_x"] == 50  # the env's own entry names (Fetch's observation layout)
        and rows["/observation/environment_state/goal_minus_gripper_x"] == 50
    )
    assert rows["/action/action_0"] == 50 and rows["/executed_action/action_0"] == 50
    assert rows["/task"] == 1
    assert (
        main(["view", "dataset.repo_id=local/reach_px", f"dataset.root={root}", "episode=5", f"save={rrd}"])
        == 2
    )


def test_eval_rollout_in_rerun_shows_the_planned_chunk(act_checkpoint, tmp_path):
    rrd = tmp_path / "rollout.rrd"
    ckpt = act_checkpoint / "checkpoints" / "000002" / "pretrained_model"
    proc = _run(
        [str(BIN / "lerobot"), "eval", f"policy.path={ckpt}", "env=fetch", "env.task=FetchPush-v4",
         "eval.n_episodes=1", "eval.batch_size=1", f"output_dir={tmp_path / 'ev'}", f"rerun={rrd}"],
        cwd=tmp_path,
    )  # fmt: skip
    assert "Rerun: logged 1 rollout" in proc.stdout
    rows = rrd_rows(rrd)
    assert rows["/action/0"] == 50 and rows["/observation/state/0"] == 50
    plans = [e for e in rows if e.startswith("/policy/plan/0/chunk_")]
    # ACT with chunk_size = n_action_steps = 4 re-plans every 4 steps: 13 chunks over 50 steps.
    assert len(plans) == 13
    assert rows["/camera"] == 50  # a state-only policy's rollout shows the rendered scene


def test_pushed_dataset_loads_offline_by_id(push_demos, tmp_path):
    root, _ = push_demos
    hf_home = tmp_path / "hf_home"
    env = {**os.environ, "HF_HOME": str(hf_home), "HF_HUB_OFFLINE": "1"}
    for var in ("HF_HUB_CACHE", "HF_LEROBOT_HOME"):
        env.pop(var, None)
    push = subprocess.run([str(BIN / "lerobot"), "push", str(root), "local/fetch_push_demos"], env=env,
                          capture_output=True, text=True, timeout=300)  # fmt: skip
    assert push.returncode == 0, push.stderr[-3000:]
    code = (
        "from lerobot.datasets.lerobot_dataset import LeRobotDataset\n"
        "ds = LeRobotDataset('local/fetch_push_demos')\n"
        "print('episodes', ds.num_episodes, 'frames', ds.num_frames)\n"
        "ds = LeRobotDataset('local/fetch_push_demos', revision='main')\n"
        "print('main ok', ds[0]['action'].shape)\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "episodes 3" in proc.stdout and "main ok" in proc.stdout
    assert (hf_home / "lerobot" / "hub" / "datasets--local--fetch_push_demos" / "refs" / "v3.0").is_file()


def test_front_door_compare_writes_report_and_rerun_recordings(act_checkpoint, tmp_path):
    ckpt = act_checkpoint / "checkpoints" / "000002" / "pretrained_model"
    out, rr_dir = tmp_path / "cmp", tmp_path / "rr"
    proc = _run(
        [str(BIN / "lerobot"), "compare", f"policy_a={ckpt}", f"policy_b={ckpt}", "env=fetch",
         "env.task=FetchPush-v4", "env.episode_length=20", "trials=2", f"out={out}", "device=cpu",
         f"rerun={rr_dir}"],
        cwd=tmp_path,
    )  # fmt: skip
    for name in ("report.md", "report.json", "episodes.jsonl", "forest.png"):
        assert (out / name).stat().st_size > 0, name
    assert "Rerun: policy_a" in proc.stdout and "Rerun: policy_b" in proc.stdout
    for arm in ("policy_a", "policy_b"):
        rows = rrd_rows(rr_dir / f"{arm}.rrd")
        assert rows["/action/0"] == 20

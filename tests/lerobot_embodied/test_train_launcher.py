"""`lerobot train launcher=accelerate num_processes=N` (issue 21 part 1): the multi-process command it builds, its
refusals, and (slow tier) a real 2-process DDP run on CPU (gloo) that writes a checkpoint lerobot-eval can load."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from lerobot_embodied.args import CliError, split_own
from lerobot_embodied.commands.train import TrainOptions
from lerobot_embodied.training import launch_command

BIN = Path(sys.executable).parent


def test_cpu_uses_torchrun_and_gpus_use_accelerate():
    flags = ["--policy.type=rh_diffusion", "--steps=4"]
    cpu = launch_command(flags, 2, gpus=0)
    assert cpu[1:6] == ["-m", "torch.distributed.run", "--standalone", "--nproc_per_node", "2"]
    assert cpu[6:] == ["-m", "lerobot.scripts.lerobot_train", *flags]
    gpu = launch_command(flags, 2, gpus=2)
    assert gpu[1:6] == ["-m", "accelerate.commands.launch", "--multi_gpu", "--num_processes", "2"]


@pytest.mark.parametrize(
    ("tokens", "needle"),
    [(["num_processes=2"], "needs launcher=accelerate"), (["launcher=ray"], "launcher must be none or accelerate"),
     (["launcher=accelerate", "num_processes=0"], "num_processes must be a positive integer")],
)  # fmt: skip
def test_bad_launcher_options_name_the_fix(tokens, needle):
    with pytest.raises(CliError, match=needle):
        split_own(TrainOptions, tokens, command="train")


def test_launcher_tokens_are_taken_out():
    own, rest = split_own(
        TrainOptions, ["steps=2", "launcher=accelerate", "num_processes=2"], command="train"
    )
    assert rest == ["steps=2"] and (own.launcher, own.num_processes) == ("accelerate", 2)


@pytest.mark.slow  # two training processes and a lerobot-eval
@pytest.mark.timeout(900)
def test_two_process_training_writes_a_checkpoint_that_evaluates(tmp_path, recorded_demos):
    root = recorded_demos("FetchReach-v4", 2, 0, repo_id="local/reach").root
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    out = tmp_path / "out"
    proc = subprocess.run(
        [str(BIN / "lerobot"), "train", "launcher=accelerate", "num_processes=2", "policy=rh_diffusion",
         "policy.down_dims=[16,32]", "policy.state_encoder_dim=16", "policy.diffusion_step_embed_dim=16",
         "dataset.repo_id=local/reach", f"dataset.root={root}", "steps=4", "batch_size=4", "save_freq=4",
         "log_freq=1", f"output_dir={out}"],
        env=env, capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    log = proc.stdout + proc.stderr
    assert proc.returncode == 0, log[-3000:]
    assert "Effective batch size: 4 x 2 = 8" in log  # two ranks
    ckpt = out / "checkpoints" / "000004" / "pretrained_model"
    assert (ckpt / "model.safetensors").exists()
    ev = subprocess.run(
        [str(BIN / "lerobot"), "eval", f"policy.path={ckpt}", "env=fetch", "env.task=FetchReach-v4",
         "eval.n_episodes=1", "eval.batch_size=1", f"output_dir={tmp_path / 'eval'}"],
        env=env, capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert ev.returncode == 0, (ev.stdout + ev.stderr)[-3000:]
    assert (
        len(
            json.loads((tmp_path / "eval" / "eval_info.json").read_text())["per_task"][0]["metrics"][
                "successes"
            ]
        )
        == 1
    )


@pytest.mark.slow  # three training processes (two of them DDP ranks), ~2 min on 2 cores
@pytest.mark.timeout(900)
def test_two_ranks_of_batch_b_train_like_one_process_of_batch_2b(tmp_path, recorded_demos):
    """DDP averages the two ranks' gradients of b samples each; accelerate hands rank r every other batch of
    LeRobot's sample order, so the first 2b samples are the single process's first batch of 2b. For the
    deterministic mlp (no noise, no dropout) the weights after 3 steps are the same up to float rounding."""
    from safetensors.torch import load_file

    root = recorded_demos("FetchReach-v4", 2, 0, repo_id="local/reach").root
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    # no warm-up, so the three steps move the weights at the full lr (1e-3)
    common = ["policy=mlp", "policy.hidden_dims=[32,32]", "policy.scheduler_warmup_steps=0",
              "dataset.repo_id=local/reach", f"dataset.root={root}",
              "steps=3", "save_freq=1", "log_freq=1", "seed=0", "num_workers=0"]  # fmt: skip
    runs = {"two": ["launcher=accelerate", "num_processes=2", "batch_size=4"],
            "one": ["fast_data=false", "batch_size=8"]}  # fmt: skip
    for name, extra in runs.items():
        proc = subprocess.run([str(BIN / "lerobot"), "train", *common, *extra, f"output_dir={tmp_path / name}"],
                              env=env, capture_output=True, text=True, timeout=600)  # fmt: skip
        assert proc.returncode == 0, (proc.stdout + proc.stderr)[-3000:]

    def weights(name: str, step: int) -> dict:
        return load_file(
            tmp_path / name / "checkpoints" / f"{step:06d}" / "pretrained_model" / "model.safetensors"
        )

    two, one, first = weights("two", 3), weights("one", 3), weights("one", 1)
    assert two.keys() == one.keys()
    gap = max(float((two[k] - one[k]).abs().max()) for k in one)
    moved = max(float((one[k] - first[k]).abs().max()) for k in one)
    assert gap < 1e-6 and moved > 1e-3, (gap, moved)  # the same steps, and the steps did something


@pytest.mark.slow  # two tok_vla ranks (each builds the tiny VLM), ~2-3 min on 2 cores
@pytest.mark.timeout(900)
def test_tok_vla_trains_as_two_ddp_ranks(tmp_path):
    """DDP raises on the second step when a parameter got no gradient in the first (unused parameters): two steps
    of two tok_vla ranks finishing says every parameter is used, and rank 0's checkpoint loads."""
    from lerobot_policy_tok_vla.modeling_tok_vla import TokVLAPolicy
    from tok_vla_helpers import make_pixel_dataset

    root = make_pixel_dataset(tmp_path / "ds")
    out = tmp_path / "out"
    proc = subprocess.run(
        [str(BIN / "lerobot"), "train", "launcher=accelerate", "num_processes=2", "policy=tok_vla",
         "policy.device=cpu", "policy.chunk_size=8", "policy.n_action_steps=4", "dataset.repo_id=local/tok_px",
         f"dataset.root={root}", "steps=2", "batch_size=4", "save_freq=2", "log_freq=1", "num_workers=0",
         f"output_dir={out}"],
        env={**os.environ, "OMP_NUM_THREADS": "1"}, capture_output=True, text=True, timeout=800,
    )  # fmt: skip
    log = proc.stdout + proc.stderr
    assert proc.returncode == 0, log[-3000:]
    assert "Effective batch size: 4 x 2 = 8" in log  # two ranks
    policy = TokVLAPolicy.from_pretrained(out / "checkpoints" / "000002" / "pretrained_model")
    assert policy.config.chunk_size == 8

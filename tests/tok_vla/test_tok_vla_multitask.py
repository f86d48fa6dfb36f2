"""Multi-task (slow): one tiny tok_vla trained on FetchReach + FetchPush pixel demos with their instructions.

The same weights are evaluated on each task with its own instruction (success with Wilson intervals, printed) and
on FetchReach with FetchPush's instruction. Asserted: the loss falls, and on recorded FetchReach frames the
FetchReach instruction gives chunks closer to the expert's labels than the FetchPush instruction does on the same
observations (learned instruction conditioning; a policy that ignored the prompt, or an untrained one, would not
show it reliably). Success numbers are reported, not asserted (a random-init backbone on 32 px images learns little
in a CPU budget). Sizes: TOK_VLA_MT_EPISODES (20 per task), TOK_VLA_MT_STEPS (800), TOK_VLA_MT_EVAL (10).
"""

from __future__ import annotations

import json
import os

import pytest
import torch
from lerobot.configs.types import FeatureType, PolicyFeature
from lerobot.utils.constants import ACTION, OBS_IMAGE, OBS_STATE
from lerobot_policy_tok_vla import TokVLAConfig
from lerobot_policy_tok_vla.modeling_tok_vla import TokVLAPolicy
from tok_vla_helpers import record_fetch

pytestmark = pytest.mark.slow
pytest.importorskip("lerobot_env_embodied")

TASKS = ("FetchReach-v4", "FetchPush-v4")
EPISODES = int(os.environ.get("TOK_VLA_MT_EPISODES", "20"))
STEPS = int(os.environ.get("TOK_VLA_MT_STEPS", "800"))
EVAL_EPISODES = int(os.environ.get("TOK_VLA_MT_EVAL", "10"))
KEEP = (OBS_IMAGE, OBS_STATE, ACTION, "task")


class _Keep(torch.utils.data.Dataset):
    """The keys both tasks share (their environment states differ in size)."""

    def __init__(self, ds):
        self.ds = ds

    def __len__(self):
        return len(self.ds)

    def __getitem__(self, i):
        item = self.ds[i]
        return {k: item[k] for k in KEEP}


def _combined_stats(metas) -> dict:
    out = {}
    for key in (OBS_STATE, ACTION):
        lo = torch.stack([torch.as_tensor(m.stats[key]["min"]) for m in metas]).min(0).values
        hi = torch.stack([torch.as_tensor(m.stats[key]["max"]) for m in metas]).max(0).values
        out[key] = {"min": lo, "max": hi}
    return out


def _evaluate(policy, pre, post, task: str, n: int, instruction: str | None) -> list[bool]:
    from lerobot.envs.configs import EnvConfig
    from lerobot.envs.factory import make_env, make_env_pre_post_processors
    from lerobot.scripts.lerobot_eval import eval_policy

    env_cfg = EnvConfig.get_choice_class("fetch")(
        task=task, obs_type="pixels_agent_pos", observation_height=32, observation_width=32
    )
    env = next(iter(next(iter(make_env(env_cfg, n_envs=1, use_async_envs=False).values())).values()))
    env_pre, env_post = make_env_pre_post_processors(env_cfg=env_cfg, policy_cfg=policy.config)
    real = policy._tasks
    if instruction is not None:
        policy._tasks = lambda batch, B: [instruction] * B  # noqa: N803
    try:
        with torch.no_grad():
            info = eval_policy(env, policy, env_pre, env_post, pre, post, n_episodes=n, start_seed=10_000)
    finally:
        policy._tasks = real
        env.close()
    return [bool(e["success"]) for e in info["per_episode"]]


@pytest.mark.timeout(3000)  # 10-25 min on 2 shared cores, depending on the load
def test_multitask_instruction_following(tmp_path):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset
    from lerobot.policies.factory import make_pre_post_processors
    from lerobot_embodied_eval.intervals import wilson_bounds

    cfg = TokVLAConfig(
        input_features={
            OBS_IMAGE: PolicyFeature(FeatureType.VISUAL, (3, 32, 32)),
            OBS_STATE: PolicyFeature(FeatureType.STATE, (10,)),
        },
        output_features={ACTION: PolicyFeature(FeatureType.ACTION, (4,))},
        chunk_size=8,
        n_action_steps=4,
        device="cpu",
        push_to_hub=False,
        scheduler_warmup_steps=50,
    )
    datasets, metas, instructions = [], [], {}
    for i, task in enumerate(TASKS):
        root = record_fetch(tmp_path / task, task, episodes=EPISODES, seed=100 * i, size=32)
        meta_ds = LeRobotDataset("local/fetch_px", root=root)
        fps = meta_ds.meta.fps
        ds = LeRobotDataset(
            "local/fetch_px", root=root, delta_timestamps={ACTION: [j / fps for j in range(cfg.chunk_size)]}
        )
        datasets.append(_Keep(ds))
        metas.append(ds.meta)
        instructions[task] = str(ds.meta.tasks.index[0])
    cfg.tiny_extra_words = " ".join(instructions.values()).split()
    stats = _combined_stats(metas)
    policy = TokVLAPolicy(cfg, dataset_stats=stats)
    pre, post = make_pre_post_processors(cfg, dataset_stats=stats)

    data = torch.utils.data.ConcatDataset(datasets)
    loader = torch.utils.data.DataLoader(
        data, batch_size=32, shuffle=True, generator=torch.Generator().manual_seed(0), drop_last=True
    )
    opt = torch.optim.AdamW(policy.get_optim_params(), lr=1e-3, weight_decay=1e-4)
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=1e-3, total_steps=STEPS, pct_start=0.05)
    policy.train()
    losses, step = [], 0
    while step < STEPS:
        for raw in loader:
            loss, _ = policy.forward(pre(raw))
            opt.zero_grad()
            loss.backward()
            torch.nn.utils.clip_grad_norm_(policy.get_optim_params(), 1.0)
            opt.step()
            sched.step()
            losses.append(loss.item())
            step += 1
            if step % 100 == 0:
                print(f"step {step}: loss {sum(losses[-100:]) / 100:.3f}", flush=True)
            if step == STEPS:
                break
    policy.eval()

    # language pathway: same observations (recorded FetchReach frames), the two instructions
    reach = datasets[0]
    idx = torch.linspace(0, len(reach) - 1, 32).long().tolist()
    frames = [reach[i] for i in idx]
    obs = pre({k: torch.stack([f[k] for f in frames]) for k in (OBS_IMAGE, OBS_STATE)} | {"task": [""] * 32})
    chunks = {}
    for task, text in instructions.items():
        policy.reset(seed=0)
        chunks[task] = policy.predict_action_chunk({**obs, "task": [text] * 32})  # (32, H, A)
    differs = (chunks[TASKS[0]] != chunks[TASKS[1]]).flatten(1).any(dim=1).float().mean().item()
    gap = (chunks[TASKS[0]] - chunks[TASKS[1]]).abs().mean().item()
    expert = torch.stack([f[ACTION] for f in frames])  # (32, H, A) FetchReach labels
    err = {t: (c - expert).abs().mean().item() for t, c in chunks.items()}

    results = {}
    for task in TASKS:
        s = _evaluate(policy, pre, post, task, EVAL_EPISODES, None)
        results[task] = s
    results["FetchReach-v4 with FetchPush instruction"] = _evaluate(
        policy, pre, post, TASKS[0], EVAL_EPISODES, instructions[TASKS[1]]
    )
    report = {
        "episodes_per_task": EPISODES,
        "steps": STEPS,
        "loss_first_last": [sum(losses[:20]) / 20, sum(losses[-20:]) / 20],
        "swap_chunks_differ": differs,
        "swap_mean_abs_gap": gap,
        "reach_frames_abs_error_by_instruction": err,
        "success": {
            k: {"successes": sum(v), "n": len(v), "wilson95": wilson_bounds(sum(v), len(v))}
            for k, v in results.items()
        },
    }
    print(json.dumps(report, indent=2))
    assert report["loss_first_last"][1] < 0.6 * report["loss_first_last"][0]
    assert differs > 0.5, report
    assert err[TASKS[0]] < err[TASKS[1]], report

#!/usr/bin/env bash
# `make demo`: the main job on the embedded default task (FetchPush-v4), start to finish on a CPU, in <= 10 minutes
# on 2 cores. It is `lerobot demo` (lerobot_embodied/demo/), which runs each step as the command a user would type:
#   1. lerobot record-demos env=fetch env.task=FetchPush-v4 episodes=40 ...         expert demos for BC
#   2. lerobot train policy=rh_diffusion ... steps=2100                              behaviour cloning
#   3. lerobot dagger env=fetch policy.learner.type=rh_diffusion rounds=2 ...         DAgger, same labels and steps
#   4. lerobot compare policy_a=DAGGER policy_b=BC ... trials=80 sequential=true    Wilson, McNemar, sequential
#   5. lerobot push BETTER demo/fetch_push_rh_diffusion                             local Hub cache ($HF_HOME/hub)
#   6. lerobot eval policy.path=demo/fetch_push_rh_diffusion ... rerun=demo_out/rollout.rrd   fresh process, by id
# and writes demo_out/report.md (plots, every command with its wall time) and a three-line verdict.
# Options are key=value and pass through: bash examples/demo.sh out=DIR seed=1 tiny=true (see `lerobot demo --help`).
set -euo pipefail
export HF_HUB_OFFLINE=${HF_HUB_OFFLINE:-1} MUJOCO_GL=${MUJOCO_GL:-egl} OMP_NUM_THREADS=${OMP_NUM_THREADS:-1}
export WANDB_MODE=${WANDB_MODE:-disabled} TOKENIZERS_PARALLELISM=${TOKENIZERS_PARALLELISM:-false}
exec lerobot demo overwrite=true "$@"

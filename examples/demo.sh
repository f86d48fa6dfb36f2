#!/usr/bin/env bash
# `make demo`: the main job on the embedded default task, start to finish on a CPU.
#   1. record FetchPush expert demonstrations (scripted privileged expert) into a LeRobotDataset,
#   2. train a policy on them with `lerobot train` (LeRobot's own training loop),
#   3. evaluate it with `lerobot eval` (LeRobot's own evaluation) and print the success rate with its interval.
# Knobs (environment variables): DEMO_OUT, DEMO_EPISODES, DEMO_POLICY, DEMO_STEPS, DEMO_EVAL_EPISODES.
set -euo pipefail
OUT=${DEMO_OUT:-demo_out}
EPISODES=${DEMO_EPISODES:-100}
POLICY=${DEMO_POLICY:-rh_diffusion}
STEPS=${DEMO_STEPS:-1500}
EVAL_EPISODES=${DEMO_EVAL_EPISODES:-50}
TASK=FetchPush-v4

rm -rf "$OUT"
mkdir -p "$OUT"
echo "== 1/3 record $EPISODES expert demos of $TASK"
lerobot record-demos env=fetch env.task=$TASK episodes="$EPISODES" repo_id=local/fetch_push \
    root="$OUT/data/fetch_push" seed=0

echo "== 2/3 train $POLICY for $STEPS steps (lerobot train -> lerobot-train)"
lerobot train policy="$POLICY" dataset.repo_id=local/fetch_push dataset.root="$OUT/data/fetch_push" \
    steps="$STEPS" batch_size=64 num_workers=0 log_freq=100 save_freq="$STEPS" seed=0 \
    policy.device=cpu output_dir="$OUT/train"

echo "== 3/3 evaluate on $EVAL_EPISODES seeded episodes (lerobot eval -> lerobot-eval)"
lerobot eval policy.path="$OUT/train/checkpoints/last/pretrained_model" env=fetch env.task=$TASK \
    eval.n_episodes="$EVAL_EPISODES" eval.batch_size=10 seed=1000 output_dir="$OUT/eval"

python - "$OUT/eval/eval_info.json" <<'PY'
import json, sys
info = json.load(open(sys.argv[1]))
successes = [bool(s) for s in info["per_task"][0]["metrics"]["successes"]]
k, n = sum(successes), len(successes)
from lerobot_embodied_eval.intervals import proportion_ci
ci = proportion_ci(k, n, method="wilson")
print(f"FetchPush success rate: {k}/{n} = {k / n:.2f} (95% Wilson interval [{ci.low:.2f}, {ci.high:.2f}])")
PY

#!/usr/bin/env bash
# The README's first command: install, build, then one batched IGE-LLM training run on DeepSea
# 64 x 64 (the paper's variant) with the offline `rules` rater (a task-knowledge rater in the
# process, not a language model), 1024 envs on 2 threads, 5 million env steps (about a minute
# on 2 cores). Prints where the results went.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
bash scripts/build.sh
BUILD_DIR=${IGE_BUILD_DIR:-build}
# A new folder every time (ige train refuses to overwrite a finished run).
OUT=${IGE_RUN_DIR:-runs/main-deepsea64-ige-$(date +%Y%m%d-%H%M%S)}
"$BUILD_DIR/ige" train --scene deepsea --variant paper --size 64 --method ige --llm rules \
  --lambda 0.1 --env-steps 5000000 --envs 1024 --threads 2 --seed 1 --out "$OUT"
echo "run_main: results in $OUT: summary.json (final_eval_return), metrics.csv, config.json,"
echo "run_main: updates.csv, checkpoint/policy.json, dictionary.sqlite (see: $BUILD_DIR/ige llm stats --dictionary $OUT/dictionary.sqlite --json)"

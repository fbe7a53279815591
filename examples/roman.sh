#!/usr/bin/env bash
# Train, evaluate and film a ROMAN run (the Franka Panda lab) with IGE-LLM, from the command line.
#
#   bash examples/roman.sh                 # case 2, 8,192 decisions: about 30 s on 2 cores
#   CASE=3 ENV_STEPS=40000 bash examples/roman.sh
#   IGE=build/ige OUT=runs/my-roman FORCE=1 bash examples/roman.sh
#
# ROMAN is slow next to DeepSea (every decision is a second of simulated physics, skills and the
# robot camera's ray casts: a few hundred decisions/s on 2 cores with the kinematic arm, tens with
# --arm dynamic), so every budget below is an environment variable, and the test runs this script
# with tiny ones. Case C starts with all but the last C of the seven sub-tasks done: case 1 needs
# Button alone, case 2 Push then Button, case 7 the whole chain (the paper's; `ige train --scene
# roman --case 7 --method ige` with its default budget of 102,400 decisions takes about 20
# minutes on 2 cores).
#
# It writes:
#   $OUT/                 the run folder: config.json, metrics.csv, updates.csv, summary.json,
#                         dictionary.sqlite (the rater's ratings), checkpoint/policy.json ...
#   $OUT/eval.json        `ige eval`'s JSON row: success_rate, mean_return, mean_decisions ...
#   $OUT/frames/          `ige render`'s PNG frames, epEEE_tTTTTTT.png (T in physics steps)
set -euo pipefail

# The ige binary and the run folder. ige refuses an --out that already holds a run; FORCE=1
# overwrites it (and this script's frames in it).
IGE="${IGE:-build/ige}"
OUT="${OUT:-runs/roman-example}"
FORCE="${FORCE:-0}"

# The task: case, method and rater. --llm rules is ige's offline task-knowledge rater (no
# language model); LLM="openai" with LLM_URL (see examples/rater_server.py) asks a model instead.
CASE="${CASE:-2}"
METHOD="${METHOD:-ige}"
LLM="${LLM:-rules}"
LLM_URL="${LLM_URL:-}"
LLM_MODEL="${LLM_MODEL:-local}"  # with LLM_URL: the model name sent (OPENAI_API_KEY must be set)
SEED="${SEED:-1}"

# The budgets: training envs and decisions, evaluations during training and their envs, then the
# episodes of `ige eval` and of `ige render`.
ENVS="${ENVS:-32}"              # env instances trained side by side
ENV_STEPS="${ENV_STEPS:-8192}"  # decisions to train for, over all envs
EVALS="${EVALS:-2}"             # evaluations during training (rows of metrics.csv)
EVAL_ENVS="${EVAL_ENVS:-8}"     # episodes per evaluation
EPISODES="${EPISODES:-8}"       # episodes `ige eval` plays with the trained policy
RENDER_EPISODES="${RENDER_EPISODES:-1}"
WIDTH="${WIDTH:-640}"
HEIGHT="${HEIGHT:-480}"
EVERY="${EVERY:-400}"           # a frame every N physics steps: 400 is one per decision (400 Hz)
THREADS="${THREADS:-2}"

# The scene flags, given to every command. --arm kinematic is the default arm, written out so the
# run's config.json records it: eval and render then use the arm it was trained with.
SCENE=(--scene roman --case "$CASE" --arm kinematic)

force=()
if [ "$FORCE" = 1 ]; then
  force=(--force)
  rm -rf "$OUT/frames"
fi
llm=(--llm "$LLM")
if [ -n "$LLM_URL" ]; then
  llm+=(--llm-url "$LLM_URL" --llm-model "$LLM_MODEL")
fi

echo "== train: ROMAN case $CASE, --method $METHOD --llm $LLM, $ENVS envs, $ENV_STEPS decisions"
"$IGE" train "${SCENE[@]}" --method "$METHOD" "${llm[@]}" --seed "$SEED" --threads "$THREADS" \
  --envs "$ENVS" --env-steps "$ENV_STEPS" --evals "$EVALS" --eval-envs "$EVAL_ENVS" \
  --out "$OUT" "${force[@]}"
# metrics.csv: one row per evaluation (greedy and sampled success, the rater's counters).
cut -d, -f1,4,5,9,10,11 "$OUT/metrics.csv"

echo "== eval: the trained policy, greedy, over $EPISODES episodes"
# --policy checkpoint plays the run's policy on the run's own scene flags; --greedy takes the
# argmax action (without it, actions are sampled from the softmax, as in training).
"$IGE" eval "${SCENE[@]}" --policy checkpoint --checkpoint "$OUT" --greedy \
  --episodes "$EPISODES" --threads "$THREADS" --seed "$SEED" --quiet --json | tee "$OUT/eval.json"

echo "== render: $RENDER_EPISODES episode(s) of the trained policy -> $OUT/frames"
# Offscreen (OSMesa): no display or GPU needed. render checks that the flags match the run's.
"$IGE" render "${SCENE[@]}" --policy checkpoint --checkpoint "$OUT" \
  --episodes "$RENDER_EPISODES" --width "$WIDTH" --height "$HEIGHT" --every "$EVERY" \
  --seed "$SEED" --out "$OUT/frames"

# A video from the frames, with ffmpeg (Debian package ffmpeg; the glob copes with the step gaps):
#   ffmpeg -framerate 4 -pattern_type glob -i "$OUT/frames/ep000_*.png" \
#     -c:v libx264 -pix_fmt yuv420p roman.mp4
echo "== done: $OUT ($(ls "$OUT/frames" | wc -l) frames)"

#!/usr/bin/env bash
# Retrains the three networks the cascade and its baselines ship with,
# from scratch, and exports them the way `weights/` holds them:
#
#   OUT/weights/reasoner        the reasoner (colour lexicon and colour-match
#                               features), on top-down scenes
#   OUT/weights/cliport-oracle  the oracle affordance network (lexicon)
#   OUT/weights/cliport         the plain CLIPort baseline (light encoder)
#
#   scripts/retrain_shipped.sh [OUT]      (default OUT: runs/retrain)
#
# Two lanes run side by side, each on one core (RAYON_NUM_THREADS=1): the
# reasoner and then the baseline in one, the oracle network in the other.
# On two cores this beats one job on both, because a compact step gains
# far less than 2x from its second core (0.55 s on one, 0.42 s on two, for
# batch 8) and the reasoner's small steps gain nothing. Interrupted, the
# script picks up where it stopped: each run whose checkpoint folder
# exists resumes from it (checkpoints every 250 steps, replaced
# atomically).
#
# Prints the wall time of each lane and of the whole retrain; each lane's
# log is OUT/LANE.log. Its last run took 2661 s of wall time on a 2-core
# AMD EPYC (Zen 3): 1841 s for the reasoner and the baseline, 2661 s for
# the oracle network (docs/training.md compares its networks with the
# shipped ones). Then evaluate, for example:
#   ssr eval --agent cliport-oracle --view cameras --episodes 100 --weights OUT/weights/cliport-oracle
#   ssr eval --agent ssr-detector --view cameras --episodes 100 \
#       --weights OUT/weights/cliport-oracle --reasoner-weights OUT/weights/reasoner
set -euo pipefail

cd "$(dirname "$0")/.."
out=${1:-runs/retrain}
mkdir -p "$out/weights"
cargo build --release -p ssr-cli
ssr=$PWD/target/release/ssr

# shellcheck source=scripts/train_run.sh
source scripts/train_run.sh

# The reasoner: 4000 steps of top-down scenes, the middle task's
# interleaved one for one with every other relation's (the CPU preset
# compares colours: colour-match features, colour words masked from its
# text). Then the baseline: the middle task, then every relation.
lane_a() {
  train reasoner "$out/reasoner" --scenes 100000 --steps 4000 --seed 1 --tasks all
  rm -rf "$out/weights/reasoner.tmp"
  mkdir -p "$out/weights/reasoner.tmp"
  cp "$out"/reasoner/{reasoner,light_encoders}.{json,safetensors} "$out/weights/reasoner.tmp/"
  rm -rf "$out/weights/reasoner"
  mv "$out/weights/reasoner.tmp" "$out/weights/reasoner"
  train affordance "$out/cliport" --encoder light --attention none --view cameras \
    --randomize-all --demos 1000 --steps 2500
  train affordance "$out/cliport-relations" --encoder light --attention none --view cameras \
    --randomize-all --tasks all --init-from "$out/cliport" --demos 2000 --steps 1000 \
    --lr 3e-4 --warmup 50 --seed 5
  "$ssr" export affordance --from "$out/cliport-relations" --to "$out/weights/cliport" --dtype f16
}

# The oracle network: 4500 steps on the 1000 demonstrations of the middle
# task seen through the cameras under every perturbation (each rendered
# once and kept), then 3000 on 2000 demonstrations of all seven relations
# (the shipped network's two relations links, 2000 and 1000 steps, in one).
lane_b() {
  train affordance "$out/cliport-oracle" --encoder lexicon --attention oracle --view cameras \
    --randomize-all --demos 1000 --steps 4500
  train affordance "$out/oracle-relations" --attention oracle --view cameras --randomize-all \
    --tasks all --init-from "$out/cliport-oracle" --demos 2000 --steps 3000 --lr 3e-4 \
    --warmup 50 --seed 5
  "$ssr" export affordance --from "$out/oracle-relations" --to "$out/weights/cliport-oracle" --dtype f16
}

timed() {
  local name=$1 start
  start=$(date +%s)
  if RAYON_NUM_THREADS=1 "$name" >"$out/$name.log" 2>&1; then
    echo "$name: $(($(date +%s) - start)) s"
  else
    echo "$name failed after $(($(date +%s) - start)) s; see $out/$name.log" >&2
    return 1
  fi
}

start=$(date +%s)
timed lane_a &
a=$!
timed lane_b &
b=$!
status=0
wait "$a" || status=1
wait "$b" || status=1
echo "retrain: $(($(date +%s) - start)) s of wall time, weights in $out/weights"
exit "$status"

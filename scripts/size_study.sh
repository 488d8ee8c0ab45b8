#!/usr/bin/env bash
# The paper's Table 1 across training sizes with the current code and
# features: every agent at every size of the table, then `ssr table` over
# all the runs, writing results/table-sizes.{md,json,png}.
#
#   scripts/size_study.sh [OUT]      (default OUT: runs/sizes)
#
# What is trained (each network in its own folder under OUT; a folder that
# holds a finished run is skipped, one that holds a checkpoint resumes):
#   - the reasoner at 100, 1k, 10k and 100k scenes of the middle task,
#     4000 steps each (the shipped recipe's step budget at every size),
#     seeds 1 and 2: the SSR rows (ssr-all-mask and ssr-detector), whose
#     stage two is this study's CLIPort oracle at 100 demonstrations for
#     the reasoners of 100 scenes and at 1000 above (the paper's: the
#     affordance network learns from at most 1000);
#   - CLIPort (light encoder, no attention) and the CLIPort oracle (lexicon,
#     oracle attention) at 100 and 1000 demonstrations through the fused
#     cameras under every perturbation: 1000 steps at 100 demonstrations,
#     the shipped recipes' 2500 (CLIPort) and 4500 (oracle) at 1000. Two
#     seeds where a run takes under 20 minutes on one core (all but the
#     oracle at 1000: about 6-7 minutes at 100 demonstrations, 16 for
#     CLIPort at 1000, 37 for the oracle at 1000), one otherwise.
#
# Two lanes run side by side, each on one core (RAYON_NUM_THREADS=1): the
# reasoners in one, the affordance networks in the other. Each run records
# its own training time (`elapsed_s` in its checkpoint), which the
# evaluation guide quotes. Interrupted, the script picks up where it
# stopped; run it again until it prints the table.
set -euo pipefail

cd "$(dirname "$0")/.."
out=${1:-runs/sizes}
mkdir -p "$out"
cargo build --release -p ssr-cli
ssr=$PWD/target/release/ssr

# shellcheck source=scripts/train_run.sh
source scripts/train_run.sh

reasoners() {
  for scenes in 100 1000 10000 100000; do
    for seed in 1 2; do
      train reasoner "$out/reasoner-$scenes-s$seed" --scenes "$scenes" --steps 4000 --seed "$seed"
    done
  done
}

affordances() {
  for seed in 1 2; do
    train affordance "$out/cliport-100-s$seed" --encoder light --attention none --view cameras \
      --randomize-all --demos 100 --steps 1000 --seed "$seed"
    train affordance "$out/oracle-100-s$seed" --encoder lexicon --attention oracle --view cameras \
      --randomize-all --demos 100 --steps 1000 --seed "$seed"
  done
  train affordance "$out/cliport-1000-s1" --encoder light --attention none --view cameras \
    --randomize-all --demos 1000 --steps 2500 --seed 1
  train affordance "$out/oracle-1000-s1" --encoder lexicon --attention oracle --view cameras \
    --randomize-all --demos 1000 --steps 4500 --seed 1
  train affordance "$out/cliport-1000-s2" --encoder light --attention none --view cameras \
    --randomize-all --demos 1000 --steps 2500 --seed 2
}

lane() {
  local name=$1 start
  start=$(date +%s)
  if RAYON_NUM_THREADS=1 "$name" >>"$out/$name.log" 2>&1; then
    echo "$name: $(($(date +%s) - start)) s"
  else
    echo "$name failed after $(($(date +%s) - start)) s; see $out/$name.log" >&2
    return 1
  fi
}

lane reasoners &
a=$!
lane affordances &
b=$!
status=0
wait "$a" || status=1
wait "$b" || status=1
[ "$status" -eq 0 ] || exit "$status"

# `ssr table` pairs each reasoner with the oracle network of the most
# demonstrations not above its scenes, the first given among equals: seed 1.
args=()
for dir in "$out"/oracle-* "$out"/cliport-*; do
  args+=(--affordance "$dir")
done
for dir in "$out"/reasoner-*; do
  args+=(--reasoner "$dir")
done
"$ssr" table --view cameras --episodes 100 "${args[@]}" --out results/table-sizes

#!/usr/bin/env bash
# Wall time of a short `ssr train affordance` run of another commit's build
# against this checkout's, alternating round by round (the shared helpers
# of scripts/alternate_builds.sh), so that the machine's drift falls on
# both alike:
#
#   scripts/compare_training.sh OLD_REV [ROUNDS] [DEMOS] [STEPS] [-- TRAIN_ARGS...]
#
# Defaults: 3 rounds of 48 steps of batch 8 over 64 demonstrations seen by
# the fused cameras under all eleven perturbations, no validation, which
# is the shipped oracle network's recipe in small: 64 demonstrations are
# drawn six times each, so a build that keeps them renders each once and
# one that does not renders every draw. Arguments after `--` replace the
# view and randomisation. Prints seconds per step, each round and the
# medians.
set -euo pipefail

root=$(cd "$(dirname "$0")/.." && pwd)
# shellcheck source=scripts/alternate_builds.sh
. "$root/scripts/alternate_builds.sh"

old_rev=${1:?usage: compare_training.sh OLD_REV [ROUNDS] [DEMOS] [STEPS] [-- TRAIN_ARGS...]}
shift
rounds=3 demos=64 steps=48
for v in rounds demos steps; do
  if [ $# -gt 0 ] && [ "$1" != -- ]; then
    printf -v "$v" '%s' "$1"
    shift
  fi
done
extra=(--view cameras --randomize-all)
if [ "${1:-}" = -- ]; then
  shift
  extra=("$@")
fi

old_worktree "$old_rev"
echo "building ssr at $old_sha and at this checkout" >&2
(cd "$old_dir" && cargo build --release -q -p ssr-cli)
(cd "$root" && cargo build --release -q -p ssr-cli)
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

# per_step BINARY: seconds per step of one run, from its wall time.
per_step() {
  rm -rf "$work/run"
  local start end
  start=$(date +%s.%N)
  "$1" train affordance --attention oracle --encoder lexicon "${extra[@]}" \
    --demos "$demos" --steps "$steps" --validation-demos 0 --out "$work/run" >/dev/null 2>&1
  end=$(date +%s.%N)
  awk -v s="$start" -v e="$end" -v n="$steps" 'BEGIN { print (e - s) / n }'
}
measure_old() { per_step "$old_dir/target/release/ssr"; }
measure_new() { per_step "$root/target/release/ssr"; }

echo "seconds per step: $steps steps of batch 8 over $demos demonstrations, ${extra[*]:-top-down, no randomisation}"
alternate "$rounds" "%9.3f s"

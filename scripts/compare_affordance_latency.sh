#!/usr/bin/env bash
# One row of `affordance_latency` from two builds, side by side in one
# run: the two alternate round by round, so that the machine's drift
# (minutes-long on shared CPUs) falls on both alike.
#
#   scripts/compare_affordance_latency.sh OLD_REV PRESET ROW [ROUNDS] [RUNS]
#
# For example, the compact training step at batch 8:
#
#   scripts/compare_affordance_latency.sh 8dbc623 cpu "batch 8" 5 5
#
# OLD_REV (a commit, tag or branch) is built in a temporary worktree under
# target/compare-OLD (its own target folder: a cold release build,
# minutes); the new side is this checkout. Each round runs
# `affordance_latency PRESET RUNS ROW` of each build, old first, and
# prints the row's median time for both and their ratio; the last line
# gives the median over rounds of each column.
set -euo pipefail

usage="usage: scripts/compare_affordance_latency.sh OLD_REV PRESET ROW [ROUNDS] [RUNS]"
old_rev=${1:?$usage}
preset=${2:?$usage}
row=${3:?$usage}
rounds=${4:-5}
runs=${5:-5}
root=$(git rev-parse --show-toplevel)
cd "$root"
# shellcheck source=scripts/alternate_builds.sh
. "$root/scripts/alternate_builds.sh"
old_worktree "$old_rev"
(cd "$old_dir" && cargo build --release -q --example affordance_latency)
cargo build --release -q --example affordance_latency
old_bin="$old_dir/target/release/examples/affordance_latency"
new_bin="$root/target/release/examples/affordance_latency"

seconds_of() {
  # The time of the first table row whose name contains ROW.
  awk -F'|' -v row="$row" 'index($2, row) && $3 ~ / s / { gsub(/[ s]/, "", $3); print $3; exit }'
}

time_row() {
  local t
  t=$("$1" "$preset" "$runs" "$row" | seconds_of)
  if [ -z "$t" ]; then
    echo "no row containing \"$row\" in the $preset preset of $1" >&2
    exit 1
  fi
  echo "$t"
}

measure_old() { time_row "$old_bin"; }
measure_new() { time_row "$new_bin"; }
alternate "$rounds" "%10.3f s"

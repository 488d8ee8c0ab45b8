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
old_sha=$(git rev-parse --short "$old_rev")
old_dir="$root/target/compare-$old_sha"

if [ ! -d "$old_dir" ]; then
  git worktree add --detach "$old_dir" "$old_sha" >/dev/null
fi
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

printf '%-6s %12s %12s %8s\n' round "old $old_sha" "new" "old/new"
olds=()
news=()
for r in $(seq 1 "$rounds"); do
  o=$(time_row "$old_bin")
  n=$(time_row "$new_bin")
  olds+=("$o")
  news+=("$n")
  awk -v r="$r" -v o="$o" -v n="$n" 'BEGIN { printf "%-6s %10.3f s %10.3f s %7.2fx\n", r, o, n, o / n }'
done

median() {
  printf '%s\n' "$@" | sort -g | awk '{ v[NR] = $1 } END { print (NR % 2) ? v[(NR + 1) / 2] : (v[NR / 2] + v[NR / 2 + 1]) / 2 }'
}
mo=$(median "${olds[@]}")
mn=$(median "${news[@]}")
awk -v o="$mo" -v n="$mn" 'BEGIN { printf "%-6s %10.3f s %10.3f s %7.2fx\n", "median", o, n, o / n }'

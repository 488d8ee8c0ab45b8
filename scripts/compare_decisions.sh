#!/usr/bin/env bash
# Decision latency of two builds of `ssr`, side by side in one run:
# `ssr soak` of each, alternating round by round, so that the machine's
# drift (minutes-long on shared CPUs) falls on both alike.
#
#   scripts/compare_decisions.sh OLD_REV [ROUNDS] [DECISIONS]
#
# OLD_REV (a commit, tag or branch) is built in a temporary worktree
# under target/compare-OLD (its own target folder: a cold release build,
# minutes); the new side is this checkout, built as usual. Each round runs
# `ssr soak --decisions DECISIONS --scenes 10` (default 12 rounds of 30)
# with the shipped weights, old first, and prints both medians and their
# ratio; the last line gives the median over rounds of each column.
set -euo pipefail

old_rev=${1:?usage: scripts/compare_decisions.sh OLD_REV [ROUNDS] [DECISIONS]}
rounds=${2:-12}
decisions=${3:-30}
root=$(git rev-parse --show-toplevel)
cd "$root"
old_sha=$(git rev-parse --short "$old_rev")
old_dir="$root/target/compare-$old_sha"

if [ ! -d "$old_dir" ]; then
  git worktree add --detach "$old_dir" "$old_sha" >/dev/null
fi
(cd "$old_dir" && cargo build --release -q -p ssr-cli)
cargo build --release -q -p ssr-cli
old_bin="$old_dir/target/release/ssr"
new_bin="$root/target/release/ssr"

median_of() {
  # The latency median of one `ssr soak --json` line.
  sed -E 's/.*"median":([0-9.]+).*/\1/'
}

soak() {
  # Each binary finds the shipped weights of its own checkout.
  (cd "$2" && "$1" soak --decisions "$decisions" --scenes 10 --warmup 3 --json | median_of)
}

printf '%-6s %12s %12s %8s\n' round "old $old_sha" "new" "old/new"
olds=()
news=()
for r in $(seq 1 "$rounds"); do
  o=$(soak "$old_bin" "$old_dir")
  n=$(soak "$new_bin" "$root")
  olds+=("$o")
  news+=("$n")
  awk -v r="$r" -v o="$o" -v n="$n" 'BEGIN { printf "%-6s %9.1f ms %9.1f ms %7.2fx\n", r, o, n, o / n }'
done

median() {
  printf '%s\n' "$@" | sort -g | awk '{ v[NR] = $1 } END { print (NR % 2) ? v[(NR + 1) / 2] : (v[NR / 2] + v[NR / 2 + 1]) / 2 }'
}
mo=$(median "${olds[@]}")
mn=$(median "${news[@]}")
awk -v o="$mo" -v n="$mn" 'BEGIN { printf "%-6s %9.1f ms %9.1f ms %7.2fx\n", "median", o, n, o / n }'

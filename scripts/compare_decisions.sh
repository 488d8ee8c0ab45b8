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
# shellcheck source=scripts/alternate_builds.sh
. "$root/scripts/alternate_builds.sh"
old_worktree "$old_rev"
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

measure_old() { soak "$old_bin" "$old_dir"; }
measure_new() { soak "$new_bin" "$root"; }
alternate "$rounds" "%9.1f ms"

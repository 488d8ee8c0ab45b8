# Sourced by the compare_* scripts: a worktree of another commit, and
# rounds that alternate a measurement of the old build and of this
# checkout, so that the machine's drift (minutes-long on shared CPUs)
# falls on both alike. Expects `root` (the repository) to be set.

# Sets old_sha and old_dir: a detached worktree of commit $1 under
# target/compare-SHA (its own target folder: a cold build, minutes).
old_worktree() {
  old_sha=$(git -C "$root" rev-parse --short "$1")
  old_dir="$root/target/compare-$old_sha"
  if [ ! -d "$old_dir" ]; then
    git -C "$root" worktree add --detach "$old_dir" "$old_sha" >/dev/null
  fi
}

median() {
  printf '%s\n' "$@" | sort -g | awk '{ v[NR] = $1 } END { print (NR % 2) ? v[(NR + 1) / 2] : (v[NR / 2] + v[NR / 2 + 1]) / 2 }'
}

# Runs $1 rounds of `measure_old` then `measure_new` (functions the caller
# defines, each printing one number) and prints each round's pair and
# ratio, then the median over rounds of each column; numbers are printed
# with the printf format $2 (for example "%9.1f ms").
alternate() {
  local rounds=$1 format=$2 o n r
  local olds=() news=()
  printf '%-6s %12s %12s %8s\n' round "old $old_sha" "new" "old/new"
  for r in $(seq 1 "$rounds"); do
    o=$(measure_old)
    n=$(measure_new)
    olds+=("$o")
    news+=("$n")
    awk -v r="$r" -v o="$o" -v n="$n" -v f="$format" 'BEGIN { printf "%-6s " f " " f " %7.2fx\n", r, o, n, o / n }'
  done
  o=$(median "${olds[@]}")
  n=$(median "${news[@]}")
  awk -v o="$o" -v n="$n" -v f="$format" 'BEGIN { printf "%-6s " f " " f " %7.2fx\n", "median", o, n, o / n }'
}

# Sourced by the training scripts (retrain_shipped.sh, size_study.sh):
# `train`, with `$ssr` the program to run.
#
# train KIND DIR ARGS...: nothing if DIR holds the finished run, its
# resumption if DIR holds a checkpoint, else a fresh run into DIR. Each
# run (fresh or resumed) appends its wall and CPU seconds, data
# generation included, to DIR/../times.tsv (`dir`, `wall_s`, `user_s`,
# `system_s`): the checkpoints' `elapsed_s` counts training steps only.
train() {
  local kind=$1 dir=$2
  shift 2
  local meta=$dir/$kind.json steps
  steps=$(printf '%s\n' "$@" | grep -A1 -x -- --steps | tail -n1)
  if [ -e "$meta" ]; then
    if [ "$(python3 -c 'import json, sys; print(json.load(open(sys.argv[1]))["step"])' "$meta")" = "$steps" ]; then
      echo "$dir: done ($steps steps)"
      return 0
    fi
    timed "$dir" "$ssr" train "$kind" --resume --steps "$steps" --out "$dir"
  else
    timed "$dir" "$ssr" train "$kind" "$@" --out "$dir"
  fi
}

# timed DIR COMMAND...: runs COMMAND, appending its times to DIR/../times.tsv.
timed() {
  local dir=$1 log
  shift
  log=$(dirname "$dir")/times.tsv
  mkdir -p "$(dirname "$dir")"
  [ -e "$log" ] || printf 'dir\twall_s\tuser_s\tsystem_s\n' >"$log"
  /usr/bin/time -q -a -o "$log" -f "$dir\t%e\t%U\t%S" "$@"
}

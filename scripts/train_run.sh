# Sourced by the training scripts (retrain_shipped.sh, size_study.sh):
# `train`, with `$ssr` the program to run.
#
# train KIND DIR ARGS...: nothing if DIR holds the finished run, its
# resumption if DIR holds a checkpoint, else a fresh run into DIR.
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
    "$ssr" train "$kind" --resume --steps "$steps" --out "$dir"
  else
    "$ssr" train "$kind" "$@" --out "$dir"
  fi
}

#!/usr/bin/env bash
# Rewrites every file under results/ from the shipped weights: the paper's
# table through the cameras and top-down, the relations' table, the
# choices of the settings (examples/choose_*), the 500-episode
# evaluations, the reasoner's selection figures and the
# robustness runs. Each file is written to a temporary sibling and
# renamed, so an interrupted run leaves the previous files whole. About
# 90 minutes on two cores.
#
#   scripts/reproduce_results.sh [SSR_BINARY]
set -euo pipefail
cd "$(dirname "$0")/.."
ssr=${1:-}
if [ -z "$ssr" ]; then
    cargo build --release -p ssr-cli
    ssr=target/release/ssr
fi
mkdir -p results

# Runs a command whose standard output is a results file, atomically.
to_file() {
    local out=$1
    shift
    "$@" > "$out.tmp-$$"
    mv "$out.tmp-$$" "$out"
}

set -x
"$ssr" table --view cameras --episodes 100 --out results/table-cameras
"$ssr" table --view topdown --episodes 100 --out results/table-topdown
"$ssr" table --tasks all --view cameras --episodes 100 --out results/table-relations
cargo run --release --example choose_height_step -- 30
cargo run --release --example fit_word_colors -- 40
cargo run --release --example choose_naming -- 40
cargo run --release --example choose_min_light -- 40
cargo run --release --example choose_color_erosion -- 40
cargo run --release --example choose_shade_ring -- 40
cargo run --release --example choose_joined -- 40
cargo run --release --example choose_pick_region -- 25
for split in seen unseen; do
    to_file "results/eval-ssr-detector-cameras-$split-500.json" \
        "$ssr" eval --agent ssr-detector --view cameras --split "$split" --episodes 500 --json
    to_file "results/eval-cliport-oracle-cameras-$split-500.json" \
        "$ssr" eval --agent cliport-oracle --view cameras --split "$split" --episodes 500 --json
    to_file "results/eval-reasoner-$split-200.json" \
        "$ssr" eval-reasoner --split "$split" --episodes 200 --by-color --json
    "$ssr" robustness --split "$split" --episodes 100 --out "results/robustness-$split"
    for set in --task=in --task=on --task=left-of --task=right-of --task=in-front-of \
        --task=behind --composition=nearest-pick --composition=behind-block; do
        name=${set#*=}
        to_file "results/eval-reasoner-$name-$split-100.json" \
            "$ssr" eval-reasoner "$set" --split "$split" --episodes 100 --json
    done
done
for split in seen unseen; do
    for task in in on left-of right-of in-front-of behind; do
        "$ssr" robustness --task "$task" --split "$split" --episodes 50 \
            --out "results/robustness-$task-$split"
    done
done

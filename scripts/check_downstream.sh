#!/usr/bin/env bash
# A scratch crate outside the workspace depends on `ssr` by path, as a
# downstream user's would, and runs the one-call cascade on a test scene
# (scripts/downstream/main.rs). It shares the workspace's target folder and
# lock file, so it rebuilds nothing the workspace has built.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
dir="$(mktemp -d)"
trap 'rm -rf "$dir"' EXIT
mkdir -p "$dir/src"
cp "$root/scripts/downstream/main.rs" "$dir/src/main.rs"
cp "$root/Cargo.lock" "$dir/Cargo.lock"
cat > "$dir/Cargo.toml" <<TOML
[package]
name = "ssr-downstream-check"
version = "0.0.0"
edition = "2021"
publish = false

[dependencies]
ssr = { path = "$root" }

# The workspace's release profile, so that its build is reused.
[profile.release]
debug = "line-tables-only"

[workspace]
TOML
cd "$dir"
CARGO_TARGET_DIR="$root/target" cargo run --release --quiet

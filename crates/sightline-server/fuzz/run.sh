#!/usr/bin/env bash
# Fuzzes the line parser for a bounded time (default 60 s): bash crates/sightline-server/fuzz/run.sh [SECONDS]
# Needs the nightly toolchain and cargo-fuzz (installed from crates.io when missing).
# Not part of `cargo test`; a crash leaves its input in fuzz/artifacts/parse_line/ and fails the script.
set -euo pipefail
seconds=${1:-60}
here=$(cd "$(dirname "$0")" && pwd)
cd "$here"
rustup toolchain list | grep -q '^nightly' || rustup toolchain install nightly --profile minimal
command -v cargo-fuzz >/dev/null || cargo install cargo-fuzz --locked
mkdir -p corpus/parse_line
# Seeds: one line of each request kind and a few malformed ones.
printf '17 LOCATE labware 8\n' > corpus/parse_line/locate
printf 'GRASP 2 NEXT\r\n' > corpus/parse_line/grasp
printf '{"seq":5,"cmd":"locate","kind":"holder","id":3,"next":true}' > corpus/parse_line/json
printf '4 FORMAT kuka' > corpus/parse_line/format
printf '\x00\xff PING' > corpus/parse_line/binary
export CARGO_TARGET_DIR=${CARGO_TARGET_DIR:-$here/target}
export CARGO_BUILD_JOBS=${CARGO_BUILD_JOBS:-2}
exec cargo +nightly fuzz run parse_line corpus/parse_line -- -max_total_time="$seconds" -max_len=8192 -timeout=5

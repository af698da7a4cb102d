#!/bin/bash
# Build the fuzz targets with libFuzzer's coverage instrumentation (what `cargo fuzz build`
# does, for machines without cargo-fuzz) and run each for a fixed budget.
# Usage: fuzz/run.sh [SECONDS_PER_TARGET=60] [TARGET...]   (needs a nightly toolchain)
# CARGO_TARGET_DIR is honoured (e.g. the main build's, to keep one target directory); a run
# that takes longer than TIMEOUT_S (default 30) on one input counts as a crash (a hang).
set -euo pipefail
cd "$(dirname "$0")"
budget="${1:-60}"
shift || true
targets=("$@")
[ ${#targets[@]} -gt 0 ] || targets=(decode_frame decode_teapot decode_text decode_auto config_parse
    session_raw session_events session_meta session_samples csv_samples csv_process csv_fuse
    udp_datagrams)
target_dir="${CARGO_TARGET_DIR:-target}"
timeout_s="${TIMEOUT_S:-30}"
triple="$(rustc -vV | sed -n 's/^host: //p')"
export RUSTFLAGS="-Cpasses=sancov-module -Cllvm-args=-sanitizer-coverage-level=4 \
-Cllvm-args=-sanitizer-coverage-inline-8bit-counters -Cllvm-args=-sanitizer-coverage-pc-table \
-Cllvm-args=-sanitizer-coverage-trace-compares --cfg fuzzing -Cdebug-assertions -Coverflow-checks"
# --target keeps RUSTFLAGS off build scripts (they cannot link the sanitizer hooks).
cargo +nightly build --release --bins --target "$triple"
failed=0
# Session targets write their files on every run: keep them in memory where possible.
if [ -d /dev/shm ]; then scratch="$(mktemp -d -p /dev/shm)"; else scratch="$(mktemp -d)"; fi
trap 'rm -rf "$scratch"' EXIT
export ARMCAP_FUZZ_SCRATCH="$scratch"
for t in "${targets[@]}"; do
    mkdir -p "corpus/$t" "artifacts/$t"
    echo "== $t: ${budget} s"
    set +e
    "$target_dir/$triple/release/$t" "corpus/$t" -artifact_prefix="artifacts/$t/" \
        -max_total_time="$budget" -max_len=4096 -timeout="$timeout_s" -print_final_stats=1 \
        >"artifacts/$t/log" 2>&1
    rc=$?
    set -e
    grep -E "DONE|number_of_executed_units|peak_rss_mb|panicked|SUMMARY" "artifacts/$t/log" || true
    echo "   exit $rc (0 = no crash; inputs that crashed are in artifacts/$t/)"
    [ "$rc" -eq 0 ] || failed=1
done
exit "$failed"

#!/usr/bin/env bash
# Build one fuzz target with libFuzzer's coverage instrumentation and run it, niced.
#   fuzz/run.sh TARGET [SECONDS]      targets: x3p ascii traction friction compression webs rollers
#   fuzz/run.sh build                 build every target
# Stable toolchain only: the coverage passes are stable codegen options (-C passes,
# -C llvm-args); no sanitizer (that would need nightly's -Z sanitizer). Debug assertions
# and overflow checks are on, so arithmetic overflow is found as a crash.
# New inputs go to fuzz/work/TARGET (not committed); `fuzz/run.sh merge TARGET` minimises
# work + corpus back into fuzz/corpus/TARGET (set cover, smallest files up to 256 KiB).
# Crashes land in fuzz/artifacts/TARGET.
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
cd "$here"
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$here/target}"
export RUSTFLAGS="-Cpasses=sancov-module -Cllvm-args=-sanitizer-coverage-level=4 \
-Cllvm-args=-sanitizer-coverage-inline-8bit-counters -Cllvm-args=-sanitizer-coverage-pc-table \
-Cllvm-args=-sanitizer-coverage-trace-compares --cfg fuzzing -Cdebug-assertions -Coverflow-checks"
# With an explicit --target, RUSTFLAGS reach only the target code, not the build scripts
# and proc macros (which would not link without the libFuzzer runtime).
triple="$(rustc -vV | sed -n 's/^host: //p')"
merge=0
if [ "${1:-}" = build ]; then exec cargo build --release --target "$triple" --bins; fi
if [ "${1:-}" = merge ]; then merge=1; shift; fi
target="$1"
secs="${2:-600}"
cargo build --release --target "$triple" --bin "$target"
bin="$CARGO_TARGET_DIR/$triple/release/$target"
mkdir -p "corpus/$target" "work/$target" "artifacts/$target"
if [ "$merge" = 1 ]; then
  # Set-cover minimisation, then the smallest files up to 256 KiB are kept.
  rm -rf "work/$target.min" "work/$target.keep" && mkdir -p "work/$target.min" "work/$target.keep"
  "$bin" -set_cover_merge=1 "work/$target.min" "corpus/$target" "work/$target"
  total=0
  for f in $(ls -Sr "work/$target.min"); do
    s=$(stat -c %s "work/$target.min/$f")
    if [ $((total + s)) -gt 262144 ]; then break; fi
    cp "work/$target.min/$f" "work/$target.keep/"
    total=$((total + s))
  done
  rm -rf "corpus/$target" "work/$target.min" && mv "work/$target.keep" "corpus/$target"
  exit 0
fi
exec nice -n 10 "$bin" -max_total_time="$secs" -rss_limit_mb=2048 -timeout=10 \
  -max_len=65536 -artifact_prefix="artifacts/$target/" "work/$target" "corpus/$target"

#!/usr/bin/env bash
# Short fixed-time run of every fuzz target (CI smoke): SECONDS_PER_TARGET each (default 60),
# one target at a time, starting from the committed seeds (fuzz/seeds/<target>) plus any local
# corpus (fuzz/corpus/<target>). Fails on the first crash, hang (>10 s an input) or RSS above
# 2 GiB; the reproducer lands in fuzz/artifacts/<target>/.
#
#   scripts/fuzz-smoke.sh            # every target, 60 s each
#   SECONDS_PER_TARGET=600 scripts/fuzz-smoke.sh read_bytes
#
# The seed is fixed (FUZZ_SEED, default 1), so a run from the committed seeds is the same input
# sequence on every machine: CI repeats what was run here instead of rolling new dice.
#
# Needs a nightly toolchain and cargo-fuzz (`cargo install cargo-fuzz`).
#
# -malloc_limit_mb=4300: the mcap crate's record parser reserves a string's u32 length (up to
# 4 GiB, virtual, never touched) before it checks the record's size (finding F6,
# docs/reliability.md); everything above that is a real finding.
set -euo pipefail
cd "$(dirname "$0")/../fuzz"
secs="${SECONDS_PER_TARGET:-60}"
targets=("$@")
if [ ${#targets[@]} -eq 0 ]; then
  targets=(read_bytes read_mutated json_messages fusion_ops ros2_cdr csv_import)
fi
# -O: fuzz the release build users run (overflow checks off, as in `cargo build --release`);
# mcap 0.26 has unchecked length arithmetic that only panics with overflow checks on (F8,
# docs/reliability.md) and wraps into a clean error in release.
cargo +nightly fuzz build -O
for t in "${targets[@]}"; do
  mkdir -p "corpus/$t"
  echo "== $t: ${secs} s"
  cargo +nightly fuzz run -O "$t" "corpus/$t" "seeds/$t" -- \
    -max_total_time="$secs" -seed="${FUZZ_SEED:-1}" -rss_limit_mb=2048 -malloc_limit_mb=4300 -timeout=10 \
    -max_len=65536 -print_final_stats=1 > "/tmp/fuzz-smoke-$t.log" 2>&1 || {
      grep -E "panicked|ERROR|SUMMARY|Test unit|artifact" "/tmp/fuzz-smoke-$t.log" | head -n 20
      echo "fuzz smoke: $t failed (full log /tmp/fuzz-smoke-$t.log)"
      exit 1
    }
  tail -n 12 "/tmp/fuzz-smoke-$t.log"
  # cargo fuzz run exits non-zero on a crash; pipefail carries it.
done
echo "fuzz smoke: all targets ran ${secs} s without a crash"

#!/usr/bin/env bash
# The one test command of strut-kf (README "Quick start", and what CI runs).
# It installs everything a fresh machine lacks, then runs every Rust and Python test and the
# no_std build. Safe to re-run; later runs reuse .venv and the cargo build cache.
set -euo pipefail
cd "$(dirname "$0")/.."
root=$(pwd)

# Each step prints the seconds since the start, so a slow CI run shows where its time went.
step() { printf '\n==> [%4ds] %s\n' "$SECONDS" "$*"; }

# A clean clone's run peaked at 5.3 GiB of disk beside the toolchains (target/ 3.1 GiB with
# incremental caches off, as .ci/run sets; fuzz/target 1.4 GiB; the venv 0.7 GiB). A developer's
# re-runs keep incremental caches, about 1.5 GiB more. Say so up front rather than in a linker error.
step "disk: free space where the build goes"
df -h . | sed 's/^/    /'
free_kib=$(df -Pk . | awk 'NR == 2 { print $4 }')
if [ "${free_kib:-0}" -lt $((8 * 1024 * 1024)) ]; then
  echo "warning: under 8 GiB free here; the build and tests need 5.5-7 GiB" >&2
fi

step "toolchain: bare-metal target for the no_std proof"
rustup target add thumbv7em-none-eabihf

step "python: virtual environment and test dependencies (.venv)"
if [ ! -x .venv/bin/python ]; then
  python3 -m venv .venv
fi
.venv/bin/python -m pip install --quiet --upgrade pip
.venv/bin/python -m pip install --quiet -r requirements-test.txt
# pyo3's build and the Rust tests that embed Python find the venv's interpreter first.
export PATH="$root/.venv/bin:$PATH"
export VIRTUAL_ENV="$root/.venv"

step "rust: formatting"
cargo fmt --all -- --check

step "rust: clippy, every target, warnings denied"
cargo clippy --workspace --all-targets -- -D warnings

step "rust: documentation builds without a warning (cargo doc --no-deps)"
RUSTDOCFLAGS="-D warnings" cargo doc --workspace --no-deps --quiet

step "rust: tests of the whole workspace"
cargo test --workspace

step "rust: no_std build for thumbv7em-none-eabihf (instantiates the public types for f32 and f64)"
(cd tools/no_std_check && cargo build --release --target thumbv7em-none-eabihf)

step "rust: the MSRV (rust-version 1.89) builds the libraries users link"
rustup toolchain install 1.89 --profile minimal
cargo +1.89 check --workspace --lib --exclude strut-py

step "python: build and install the package (maturin, the dev profile: the crates cargo test compiled)"
# `pip install .` builds the release profile (thin LTO, one codegen unit), which users get; the
# tests need the same code, not its last percent of speed, so they take the dev profile, whose
# compiled crates the Rust tests above already left in target/debug (Cargo.toml).
maturin develop --quiet --profile dev

step "python: mypy --strict on python/strut_kf (pyproject's [tool.mypy])"
python -m mypy

step "node: @mcap/core and decompressors for the MCAP format check (tools/mcap-ts-check)"
npm ci --prefix tools/mcap-ts-check --no-audit --no-fund

step "fuzz: smoke run of every target (scripts/fuzz-smoke.sh, 10 s each, fixed seed)"
if rustup toolchain list | grep -q '^nightly'; then
  command -v cargo-fuzz >/dev/null 2>&1 || cargo install cargo-fuzz --locked
  SECONDS_PER_TARGET="${FUZZ_SECONDS:-10}" bash scripts/fuzz-smoke.sh
elif [ -n "${STRUT_CI:-}" ]; then
  # .ci/run sets STRUT_CI: there a missing toolchain is a broken machine, not a choice.
  echo "fuzz smoke: no nightly toolchain under CI (cargo-fuzz needs one): failing" >&2
  exit 1
else
  echo "no nightly toolchain on this machine (cargo-fuzz needs one): fuzz smoke not run"
fi

step "python: tests"
set +e
python -m pytest tests -q
rc=$?
set -e
if [ "$rc" -eq 5 ]; then
  echo "pytest collected no tests (no Python tests yet)"
  rc=0
fi
step "done (exit $rc)"
exit "$rc"

#!/usr/bin/env bash
# The one test command of strut-kf (README "Quick start", and what CI runs).
# It installs everything a fresh machine lacks, then runs every Rust and Python test and the
# no_std build. Safe to re-run; later runs reuse .venv and the cargo build cache.
set -euo pipefail
cd "$(dirname "$0")/.."
root=$(pwd)

# Each step prints the seconds since the start, so a slow CI run shows where its time went.
step() { printf '\n==> [%4ds] %s\n' "$SECONDS" "$*"; }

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

step "rust: tests of the whole workspace"
cargo test --workspace

step "rust: no_std build for thumbv7em-none-eabihf (instantiates the public types for f32 and f64)"
(cd tools/no_std_check && cargo build --release --target thumbv7em-none-eabihf)

step "python: build and install the package"
if [ -f pyproject.toml ]; then
  python -m pip install --quiet .
fi

step "node: @mcap/core and decompressors for the MCAP format check (tools/mcap-ts-check)"
npm ci --prefix tools/mcap-ts-check --no-audit --no-fund

step "fuzz: smoke run of every target (scripts/fuzz-smoke.sh, 30 s each, fixed seed)"
if rustup toolchain list | grep -q '^nightly'; then
  command -v cargo-fuzz >/dev/null 2>&1 || cargo install cargo-fuzz --locked
  SECONDS_PER_TARGET="${FUZZ_SECONDS:-30}" bash scripts/fuzz-smoke.sh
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

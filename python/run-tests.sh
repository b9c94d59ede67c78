#!/usr/bin/env bash
# The Mitsuba plugin's tests from scratch: a fresh venv, maturin, Mitsuba and this package
# (one `pip install ./python`), clothrender for the sphere comparison, then pytest. Needs
# Python >= 3.11 and the Rust toolchain; everything else comes from PyPI and crates.io.
# Mitsuba's llvm_ad_rgb variant also needs a libLLVM that Dr.Jit can compile for (Debian:
# libllvm19 works, LLVM 14 and 15 do not); without one those tests are skipped, saying why.
#
#   python/run-tests.sh            # venv in $WOVEN_VENV (default target/woven-venv)
set -euo pipefail
start=$(date +%s)
here=$(cd "$(dirname "$0")" && pwd)
root=$(dirname "$here")
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$root/target}"
venv="${WOVEN_VENV:-$CARGO_TARGET_DIR/woven-venv}"
python="${PYTHON:-python3}"

step() { echo "== $1 ($(( $(date +%s) - start )) s)"; }

step "venv $venv"
"$python" -m venv "$venv"
"$venv/bin/pip" install --quiet --upgrade pip
step "pip install maturin, pytest and the package (Mitsuba with it)"
# The dev profile (optimised, see Cargo.toml) shares its build with `cargo test`.
MATURIN_PEP517_ARGS="--profile dev" "$venv/bin/pip" install --quiet "maturin>=1.9.4,<2" "pytest>=7" "$here"
step "clothrender (the sphere's reference)"
cargo build --quiet -p cloth-cli --bin clothrender --manifest-path "$root/Cargo.toml"
export CLOTHRENDER="$CARGO_TARGET_DIR/debug/clothrender"
step "pytest"
# From tests/, so that the installed package is imported, not the source tree's.
cd "$here/tests"
status=0
"$venv/bin/python" -m pytest -q -rs . || status=$?
echo "python/run-tests.sh: $(( $(date +%s) - start )) s"
exit "$status"

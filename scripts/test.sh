#!/usr/bin/env bash
# Every test of the repository (README's second command; .ci/run runs exactly this):
#   1. the workspace's Rust tests, `cargo test --workspace --locked`;
#   2. the Python bindings (crates/lear-py): a wheel built by maturin in the dev profile (it
#      shares the dependencies the Rust tests built), installed into a virtualenv of its own
#      under the target folder, then pytest on crates/lear-py/tests, with LEAR_BIN pointing
#      at the `lear` binary the bindings' results are compared with (the one step 1 built for
#      lear-cli's tests).
# Needs python3 with venv and pip (Debian: python3-venv) and network access to PyPI for
# maturin, numpy, pytest and h5py on the first run.
set -euo pipefail
cd "$(dirname "$0")/.."
target="${CARGO_TARGET_DIR:-$PWD/target}"

cargo test --workspace --locked

venv="$target/py-venv"
if [ ! -x "$venv/bin/python" ]; then
    python3 -m venv "$venv" || { echo "python3 -m venv failed: install python3-venv" >&2; exit 1; }
fi
"$venv/bin/pip" install -q --disable-pip-version-check "maturin>=1.9,<2" numpy pytest h5py
rm -rf "$target/wheels"
"$venv/bin/maturin" build --quiet --manifest-path crates/lear-py/Cargo.toml --profile dev --locked --compatibility linux --auditwheel skip --out "$target/wheels"
"$venv/bin/pip" install -q --disable-pip-version-check --force-reinstall --no-deps "$target"/wheels/lear-*.whl
LEAR_BIN="$target/debug/lear" "$venv/bin/python" -m pytest -q -p no:cacheprovider crates/lear-py/tests

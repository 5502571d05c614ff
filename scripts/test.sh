#!/usr/bin/env bash
# Every test of the repository (README's second command; .ci/run runs exactly this):
#   1. every target of the workspace builds (benches and examples included), and the Rust
#      tests run, `cargo test --workspace --locked`;
#   2. the Python bindings (crates/lear-py): the module is the `liblear.so` step 1 built
#      (.cargo/config.toml makes it an extension module), copied as `lear.abi3.so` beside its
#      type stub into a folder on PYTHONPATH, and pytest runs crates/lear-py/tests in a
#      virtualenv of its own under the target folder, with LEAR_BIN pointing at the `lear`
#      binary the bindings' results are compared with. Building the module here rather than
#      through maturin keeps one feature resolution, so our crates compile once;
#   3. maturin packs the bindings' source distribution (pyproject.toml and the crates it
#      needs), which checks the packaging the README's `maturin build` uses.
# Needs python3 with venv and pip (Debian: python3-venv) and network access to PyPI for
# maturin, numpy, pytest and h5py on the first run.
set -euo pipefail
cd "$(dirname "$0")/.."
target="${CARGO_TARGET_DIR:-$PWD/target}"

# One build for both steps: --all-targets resolves the features `cargo test` does.
cargo build --workspace --all-targets --locked
cargo test --workspace --locked

venv="$target/py-venv"
if [ ! -x "$venv/bin/python" ]; then
    python3 -m venv "$venv" || { echo "python3 -m venv failed: install python3-venv" >&2; exit 1; }
fi
"$venv/bin/pip" install -q --disable-pip-version-check "maturin>=1.9,<2" numpy pytest h5py
# A wheel an earlier version of this script installed would shadow nothing (PYTHONPATH comes
# first), but it is stale: remove it.
"$venv/bin/pip" uninstall -q -y lear >/dev/null 2>&1 || true
module="$target/py-module"
rm -rf "$module"
mkdir -p "$module"
cp "$target/debug/liblear.so" "$module/lear.abi3.so"
cp crates/lear-py/lear.pyi "$module/lear.pyi"
PYTHONPATH="$module" LEAR_BIN="$target/debug/lear" \
    "$venv/bin/python" -m pytest -q -p no:cacheprovider crates/lear-py/tests
rm -rf "$target/sdist"
if ! "$venv/bin/maturin" sdist --manifest-path crates/lear-py/Cargo.toml --out "$target/sdist" > "$target/sdist.log" 2>&1; then
    cat "$target/sdist.log" >&2
    exit 1
fi
tail -n 1 "$target/sdist.log"

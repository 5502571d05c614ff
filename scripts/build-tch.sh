#!/usr/bin/env bash
# Builds the LibTorch (`tch`) backend of lear-net / the `lear` binary and, unless told
# otherwise, runs lear-net's parity tests on it (docs: ../shared/docs/rust-dl.md §5, §6).
#
# Why a script: burn 0.22.1's `tch` feature uses burn-tch → tch 0.22, which expects PyTorch
# 2.9.0; we build against pip's torch 2.11.0 (the GPU machine's version) with the version check
# bypassed, which rust-dl.md §5 found to compile and run correctly. CI stays on Flex (no torch).
#
# Usage:
#   scripts/build-tch.sh                 # build lear-net + lear with `tch`, run lear-net's tests on tch
#   scripts/build-tch.sh --release       # the same in the release profile (benchmarks; one burn build)
#   scripts/build-tch.sh --no-test       # build only
#   TORCH_VENV=/path/to/venv scripts/build-tch.sh
#
# Needs a virtualenv with `pip install torch==2.11.0` (4.7 GB with the nvidia-* wheels; PyPI
# ships only the CUDA build for Linux). Default: /tmp/venv-torch.
#   python3 -m venv /tmp/venv-torch && /tmp/venv-torch/bin/pip install torch==2.11.0 numpy
#
# Running a tch binary later needs the torch shared libraries on the loader path:
#   export LD_LIBRARY_PATH="$(scripts/build-tch.sh --print-libdir)${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
#   target/release/lear bench net --arch lear --backend tch
# One cargo build at a time: this uses the shared target dir; the feature change rebuilds burn.
set -euo pipefail
cd "$(dirname "$0")/.."

venv="${TORCH_VENV:-/tmp/venv-torch}"
run_tests=1
profile_flag=()
for arg in "$@"; do
    case "$arg" in
        --no-test) run_tests=0 ;;
        --release) profile_flag=(--release) ;;
        --print-libdir) ;;
        *) echo "unknown option $arg (expected --no-test, --release, --print-libdir)" >&2; exit 2 ;;
    esac
done

python="$venv/bin/python"
if [ ! -x "$python" ]; then
    echo "no python at $python: create the venv first (see the header of $0) or set TORCH_VENV" >&2
    exit 1
fi
torch_lib="$("$python" -c 'import os, torch; print(os.path.join(os.path.dirname(torch.__file__), "lib"))')"
if [ "${1:-}" = "--print-libdir" ]; then
    echo "$torch_lib"
    exit 0
fi
echo "torch $("$python" -c 'import torch; print(torch.__version__)') from $venv" >&2

# torch-sys finds libtorch through the active venv's python (LIBTORCH_USE_PYTORCH) and, with the
# bypass, accepts 2.11 although tch 0.22 was written for 2.9.
export VIRTUAL_ENV="$venv"
export PATH="$venv/bin:$PATH"
export LIBTORCH_USE_PYTORCH=1
export LIBTORCH_BYPASS_VERSION_CHECK=1
# The test binaries link libtorch_cpu.so / libc10.so dynamically.
export LD_LIBRARY_PATH="$torch_lib${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"

cargo build "${profile_flag[@]}" -p lear-net -p lear-cli --features tch
if [ "$run_tests" = 1 ]; then
    # The tests pick their device from LEAR_TEST_DEVICE (Flex by default).
    LEAR_TEST_DEVICE=tch cargo test "${profile_flag[@]}" -p lear-net --features tch
fi

#!/usr/bin/env bash
# Builds and tests the LibTorch (`tch`) backend of lear-net / the `lear` binary
# (docs: ../shared/docs/rust-dl.md §5, §6).
#
# Why a script: burn 0.22.1's `tch` feature uses burn-tch → tch 0.22, which expects PyTorch
# 2.9.0; we build against pip's torch 2.11.0 (the GPU machine's version) with the version check
# bypassed, which rust-dl.md §5 found to compile and run correctly. CI stays on Flex (no torch):
# plain `cargo test --workspace` never needs libtorch.
#
# Usage:
#   scripts/build-tch.sh [test [--release] [ARGS]]      # lear-net's tests on LibTorch (CPU)
#   scripts/build-tch.sh build [--release]              # the `lear` binary with flex AND tch
#   scripts/build-tch.sh --print-libdir                 # the torch lib folder (for LD_LIBRARY_PATH)
#   TORCH_VENV=/path/to/venv scripts/build-tch.sh ...
# (Older spellings: `--no-test` = `build`; `--release` alone = `build --release`.)
#
# Parity tests on tch: `scripts/build-tch.sh test` runs, in the dev profile,
#   cargo test -p lear-net --no-default-features --features tch --lib --tests [ARGS]
# with the environment below (ARGS as for `cargo test`; naming targets drops `--lib --tests`).
# Built without `flex`, every test of lear-net (unit, gradient check, and the parity tests
# against fixtures/parity at the tolerances of its README) runs on LibTorch's CPU
# device: tests/common picks the backend from the `tch` feature. To see the max |diff| of every
# checked tensor:
#   scripts/build-tch.sh test --test parity_evloc --test parity_lear -- --nocapture
# LibTorch runs at its default intra-op thread count (OMP_NUM_THREADS to change it; the parity
# tests pass at 1 and at 2 threads, max |diff| of the same order as Flex's). The first build compiles torch-sys's C++ wrapper and burn with
# `tch` only (~20 min on the 2 shared cores); later runs only rebuild lear-net.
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
mode=""
profile_flag=()
print_libdir=0
extra=()
while [ $# -gt 0 ]; do
    case "$1" in
        test)
            # The rest are `cargo test` arguments (targets, filters, `-- --nocapture`).
            mode=test
            shift
            for arg in "$@"; do
                if [ "$arg" = --release ]; then profile_flag=(--release); else extra+=("$arg"); fi
            done
            break
            ;;
        build) mode=build ;;
        --no-test) mode=build ;;
        --release) profile_flag=(--release) ;;
        --print-libdir) print_libdir=1 ;;
        *) echo "unknown option $1 (expected test [CARGO-TEST-ARGS], build, --release, --no-test, --print-libdir)" >&2; exit 2 ;;
    esac
    shift
done
if [ -z "$mode" ]; then
    # Bare `--release` was the release build of the binary for benchmarks (docs/benchmarks.md).
    if [ ${#profile_flag[@]} -gt 0 ]; then mode=build; else mode=test; fi
fi

python="$venv/bin/python"
if [ ! -x "$python" ]; then
    echo "no python at $python: create the venv first (see the header of $0) or set TORCH_VENV" >&2
    exit 1
fi
torch_lib="$("$python" -c 'import os, torch; print(os.path.join(os.path.dirname(torch.__file__), "lib"))')"
if [ "$print_libdir" = 1 ]; then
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
# The test binaries and `lear` link libtorch_cpu.so / libc10.so dynamically.
export LD_LIBRARY_PATH="$torch_lib${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"

case "$mode" in
    build)
        # Both backends in one binary: `lear bench net --backend flex|tch` side by side.
        cargo build "${profile_flag[@]}" -p lear-cli --features tch
        ;;
    test)
        # Without `flex` the unit tests' device (lib.rs) is LibTorch as well; LEAR_TEST_DEVICE
        # also says so for builds that have both features.
        # Unless ARGS pick targets, the library's and tests/'s tests: examples and benches need
        # not build without Flex.
        targets=(--lib --tests)
        for arg in "${extra[@]}"; do
            case "$arg" in
                --) break ;;
                --lib | --test | --test=* | --tests | --bins | --bin | --bin=* | --example* | --bench* | --all-targets | --doc) targets=() ;;
            esac
        done
        LEAR_TEST_DEVICE=tch cargo test "${profile_flag[@]}" -p lear-net --no-default-features --features tch "${targets[@]}" "${extra[@]}"
        ;;
esac

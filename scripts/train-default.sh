#!/usr/bin/env bash
# The default model's recipe (docs/localize.md): simulates the training and held-out sequences,
# prepares them, trains LEAR and EVLoc at the same budget, evaluates LEAR on the held-out test
# split and exports its best checkpoint as a model folder (EXPORT). The shipped models/default
# was made by this script as it was at commit 53ea94f (12 sequences, 4000 steps in stage 2);
# it is replaced (EXPORT=models/default) only by a model that beats it on the test split.
#
# Every stage is resumable: sequences and prepared frames already written are kept, and
# training continues from its latest checkpoint (`lear train --resume`), so a killed run is
# simply started again. The run folders live outside the repository.
#
# Each network trains in two stages: `ARCH-warmup` on small perturbations, then `ARCH` from the
# warm-up's best weights on a perturbation range growing to the test range (the configs say why);
# STEPS=N stops each stage's sitting at step N. A run folder made by an earlier recipe is refused
# on resume ("trained with another configuration"): move it aside.
#
# Training outlives the machine through the repository: the `save` stage copies each run's state
# into CARRY (models/in-training, committed) — the logs, the best weights and, for a run that
# has not finished, its latest checkpoint with the optimiser state — and every invocation first
# copies a carried run that RUNS lacks back into RUNS, so that on a new machine
# `scripts/train-default.sh data lear` regenerates the (deterministic) data and the training
# resumes where the last `save` left it.
#
# The RGB peer's three-way comparison (docs/rgb.md) adds three stages, not run by default:
# `rgb-data` simulates the same sequences again with a 10 Hz standard camera (the events and
# maps are those of the first simulation: the camera's frames are rendered after the event
# loop) and the test sequences in low light, and prepares the RGB camera's frames beside the
# event frames; `i2dloc` trains I2D-Loc at EVLoc's budget; `compare` evaluates I2D-Loc, EVLoc
# and LEAR on the day and the low-light test sequences.
#
# Usage: scripts/train-default.sh [stage ...]      stages: data lear evloc eval export (default: all),
#                                                  rgb-data i2dloc compare, save
#   RUNS=DIR          where everything is written [default: $HOME/lear-default-runs]
#   CARRY=DIR         the carried training state [default: models/in-training]
#   LEAR=BIN          the lear binary [default: target/release/lear]
#   BACKEND=flex|tch  the training backend (tch: a `scripts/build-tch.sh build --release` binary)
#   STEPS=N           stop this invocation at step N (the schedule stays that of the config)
#   SIM_JOBS=N        simulations run at once [default: 1]
#   WORKERS=N         loader threads of training [default: the config's]
#   EXPORT=DIR        where `export` writes the model folder [default: RUNS/model]
set -euo pipefail
cd "$(dirname "$0")/.."
runs="${RUNS:-$HOME/lear-default-runs}"
lear="${LEAR:-target/release/lear}"
backend="${BACKEND:-flex}"
configs=configs/default-model
stages=("$@")
[ ${#stages[@]} -gt 0 ] || stages=(data lear evloc eval export)
has() { local s; for s in "${stages[@]}"; do [ "$s" = "$1" ] && return 0; done; return 1; }
carry="${CARRY:-models/in-training}"
runs_trained="lear-warmup lear evloc-warmup evloc i2dloc-warmup i2dloc"

# A carried run that RUNS lacks is put back, whole or not at all (copied beside, then renamed).
for name in $runs_trained; do
    if [ -d "$carry/$name" ] && [ ! -e "$runs/$name" ]; then
        mkdir -p "$runs"
        rm -rf "$runs/$name.restoring"
        cp -r "$carry/$name" "$runs/$name.restoring"
        mv "$runs/$name.restoring" "$runs/$name"
        echo "restored $runs/$name from $carry/$name"
    fi
done

# Training seeds (< 900) and held-out seeds (901+; forest is never trained on). Each 8 s at
# the event sensor size below: about 80 GT poses. 320×180 (prepared at half resolution, 160×90)
# since the recipe of 2026-12-21; the shipped models/default was trained at 640×360. A RUNS
# folder simulated at another size is refused (its SENSOR file says which).
sensor_width=320
sensor_height=180
sensor="${sensor_width}x${sensor_height}"
for dir in sim sim-rgb sim-night; do
    [ -d "$runs/$dir" ] || continue
    made="$(cat "$runs/$dir/SENSOR" 2>/dev/null || echo "640x360 (no $runs/$dir/SENSOR: an earlier recipe)")"
    if [ "$made" != "$sensor" ]; then
        echo "$runs/$dir was simulated at $made, this recipe simulates at $sensor: use another RUNS" >&2
        exit 1
    fi
done
train_sequences="indoor:1 indoor:2 indoor:3 indoor:4 indoor:5 indoor:6 indoor:7 indoor:8 indoor:9 indoor:10 indoor:11 indoor:12 corridor:1 corridor:2 corridor:3 corridor:4 corridor:5 corridor:6 corridor:7 corridor:8"
test_sequences="indoor:901 indoor:902 corridor:901 forest:901"

if has data; then
    mkdir -p "$runs/sim" && echo "$sensor" > "$runs/sim/SENSOR"
    # SIM_JOBS simulations at once (each is parallel inside too; on many cores several at once
    # keep them busy).
    for entry in $train_sequences $test_sequences; do
        preset="${entry%%:*}"; seed="${entry##*:}"; name="sim_${preset}_${seed}"
        if [ ! -f "$runs/sim/$name/${name}_pose_gt.h5" ]; then
            while [ "$(jobs -rp | wc -l)" -ge "${SIM_JOBS:-1}" ]; do wait -n; done
            "$lear" simulate --preset "$preset" --seed "$seed" --seconds 8 --width "$sensor_width" --height "$sensor_height" --out "$runs/sim/$name" &
        fi
    done
    # Each simulation's exit status: a failed one stops the stage.
    for job in $(jobs -p); do wait "$job"; done
    "$lear" prepare m3ed "$runs/sim" --out "$runs/prepared" --range indoor
    "$lear" dataset info "$runs/prepared" --description "$configs/dataset.toml"
fi

# train CONFIG [FLAGS]: one run in $runs/CONFIG, resumed if it has started.
train() {
    local name="$1" out="$runs/$1"
    shift
    local resume=()
    [ -f "$out/config.toml" ] && resume=(--resume)
    local steps=() workers=()
    [ -n "${STEPS:-}" ] && steps=(--stop-at "$STEPS")
    [ -n "${WORKERS:-}" ] && workers=(--workers "$WORKERS")
    "$lear" train --config "$configs/$name.toml" --data "$runs/prepared" --description "$configs/dataset.toml" \
        --out "$out" --backend "$backend" "${resume[@]}" "${steps[@]}" "${workers[@]}" "$@"
}
# finished CONFIG: its run has the checkpoint of its last step.
finished() {
    local steps
    steps=$(sed -n 's/^steps *= *//p' "$configs/$1.toml")
    [ -d "$runs/$1/checkpoints/step-$(printf %08d "$steps")" ]
}
if has rgb-data; then
    mkdir -p "$runs/sim-rgb" "$runs/sim-night"
    echo "$sensor" > "$runs/sim-rgb/SENSOR" && echo "$sensor" > "$runs/sim-night/SENSOR"
    for entry in $train_sequences $test_sequences; do
        preset="${entry%%:*}"; seed="${entry##*:}"; name="sim_${preset}_${seed}"
        if [ ! -f "$runs/sim-rgb/$name/${name}_pose_gt.h5" ]; then
            while [ "$(jobs -rp | wc -l)" -ge "${SIM_JOBS:-1}" ]; do wait -n; done
            "$lear" simulate --preset "$preset" --seed "$seed" --seconds 8 --width "$sensor_width" --height "$sensor_height" --standard-camera-hz 10 --out "$runs/sim-rgb/$name" &
        fi
    done
    for entry in $test_sequences; do
        preset="${entry%%:*}"; seed="${entry##*:}"; name="sim_${preset}_${seed}"
        if [ ! -f "$runs/sim-night/$name/${name}_pose_gt.h5" ]; then
            while [ "$(jobs -rp | wc -l)" -ge "${SIM_JOBS:-1}" ]; do wait -n; done
            "$lear" simulate --preset "$preset" --seed "$seed" --seconds 8 --width "$sensor_width" --height "$sensor_height" --standard-camera-hz 10 --low-light --out "$runs/sim-night/$name" &
        fi
    done
    for job in $(jobs -p); do wait "$job"; done
    "$lear" prepare m3ed "$runs/sim-rgb" --camera rgb --out "$runs/prepared" --range indoor
    "$lear" dataset info "$runs/prepared" --description "$configs/dataset.toml" --image rgb --preview "$runs/prepared/preview-rgb.png"
    for camera in left rgb; do
        "$lear" prepare m3ed "$runs/sim-night" --camera "$camera" --out "$runs/prepared-night" --range indoor
    done
fi

for arch in lear evloc i2dloc; do
    if has "$arch"; then
        # A finished stage is not resumed: a carried one has no optimiser state.
        finished "$arch-warmup" || train "$arch-warmup"
        # Stage 2 starts from the finished warm-up only (a resumed stage 2 reads its checkpoint).
        if finished "$arch-warmup"; then
            train "$arch" --init-weights "$runs/$arch-warmup"
        else
            echo "$arch-warmup stopped before its last step: run this again to finish it, then $arch starts" >&2
        fi
    fi
done

if has eval; then
    for arch in lear evloc; do
        [ -d "$runs/$arch" ] || continue
        "$lear" eval --checkpoint "$runs/$arch" --split test --seed 7 --backend "$backend" --out "$runs/$arch/eval-test"
    done
fi

if has compare; then
    # Day: the test split of the training data; night: the low-light copies of the test sequences.
    # One set of initial-pose CSVs (seed 7, the official format: row k is test frame k of its
    # sequence) for every network and light.
    init="$runs/compare/init-poses"
    [ -d "$init" ] || "$lear" init-poses generate --dataset "$runs/prepared" --description "$configs/dataset-test.toml" --seed 7 --out "$init"
    for arch in i2dloc evloc lear; do
        [ -d "$runs/$arch" ] || continue
        "$lear" eval --checkpoint "$runs/$arch" --split test --init-poses "$init" --backend "$backend" --out "$runs/compare/$arch-day"
        "$lear" eval --checkpoint "$runs/$arch" --data "$runs/prepared-night" --description "$configs/dataset-test.toml" \
            --split test --init-poses "$init" --backend "$backend" --out "$runs/compare/$arch-night"
    done
fi

if has save; then
    # Per run: config, logs, best/ without its optimiser state, and the latest checkpoint (with
    # the optimiser state only while the run is unfinished). Git stores an unchanged file once.
    for name in $runs_trained; do
        src="$runs/$name"
        [ -f "$src/config.toml" ] || continue
        latest=$(ls -d "$src"/checkpoints/step-* 2>/dev/null | grep -v '\.tmp$\|\.old$' | sort | tail -1 || true)
        [ -n "$latest" ] || continue
        tmp="$carry/$name.saving"
        rm -rf "$tmp"
        mkdir -p "$tmp/checkpoints"
        cp "$src/config.toml" "$tmp/"
        for f in metrics.csv val.csv; do [ -f "$src/$f" ] && cp "$src/$f" "$tmp/"; done
        if [ -d "$src/best" ]; then
            mkdir -p "$tmp/best"
            cp "$src/best/model.bpk" "$src/best/state.toml" "$src/best/config.toml" "$tmp/best/"
        fi
        cp -r "$latest" "$tmp/checkpoints/"
        if finished "$name"; then rm -f "$tmp/checkpoints/$(basename "$latest")/optim.bpk"; fi
        rm -rf "$carry/$name"
        mv "$tmp" "$carry/$name"
        echo "saved $name ($(basename "$latest"), $(du -sh "$carry/$name" | cut -f1)) to $carry/$name"
    done
fi

if has export; then
    "$lear" export --checkpoint "$runs/lear" --out "${EXPORT:-$runs/model}" \
        --trained-on "scripts/train-default.sh: $configs/lear-warmup.toml, then $configs/lear.toml from its best weights, on $configs/dataset.toml (simulated, $sensor)"
fi

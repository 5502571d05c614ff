#!/usr/bin/env python3
"""Our Python event calls against evlib's and numpy's on the same events, in one sitting.

    python bench_events.py [--events 2000000] [--repeats 3]

Needs `lear` (a release wheel: `maturin build --release -m crates/lear-py/Cargo.toml`),
numpy, and optionally `evlib` (PyPI; its calls are skipped when it is missing). Prints one
markdown table: best-of-N wall time and events/s per call, and our speed over each other's.

What is compared with what (evlib 0.13 has no STC or Trail filter; its one time-based noise
filter is the refractory `filter_noise`, its time surface is the exponentially decaying
surface of HOTS/tonic): the rows pair calls of the same kind and cost class, not of identical
output. evlib's calls take a polars DataFrame; the numpy → DataFrame conversion is timed in a
row of its own and not charged to its calls. Times in µs throughout.
"""

import argparse
import os
import time

import numpy as np

import lear

W, H = 640, 480


def best_of(fn, repeats):
    fn()  # warm-up
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def make_events(n, seed=42):
    rng = np.random.default_rng(seed)
    t = np.sort(rng.integers(0, 1_000_000, n)).astype(np.int64)
    x = rng.integers(0, W, n).astype(np.uint16)
    y = rng.integers(0, H, n).astype(np.uint16)
    p = rng.integers(0, 2, n).astype(np.uint8)
    return {"t": t, "x": x, "y": y, "p": p}


def numpy_count(ev):
    channel = np.where(ev["p"] > 0, 0, 1)
    flat = (channel * H + ev["y"].astype(np.int64)) * W + ev["x"]
    return np.bincount(flat, minlength=2 * H * W).reshape(2, H, W).astype(np.float32)


def numpy_time_surface(ev):
    img = np.zeros((2, H, W), np.float32)
    channel = np.where(ev["p"] > 0, 0, 1)
    img[channel, ev["y"], ev["x"]] = (ev["t"] - ev["t"][0]).astype(np.float32)  # last one wins
    return img


def numpy_voxel(ev, bins=5):
    t = ev["t"]
    tau = (bins - 1) * (t - t[0]) / float(t[-1] - t[0])
    lo = np.floor(tau).astype(np.int64)
    frac = tau - lo
    sign = np.where(ev["p"] > 0, 1.0, -1.0)
    grid = np.zeros(bins * H * W)
    pix = ev["y"].astype(np.int64) * W + ev["x"]
    np.add.at(grid, lo * H * W + pix, sign * (1 - frac))
    upper = lo + 1 < bins
    np.add.at(grid, (lo[upper] + 1) * H * W + pix[upper], (sign * frac)[upper])
    return grid.reshape(bins, H, W).astype(np.float32)


def main():
    args = argparse.ArgumentParser()
    args.add_argument("--events", type=int, default=2_000_000)
    args.add_argument("--repeats", type=int, default=3)
    a = args.parse_args()
    n, r = a.events, a.repeats
    ev = make_events(n)
    rows = []  # (kind, caller, call, seconds)

    def add(kind, who, call, fn):
        rows.append((kind, who, call, best_of(fn, r)))

    add("time-based filter", "lear", "stc(cut_trail) 10 ms", lambda: lear.stc(ev, W, H, 10_000))
    add("time-based filter", "lear", "trail 10 ms", lambda: lear.trail(ev, W, H, 10_000))
    add("time-based filter", "lear", "stc_trail 10 ms", lambda: lear.stc_trail(ev, W, H, 10_000))
    add("time surface", "lear", "time_surface(deblurred=False)", lambda: lear.time_surface(ev, W, H, deblurred=False))
    add("time surface", "lear", "time_surface (LEAR's deblurred, 13×13 patch per event)", lambda: lear.time_surface(ev, W, H))
    add("time surface", "numpy", "last timestamp per pixel (fancy indexing)", lambda: numpy_time_surface(ev))
    add("voxel grid (5 bins)", "lear", "voxel_grid", lambda: lear.voxel_grid(ev, W, H, bins=5))
    add("voxel grid (5 bins)", "numpy", "np.add.at, bilinear in time", lambda: numpy_voxel(ev))
    add("event count image", "lear", "count_events", lambda: lear.count_events(ev, W, H))
    add("event count image", "numpy", "np.bincount", lambda: numpy_count(ev))

    try:
        import evlib
        import evlib.filtering as evf
        import evlib.representations as evr
        import polars as pl

        def frame():
            return pl.DataFrame({"x": ev["x"].astype(np.int16), "y": ev["y"].astype(np.int16),
                                 "t": ev["t"].astype("timedelta64[us]"), "polarity": ev["p"].astype(np.int8) * 2 - 1})

        df = frame()
        from importlib.metadata import version as installed

        version = installed("evlib")
        add("conversion", f"evlib {version}", "numpy → polars DataFrame (not charged below)", frame)
        add("time-based filter", f"evlib {version}", "filtering.filter_noise(refractory 10 ms)",
            lambda: evf.filter_noise(df, method="refractory", refractory_period_us=10_000.0).collect())
        span = float(ev["t"][-1] - ev["t"][0])
        dt = 50_000.0
        slices = max(int(np.floor((span - dt) / dt)) + 1, 1)

        def evlib_surface():
            ts = evr.create_time_surface(df, H, W, dt=dt, tau=dt)
            return evr.densify_time_surface(ts, slices, 2, H, W, dt, dt, int(ev["t"][0]))

        add("time surface", f"evlib {version}", "create_time_surface + densify (50 ms slices)", evlib_surface)
        add("voxel grid (5 bins)", f"evlib {version}", "create_voxel_grid + densify",
            lambda: evr.densify_voxel_grid(evr.create_voxel_grid(df, H, W, n_time_bins=5), 5, H, W))
        add("event count image", f"evlib {version}", "create_event_frame(1 bin) + densify",
            lambda: evr.densify_event_frame(evr.create_event_frame(df, H, W, n_time_bins=1), 1, 2, H, W))
    except ImportError as e:
        print(f"evlib not measured: {e}")

    print(f"{n:,} events, {W}×{H}, 1 s; best of {r} after a warm-up; {os.cpu_count()} CPUs; numpy {np.__version__}; lear {lear.__version__}\n")
    # Each other call against our call of the same kind and cost class.
    counterpart = {"time-based filter": "trail 10 ms", "time surface": "time_surface(deblurred=False)",
                   "voxel grid (5 bins)": "voxel_grid", "event count image": "count_events"}
    ours = {(kind, call): s for kind, who, call, s in rows if who == "lear"}
    print("| kind | library | call | best time | events/s | lear × faster (against) |")
    print("|---|---|---|---|---|---|")
    for kind, who, call, s in rows:
        mine = ours.get((kind, counterpart.get(kind)))
        ratio = "" if who == "lear" or mine is None else f"{s / mine:.1f}× (`{counterpart[kind]}`)"
        print(f"| {kind} | {who} | `{call}` | {s * 1e3:.1f} ms | {n / s / 1e6:.1f} M | {ratio} |")


if __name__ == "__main__":
    main()

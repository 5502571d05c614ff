//! Median / best timings of the depth hot path, the cases of `lear bench depth`
//! ([`lear_depth::workload`]) without building the CLI, plus a checksum of the filtered image:
//! for A/B runs of two builds side by side (docs/benchmarks.md "Depth").
//! `cargo run --release -p lear-depth --example depth_timing -- [repeat]`.

use lear_depth::workload::{DepthWorkload, time_cases, time_target};

fn main() {
    let repeat: usize = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(30)
        .max(1);
    let dense = DepthWorkload::new(640, 360, 1_000_000, 0);
    println!(
        "depth_timing: {} points, 640x360, {} threads, {} filled, {} kept, checksum {:016x}, \
         median / best of {repeat}",
        dense.points.len(),
        rayon::current_num_threads(),
        dense.filled(),
        dense.kept(),
        dense.checksum(),
    );
    let report = |name: &str, (median, best): (f64, f64)| {
        println!("  {name:<44} {median:>8.2} ms  (best {best:.2})")
    };
    time_cases(&dense, repeat, report);
    let sparse = DepthWorkload::new(640, 360, 100_000, 0);
    report(
        "sparser map (100 k): z-buffer + occlusion",
        time_target(&sparse, repeat),
    );
}

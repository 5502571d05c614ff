//! `cargo run --release -p lear-events --example bench_events -- [N] [REPEAT] [OUT.npy]`: the
//! same measurement as `lear bench events`, without building the CLI (and its networks).

use lear_events::{synthetic, text_io, throughput};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let n: usize = args
        .first()
        .map(|s| s.parse())
        .transpose()?
        .unwrap_or(10_000_000);
    let repeat: usize = args.get(1).map(|s| s.parse()).transpose()?.unwrap_or(3);
    let events = synthetic::edge_stream(n, 1280, 720, (n as i64 / 5).max(1), 1);
    if let Some(path) = args.get(2) {
        text_io::write_npy(std::path::Path::new(path), &events)?;
    }
    let span_s = (events.t.last().unwrap_or(&0) - events.t.first().unwrap_or(&0)) as f64 * 1e-6;
    println!(
        "{n} synthetic events (edge bursts + 10 % noise) over {span_s:.1} s, 1280×720, 1 thread, best of {repeat}"
    );
    for r in throughput::measure(&events, repeat) {
        println!(
            "{:<26} {:>9.1} ms {:>9.1} M events/s  (output {})",
            r.name,
            r.best_s * 1e3,
            r.events_per_s / 1e6,
            r.output
        );
    }
    Ok(())
}

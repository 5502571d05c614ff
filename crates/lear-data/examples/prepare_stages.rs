//! Where `lear prepare`'s time goes, per frame and on one thread (docs/benchmarks.md, "`lear
//! prepare` throughput"):
//!
//! `cargo run --release -p lear-data --example prepare_stages -- M3ED_DIR [FRAMES]`
//!
//! For the first FRAMES frames (default: all) of the one sequence in M3ED_DIR, with the default
//! event-frame options and the indoor crop: the window's events read from HDF5, STC + Trail,
//! the half-resolution binning, the deblurred time surface and the local map, each timed
//! alone, with the events per second of each event stage.

use std::time::Instant;

use lear_data::event_frame::EventFrameOptions;
use lear_data::frame::M3edFrames;
use lear_data::local_map::MapRange;
use lear_data::m3ed::{Camera, M3edFiles, M3edSequence};
use lear_events::{FilterChain, half_resolution, half_size, time_surface};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let dir = args
        .first()
        .ok_or("usage: prepare_stages M3ED_DIR [FRAMES]")?;
    let files = M3edFiles::in_dir(std::path::Path::new(dir))?;
    let opts = EventFrameOptions::default();
    let frames = M3edFrames::new(
        M3edSequence::open(files, Camera::Left)?,
        MapRange::Indoor,
        opts,
    );
    let reader = &frames.sequence.events;
    let (width, height) = reader.size();
    let (hw, hh) = half_size(width, height);
    let limit: usize = args
        .get(1)
        .map(|s| s.parse())
        .transpose()?
        .unwrap_or(usize::MAX);
    let indices: Vec<usize> = (1..frames.len().saturating_sub(1)).take(limit).collect();
    let mut seconds = [0.0f64; 5];
    let (mut window_events, mut filtered_events, mut points) = (0usize, 0usize, 0usize);
    let mut lap = |stage: usize, start: &mut Instant| {
        seconds[stage] += start.elapsed().as_secs_f64();
        *start = Instant::now();
    };
    for &n in &indices {
        let t_us = frames.sequence.frame_time_us(n)?;
        let mut start = Instant::now();
        let (_, events) = reader.read_window_official(t_us, opts.window_us, opts.idx_cur_quirk)?;
        lap(0, &mut start);
        let filtered = FilterChain::lear(width, height, opts.threshold_us())?
            .filter(events.as_ref())
            .map_err(|p| p.to_string())?;
        lap(1, &mut start);
        let half = half_resolution(filtered.as_ref());
        lap(2, &mut start);
        std::hint::black_box(time_surface::deblurred(
            half.as_ref(),
            hw as usize,
            hh as usize,
        ));
        lap(3, &mut start);
        points += frames.local_map(n).len();
        lap(4, &mut start);
        window_events += events.len();
        filtered_events += filtered.len();
    }
    let k = indices.len().max(1) as f64;
    let total: f64 = seconds.iter().sum();
    println!(
        "{} frames of {dir}: {:.0} events per window, {:.0} after STC + Trail, {:.0} map points per frame; 1 thread",
        indices.len(),
        window_events as f64 / k,
        filtered_events as f64 / k,
        points as f64 / k
    );
    let rate = |events: usize, s: f64| {
        if s > 0.0 {
            format!("{:>7.1} M events/s", events as f64 / s / 1e6)
        } else {
            String::new()
        }
    };
    for (stage, (name, events)) in [
        ("read the window (HDF5)", window_events),
        ("STC + Trail", window_events),
        ("half resolution", filtered_events),
        ("deblurred time surface", filtered_events),
        ("local map", 0),
    ]
    .into_iter()
    .enumerate()
    {
        println!(
            "{name:<24} {:>7.1} ms/frame {:>5.1} %  {}",
            seconds[stage] / k * 1e3,
            100.0 * seconds[stage] / total,
            rate(events, seconds[stage])
        );
    }
    println!(
        "{:<24} {:>7.1} ms/frame, {:.1} frames/s",
        "total",
        total / k * 1e3,
        k / total
    );
    Ok(())
}

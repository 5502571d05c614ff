//! Times the simulator: `cargo run --release -p lear-sim --example sim_speed -- indoor 10 1280 720
//! [OUT_DIR]` (preset, seconds, width, height). Prints the per-frame cost of each stage (render,
//! log, ESIM), then runs the whole sequence; with OUT_DIR it also writes the M3ED files there
//! (as `lear simulate` does), otherwise it only counts the events.

use std::time::Instant;

use lear_sim::{Esim, EventSink, M3edWriter, RenderOptions, Renderer, Rig, Scene, SimConfig, SimEvent, Trajectory, World, log_frame, preset, simulate};
use rand::SeedableRng;

/// Times 50 frames of each stage alone: render, log, ESIM.
fn stage_times(scene: &Scene, config: &SimConfig) {
    let world = World::new(scene);
    let rig = Rig::evk4_like(config.width, config.height);
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(0);
    let traj = Trajectory::generate(scene.profile, &scene.region, &world, 2.0, 0.5, &mut rng);
    let renderer = Renderer::new(&rig.camera, RenderOptions { edge_supersample: config.edge_supersample, background: 0.7 });
    let mut esim = Esim::new(config.esim.clone(), config.width, config.height, 0);
    let (mut t_render, mut t_log, mut t_esim, mut events) = (0.0, 0.0, 0.0, 0);
    for k in 0..50 {
        let t_us = k * 5000;
        let s = Instant::now();
        let frame = renderer.render(&world, &rig.world_from_cam(&traj.world_from_body(t_us as f64 * 1e-6)));
        t_render += s.elapsed().as_secs_f64();
        let s = Instant::now();
        let log = log_frame(&frame.intensity, 1e-3);
        t_log += s.elapsed().as_secs_f64();
        let s = Instant::now();
        events += esim.step(&log, t_us).len();
        t_esim += s.elapsed().as_secs_f64();
    }
    println!(
        "per frame: render {:.1} ms, log {:.1} ms, esim {:.1} ms ({} events/frame)",
        t_render * 20.0,
        t_log * 20.0,
        t_esim * 20.0,
        events / 50
    );
}

struct Count(u64);
impl EventSink for Count {
    fn push(&mut self, events: &[SimEvent]) -> Result<(), Box<dyn std::error::Error + Send + Sync>> {
        self.0 += events.len() as u64;
        Ok(())
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let name = args.get(1).map_or("indoor", String::as_str);
    let seconds: f64 = args.get(2).map_or(Ok(10.0), |s| s.parse())?;
    let width: usize = args.get(3).map_or(Ok(1280), |s| s.parse())?;
    let height: usize = args.get(4).map_or(Ok(720), |s| s.parse())?;
    let scene = preset(name, 0)?;
    let config = SimConfig { seconds, width, height, ..SimConfig::default() };
    stage_times(&scene, &config);
    let start = Instant::now();
    let mut last_tenth = 0;
    let mut progress = |f: f64| {
        let tenth = (f * 10.0) as i32;
        if tenth > last_tenth {
            last_tenth = tenth;
            eprintln!("{:>5.1} s  {:>3.0} %", start.elapsed().as_secs_f64(), f * 100.0);
        }
    };
    let seq = match args.get(5) {
        Some(dir) => {
            let mut writer = M3edWriter::create(std::path::Path::new(dir), &format!("sim_{name}_0"), "sim_speed")?;
            let seq = simulate(&scene, &config, &mut writer, &mut progress)?;
            writer.finish(&seq)?;
            seq
        }
        None => simulate(&scene, &config, &mut Count(0), &mut progress)?,
    };
    println!(
        "{name} {seconds} s at {width}x{height}: {} frames, {} events ({:.2} Mev/s), {} map points, {:.1} s wall on {} threads",
        seq.frame_count,
        seq.event_count,
        seq.event_count as f64 / seconds / 1e6,
        seq.map.len(),
        start.elapsed().as_secs_f64(),
        rayon::current_num_threads()
    );
    Ok(())
}

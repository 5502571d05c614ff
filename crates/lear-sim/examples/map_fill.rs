//! How much of the depth input the simulated global map fills:
//! `cargo run -p lear-sim --release --example map_fill [-- SECONDS [PRESET|all [SEED]]]` (default:
//! 3 s, every preset, seed 0).
//!
//! For each preset it simulates SECONDS of the sequence, projects the whole global map (frame L0)
//! into the half-resolution EVK4-like camera (640×360, fx 517.2, fy 517.4, cx 318.1, cy 182.4:
//! the README's `lear depth` intrinsics) at the middle ground-truth pose,
//! `X_Cn = cam_from_lidar · Ln_T_L0[n] · X_L0` (data-formats.md §1.5), z-buffers it and applies
//! the official occlusion filter (r = 5, τ = 3), and prints one line per preset: map points, map
//! points in view, the fill (pixels with depth > 0) before and after the occlusion filter, and
//! the size of `<seq>_global.pcd` (32 bytes a point) per second of sequence. The header gives the
//! share of pixels whose ray lies within the LiDAR's beam elevations (a constant of the rig: the
//! part of the image the LiDAR's vertical field of view covers from the same pose).
//!
//! The map and the poses depend only on the seed, the scene and the LiDAR settings, not on the
//! event camera, so the events are simulated cheaply (frames at a fixed 10 Hz); the rig's
//! camera–LiDAR extrinsic does not depend on the resolution either.

use lear_depth::{OcclusionParams, project_points, render_view};
use lear_sim::{EventSink, PRESETS, Rig, SamplingConfig, SimConfig, SimEvent, preset, simulate};
use nalgebra::Point3;

struct Discard;
impl EventSink for Discard {
    fn push(&mut self, _: &[SimEvent]) -> Result<(), Box<dyn std::error::Error + Send + Sync>> {
        Ok(())
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let seconds: f64 = args.get(1).map_or(Ok(3.0), |s| s.parse())?;
    let only = args.get(2).map_or("all", String::as_str);
    let seed: u64 = args.get(3).map_or(Ok(0), |s| s.parse())?;
    let (width, height) = (640, 360);
    let rig = Rig::evk4_like(width, height);
    let lidar = SimConfig::default().lidar;
    let (lo, hi) = (lidar.fov_down_deg.to_radians(), lidar.fov_up_deg.to_radians());
    let in_band = (0..height)
        .flat_map(|row| (0..width).map(move |col| (row, col)))
        .filter(|&(row, col)| {
            let d = rig.cam_from_lidar.rotation.inverse() * rig.camera.backproject(row, col, 1.0).coords;
            (lo..=hi).contains(&d.z.atan2(d.xy().norm()))
        })
        .count();
    println!(
        "{seconds} s, seed {seed}, camera {width}x{height} fx {:.1} fy {:.1} cx {:.1} cy {:.1}; {:.1} % of the pixels within the beams' {}..{}°",
        rig.camera.fx, rig.camera.fy, rig.camera.cx, rig.camera.cy,
        100.0 * in_band as f64 / (width * height) as f64,
        lidar.fov_down_deg,
        lidar.fov_up_deg
    );
    println!("preset    sweeps  map_points  in_view  fill_zbuffer_%  fill_occlusion_%  pcd_MB_per_s");
    for name in PRESETS.into_iter().filter(|&p| only == "all" || only == p) {
        let scene = preset(name, seed)?;
        let config = SimConfig {
            seed,
            seconds,
            width,
            height,
            sampling: SamplingConfig { min_rate_hz: 10.0, max_rate_hz: 10.0, ..SamplingConfig::default() },
            ..SimConfig::default()
        };
        let seq = simulate(&scene, &config, &mut Discard, &mut |_| {})?;
        let n = seq.ts_us.len() / 2;
        let cam_from_map = rig.cam_from_lidar * seq.lidar_from_map[n];
        let points: Vec<Point3<f32>> = seq.map.iter().map(|p| p.p.cast::<f32>()).collect();
        let pixels = (width * height) as f64;
        let fill = |occlusion: Option<&OcclusionParams>| {
            let view = render_view(&rig.camera, &cam_from_map, &points, occlusion);
            100.0 * view.depth.data.iter().filter(|&&d| d > 0.0).count() as f64 / pixels
        };
        let in_view = project_points(&rig.camera, &cam_from_map, &points).len();
        println!(
            "{name:<9} {:>6}  {:>10}  {:>7}  {:>14.2}  {:>16.2}  {:>12.2}",
            seq.ts_us.len(),
            seq.map.len(),
            in_view,
            fill(None),
            fill(Some(&OcclusionParams::default())),
            seq.map.len() as f64 * 32.0 / seconds / 1e6
        );
    }
    Ok(())
}

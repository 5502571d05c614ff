//! `lear depth` (render a point map into a depth image) and `lear bench depth` (the z-buffer +
//! occlusion hot path, docs/benchmarks.md "Depth"). Flags only; the work is in `lear-depth`.

use std::path::PathBuf;

use anyhow::{Context, bail};
use clap::Args;
use lear_depth::workload::{DepthWorkload, time_cases, time_target};
use lear_depth::{OcclusionParams, depth_io, read_point_map, render_view};
use lear_geom::{PinholeCamera, Quat, isometry_from_quat_translation};
use nalgebra::{Isometry3, Vector3};

/// `lear depth`: project a point map through a pinhole camera into a z-buffered depth image.
#[derive(Args, Debug)]
pub struct DepthArgs {
    /// Point map: .pcd (ascii or binary), .ply (ascii or binary) or .npy (float32/64, N×3, N×4,
    /// 3×N or 4×N). NaN or infinite points are skipped and counted.
    #[arg(long)]
    points: PathBuf,
    /// Pinhole intrinsics `fx,fy,cx,cy` in pixels, at the output resolution.
    #[arg(long, value_parser = parse_intrinsics)]
    intrinsics: Intrinsics,
    /// Image size `WxH` in pixels, e.g. `640x360`.
    #[arg(long, value_parser = parse_size)]
    size: Size,
    /// Pose of the map in the camera, `x,y,z,qw,qx,qy,qz`: translation in metres and a
    /// (w, x, y, z) quaternion (normalised here); maps map points into the camera frame.
    /// Default: the identity (the map is already in the camera frame).
    #[arg(long, value_parser = parse_pose)]
    cam_from_world: Option<Pose>,
    /// Apply the official occlusion filter (radius 5 px, threshold 3.0; lear-reference.md §4.4).
    #[arg(long)]
    occlusion: bool,
    /// Colour-mapped depth PNG to write (turbo, near = red, empty = black).
    #[arg(long)]
    out: PathBuf,
    /// Also write the float32 depth image (metres, 0 = empty) as an H×W `.npy` file here.
    #[arg(long)]
    raw: Option<PathBuf>,
    /// Depth in metres at the far end of the colour scale (default: the image's maximum).
    #[arg(long)]
    max_depth: Option<f32>,
}

/// `fx, fy, cx, cy` from the command line.
#[derive(Clone, Copy, Debug)]
struct Intrinsics([f64; 4]);

/// `W × H` from the command line.
#[derive(Clone, Copy, Debug)]
struct Size(usize, usize);

/// A `cam_from_world` pose from the command line.
#[derive(Clone, Copy, Debug)]
struct Pose(Isometry3<f64>);

fn parse_floats<const N: usize>(s: &str, what: &str) -> Result<[f64; N], String> {
    let vals: Vec<f64> = s
        .split(',')
        .map(|v| {
            v.trim()
                .parse::<f64>()
                .map_err(|_| format!("{what}: cannot parse {v:?} as a number"))
        })
        .collect::<Result<_, _>>()?;
    let arr: [f64; N] = vals.try_into().map_err(|v: Vec<f64>| {
        format!(
            "{what}: expected {N} comma-separated numbers, got {}",
            v.len()
        )
    })?;
    if arr.iter().any(|v| !v.is_finite()) {
        return Err(format!("{what}: values must be finite"));
    }
    Ok(arr)
}

fn parse_intrinsics(s: &str) -> Result<Intrinsics, String> {
    let v = parse_floats::<4>(s, "fx,fy,cx,cy")?;
    if v[0] <= 0.0 || v[1] <= 0.0 {
        return Err("fx and fy must be positive".into());
    }
    Ok(Intrinsics(v))
}

fn parse_size(s: &str) -> Result<Size, String> {
    let (w, h) = s
        .split_once(['x', 'X'])
        .ok_or_else(|| format!("expected WxH, got {s:?}"))?;
    let parse = |v: &str| {
        v.trim()
            .parse::<usize>()
            .map_err(|_| format!("WxH: cannot parse {v:?}"))
    };
    let (w, h) = (parse(w)?, parse(h)?);
    if w == 0 || h == 0 || w > 1 << 15 || h > 1 << 15 {
        return Err(format!("WxH: {w}x{h} is not a usable image size"));
    }
    Ok(Size(w, h))
}

fn parse_pose(s: &str) -> Result<Pose, String> {
    let v = parse_floats::<7>(s, "x,y,z,qw,qx,qy,qz")?;
    let q = Quat::new(v[3], v[4], v[5], v[6]);
    if q.norm() < 1e-9 {
        return Err("the quaternion (qw,qx,qy,qz) must not be zero".into());
    }
    Ok(Pose(isometry_from_quat_translation(
        q,
        Vector3::new(v[0], v[1], v[2]),
    )))
}

/// Runs `lear depth`.
pub fn run(a: DepthArgs) -> anyhow::Result<()> {
    let [fx, fy, cx, cy] = a.intrinsics.0;
    let Size(width, height) = a.size;
    let camera = PinholeCamera::new(fx, fy, cx, cy, width, height);
    let map = read_point_map(&a.points).context("loading the point map")?;
    if map.skipped_non_finite > 0 {
        tracing::warn!(
            "{}: skipped {} points with NaN or infinite coordinates",
            a.points.display(),
            map.skipped_non_finite
        );
    }
    let cam_from_world = a.cam_from_world.map_or_else(Isometry3::identity, |p| p.0);
    let occlusion = a.occlusion.then(OcclusionParams::default);
    let view = render_view(&camera, &cam_from_world, &map.points, occlusion.as_ref());
    let filled = view.depth.data.iter().filter(|&&d| d > 0.0).count();
    tracing::info!(
        "{} points read, {} pixels of {}x{} filled{}",
        map.points.len(),
        filled,
        width,
        height,
        if a.occlusion {
            " after occlusion filtering"
        } else {
            ""
        }
    );
    depth_io::write_depth_png(&a.out, &view.depth, a.max_depth).context("writing the depth PNG")?;
    if let Some(raw) = &a.raw {
        depth_io::write_depth_npy(raw, &view.depth).context("writing the raw depth")?;
    }
    Ok(())
}

/// `lear bench depth`: z-buffer + occlusion filter on a synthetic map (architecture.md §4).
#[derive(Args, Debug)]
pub struct BenchDepthArgs {
    /// Number of synthetic points (uniform over the image, depths 1–60 m).
    #[arg(long, default_value_t = 1_000_000)]
    points: usize,
    /// Image size `WxH`.
    #[arg(long, default_value = "640x360", value_parser = parse_size)]
    size: Size,
    /// Timed repetitions (after one warm-up); the median and the best are printed.
    #[arg(long, default_value_t = 30)]
    repeat: usize,
    /// Seed of the synthetic map.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Points of a second, sparser synthetic map timed separately (closer to one LiDAR
    /// scan than the worst-case dense map); 0 skips it.
    #[arg(long, default_value_t = 100_000)]
    sparse_points: usize,
}

/// Runs `lear bench depth`.
pub fn run_bench(a: BenchDepthArgs) -> anyhow::Result<()> {
    if a.repeat == 0 {
        bail!("--repeat must be at least 1");
    }
    let Size(width, height) = a.size;
    let dense = DepthWorkload::new(width, height, a.points, a.seed);
    println!(
        "lear bench depth: {} points, {width}x{height}, {} rayon threads, median / best of {} runs",
        dense.points.len(),
        rayon::current_num_threads(),
        a.repeat
    );
    println!(
        "  {} pixels filled by the z-buffer, {} kept by the occlusion filter",
        dense.filled(),
        dense.kept()
    );
    let report = |name: &str, (median, best): (f64, f64)| {
        println!("  {name:<44} {median:>8.2} ms  (best {best:.2} ms)")
    };
    time_cases(&dense, a.repeat, report);
    // A sparser map, closer to one LiDAR scan: a second, clearly separate figure.
    if a.sparse_points > 0 {
        let sparse = DepthWorkload::new(width, height, a.sparse_points, a.seed);
        println!(
            "  sparser map: {} points, {} pixels filled, {} kept",
            sparse.points.len(),
            sparse.filled(),
            sparse.kept()
        );
        report(
            "sparser map: z-buffer + occlusion",
            time_target(&sparse, a.repeat),
        );
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flag_parsers() {
        assert_eq!(parse_size("640x360").map(|s| (s.0, s.1)), Ok((640, 360)));
        assert!(parse_size("640").is_err() && parse_size("0x3").is_err());
        assert!(parse_intrinsics("500,500,320,180").is_ok());
        assert!(
            parse_intrinsics("500,500,320")
                .unwrap_err()
                .contains("expected 4")
        );
        assert!(parse_intrinsics("-1,500,320,180").is_err());
        let pose = parse_pose("1,2,3,1,0,0,0").expect("pose").0;
        assert_eq!(pose.translation.vector, Vector3::new(1.0, 2.0, 3.0));
        assert!(parse_pose("0,0,0,0,0,0,0").is_err());
        assert!(parse_pose("0,0,0,1,0,0,x").unwrap_err().contains("\"x\""));
    }

    /// End to end: a binary PCD map with a NaN point, rendered with a pose and occlusion.
    #[test]
    fn renders_a_pcd_map_to_png_and_npy() {
        let dir = tempfile::tempdir().expect("temp dir");
        let map = dir.path().join("map.pcd");
        let points = [
            nalgebra::Point3::new(0.0f32, 0.0, 4.0),
            nalgebra::Point3::new(f32::NAN, 0.0, 1.0),
            nalgebra::Point3::new(0.5, 0.0, 4.0),
        ];
        lear_depth::write_pcd_binary(&map, &points, lear_depth::PcdFields::Xyz).expect("pcd");
        let args = DepthArgs {
            points: map,
            intrinsics: Intrinsics([100.0, 100.0, 32.0, 24.0]),
            size: Size(64, 48),
            cam_from_world: Some(parse_pose("0,0,1,1,0,0,0").expect("pose")),
            occlusion: true,
            out: dir.path().join("d.png"),
            raw: Some(dir.path().join("d.npy")),
            max_depth: None,
        };
        run(args).expect("lear depth");
        let bytes = std::fs::read(dir.path().join("d.npy")).expect("npy");
        let depth: Vec<f32> = npyz::NpyFile::new(&bytes[..])
            .expect("header")
            .into_vec()
            .expect("data");
        assert_eq!(depth.len(), 64 * 48);
        // (0, 0, 4) moved 1 m back: Z = 5 at (24, 32); (0.5, 0, 4): u = 32 + 100·0.5/5 = 42.
        assert_eq!(depth[24 * 64 + 32], 5.0);
        assert_eq!(depth[24 * 64 + 42], 5.0);
        assert_eq!(depth.iter().filter(|&&d| d != 0.0).count(), 2);
        assert!(image::open(dir.path().join("d.png")).is_ok());
    }

    #[test]
    fn empty_map_gives_an_empty_image() {
        let dir = tempfile::tempdir().expect("temp dir");
        let map = dir.path().join("empty.pcd");
        lear_depth::write_pcd_binary(&map, &[], lear_depth::PcdFields::Xyz).expect("pcd");
        let raw = dir.path().join("e.npy");
        let args = DepthArgs {
            points: map,
            intrinsics: Intrinsics([100.0, 100.0, 32.0, 24.0]),
            size: Size(8, 4),
            cam_from_world: None,
            occlusion: true,
            out: dir.path().join("e.png"),
            raw: Some(raw.clone()),
            max_depth: None,
        };
        run(args).expect("empty map renders");
        let bytes = std::fs::read(raw).expect("npy");
        let depth: Vec<f32> = npyz::NpyFile::new(&bytes[..])
            .expect("header")
            .into_vec()
            .expect("data");
        assert_eq!(depth, vec![0.0; 32]);
    }
}

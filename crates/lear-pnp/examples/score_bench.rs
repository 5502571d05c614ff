//! Times the MSAC scoring kernel (the RANSAC hot path) on one anchor problem:
//! `score_bench FILE.pnp [REPEATS]` prints ns per point.

use std::time::Instant;

use lear_pnp::anchor;
use lear_pnp::lm::Correspondences;
use lear_pnp::score::msac_score;
use lear_pnp::{Camera, CameraPose};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let path = args.next().ok_or("usage: score_bench FILE.pnp [REPEATS]")?;
    let repeats: usize = args.next().map(|s| s.parse()).transpose()?.unwrap_or(2000);
    let p = anchor::read_problem(std::path::Path::new(&path))?;
    let [f, _, cx, cy] = p.calib;
    let camera = Camera::SimplePinhole { f, cx, cy };
    let mut data = Correspondences::with_capacity(p.points2d.len(), 1.0, 1.0);
    for (px, pw) in p.points2d.iter().zip(&p.points3d) {
        let xn = camera.unproject(px);
        data.push([xn.x, xn.y], [pw.x, pw.y, pw.z]);
    }
    let pose = CameraPose::from_isometry(&p.gt_cam_from_world);
    let thr = 12.0 / f;
    let start = Instant::now();
    let mut total = 0usize;
    for _ in 0..repeats {
        total += msac_score(std::hint::black_box(&pose), &data, thr * thr).1;
    }
    let ns = start.elapsed().as_secs_f64() * 1e9 / (repeats * data.len()) as f64;
    println!("{ns:.3} ns/point ({} inliers)", total / repeats);
    Ok(())
}

//! Writes every figure of `lear_train::figures` from synthetic data, to look at them:
//! `cargo run -p lear-train --example figures_gallery -- /tmp/figs` (the default folder).

use std::path::PathBuf;

use lear_train::figures::{self, TrainingCurves};

/// A small deterministic noise source (xorshift64*), uniform in [−1, 1).
struct Noise(u64);

impl Noise {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let dir = PathBuf::from(std::env::args().nth(1).unwrap_or_else(|| "/tmp/figs".to_string()));
    std::fs::create_dir_all(&dir)?;
    let mut noise = Noise(0x1234_5678_9abc_def1);

    // A 150 m drive in the first camera's frame (x right, y down, z forward): a curve to the
    // right, a slight climb; initial poses ±1.5 m off, refined ones ±10 cm.
    let gt: Vec<[f64; 3]> = (0..300).map(|i| f64::from(i) * 0.5).map(|s| [0.004 * s * s - 8.0 * (s / 40.0).sin(), -0.03 * s, s - 0.002 * s * s]).collect();
    let initial: Vec<[f64; 3]> = gt.iter().map(|p| [p[0] + 1.5 * noise.next(), p[1] + 0.5 * noise.next(), p[2] + 1.5 * noise.next()]).collect();
    let refined: Vec<[f64; 3]> = gt.iter().map(|p| [p[0] + 0.1 * noise.next(), p[1] + 0.05 * noise.next(), p[2] + 0.1 * noise.next()]).collect();
    figures::trajectory_png(&dir.join("trajectory.png"), "M3ED falcon_indoor_flight_1 (synthetic)", &gt, &initial, &refined)?;
    figures::trajectory_png(&dir.join("trajectory_no_refined.png"), "initial poses only", &gt, &initial, &[])?;

    // The flow of a camera moving forward and turning: expansion plus a shift; LEAR-like
    // edges on a grid of lines; iterations converge to it.
    let (h, w) = (128, 192);
    let iterations = 6;
    let mut flows = Vec::new();
    let mut edges = Vec::new();
    for k in 1..=iterations {
        let t = k as f32 / iterations as f32;
        let mut flow = vec![0.0f32; 2 * h * w];
        let mut edge = vec![0.0f32; h * w];
        for r in 0..h {
            for c in 0..w {
                let (x, y) = (c as f32 - w as f32 / 2.0, r as f32 - h as f32 / 2.0);
                flow[r * w + c] = t * (0.08 * x + 4.0);
                flow[h * w + r * w + c] = t * (0.08 * y - 1.0);
                let line = |v: f32, period: f32| 1.0 - ((v / period).fract() - 0.5).abs() * 2.0;
                edge[r * w + c] = line(x + 100.0, 24.0).max(line(y + 100.0, 24.0)).powf(2.0 + 10.0 * t);
            }
        }
        flows.push(flow);
        edges.push(edge);
    }
    figures::flow_to_rgb(&flows[iterations - 1], h, w, None)?.save(dir.join("flow.png"))?;
    figures::edge_to_gray(&edges[iterations - 1], h, w)?.save(dir.join("edge.png"))?;
    figures::flow_wheel_legend(129).save(dir.join("flow_wheel.png"))?;
    figures::iterations_png(&dir.join("iterations_lear.png"), &[], &flows, &edges, h, w, None)?;
    figures::iterations_png(&dir.join("iterations_evloc.png"), &[], &flows, &[], h, w, None)?;

    // Training curves through the CSV reader.
    let mut metrics = String::from("step,loss,epe,edge_loss,lr,grad_norm\n");
    let steps = 20_000u64;
    for step in (0..=steps).step_by(20) {
        let t = step as f64 / steps as f64;
        let n = 1.0 + 0.35 * noise.next();
        let lr = if t < 0.05 { 4e-4 * t / 0.05 } else { 4e-4 * (1.0 - t) / 0.95 };
        metrics += &format!("{step},{},{},{},{lr},1.0\n", 30.0 * (-5.0 * t).exp() * n + 0.5, 10.0 * (-4.0 * t).exp() * n + 0.4, 0.3 * (-2.0 * t).exp() * n + 0.05);
    }
    let mut val = String::from("step,epe_median,median_trans_cm,median_rot_deg\n");
    for step in (2_000..=steps).step_by(2_000) {
        let t = step as f64 / steps as f64;
        val += &format!("{step},{},{},{}\n", 6.0 * (-3.0 * t).exp() + 0.3, 60.0 * (-3.0 * t).exp() + 6.0, 4.0 * (-1.2 * t).exp() + 0.2);
    }
    std::fs::write(dir.join("metrics.csv"), metrics)?;
    std::fs::write(dir.join("val.csv"), val)?;
    let curves = figures::read_training_curves(&dir.join("metrics.csv"), Some(&dir.join("val.csv")))?;
    figures::training_curves_png(&dir.join("curves.png"), &curves)?;
    // An EVLoc run without validation yet: no edge loss, no validation rows.
    let evloc = TrainingCurves { edge_loss: Vec::new(), step: curves.step, loss: curves.loss, epe: curves.epe, lr: curves.lr, ..TrainingCurves::default() };
    figures::training_curves_png(&dir.join("curves_no_val.png"), &evloc)?;
    println!("figures written to {}", dir.display());
    Ok(())
}

//! Why a network's flow does or does not give good poses: for evaluation samples of a
//! checkpoint, the flow's gain and correlation against the GT flow, and the pose Flow2Pose
//! makes from the network flow, from the GT flow scaled by that gain, from the GT flow plus the
//! network's residual (its error, as it lies in the image), and from the GT flow plus the same
//! residual values moved to other pixels (the same error magnitudes, no spatial structure).
//!
//! ```text
//! cargo run --release -p lear-train --example flow_structure -- CHECKPOINT DATA DESCRIPTION train|val|test N
//! ```
//! (docs/localize.md, "Why the poses do not follow the flow yet").

use std::path::Path;

use burn::tensor::Device;
use lear_data::{Dataset, DatasetDescription, Draw, Loader, LoaderConfig, Split, Targets};
use lear_geom::{PerturbationRange, pose_errors};
use lear_net::{BackboneEdgeFF, BackboneEvent};
use lear_pnp::{FlowMatchMode, FlowPoseInput, FlowPoseOutcome, PnpOptions, flow_to_pose};
use lear_train::batch::make_batch;
use lear_train::model::FlowNet;
use lear_train::{Arch, TrainConfig};

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [checkpoint, data, description, split, n] = args.as_slice() else {
        anyhow::bail!("usage: flow_structure CHECKPOINT DATA DESCRIPTION train|val|test N");
    };
    let dir = lear_train::train::resolve_checkpoint(Path::new(checkpoint))?;
    let config = lear_train::checkpoint::read_checkpoint_config(&dir)?;
    match config.arch {
        Arch::Lear | Arch::Cff => run::<BackboneEdgeFF>(&dir, &config, data, description, split, n.parse()?),
        Arch::Evloc | Arch::I2dloc => run::<BackboneEvent>(&dir, &config, data, description, split, n.parse()?),
        other => anyhow::bail!("{other}: not measured here"),
    }
}

fn median(mut v: Vec<f64>) -> f64 {
    v.retain(|x| x.is_finite());
    v.sort_by(|a, b| a.total_cmp(b));
    v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
}

fn run<M: FlowNet>(dir: &Path, config: &TrainConfig, data: &str, description: &str, split: &str, n: usize) -> anyhow::Result<()> {
    let device = Device::flex();
    let (model, _) = lear_train::checkpoint::load_checkpoint_model::<M>(dir, &device)?;
    let split: Split = split.parse().map_err(anyhow::Error::msg)?;
    let dataset = Dataset::open_images(Path::new(data), DatasetDescription::read(Path::new(description))?, config.image())?;
    let frames = lear_train::train::spread(dataset.frames(split), n);
    let draw = Draw::Eval { init_poses: Default::default(), fallback: PerturbationRange::default() };
    let loader = LoaderConfig { batch_size: 1, seed: 3, epoch: 0, workers: 1, prefetch: 1, sample: config.sample_options(), targets: Targets::Training, draw };
    let pnp = PnpOptions::lear_exact();
    // Per frame: initial, network, gain × GT, GT + residual, GT + moved residual (cm, °), gain, correlation.
    let mut rows: Vec<[f64; 12]> = Vec::new();
    println!("sequence frame | initial t R | gain corr | network t R | gain x GT t R | GT + residual t R | GT + moved residual t R");
    for batch in Loader::new(&dataset, &frames, loader)? {
        let s = &batch?[0];
        let b = make_batch(std::slice::from_ref(s), config.arch, f32::INFINITY, &device)?;
        let [h, w] = b.size;
        let hw = h * w;
        let flow: Vec<f32> = model.infer(b.depth.clone(), b.event.clone(), config.test_iters, false)?.flow.into_data().try_into_vec_as::<f32>().map_err(|e| anyhow::anyhow!("{e:?}"))?;
        let gt = &s.gt.as_ref().expect("training targets").flow.data;
        let gt_flow: Vec<f32> = gt.iter().map(|g| g[0]).chain(gt.iter().map(|g| g[1])).collect();
        let on_gt: Vec<usize> = (0..hw).filter(|&i| gt[i] != [0.0, 0.0]).collect();
        let dot = |a: &[f32], b: &[f32]| on_gt.iter().map(|&i| f64::from(a[i] * b[i] + a[hw + i] * b[hw + i])).sum::<f64>();
        let gain = dot(&flow, &gt_flow) / dot(&gt_flow, &gt_flow);
        let correlation = dot(&flow, &gt_flow) / (dot(&flow, &flow) * dot(&gt_flow, &gt_flow)).sqrt();
        // Flow2Pose on the GT pixels (sub-pixel matches), so that only the flow differs.
        let depth: Vec<f32> = (0..hw).map(|i| if gt[i] != [0.0, 0.0] { b.depth_values[i] } else { 0.0 }).collect();
        let truth = s.perturbation.gt_from_init();
        let cam = &s.full_camera;
        let solve = |flow: &[f32]| -> [f64; 2] {
            let input = FlowPoseInput {
                flow,
                depth: &depth,
                mode: FlowMatchMode::SubPixel,
                height: h,
                width: w,
                calib: [cam.fx, cam.fy, cam.cx, cam.cy],
                crop_row: s.crop.row_off as f64,
                crop_col: s.crop.col_off as f64,
                max_depth: f64::from(config.max_depth_m),
            };
            match flow_to_pose(&input, &pnp) {
                Ok(FlowPoseOutcome::Pose(p)) => {
                    let e = pose_errors(&p.est_from_init, &truth);
                    [e.translation_cm, e.rotation_deg]
                }
                _ => [f64::NAN; 2],
            }
        };
        let scaled: Vec<f32> = gt_flow.iter().map(|v| v * gain as f32).collect();
        let residual: Vec<f32> = flow.iter().zip(&scaled).map(|(f, s)| f - s).collect();
        let with_residual: Vec<f32> = gt_flow.iter().zip(&residual).map(|(g, r)| g + r).collect();
        // A fixed permutation of the GT pixels (stride coprime to nearly every count).
        let mut moved = gt_flow.clone();
        for (k, &i) in on_gt.iter().enumerate() {
            let j = on_gt[(k * 7919 + 13) % on_gt.len()];
            moved[i] = gt_flow[i] + residual[j];
            moved[hw + i] = gt_flow[hw + i] + residual[hw + j];
        }
        let init = pose_errors(&nalgebra::Isometry3::identity(), &truth);
        let [net, sc, res, mov] = [&flow, &scaled, &with_residual, &moved].map(|f| solve(f));
        println!(
            "{} {:3} | {:5.1} {:4.2} | {:5.2} {:5.2} | {:5.1} {:5.2} | {:5.1} {:5.2} | {:5.1} {:5.2} | {:5.1} {:5.2}",
            s.sequence, s.index, init.translation_cm, init.rotation_deg, gain, correlation, net[0], net[1], sc[0], sc[1], res[0], res[1], mov[0], mov[1]
        );
        rows.push([init.translation_cm, init.rotation_deg, gain, correlation, net[0], net[1], sc[0], sc[1], res[0], res[1], mov[0], mov[1]]);
    }
    let m: Vec<f64> = (0..12).map(|k| median(rows.iter().map(|r| r[k]).collect())).collect();
    println!(
        "median of {} frames | {:.1} {:.2} | {:.2} {:.2} | {:.1} {:.2} | {:.1} {:.2} | {:.1} {:.2} | {:.1} {:.2}",
        rows.len(), m[0], m[1], m[2], m[3], m[4], m[5], m[6], m[7], m[8], m[9], m[10], m[11]
    );
    Ok(())
}

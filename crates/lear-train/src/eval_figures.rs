//! The figures of an evaluation: the trajectory of each sequence (the paper's Fig. 6: ground
//! truth green, initial blue, refined red), the per-iteration flow and edge maps of chosen
//! frames (Fig. 5, with the GT flow beside them at the same colour scale), and the run's
//! training curves when the checkpoint belongs to a run folder.

use std::path::{Path, PathBuf};

use crate::error::Result;
use crate::eval::{FrameIterations, FrameResult, camera_centre};
use crate::figures::{iteration_figures, read_training_curves, trajectory_png, training_curves_png};
use crate::report::per_sequence;

/// Writes the figures into `out`; returns the files.
pub fn write_figures(out: &Path, checkpoint: &Path, frames: &[FrameResult], iterations: &[FrameIterations]) -> Result<Vec<PathBuf>> {
    let mut files = Vec::new();
    for (name, _) in per_sequence(frames) {
        let of: Vec<&FrameResult> = frames.iter().filter(|f| f.sequence == name).collect();
        let xyz = |v: nalgebra::Vector3<f64>| [v.x, v.y, v.z];
        let gt: Vec<[f64; 3]> = of.iter().map(|f| xyz(camera_centre(&f.cam_from_cam0))).collect();
        let initial: Vec<[f64; 3]> = of.iter().map(|f| xyz(camera_centre(&f.init_from_cam0))).collect();
        let refined: Vec<[f64; 3]> = of.iter().filter_map(|f| f.refined_from_cam0.as_ref().map(|p| xyz(camera_centre(p)))).collect();
        let path = out.join(format!("trajectory_{name}.png"));
        trajectory_png(&path, &name, &gt, &initial, &refined)?;
        files.push(path);
    }
    for it in iterations {
        let [h, w] = it.size;
        let path = out.join(format!("iterations_{}_{:05}.png", it.sequence, it.index));
        let gt_path = out.join(format!("gt_flow_{}_{:05}.png", it.sequence, it.index));
        // One colour scale for the iterations and the GT: the GT's largest flow.
        let (strip, gt) = iteration_figures(&path, &it.flows, &it.edges, &it.gt_flow, h, w)?;
        for (image, path) in [(Some(strip), path), (gt, gt_path)] {
            let Some(image) = image else { continue };
            lear_io::write_with(&path, |part| image.save(part).map_err(std::io::Error::other))
                .map_err(|e| crate::error::TrainError::Invalid { path: path.clone(), what: e.to_string() })?;
            files.push(path);
        }
    }
    // A checkpoint inside a run folder (RUNDIR/best or RUNDIR/checkpoints/step-N): its curves.
    let run_root = checkpoint.ancestors().skip(1).find(|p| p.join("metrics.csv").is_file());
    if let Some(root) = run_root {
        let val = root.join("val.csv");
        let curves = read_training_curves(&root.join("metrics.csv"), val.is_file().then_some(val.as_path()))?;
        let path = out.join("training_curves.png");
        training_curves_png(&path, &curves)?;
        files.push(path);
    }
    Ok(files)
}

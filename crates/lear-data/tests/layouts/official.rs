//! The official tools' `generated_PoseTracking` layout (`tools/m3ed/map2pc.py`,
//! `event2frame.py`): per sequence a copy of `<seq>_pose_gt.h5`, float16 `PC` local maps
//! `local_maps/point_cloud_%05d.h5` and H×W×2 float32 `event_frames_<repr>/left/event_frame_%05d.npy`,
//! written from an M3ED-layout sequence. Shared by lear-data's official-layout test and lear-cli's
//! guide test (`#[path]`-included).

use std::path::Path;

use lear_data::M3edFrames;

/// The representation folder of the official event frames (STC + Trail, 100 ms, half resolution).
pub const REPR: &str = "ours_denoise_stc_trail_pre_100000_half";

/// Writes `root/seq/` in the official layout from the frames of `m3ed`: maps for GT poses
/// 1..N−2, event frame i for pose i + 1 (as the official tools index them).
pub fn write_official_layout(m3ed: &M3edFrames, root: &Path, seq: &str, repr: &str) {
    let dir = root.join(seq);
    std::fs::create_dir_all(dir.join("local_maps")).unwrap();
    std::fs::create_dir_all(dir.join(format!("event_frames_{repr}/left"))).unwrap();
    std::fs::copy(&m3ed.sequence.files.pose_gt, dir.join(format!("{seq}_pose_gt.h5"))).unwrap();
    let n_poses = m3ed.len();
    for n in 1..n_poses - 1 {
        let points = m3ed.local_map(n);
        let mut pc = vec![half::f16::ZERO; 4 * points.len()];
        for (k, p) in points.iter().enumerate() {
            for c in 0..3 {
                pc[c * points.len() + k] = half::f16::from_f32(p[c]);
            }
            pc[3 * points.len() + k] = half::f16::ONE;
        }
        let f = lear_h5::H5File::create(dir.join(format!("local_maps/point_cloud_{n:05}.h5"))).unwrap();
        f.write_nd("/PC", &[4, points.len()], &pc, &lear_h5::DatasetOptions::chunked(4, lear_h5::Compression::Lzf)).unwrap();
        f.close().unwrap();
    }
    for i in 0..n_poses - 2 {
        let (frame, _) = m3ed.frame(i + 1).unwrap();
        lear_events::text_io::write_frame_npy(&dir.join(format!("event_frames_{repr}/left/event_frame_{i:05}.npy")), &frame.event_frame).unwrap();
    }
}

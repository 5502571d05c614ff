//! One complete synthetic sequence: trajectory → frames → events, LiDAR sweeps → map, GT poses
//! (data-formats.md §5.3–§5.6).
//!
//! One LiDAR sweep starts at each ground-truth time; the global map is every sweep, downsampled
//! on its own at `lidar.voxel_m` in its LiDAR frame, moved into L0 and concatenated in sweep order
//! with no global downsampling (unless `lidar.map_voxel_m` > 0), like M3ED's
//! `<seq>_global.pcd` (data-formats.md §1.5, §5.5; [`GlobalMap`]).
//!
//! Frames are rendered with ESIM-style adaptive sampling: after each frame the next step is
//! `Δt = λ·C / r`, where `r` is a high quantile of |ΔL|/Δt over the pixels, clamped to
//! [1/`max_rate_hz`, 1/`min_rate_hz`]. Between two frames ESIM interpolates the crossing times
//! linearly. Events are handed to an [`EventSink`] frame by frame (sorted by t, then y, x), so a
//! long sequence never sits in memory. Frames: `W` world, `L` LiDAR = body, `C` camera, `L0` /
//! `C0` the LiDAR and camera at the first ground-truth time, which is the map frame (M3ED).

use nalgebra::Isometry3;
use rand::SeedableRng;
use rand_pcg::Pcg64Mcg;
use serde::{Deserialize, Serialize};

use crate::esim::{Esim, EsimConfig, EsimState, SimEvent, log_frame};
use crate::intersect::World;
use crate::lidar::{GlobalMap, LidarConfig, LidarPoint, sweep, to_frame};
use crate::render::{Frame, RenderOptions, Renderer};
use crate::rig::Rig;
use crate::scene::Scene;
use crate::standard_camera::StandardCameraConfig;
use crate::trajectory::{Trajectory, gt_times_us};

/// Frame-sampling parameters of the adaptive renderer loop.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SamplingConfig {
    /// Lowest frame rate, Hz (ESIM: 30).
    pub min_rate_hz: f64,
    /// Highest frame rate, Hz: bounds the cost; above it crossing times are interpolated.
    pub max_rate_hz: f64,
    /// λ: the target log-intensity change per frame as a fraction of the contrast threshold.
    pub lambda: f64,
    /// Quantile of |ΔL| over the pixels used as "the" change (1.0 = ESIM's maximum).
    pub quantile: f64,
}

impl Default for SamplingConfig {
    fn default() -> Self {
        SamplingConfig { min_rate_hz: 30.0, max_rate_hz: 200.0, lambda: 0.5, quantile: 0.99 }
    }
}

/// Everything that defines a sequence besides the scene (written as `resolved.toml` by the CLI).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimConfig {
    /// Seed of the trajectory, the thresholds, the noise and the LiDAR.
    pub seed: u64,
    /// Length, s.
    pub seconds: f64,
    /// Event-camera width, pixels.
    pub width: usize,
    /// Event-camera height, pixels.
    pub height: usize,
    /// Minimum distance of trajectory control points from any body, m.
    pub clearance_m: f64,
    /// Rays per pixel side at face boundaries.
    pub edge_supersample: usize,
    /// Intensity of the sky (rays that hit nothing), [0, 1].
    pub background: f64,
    /// Frame sampling.
    pub sampling: SamplingConfig,
    /// Event simulator.
    pub esim: EsimConfig,
    /// LiDAR.
    pub lidar: LidarConfig,
    /// Baseline of a second, right event camera, m (0: the left camera only). Its events go to
    /// `/prophesee/right` (M3ED's stereo layout).
    pub right_baseline_m: f64,
    /// A standard camera beside the event camera (off by default): frames to `/ovc/rgb`.
    pub standard_camera: StandardCameraConfig,
}

impl Default for SimConfig {
    fn default() -> Self {
        SimConfig {
            seed: 0,
            seconds: 20.0,
            width: 1280,
            height: 720,
            clearance_m: 0.5,
            edge_supersample: 2,
            background: 0.7,
            sampling: SamplingConfig::default(),
            esim: EsimConfig::default(),
            lidar: LidarConfig::default(),
            right_baseline_m: 0.0,
            standard_camera: StandardCameraConfig::default(),
        }
    }
}

/// Errors while simulating.
#[derive(Debug, thiserror::Error)]
#[allow(missing_docs)]
pub enum SimError {
    #[error("simulation setting `{field}`: {reason}")]
    Config { field: &'static str, reason: String },
    #[error("scene is invalid")]
    Scene(#[from] crate::scene::SceneError),
    #[error("writing the events failed")]
    Sink(#[source] Box<dyn std::error::Error + Send + Sync>),
    #[error("cannot resume: {0}")]
    Resume(String),
}

/// Receives the events of each frame interval, in order.
pub trait EventSink {
    /// Takes one sorted batch; batches come in time order.
    fn push(&mut self, events: &[SimEvent]) -> Result<(), Box<dyn std::error::Error + Send + Sync>>;

    /// Asked after every frame (simulated time `t_us`): whether to take a checkpoint now.
    /// The default never does.
    fn checkpoint_due(&mut self, _t_us: i64) -> bool {
        false
    }

    /// Takes the standard camera's frame at `t_us` (row-major H × W × 3 bytes,
    /// `crate::standard_camera`), in time order, after all events. The default refuses it.
    fn push_standard_frame(&mut self, _t_us: i64, _rgb: &[u8]) -> Result<(), Box<dyn std::error::Error + Send + Sync>> {
        Err("this sink takes no standard-camera frames".into())
    }

    /// Takes one sorted batch of the right camera's events (a stereo run), in time order.
    /// The default refuses them.
    fn push_right(&mut self, _events: &[SimEvent]) -> Result<(), Box<dyn std::error::Error + Send + Sync>> {
        Err("this sink takes the left camera's events only".into())
    }

    /// Keeps `state` (every event pushed so far must then be kept too): a later
    /// [`simulate_from`] with it continues the run exactly. Called when
    /// [`EventSink::checkpoint_due`] said so.
    fn checkpoint(&mut self, _state: &EventLoopState) -> Result<(), Box<dyn std::error::Error + Send + Sync>> {
        Ok(())
    }
}

/// Where the event loop of a simulation stands after a frame: with the scene and the settings,
/// what a run needs to go on exactly as an uninterrupted one would ([`simulate_from`]).
#[derive(Clone, Debug, PartialEq)]
pub struct EventLoopState {
    /// Time of the last rendered frame, µs.
    pub t_us: i64,
    /// The adaptive sampler's next step, µs.
    pub dt_us: f64,
    /// Events handed to the sink so far.
    pub event_count: u64,
    /// Frames rendered so far.
    pub frame_count: u64,
    /// `ts_event_index` of the ground-truth times passed so far.
    pub ts_event_index: Vec<u64>,
    /// The preview's ON counts so far (one per pixel).
    pub on_counts: Vec<u16>,
    /// The preview's OFF counts so far (one per pixel).
    pub off_counts: Vec<u16>,
    /// The ESIM memory.
    pub esim: EsimState,
    /// The right camera's ESIM memory (a stereo run).
    pub right_esim: Option<EsimState>,
    /// Right-camera events handed to the sink so far.
    pub right_event_count: u64,
}

/// A picture for people: a frame, the events of the 100 ms before it, counted per pixel.
#[derive(Clone, Debug)]
pub struct Preview {
    /// Time of the frame, µs.
    pub t_us: i64,
    /// The rendered frame.
    pub frame: Frame,
    /// ON events per pixel in [t − 100 ms, t).
    pub on_counts: Vec<u16>,
    /// OFF events per pixel in [t − 100 ms, t).
    pub off_counts: Vec<u16>,
}

/// The labels of a simulated sequence (the events went to the sink).
#[derive(Clone, Debug)]
pub struct Sequence {
    /// The sensor rig.
    pub rig: Rig,
    /// The platform trajectory (`world_from_lidar`).
    pub trajectory: Trajectory,
    /// Ground-truth times, µs (10 Hz).
    pub ts_us: Vec<i64>,
    /// Index of the first event with t ≥ `ts[n]` (M3ED `ts_map_prophesee_left`).
    pub ts_event_index: Vec<u64>,
    /// `Ln_T_L0` per ground-truth time.
    pub lidar_from_map: Vec<Isometry3<f64>>,
    /// `Cn_T_C0` per ground-truth time.
    pub cam_from_cam0: Vec<Isometry3<f64>>,
    /// The global map, frame L0: the concatenation of every sweep in order, each voxel-downsampled
    /// on its own at `lidar.voxel_m` (M3ED's `<seq>_global.pcd`); globally voxel-filtered at
    /// `lidar.map_voxel_m` (and then in voxel order) only when that is positive.
    pub map: Vec<LidarPoint>,
    /// Number of events handed to the sink.
    pub event_count: u64,
    /// Number of right-camera events handed to the sink (0 without a right camera).
    pub right_event_count: u64,
    /// Number of rendered frames.
    pub frame_count: u64,
    /// The preview at the middle ground-truth time.
    pub preview: Option<Preview>,
}

impl EventLoopState {
    /// Whether this state can belong to a run of `config` (what [`simulate_from`] checks before
    /// going on from it): per-pixel arrays of its size, for both cameras' ESIM memory too; a
    /// time within the run; no more GT times passed than the run has; a right-camera state
    /// exactly when the run has a right camera. The error says what does not fit.
    pub fn check_fits(&self, config: &SimConfig) -> Result<(), String> {
        let pixels = config.width * config.height;
        let duration_us = (config.seconds * 1e6).round() as i64;
        let per_pixel = |esim: &EsimState| [esim.reference.len(), esim.last_log.len(), esim.last_event_us.len()].iter().all(|&n| n == pixels);
        if self.on_counts.len() != pixels || self.off_counts.len() != pixels || !per_pixel(&self.esim) {
            return Err(format!("its per-pixel arrays are not {}×{} px", config.width, config.height));
        }
        if !(0..=duration_us).contains(&self.t_us) {
            return Err(format!("its time {} µs is outside the {} s run", self.t_us, config.seconds));
        }
        let gt_times = gt_times_us(duration_us).len();
        if self.ts_event_index.len() > gt_times {
            return Err(format!("it indexes {} GT times of the run's {gt_times}", self.ts_event_index.len()));
        }
        match (&self.right_esim, config.right_baseline_m > 0.0) {
            (None, false) => Ok(()),
            (Some(esim), true) if per_pixel(esim) => Ok(()),
            _ => Err("its right camera does not match the settings'".into()),
        }
    }
}

impl SimConfig {
    /// The whole rig in low light (`lear simulate --low-light`): the event camera's
    /// ([`EsimConfig::low_light`]) and the standard camera's
    /// ([`crate::StandardCameraConfig::low_light`]) settings at a twentieth of the light.
    pub fn low_light(self) -> Self {
        SimConfig { esim: self.esim.clone().low_light(), standard_camera: self.standard_camera.low_light(), ..self }
    }

    /// Checks the settings; errors name the field.
    pub fn validate(&self) -> Result<(), SimError> {
        let bad = |field, reason: String| Err(SimError::Config { field, reason });
        if !(self.seconds.is_finite() && self.seconds > 0.0) {
            return bad("seconds", format!("{} s is not a positive duration", self.seconds));
        }
        if self.width < 8 || self.height < 8 || self.width > u16::MAX as usize || self.height > u16::MAX as usize {
            return bad("width", format!("{}×{} px is not in 8..65535", self.width, self.height));
        }
        if !(self.sampling.min_rate_hz > 0.0 && self.sampling.max_rate_hz >= self.sampling.min_rate_hz) {
            return bad("sampling.max_rate_hz", "rates must satisfy 0 < min_rate_hz ≤ max_rate_hz".into());
        }
        if !(self.sampling.quantile > 0.0 && self.sampling.quantile <= 1.0 && self.sampling.lambda > 0.0) {
            return bad("sampling.quantile", "quantile must be in (0, 1] and lambda positive".into());
        }
        if !(self.esim.contrast_on > 0.0 && self.esim.contrast_off > 0.0) {
            return bad("esim.contrast_on", "contrast thresholds must be positive".into());
        }
        if self.lidar.columns == 0 || self.lidar.beams == 0 || self.lidar.voxel_m <= 0.0 || self.lidar.sweep_us <= 0 {
            return bad("lidar", "beams, columns, voxel_m and sweep_us must be positive".into());
        }
        if !(self.right_baseline_m.is_finite() && (0.0..=10.0).contains(&self.right_baseline_m)) {
            return bad("right_baseline_m", format!("{} m is not 0 (one camera) or a baseline up to 10 m", self.right_baseline_m));
        }
        if let Err((field, reason)) = self.standard_camera.validate() {
            return Err(SimError::Config { field, reason });
        }
        if !(self.lidar.map_voxel_m.is_finite() && self.lidar.map_voxel_m >= 0.0) {
            return bad("lidar.map_voxel_m", format!("{} m is not 0 (no global filter) or a positive voxel size", self.lidar.map_voxel_m));
        }
        Ok(())
    }
}

/// Simulates `scene` under `config`; events go to `sink`, `progress(fraction)` is called as the
/// work advances. Deterministic for `config.seed`.
pub fn simulate(scene: &Scene, config: &SimConfig, sink: &mut dyn EventSink, progress: &mut dyn FnMut(f64)) -> Result<Sequence, SimError> {
    simulate_from(scene, config, None, sink, progress)
}

/// [`simulate`], continued from `resume` when given: a state the sink was handed by
/// [`EventSink::checkpoint`] in a run of the same scene and settings. The sink receives only
/// the events after that state, and the result equals an uninterrupted run's.
pub fn simulate_from(
    scene: &Scene,
    config: &SimConfig,
    resume: Option<EventLoopState>,
    sink: &mut dyn EventSink,
    progress: &mut dyn FnMut(f64),
) -> Result<Sequence, SimError> {
    config.validate()?;
    scene.validate(std::path::Path::new(&format!("<scene {}>", scene.name)))?;
    let world = World::new(scene);
    let rig = match config.right_baseline_m {
        b if b > 0.0 => Rig::evk4_like(config.width, config.height).with_right_camera(b),
        _ => Rig::evk4_like(config.width, config.height),
    };
    let rig = if config.standard_camera.enabled() { rig.with_standard_camera(config.standard_camera.baseline_m) } else { rig };
    let duration_us = (config.seconds * 1e6).round() as i64;
    let mut rng = Pcg64Mcg::seed_from_u64(config.seed);
    // The spline covers the last LiDAR sweep, which starts at the last GT time.
    let span_s = config.seconds + config.lidar.sweep_us as f64 * 1e-6;
    let trajectory = Trajectory::generate(scene.profile, &scene.region, &world, span_s, config.clearance_m, &mut rng);
    let world_from_lidar = |t_us: i64| trajectory.world_from_body(t_us as f64 * 1e-6);
    let ts_us = gt_times_us(duration_us);
    let preview_t = ts_us[ts_us.len() / 2].max(ts_us[ts_us.len().min(2) - 1]);

    // Events: render with adaptive sampling and feed ESIM.
    let renderer = Renderer::new(&rig.camera, RenderOptions { edge_supersample: config.edge_supersample, background: config.background });
    let render_at = |t_us: i64| renderer.render(&world, &rig.world_from_cam(&world_from_lidar(t_us)));
    let mut esim = Esim::new(config.esim.clone(), config.width, config.height, config.seed ^ 0xE5_1A);
    // The right camera (stereo runs): rendered at the left camera's sample times, its own
    // thresholds and noise.
    let render_right = |t_us: i64, left_from_right: &Isometry3<f64>| {
        let frame = renderer.render(&world, &(rig.world_from_cam(&world_from_lidar(t_us)) * left_from_right));
        log_frame(&frame.intensity, config.esim.log_eps)
    };
    let mut right = rig.left_from_right.map(|extrinsic| (extrinsic, Esim::new(config.esim.clone(), config.width, config.height, config.seed ^ 0xE5_1B)));
    let mut right_event_count: u64 = 0;
    let c_min = config.esim.contrast_on.min(config.esim.contrast_off);
    let (dt_min_us, dt_max_us) = (1e6 / config.sampling.max_rate_hz, 1e6 / config.sampling.min_rate_hz);
    let mut ts_event_index = Vec::with_capacity(ts_us.len());
    let mut pending_ts = ts_us.iter().copied().peekable();
    let mut event_count: u64 = 0;
    let mut frame_count: u64 = 0;
    let mut preview: Option<Preview> = None;
    let pixels = config.width * config.height;
    let (mut on_counts, mut off_counts) = (vec![0u16; pixels], vec![0u16; pixels]);

    let (mut prev_log, mut t_us, mut dt_us) = match resume {
        None => {
            let first = render_at(0);
            let log = log_frame(&first.intensity, config.esim.log_eps);
            esim.step(&log, 0);
            if let Some((extrinsic, esim_right)) = right.as_mut() {
                esim_right.step(&render_right(0, extrinsic), 0);
            }
            frame_count += 1;
            (log, 0i64, dt_min_us)
        }
        Some(state) => {
            state.check_fits(config).map_err(|why| SimError::Resume(format!("the state at {} µs: {why}", state.t_us)))?;
            let passed = state.ts_event_index.len();
            esim.restore(state.esim).map_err(SimError::Resume)?;
            if let (Some((_, esim_right)), Some(saved)) = (right.as_mut(), state.right_esim) {
                esim_right.restore(saved).map_err(SimError::Resume)?;
            }
            right_event_count = state.right_event_count;
            ts_event_index = state.ts_event_index;
            pending_ts.by_ref().take(passed).for_each(drop);
            (event_count, frame_count) = (state.event_count, state.frame_count);
            (on_counts, off_counts) = (state.on_counts, state.off_counts);
            // The loop lands on `preview_t` exactly (when it is after 0), so it has taken the
            // preview iff it got that far.
            if preview_t > 0 && state.t_us >= preview_t {
                preview = Some(Preview { t_us: preview_t, frame: render_at(preview_t), on_counts: Vec::new(), off_counts: Vec::new() });
            }
            (esim.last_log().to_vec(), state.t_us, state.dt_us)
        }
    };
    while t_us < duration_us {
        let mut t_next = (t_us + dt_us.round().max(1.0) as i64).min(duration_us);
        // Land exactly on the preview time so its frame is rendered there.
        if t_us < preview_t && t_next > preview_t {
            t_next = preview_t;
        }
        let frame = render_at(t_next);
        let log = log_frame(&frame.intensity, config.esim.log_eps);
        let change = change_quantile(&prev_log, &log, config.sampling.quantile);
        let events = esim.step(&log, t_next);
        frame_count += 1;
        // Ground-truth event indices: the first event with t ≥ ts.
        if let Some(last) = events.last() {
            while let Some(&ts) = pending_ts.peek() {
                if ts > last.t_us {
                    break;
                }
                ts_event_index.push(event_count + events.partition_point(|e| e.t_us < ts) as u64);
                pending_ts.next();
            }
        }
        for e in events.iter().filter(|e| e.t_us >= preview_t - 100_000 && e.t_us < preview_t) {
            let i = e.y as usize * config.width + e.x as usize;
            let counts = if e.on { &mut on_counts } else { &mut off_counts };
            counts[i] = counts[i].saturating_add(1);
        }
        event_count += events.len() as u64;
        sink.push(&events).map_err(SimError::Sink)?;
        if let Some((extrinsic, esim_right)) = right.as_mut() {
            let events = esim_right.step(&render_right(t_next, extrinsic), t_next);
            right_event_count += events.len() as u64;
            sink.push_right(&events).map_err(SimError::Sink)?;
        }
        if t_next == preview_t {
            preview = Some(Preview { t_us: preview_t, frame, on_counts: Vec::new(), off_counts: Vec::new() });
        }
        let rate = change / (t_next - t_us) as f64;
        dt_us = if rate > 0.0 { (config.sampling.lambda * c_min / rate).clamp(dt_min_us, dt_max_us) } else { dt_max_us };
        prev_log = log;
        t_us = t_next;
        if sink.checkpoint_due(t_us) {
            let state = EventLoopState {
                t_us,
                dt_us,
                event_count,
                frame_count,
                ts_event_index: ts_event_index.clone(),
                on_counts: on_counts.clone(),
                off_counts: off_counts.clone(),
                esim: esim.state(),
                right_esim: right.as_ref().map(|(_, e)| e.state()),
                right_event_count,
            };
            sink.checkpoint(&state).map_err(SimError::Sink)?;
        }
        progress(0.8 * t_us as f64 / duration_us as f64);
    }
    ts_event_index.extend(pending_ts.map(|_| event_count));
    if let Some(p) = preview.as_mut() {
        p.on_counts = on_counts;
        p.off_counts = off_counts;
    }

    // The standard camera: each frame exposed from renders at its own times (after the event
    // loop, so a resumed run renders them all again).
    if let Some(left_from_standard) = rig.left_from_standard {
        let camera = &config.standard_camera;
        for (k, t) in camera.frame_times_us(duration_us).into_iter().enumerate() {
            let renders: Vec<Vec<f32>> = camera
                .sample_times_us(t)
                .into_iter()
                .map(|ts| renderer.render(&world, &(rig.world_from_cam(&world_from_lidar(ts)) * left_from_standard)).intensity)
                .collect();
            sink.push_standard_frame(t, &camera.expose(&renders, config.seed, k)).map_err(SimError::Sink)?;
        }
    }

    // LiDAR: one sweep per GT time, each downsampled in its own LiDAR frame (the one at its start
    // time) and appended to the map in L0.
    let lidar0_from_world = world_from_lidar(ts_us[0]).inverse();
    let mut map = GlobalMap::new(&config.lidar);
    for (n, &ts) in ts_us.iter().enumerate() {
        let world_from_ln = world_from_lidar(ts);
        let points = lidar_sweep(&world, config, &world_from_lidar, ts, n);
        map.add_sweep(to_frame(points, &world_from_ln.inverse()), &(lidar0_from_world * world_from_ln));
        progress(0.8 + 0.2 * (n + 1) as f64 / ts_us.len() as f64);
    }

    // Poses: Ln_T_L0 = (W_T_Ln)⁻¹·W_T_L0 and Cn_T_C0 = Cn_T_L·Ln_T_L0·L_T_Cn (data-formats.md §1.3).
    let world_from_lidar0 = lidar0_from_world.inverse();
    let lidar_from_map: Vec<Isometry3<f64>> = ts_us.iter().map(|&t| world_from_lidar(t).inverse() * world_from_lidar0).collect();
    let cam_from_cam0 = lidar_from_map.iter().map(|ln_t_l0| rig.cam_from_lidar * ln_t_l0 * rig.cam_from_lidar.inverse()).collect();
    Ok(Sequence {
        rig,
        trajectory,
        ts_us,
        ts_event_index,
        lidar_from_map,
        cam_from_cam0,
        map: map.into_points(),
        event_count,
        right_event_count,
        frame_count,
        preview,
    })
}

/// Sweep `n` of a sequence, starting at `t_us`, in the world frame (its seed is the sequence's).
fn lidar_sweep(
    world: &World,
    config: &SimConfig,
    world_from_lidar: &(dyn Fn(i64) -> Isometry3<f64> + Sync),
    t_us: i64,
    n: usize,
) -> Vec<LidarPoint> {
    sweep(world, &config.lidar, world_from_lidar, t_us, config.seed ^ 0x0001_1DA5, n as u64)
}

/// The `quantile` of |b − a| over a strided subset of the pixels (every 7th: plenty for a
/// quantile, and cheap).
fn change_quantile(a: &[f32], b: &[f32], quantile: f64) -> f64 {
    let mut d: Vec<f32> = a.iter().zip(b).step_by(7).map(|(x, y)| (y - x).abs()).collect();
    if d.is_empty() {
        return 0.0;
    }
    let k = ((d.len() - 1) as f64 * quantile).round() as usize;
    let (_, v, _) = d.select_nth_unstable_by(k, f32::total_cmp);
    f64::from(*v)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lidar::VoxelMap;
    use crate::presets::preset;
    use lear_depth::{OcclusionParams, render_view};
    use nalgebra::Point3;

    struct Collect(Vec<SimEvent>);
    impl EventSink for Collect {
        fn push(&mut self, events: &[SimEvent]) -> Result<(), Box<dyn std::error::Error + Send + Sync>> {
            self.0.extend_from_slice(events);
            Ok(())
        }
    }

    pub(crate) fn tiny() -> SimConfig {
        SimConfig {
            seconds: 0.3,
            width: 160,
            height: 120,
            lidar: LidarConfig { columns: 128, beams: 16, ..LidarConfig::default() },
            ..SimConfig::default()
        }
    }

    #[test]
    fn tiny_sequence_is_consistent() {
        let scene = preset("indoor", 1).unwrap();
        let mut sink = Collect(Vec::new());
        let seq = simulate(&scene, &tiny(), &mut sink, &mut |_| {}).unwrap();
        let events = sink.0;
        assert_eq!(seq.event_count as usize, events.len());
        assert!(events.len() > 1000, "only {} events", events.len());
        assert!(events.windows(2).all(|w| w[0].t_us <= w[1].t_us), "events are not sorted by time");
        assert_eq!(seq.ts_us, vec![0, 100_000, 200_000, 300_000]);
        for (ts, &idx) in seq.ts_us.iter().zip(&seq.ts_event_index) {
            assert_eq!(idx as usize, events.partition_point(|e| e.t_us < *ts), "ts {ts}");
        }
        // Cn_T_C0 is the identity at n = 0 and matches the rig chain everywhere.
        assert!(seq.cam_from_cam0[0].translation.vector.norm() < 1e-12 && seq.cam_from_cam0[0].rotation.angle() < 1e-12);
        let world_from_cam = |t: i64| seq.rig.world_from_cam(&seq.trajectory.world_from_body(t as f64 * 1e-6));
        let direct = world_from_cam(200_000).inverse() * world_from_cam(0);
        let diff = direct.inverse() * seq.cam_from_cam0[2];
        assert!(diff.translation.vector.norm() < 1e-9 && diff.rotation.angle() < 1e-9);
        assert!(seq.map.len() > 200, "{} map points", seq.map.len());
        let preview = seq.preview.expect("a preview");
        assert_eq!(preview.t_us, 200_000);
        assert!(preview.on_counts.iter().chain(&preview.off_counts).any(|&c| c > 0));
    }

    #[test]
    fn map_is_the_concatenation_of_per_sweep_grids() {
        let scene = preset("indoor", 1).unwrap();
        let config = tiny();
        let seq = simulate(&scene, &config, &mut Collect(Vec::new()), &mut |_| {}).unwrap();
        // The same sweeps again, from the returned trajectory.
        let world = World::new(&scene);
        let world_from_lidar = |t_us: i64| seq.trajectory.world_from_body(t_us as f64 * 1e-6);
        let lidar0_from_world = world_from_lidar(0).inverse();
        let (mut per_sweep, mut one_grid) = (Vec::new(), VoxelMap::new(0.2));
        for (n, &ts) in seq.ts_us.iter().enumerate() {
            let points = lidar_sweep(&world, &config, &world_from_lidar, ts, n);
            one_grid.insert(points.iter().map(|p| LidarPoint { p: lidar0_from_world * p.p, ..*p }));
            // FasterLIO's scan filter works in the LiDAR frame of the scan.
            let lidar_from_world = world_from_lidar(ts).inverse();
            let mut grid = VoxelMap::new(0.2);
            grid.insert(points.iter().map(|p| LidarPoint { p: lidar_from_world * p.p, ..*p }));
            let l0_from_ln = lidar0_from_world * lidar_from_world.inverse();
            per_sweep.extend(grid.points().into_iter().map(|p| l0_from_ln * p.p));
        }
        assert_eq!(seq.map.len(), per_sweep.len());
        for (k, (got, want)) in seq.map.iter().zip(&per_sweep).enumerate() {
            assert!((got.p - want).norm() < 1e-9, "map point {k}: {} instead of {want}", got.p);
        }
        assert!(seq.map.len() > 2 * one_grid.len(), "{} map points, one 0.2 m grid has {}", seq.map.len(), one_grid.len());

        // A global filter on request: the concatenation's grid, fewer points.
        let filtered_config = SimConfig { lidar: LidarConfig { map_voxel_m: 0.1, ..config.lidar.clone() }, ..config.clone() };
        let filtered = simulate(&scene, &filtered_config, &mut Collect(Vec::new()), &mut |_| {}).unwrap();
        let mut grid = VoxelMap::new(0.1);
        grid.insert(seq.map.iter().copied());
        assert_eq!(filtered.map, grid.points());
        assert!(filtered.map.len() < seq.map.len());
        for bad in [-0.1, f64::NAN, f64::INFINITY] {
            let config = SimConfig { lidar: LidarConfig { map_voxel_m: bad, ..config.lidar.clone() }, ..config.clone() };
            match config.validate() {
                Err(SimError::Config { field, .. }) => assert_eq!(field, "lidar.map_voxel_m"),
                other => panic!("map_voxel_m = {bad}: {other:?}"),
            }
        }
    }

    /// The share of the sequence camera's pixels that `map` fills at GT index `n`, after the
    /// occlusion filter.
    fn fill(seq: &Sequence, map: &[LidarPoint], n: usize) -> f64 {
        let cam_from_map = seq.rig.cam_from_lidar * seq.lidar_from_map[n];
        let points: Vec<Point3<f32>> = map.iter().map(|p| p.p.cast::<f32>()).collect();
        let view = render_view(&seq.rig.camera, &cam_from_map, &points, Some(&OcclusionParams::default()));
        view.depth.data.iter().filter(|&&d| d > 0.0).count() as f64 / view.depth.data.len() as f64
    }

    #[test]
    fn indoor_map_fills_the_depth_input() {
        // 1 s of the indoor preset at 320×180; frames at 10 Hz (the map does not depend on them).
        let config = SimConfig {
            seconds: 1.0,
            width: 320,
            height: 180,
            sampling: SamplingConfig { min_rate_hz: 10.0, max_rate_hz: 10.0, ..SamplingConfig::default() },
            ..SimConfig::default()
        };
        let seq = simulate(&preset("indoor", 0).unwrap(), &config, &mut Collect(Vec::new()), &mut |_| {}).unwrap();
        let n = seq.ts_us.len() / 2;
        let dense = fill(&seq, &seq.map, n);
        // The old map: one 0.2 m grid over everything.
        let mut grid = VoxelMap::new(0.2);
        grid.insert(seq.map.iter().copied());
        let sparse = fill(&seq, &grid.points(), n);
        let (points, grid_points) = (seq.map.len(), grid.len());
        eprintln!("indoor 1 s, 320x180: {points} map points fill {:.2} %; one 0.2 m grid: {grid_points} fill {:.2} %", 100.0 * dense, 100.0 * sparse);
        // Measured: 29 797 points fill 5.41 %; one grid: 3887 points, 0.70 %.
        assert!(dense > 5.0 * sparse, "fill {dense} vs {sparse} with one grid");
        assert!(dense > 0.04, "fill {dense}");
    }
}

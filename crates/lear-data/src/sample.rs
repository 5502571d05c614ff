//! A *sample*: a [`Frame`] plus an initial pose, turned into what the networks eat
//! (lear-reference.md §4.5–§4.8, §6.6). This module is the one place that assembles lear-depth's
//! GT generation: training, evaluation and `lear localize` all call [`build_sample`], so train
//! and test inputs cannot drift apart.
//!
//! Everything is computed on the uncropped frame, then cut by one crop window: the
//! normalised event input, the depth input (z-buffer + occlusion of every point visible from
//! the initial pose, / max depth), and for training and evaluation the GT flow (§4.5), the GT
//! edge mask I_ED (§4.6) and the oracle depth (§4.7).

use lear_depth::{
    CropWindow, DepthImage, FlowImage, Mask, OcclusionParams, event_activity_mask, gt_edge_mask, gt_flow, oracle_masked_depth,
    render_view,
};
use lear_events::{NormaliseOptions, normalise};
use lear_geom::{Perturbation, PinholeCamera};
use nalgebra::Isometry3;
use serde::{Deserialize, Serialize};

use crate::error::{DataError, Result};
use crate::frame::Frame;

/// How samples are built. The defaults are the official M3ED settings.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SampleOptions {
    /// Crop width, px (M3ED: 512).
    pub crop_width: usize,
    /// Crop height, px (M3ED: 288).
    pub crop_height: usize,
    /// Depth normalisation, metres (`--max_depth`: 10 indoor, 100 outdoor).
    pub max_depth_m: f32,
    /// Occlusion-filter radius, px (`occlusion_kernel`).
    pub occlusion_radius: usize,
    /// Occlusion-filter threshold (`occlusion_threshold`).
    pub occlusion_threshold: f32,
    /// `--bin`: event pixels > 0 become 1 before the normalisation.
    pub binarise_events: bool,
    /// What the frame's image is: an event frame (the default) or a standard camera's RGB frame
    /// (the RGB peer, [`crate::rgb`]).
    pub image: ImageKind,
}

/// The image of a frame beside its local map.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ImageKind {
    /// LEAR's raw event frame, 2 channels; the input is normalised as §6.6.
    #[default]
    Events,
    /// A standard camera's frame, 3 channels (R, G, B) in [0, 1]; the input is normalised with
    /// ImageNet's mean and standard deviation (§7.3, `DatasetDSECRGB`).
    Rgb,
}

impl ImageKind {
    /// `events` or `rgb`, as in configs and flags.
    pub fn name(self) -> &'static str {
        match self {
            ImageKind::Events => "events",
            ImageKind::Rgb => "rgb",
        }
    }

    /// What one image is called in messages: `event frame` or `RGB frame`.
    pub fn frame_name(self) -> &'static str {
        match self {
            ImageKind::Events => "event frame",
            ImageKind::Rgb => "RGB frame",
        }
    }

    /// Channels of the image: 2 or 3.
    pub fn channels(self) -> usize {
        match self {
            ImageKind::Events => 2,
            ImageKind::Rgb => 3,
        }
    }
}

impl std::str::FromStr for ImageKind {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        match s {
            "events" => Ok(ImageKind::Events),
            "rgb" => Ok(ImageKind::Rgb),
            other => Err(format!("image `{other}`: expected `events` or `rgb`")),
        }
    }
}

impl Default for SampleOptions {
    fn default() -> Self {
        SampleOptions {
            crop_width: 512,
            crop_height: 288,
            max_depth_m: 10.0,
            occlusion_radius: 5,
            occlusion_threshold: 3.0,
            binarise_events: false,
            image: ImageKind::Events,
        }
    }
}

impl SampleOptions {
    fn occlusion(&self) -> OcclusionParams {
        OcclusionParams { radius: self.occlusion_radius, threshold: self.occlusion_threshold }
    }
}

/// What a sample needs besides its inputs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Targets {
    /// Inputs only (localisation: no GT needed).
    None,
    /// GT flow, GT edge mask and oracle depth (training and evaluation).
    Training,
}

/// The ground truth of a sample, cropped like its inputs.
#[derive(Clone, Debug, PartialEq)]
pub struct SampleGt {
    /// GT flow (Δu, Δv) from an initial-view pixel to its GT-view pixel; (0, 0) = invalid.
    pub flow: FlowImage,
    /// Pixels of the uncropped image holding a valid flow (points owning a pixel in both views).
    pub flow_owners: usize,
    /// I_ED, the GT edge mask at initial-view pixels.
    pub edge_mask: Mask,
    /// The oracle input: the depth input kept only on I_ED (§4.7), / max depth.
    pub oracle_depth: DepthImage,
}

/// One network input, cropped, with its provenance.
#[derive(Clone, Debug, PartialEq)]
pub struct Sample {
    /// The sequence.
    pub sequence: String,
    /// The frame's GT pose index.
    pub index: usize,
    /// The uncropped camera (intrinsics and size the GT was computed with).
    pub full_camera: PinholeCamera,
    /// The crop window.
    pub crop: CropWindow,
    /// The cropped camera: principal point shifted by the crop (§8.2).
    pub camera: PinholeCamera,
    /// The perturbation H_s: X_init = H_s⁻¹·X_gt (§5.1).
    pub perturbation: Perturbation,
    /// The GT pose of the frame (`Cn_T_C0`).
    pub cam_from_cam0: Isometry3<f64>,
    /// The event input, 2×h×w in [0, 1] (values k/255, §6.6), or with [`ImageKind::Rgb`] the
    /// RGB input, 3×h×w ImageNet-normalised.
    pub event_input: lear_events::Frame,
    /// The depth input, h×w: z-buffer + occlusion from the initial pose, / max depth (§4.5 step 6).
    pub depth_input: DepthImage,
    /// GT, when asked for.
    pub gt: Option<SampleGt>,
}

/// Builds the sample of `frame` seen from the initial pose given by `perturbation`, cut by
/// `crop` (made for the frame's size). Errors name the sequence and the frame.
pub fn build_sample(frame: &Frame, perturbation: &Perturbation, crop: CropWindow, opts: &SampleOptions, targets: Targets) -> Result<Sample> {
    let bad = |what: String| DataError::Sample { sequence: frame.sequence.clone(), frame: frame.index, what };
    let camera = frame.camera;
    let ev = &frame.event_frame;
    let channels = opts.image.channels();
    if ev.channels != channels || ev.width != camera.width || ev.height != camera.height {
        return Err(bad(format!(
            "{} is {}×{}×{}, the camera expects {channels}×{}×{}",
            opts.image.frame_name(),
            ev.channels,
            ev.height,
            ev.width,
            camera.height,
            camera.width
        )));
    }
    if !(opts.max_depth_m.is_finite() && opts.max_depth_m > 0.0) {
        return Err(bad(format!("max depth {} m", opts.max_depth_m)));
    }
    // NaN or ∞ enters here or nowhere: a prepared file edited by hand, a reader's bug. Past
    // this point it would surface as a NaN loss steps later, with no frame to blame.
    let nonfinite = ev.data.iter().filter(|v| !v.is_finite()).count();
    if nonfinite > 0 {
        return Err(bad(format!("the event frame has {nonfinite} values that are not finite (NaN or ∞)")));
    }
    let pose = [perturbation.tx, perturbation.ty, perturbation.tz, perturbation.rx, perturbation.ry, perturbation.rz];
    if !pose.iter().all(|v| v.is_finite()) {
        return Err(bad(format!("the initial pose's perturbation {pose:?} is not finite")));
    }
    if !frame.cam_from_cam0.to_homogeneous().iter().all(|v| v.is_finite()) {
        return Err(bad("the GT pose is not finite".into()));
    }
    if let Some(k) = frame.points.iter().position(|p| !p.coords.iter().all(|c| c.is_finite())) {
        return Err(bad(format!("local-map point {k} is not finite: {:?}", frame.points[k].coords.as_slice())));
    }
    let init_from_gt = perturbation.init_from_gt();
    let occlusion = opts.occlusion();
    let events = match opts.image {
        ImageKind::Events => normalise(ev, NormaliseOptions { binarise: opts.binarise_events, no_quantise: false }),
        ImageKind::Rgb => lear_events::Frame {
            channels: 3,
            height: ev.height,
            width: ev.width,
            data: crate::rgb::imagenet_normalise(&ev.data, ev.width * ev.height),
        },
    };
    let sparse_init = render_view(&camera, &init_from_gt, &frame.points, Some(&occlusion)).depth;
    let max_depth = opts.max_depth_m;
    let cut = |image: &DepthImage| crop.apply(image).map_err(|e| bad(e.to_string()));
    let depth_input = cut(&sparse_init.map(|&d| d / max_depth))?;
    let gt = match targets {
        Targets::None => None,
        Targets::Training => {
            let flow = gt_flow(&camera, &frame.points, &init_from_gt, &occlusion);
            let activity = match opts.image {
                ImageKind::Events => event_activity_mask(events.channel(0), events.channel(1), camera.width, camera.height)
                    .map_err(|e| bad(e.to_string()))?,
                ImageKind::Rgb => crate::rgb::intensity_edge_mask(&ev.data, camera.width, camera.height),
            };
            let edges = gt_edge_mask(&frame.points, &camera, &init_from_gt, &activity, &occlusion).map_err(|e| bad(e.to_string()))?;
            let oracle = oracle_masked_depth(&sparse_init, &edges.edge_mask, max_depth).map_err(|e| bad(e.to_string()))?;
            Some(SampleGt {
                flow: crop.apply(&flow.flow).map_err(|e| bad(e.to_string()))?,
                flow_owners: flow.owners,
                edge_mask: crop.apply(&edges.edge_mask).map_err(|e| bad(e.to_string()))?,
                oracle_depth: cut(&oracle)?,
            })
        }
    };
    Ok(Sample {
        sequence: frame.sequence.clone(),
        index: frame.index,
        full_camera: camera,
        crop,
        camera: crop.camera(&camera),
        perturbation: *perturbation,
        cam_from_cam0: frame.cam_from_cam0,
        event_input: crop_frame(&events, &crop).map_err(bad)?,
        depth_input,
        gt,
    })
}

/// Cuts `crop` out of every channel of a C×H×W frame.
pub fn crop_frame(frame: &lear_events::Frame, crop: &CropWindow) -> std::result::Result<lear_events::Frame, String> {
    if crop.row_off + crop.height > frame.height || crop.col_off + crop.width > frame.width {
        return Err(format!(
            "crop {}×{} at ({}, {}) does not fit the {}×{} event frame",
            crop.width, crop.height, crop.row_off, crop.col_off, frame.width, frame.height
        ));
    }
    let mut data = Vec::with_capacity(frame.channels * crop.width * crop.height);
    for c in 0..frame.channels {
        let plane = frame.channel(c);
        for row in crop.row_off..crop.row_off + crop.height {
            let start = row * frame.width + crop.col_off;
            data.extend_from_slice(&plane[start..start + crop.width]);
        }
    }
    Ok(lear_events::Frame { channels: frame.channels, height: crop.height, width: crop.width, data })
}

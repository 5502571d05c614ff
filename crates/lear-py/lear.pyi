"""lear: event-to-LiDAR localisation (LEAR, EVLoc) and its building blocks.

Units and frames, everywhere:
- events: a dict of numpy columns ``t`` (int64, microseconds), ``x``, ``y`` (uint16 pixels:
  column and row at the sensor's resolution), ``p`` (uint8, 0 = OFF, 1 = ON), as
  :func:`read_events` returns them, or a structured array with those fields; in time order;
- cameras: PoseLib's dict ``{"model": "PINHOLE", "width": W, "height": H,
  "params": [fx, fy, cx, cy]}`` (or ``"SIMPLE_PINHOLE"`` with ``[f, cx, cy]``), pixels;
- points: (N, 3) arrays in metres; poses: 4x4 matrices, ``cam_from_world`` maps world
  points into the camera frame (x right, y down, z forward).
"""

from os import PathLike
from typing import Any, Mapping, Optional, Sequence, Tuple, TypedDict, Union

import numpy as np
import numpy.typing as npt

__version__: str

Path = Union[str, PathLike]
Events = Union[Mapping[str, npt.ArrayLike], np.ndarray]
Camera = Mapping[str, Any]

class EventColumns(TypedDict):
    t: npt.NDArray[np.int64]
    x: npt.NDArray[np.uint16]
    y: npt.NDArray[np.uint16]
    p: npt.NDArray[np.uint8]

class LearError(Exception):
    """A file that cannot be read or written, a bad model, a frame that cannot be built;
    the message names the file, the field and the frame."""

def read_events(path: Path, camera: Optional[str] = None, start: int = 0, stop: Optional[int] = None) -> EventColumns:
    """Events of an M3ED ``<seq>_data.h5`` (``camera`` "left"/"right"), a DSEC ``events.h5``
    (absolute µs, ``t + t_offset``), an MVSEC ``*_data.hdf5`` (``davis/<camera>/events``),
    a ``t,x,y,p`` CSV or an (N, 4) npy file; rows ``start:stop`` of HDF5 files."""

def stc(events: Events, width: int, height: int, threshold_us: int = 10_000, cut_trail: bool = True) -> EventColumns:
    """The Metavision SDK's Spatio-Temporal Contrast filter: the kept events."""

def trail(events: Events, width: int, height: int, threshold_us: int = 10_000) -> EventColumns:
    """The Metavision SDK's Trail filter: the kept events."""

def stc_trail(events: Events, width: int, height: int, threshold_us: int = 10_000) -> EventColumns:
    """LEAR's chain: STC (cut-trail) then Trail at one threshold, in one pass."""

def half_res(events: Events) -> EventColumns:
    """Events binned to half resolution (x // 2, y // 2)."""

def time_surface(
    events: Events, width: int, height: int, deblurred: bool = True, t_start_us: Optional[int] = None
) -> npt.NDArray[np.float32]:
    """(2, H, W) float32, channel 0 = ON. ``deblurred``: LEAR's time surface (µs since the
    first event, 13x13 decay); else the last timestamp per pixel minus ``t_start_us``."""

def voxel_grid(
    events: Events, width: int, height: int, bins: int = 5, t_start_us: Optional[int] = None, t_end_us: Optional[int] = None
) -> npt.NDArray[np.float32]:
    """(bins, H, W) float32: ±1 per event, bilinear in time between the two nearest bins."""

def count_events(events: Events, width: int, height: int) -> npt.NDArray[np.float32]:
    """(2, H, W) float32 event counts, channel 0 = ON."""

def event_frame(
    events: Events, width: int, height: int, threshold_us: int = 10_000, half_resolution: bool = True
) -> npt.NDArray[np.float32]:
    """LEAR's raw event frame of one window: STC + Trail, half resolution, deblurred time
    surface; float32 (2, H, W), or (2, ceil(H/2), ceil(W/2)) at half resolution; not
    normalised."""

def depth_image(
    points: npt.ArrayLike,
    camera: Camera,
    cam_from_world: Optional[npt.ArrayLike] = None,
    occlusion: bool = True,
    radius: int = 5,
    threshold: float = 3.0,
) -> Tuple[npt.NDArray[np.float32], npt.NDArray[np.int32]]:
    """Z-buffered depth (H, W) metres (0 = none) and the owning point's index (−1 = none),
    occlusion-filtered unless ``occlusion=False``."""

class GtFlow(TypedDict):
    flow: npt.NDArray[np.float32]
    common_points: int
    owners: int

def gt_flow(
    points_gt: npt.ArrayLike, camera: Camera, init_from_gt: npt.ArrayLike, radius: int = 5, threshold: float = 3.0
) -> GtFlow:
    """LEAR's GT flow (H, W, 2) from the initial view to the true view, integer pixels."""

class CameraPose:
    """World to camera: x_cam = R · x_world + t (PoseLib's CameraPose)."""

    def __init__(self, q: Optional[Sequence[float]] = None, t: Optional[Sequence[float]] = None) -> None: ...
    @property
    def q(self) -> npt.NDArray[np.float64]:
        """Unit quaternion (w, x, y, z)."""
    @q.setter
    def q(self, value: Sequence[float]) -> None: ...
    @property
    def t(self) -> npt.NDArray[np.float64]:
        """Translation, metres."""
    @t.setter
    def t(self, value: Sequence[float]) -> None: ...
    @property
    def R(self) -> npt.NDArray[np.float64]:
        """3x3 rotation."""
    @property
    def Rt(self) -> npt.NDArray[np.float64]:
        """3x4 [R | t]."""
    def matrix(self) -> npt.NDArray[np.float64]:
        """4x4 camera from world."""
    def center(self) -> npt.NDArray[np.float64]:
        """Camera centre in the world frame, metres."""

def estimate_absolute_pose(
    points2D: npt.ArrayLike,
    points3D: npt.ArrayLike,
    camera: Camera,
    ransac_opt: Optional[Mapping[str, Any]] = None,
    bundle_opt: Optional[Mapping[str, Any]] = None,
) -> Tuple[CameraPose, dict]:
    """PoseLib 2.0.5's call: LO-MSAC (P3P) + robust LM; info has ``inliers``, ``num_inliers``,
    ``inlier_ratio``, ``iterations``, ``refinements``, ``model_score`` and ``bundle_iterations``."""

def simulate(
    out: Path,
    preset: str = "indoor",
    seconds: Optional[float] = None,
    seed: Optional[int] = None,
    width: Optional[int] = None,
    height: Optional[int] = None,
    noise: bool = False,
    scene: Optional[Path] = None,
    name: Optional[str] = None,
    config: Optional[Path] = None,
    checkpoint_every_s: float = 30.0,
    right_baseline_m: Optional[float] = None,
    standard_camera_hz: Optional[float] = None,
    low_light: bool = False,
) -> dict:
    """A synthetic sequence in the M3ED layout (``lear simulate``; ``standard_camera_hz`` adds a
    frame camera, M3ED's ``/ovc/rgb``, ``low_light`` dims the rig: both cameras); the paths and counts, and
    ``resumed_at_s`` (the simulated time it went on from, or None) and ``discarded_checkpoint``
    (why a checkpoint found was not used, or None). A run stopped by Ctrl-C goes on from its
    checkpoint when called again with the same arguments."""

class Localizer:
    """A trained LEAR or EVLoc network: ``model`` is "default", a model folder or file, or a
    training checkpoint; ``backend`` "flex" (or "tch", "tch-cuda" in a LibTorch build; None: the
    build's default)."""

    def __init__(self, model: str = "default", backend: Optional[str] = None) -> None: ...
    @property
    def arch(self) -> str: ...
    @property
    def card(self) -> dict: ...
    def refine(
        self,
        events: Events,
        local_map: npt.ArrayLike,
        camera: Camera,
        init_pose: npt.ArrayLike,
        t_us: int = 0,
        iters: Optional[int] = None,
        flow2pose: str = "official",
        passes: int = 1,
        size: Optional[Tuple[int, int]] = None,
    ) -> dict:
        """One frame: the window's raw events on the sensor ``camera``, the world-frame map,
        the initial 4x4 ``cam_from_world``; ``cam_from_world`` refined (None on failure),
        ``failure``, ``matches``, ``inliers``, ``correction_cm``, ``correction_deg``, times."""

def localize(
    sequence: Path,
    out: Path,
    model: str = "default",
    init_poses: Optional[Path] = None,
    init_pose: Optional[Sequence[float]] = None,
    track: bool = False,
    seed: int = 0,
    max_r_deg: float = 5.0,
    max_t: float = 0.5,
    iters: Optional[int] = None,
    flow2pose: str = "official",
    passes: int = 1,
    camera: Optional[str] = None,
    name: Optional[str] = None,
    backend: Optional[str] = None,
    size: Optional[Tuple[int, int]] = None,
    epe: bool = False,
    gt_flow: bool = False,
    probe_every: int = 1,
    probe_deg: float = 2.0,
    probe_m: float = 0.2,
    max_contraction: float = 0.5,
    figure_frames: Sequence[int] = (),
) -> dict:
    """``lear localize`` on a sequence folder (the flags of the same names; ``camera`` is
    ``"left"``, ``"right"`` or ``"rgb"``, by default the model's input); writes its files into
    ``out`` and returns ``summary.json`` as a dict."""

"""`lear.simulate` with a standard camera writes M3ED's OVC RGB camera as `lear simulate` does."""

import h5py
import numpy as np
import pytest

import lear


def test_standard_camera_frames_in_the_m3ed_layout(tmp_path):
    info = lear.simulate(tmp_path, preset="indoor", seconds=0.2, width=64, height=48, seed=4,
                         standard_camera_hz=25.0, low_light=True)
    with h5py.File(info["data"], "r") as f:
        frames = f["/ovc/rgb/data"]
        assert frames.shape == (6, 48, 64, 3) and frames.dtype == np.uint8
        assert list(f["/ovc/ts"][:]) == [0, 40_000, 80_000, 120_000, 160_000, 200_000]
        first = frames[0]
        assert (first[..., 0] == first[..., 1]).all() and first.std() > 0
        assert f["/ovc/rgb/calib/T_to_prophesee_left"].shape == (4, 4)


def test_low_light_darkens_the_event_camera_too(tmp_path):
    def events(name, **kw):
        info = lear.simulate(tmp_path / name, preset="indoor", seconds=0.2, width=64, height=48, seed=4, **kw)
        with h5py.File(info["data"], "r") as f:
            return f["/prophesee/left/t"].shape[0]
    # 5 Hz background noise on 3072 pixels over 0.2 s alone adds about 3000 events.
    assert events("night", low_light=True) > events("day") + 1500

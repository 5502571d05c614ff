"""Event readers, filters and representations against direct numpy transcriptions of their
definitions (lear-reference.md §6, data-formats.md §4) and against the `lear` binary."""

import numpy as np
import pytest

import lear
from conftest import make_events, run


def stc_reference(ev, width, height, threshold, cut_trail):
    """data-formats.md §4.1, one event at a time."""
    very_old = -(1 << 62)
    last_t = np.full(width * height, very_old, dtype=np.int64)
    last_p = np.zeros(width * height, dtype=np.int64)
    armed = np.full(width * height, not cut_trail)
    keep = np.zeros(len(ev["t"]), dtype=bool)
    for i, (t, x, y, p) in enumerate(zip(ev["t"], ev["x"], ev["y"], ev["p"])):
        k = int(y) * width + int(x)
        t, p = int(t), int(p)
        if p == last_p[k]:
            if armed[k] and t - last_t[k] <= threshold:
                keep[i] = True
                if cut_trail:
                    armed[k] = False
        else:
            armed[k] = True
            last_p[k] = p
        last_t[k] = t
    return keep


def trail_reference(ev, width, height, threshold):
    """data-formats.md §4.2, one event at a time."""
    very_old = -(1 << 62)
    last_t = np.full(width * height, very_old, dtype=np.int64)
    last_p = np.zeros(width * height, dtype=np.int64)
    keep = np.zeros(len(ev["t"]), dtype=bool)
    for i, (t, x, y, p) in enumerate(zip(ev["t"], ev["x"], ev["y"], ev["p"])):
        k = int(y) * width + int(x)
        t, p = int(t), int(p)
        if p != last_p[k] or t - last_t[k] >= threshold:
            keep[i] = True
            last_p[k] = p
        last_t[k] = t
    return keep


def select(ev, keep):
    return {k: v[keep] for k, v in ev.items()}


def assert_events_equal(a, b):
    for key in "txyp":
        np.testing.assert_array_equal(a[key], b[key], err_msg=key)


def test_stc_golden_cases():
    # data-formats.md §4.1's golden tests: one pixel, threshold 1000 µs.
    t = np.array([0, 100, 200, 300, 400, 5000, 5100], dtype=np.int64)
    p = np.array([1, 1, 1, 0, 0, 0, 0], dtype=np.uint8)
    ev = {"t": t, "x": np.zeros(7, np.uint16), "y": np.zeros(7, np.uint16), "p": p}
    cut = lear.stc(ev, 4, 4, threshold_us=1000, cut_trail=True)
    assert cut["t"].tolist() == [100, 400]
    keep = lear.stc(ev, 4, 4, threshold_us=1000, cut_trail=False)
    assert keep["t"].tolist() == [100, 200, 400, 5100]


@pytest.mark.parametrize("cut_trail", [True, False])
def test_stc_equals_the_numpy_transcription(events_small, cut_trail):
    got = lear.stc(events_small, 64, 48, threshold_us=5000, cut_trail=cut_trail)
    want = select(events_small, stc_reference(events_small, 64, 48, 5000, cut_trail))
    assert len(want["t"]) > 50
    assert_events_equal(got, want)


def test_trail_equals_the_numpy_transcription(events_small):
    got = lear.trail(events_small, 64, 48, threshold_us=5000)
    want = select(events_small, trail_reference(events_small, 64, 48, 5000))
    assert 50 < len(want["t"]) < len(events_small["t"])
    assert_events_equal(got, want)


def test_the_chain_is_stc_then_trail(events_small):
    chained = lear.stc_trail(events_small, 64, 48, threshold_us=5000)
    staged = lear.trail(lear.stc(events_small, 64, 48, threshold_us=5000), 64, 48, threshold_us=5000)
    assert_events_equal(chained, staged)


def test_outputs_have_the_documented_dtypes(events_small):
    out = lear.stc(events_small, 64, 48)
    assert [out[k].dtype for k in "txyp"] == [np.int64, np.uint16, np.uint16, np.uint8]


def test_other_integer_dtypes_and_structured_arrays_are_accepted(events_small):
    wide = {k: v.astype(np.int64) for k, v in events_small.items()}
    assert_events_equal(lear.stc(wide, 64, 48), lear.stc(events_small, 64, 48))
    rec = np.zeros(len(events_small["t"]), dtype=[("t", "<i8"), ("x", "<u2"), ("y", "<u2"), ("p", "u1")])
    for k in "txyp":
        rec[k] = events_small[k]
    assert_events_equal(lear.stc(rec, 64, 48), lear.stc(events_small, 64, 48))


def test_bad_events_raise_value_errors(events_small):
    with pytest.raises(ValueError, match="no column"):
        lear.stc({"t": events_small["t"]}, 64, 48)
    with pytest.raises(ValueError, match="integer"):
        lear.stc({**events_small, "t": events_small["t"] / 1e6}, 64, 48)
    with pytest.raises(ValueError, match="different lengths"):
        lear.stc({**events_small, "x": events_small["x"][:-1]}, 64, 48)
    with pytest.raises(ValueError, match="outside"):
        lear.stc({**events_small, "x": events_small["x"].astype(np.int64) - 1}, 64, 48)
    unsorted = {**events_small, "t": events_small["t"][::-1].copy()}
    with pytest.raises(ValueError, match="goes backwards"):
        lear.stc(unsorted, 64, 48)


def test_sizes_polarities_and_times_are_checked(events_small):
    with pytest.raises(ValueError, match="image size"):
        lear.stc(events_small, 100_000, 100_000)
    with pytest.raises(ValueError, match="image size"):
        lear.time_surface(events_small, 2**32 + 1, 48)
    with pytest.raises(ValueError, match="bins"):
        lear.voxel_grid(events_small, 64, 48, bins=0)
    with pytest.raises(ValueError, match="polarities are 0"):
        lear.stc({**events_small, "p": events_small["p"] * 3}, 64, 48)
    with pytest.raises(ValueError, match="outside"):
        lear.stc({**events_small, "t": events_small["t"].astype(np.uint64) + np.uint64(2**63)}, 64, 48)
    with pytest.raises(ValueError, match="2⁵⁹"):
        lear.voxel_grid({**events_small, "t": events_small["t"] + 2**60}, 64, 48)


def test_half_res(events_small):
    half = lear.half_res(events_small)
    np.testing.assert_array_equal(half["x"], events_small["x"] // 2)
    np.testing.assert_array_equal(half["y"], events_small["y"] // 2)
    np.testing.assert_array_equal(half["t"], events_small["t"])


def test_count_events(events_small):
    got = lear.count_events(events_small, 64, 48)
    want = np.zeros((2, 48, 64), np.float32)
    channel = np.where(events_small["p"] > 0, 0, 1)
    np.add.at(want, (channel, events_small["y"], events_small["x"]), 1)
    np.testing.assert_array_equal(got, want)


def test_voxel_grid(events_small):
    bins = 5
    got = lear.voxel_grid(events_small, 64, 48, bins=bins)
    t = events_small["t"]
    tau = ((bins - 1) * (t - t[0]).astype(np.float64) / float(t[-1] - t[0])).astype(np.float32)
    lo = np.floor(tau).astype(np.int64)
    frac = tau - lo
    sign = np.where(events_small["p"] > 0, 1.0, -1.0).astype(np.float32)
    want = np.zeros((bins, 48, 64), np.float64)
    x, y = events_small["x"], events_small["y"]
    inside = lo < bins
    np.add.at(want, (lo[inside], y[inside], x[inside]), (sign * (1 - frac))[inside])
    upper = lo + 1 < bins
    np.add.at(want, (lo[upper] + 1, y[upper], x[upper]), (sign * frac)[upper])
    np.testing.assert_allclose(got, want, atol=1e-4)
    assert got.shape == (bins, 48, 64) and got.dtype == np.float32


def test_plain_time_surface(events_small):
    got = lear.time_surface(events_small, 64, 48, deblurred=False, t_start_us=1000)
    want = np.zeros((2, 48, 64), np.float32)
    channel = np.where(events_small["p"] > 0, 0, 1)
    # The last event per pixel and polarity wins (time order).
    want[channel, events_small["y"], events_small["x"]] = (events_small["t"]).astype(np.float32)
    want = np.where(want.astype(np.float64) - 1000 > 0, (want.astype(np.float64) - 1000).astype(np.float32), 0)
    np.testing.assert_array_equal(got, want)  # µs below 2²⁴ are exact in float32


def deblurred_reference(ev, width, height):
    """lear-reference.md §6.4: the official numpy loop (f32 image, f64 arithmetic)."""
    img = np.zeros((2, height, width), np.float32)
    for t, x, y, p in zip(ev["t"], ev["x"], ev["y"], ev["p"]):
        c = 0 if p > 0 else 1
        r0, r1 = max(int(y) - 6, 0), min(int(y) + 7, height)
        c0, c1 = max(int(x) - 6, 0), min(int(x) + 7, width)
        patch = img[c, r0:r1, c0:c1].astype(np.float64)
        positive = patch > 0
        new = np.where(positive, patch - (float(t) - patch) / 15.0, patch).astype(np.float32)
        new[new < 0] = 0
        img[c, r0:r1, c0:c1] = new
        img[c, int(y), int(x)] = np.float32(t)
    t0 = float(ev["t"][0])
    positive = img > 0
    shifted = (img.astype(np.float64) - t0).astype(np.float32)
    img = np.where(positive, np.maximum(shifted, 0), img).astype(np.float32)
    return img


def test_deblurred_time_surface_is_the_official_loop():
    ev = make_events(600, 40, 30, seed=3, span_us=50_000)
    got = lear.time_surface(ev, 40, 30)
    np.testing.assert_array_equal(got, deblurred_reference(ev, 40, 30))


def test_event_frame_is_filter_half_res_then_deblurred():
    ev = make_events(4000, 64, 48, seed=4)
    frame = lear.event_frame(ev, 64, 48, threshold_us=10_000)
    kept = lear.half_res(lear.stc_trail(ev, 64, 48, threshold_us=10_000))
    np.testing.assert_array_equal(frame, lear.time_surface(kept, 32, 24))
    assert frame.shape == (2, 24, 32)


def test_read_csv_and_npy(tmp_path, events_small):
    csv = tmp_path / "ev.csv"
    rows = np.stack([events_small[k].astype(np.int64) for k in "txyp"], axis=1)
    np.savetxt(csv, rows, fmt="%d", delimiter=",", header="t,x,y,p", comments="")
    assert_events_equal(lear.read_events(csv), events_small)
    npy = tmp_path / "ev.npy"
    np.save(npy, rows)
    assert_events_equal(lear.read_events(npy), events_small)


def test_read_m3ed_dsec_and_mvsec_hdf5(tmp_path, events_small):
    h5py = pytest.importorskip("h5py")
    m3ed = tmp_path / "seq_data.h5"
    with h5py.File(m3ed, "w") as f:
        for k, dtype in zip("xytp", ["u2", "u2", "i8", "i1"]):
            f.create_dataset(f"prophesee/left/{k}", data=events_small[k].astype(dtype))
    assert_events_equal(lear.read_events(m3ed, camera="left"), events_small)
    part = lear.read_events(m3ed, start=10, stop=20)
    np.testing.assert_array_equal(part["t"], events_small["t"][10:20])

    dsec = tmp_path / "events.h5"
    with h5py.File(dsec, "w") as f:
        for k, dtype in zip("xytp", ["u2", "u2", "u4", "u1"]):
            f.create_dataset(f"events/{k}", data=events_small[k].astype(dtype))
        f.create_dataset("t_offset", data=np.int64(5_000_000))
    got = lear.read_events(dsec)
    np.testing.assert_array_equal(got["t"], events_small["t"] + 5_000_000)

    mvsec = tmp_path / "indoor_flying1_data.hdf5"
    rows = np.stack([events_small["x"], events_small["y"], 1.5e9 + events_small["t"] / 1e6, np.where(events_small["p"] > 0, 1.0, -1.0)], axis=1)
    with h5py.File(mvsec, "w") as f:
        f.create_dataset("davis/left/events", data=rows)
    got = lear.read_events(mvsec)
    for k in "xyp":
        np.testing.assert_array_equal(got[k], events_small[k], err_msg=k)
    # ROS seconds to absolute µs (float64 rounding of 1.5e9 s: within 1 µs).
    np.testing.assert_allclose(got["t"], 1_500_000_000_000_000 + events_small["t"], atol=1, rtol=0)
    part = lear.read_events(mvsec, start=5, stop=9)
    np.testing.assert_array_equal(part["x"], events_small["x"][5:9])


def test_read_errors_name_the_file(tmp_path):
    bad = tmp_path / "broken_data.h5"
    bad.write_bytes(b"not an hdf5 file")
    with pytest.raises(lear.LearError, match="broken_data.h5"):
        lear.read_events(bad)


def test_filter_and_frame_equal_the_lear_binary(tmp_path, lear_bin):
    ev = make_events(20000, 1280, 720, seed=5, hot=64)
    rows = np.stack([ev[k].astype(np.int64) for k in "txyp"], axis=1)
    src = tmp_path / "ev.csv"
    np.savetxt(src, rows, fmt="%d", delimiter=",", header="t,x,y,p", comments="")
    out = tmp_path / "kept.csv"
    run([lear_bin, "events", "filter", src, out])
    assert_events_equal(lear.stc_trail(ev, 1280, 720), lear.read_events(out))

    frame = tmp_path / "frame.npy"
    at = int(ev["t"][-1]) + 1
    run([lear_bin, "events", "frame", src, "--at", at, "--window-us", at + 1, "--exact-window", "--half-res", "--out", frame])
    # The command writes the official event_frame_*.npy layout, H x W x 2.
    np.testing.assert_array_equal(lear.event_frame(ev, 1280, 720), np.load(frame).transpose(2, 0, 1))

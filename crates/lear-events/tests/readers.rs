//! Readers on files written here in the exact M3ED and DSEC layouts (data-formats.md §1.2,
//! §2.2): dataset names, dtypes (u2/u2/i8/i1 vs u2/u2/u4/u1), chunking, LZF and Blosc filters;
//! windows via the ms indices; streaming; round trips of the writer; bad input.

use lear_events::h5_layout::{H5EventReader, H5EventWriter, Layout};
use lear_events::{Events, window};
use lear_h5::{Compression, DatasetOptions, H5File};

/// A deterministic stream of `n` events on a `w × h` sensor, t from `t0`.
fn stream(n: usize, w: u16, h: u16, t0: i64) -> Events {
    let mut e = Events::with_capacity(n);
    for i in 0..n {
        let t = t0 + (i as i64) * 13 / 4;
        e.push(
            t,
            (i * 37 % w as usize) as u16,
            (i * 11 % h as usize) as u16,
            ((i / 3) % 2) as u8,
        );
    }
    e
}

fn ms_index(t: &[i64], entries: usize) -> Vec<u64> {
    (0..entries as i64)
        .map(|k| t.partition_point(|&v| v < k * 1000) as u64)
        .collect()
}

/// Writes an M3ED-layout file with lear-h5 directly: left camera, LZF chunks of 40 000.
fn write_m3ed(path: &std::path::Path, ev: &Events) {
    let f = H5File::create(path).unwrap();
    let o = DatasetOptions::m3ed_events();
    f.write_1d("/prophesee/left/x", &ev.x, &o).unwrap();
    f.write_1d("/prophesee/left/y", &ev.y, &o).unwrap();
    f.write_1d("/prophesee/left/t", &ev.t, &o).unwrap();
    f.write_1d(
        "/prophesee/left/p",
        &ev.p.iter().map(|&p| p as i8).collect::<Vec<_>>(),
        &o,
    )
    .unwrap();
    let last = *ev.t.last().unwrap();
    f.write_1d(
        "/prophesee/left/ms_map_idx",
        &ms_index(&ev.t, (last / 1000) as usize),
        &DatasetOptions::default(),
    )
    .unwrap();
    f.write_1d(
        "/prophesee/left/calib/resolution",
        &[1280i64, 720],
        &DatasetOptions::default(),
    )
    .unwrap();
    f.write_string("/prophesee/left/calib/camera_model", "pinhole")
        .unwrap();
}

#[test]
fn m3ed_layout_reads_whole_windowed_and_streamed() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("seq_data.h5");
    let ev = stream(100_003, 1280, 720, 0);
    write_m3ed(&path, &ev);
    let f = H5File::open(&path).unwrap();
    assert_eq!(
        f.compression("/prophesee/left/t").unwrap(),
        vec![Compression::Lzf]
    );
    assert_eq!(
        f.chunk_shape("/prophesee/left/x").unwrap(),
        Some(vec![40_000])
    );
    assert_eq!(f.dtype("/prophesee/left/p").unwrap().to_string(), "i1");
    drop(f);

    let r = H5EventReader::open(&path, None).unwrap();
    assert_eq!(
        r.layout(),
        &Layout::M3ed {
            camera: "left".into()
        }
    );
    assert_eq!(
        (r.len(), r.size(), r.t_offset_us()),
        (ev.len(), (1280, 720), 0)
    );
    assert_eq!(r.read(0..r.len()).unwrap(), ev);
    for (t0, t1) in [
        (0, 1000),
        (12_345, 99_999),
        (200_000, 400_000),
        (324_000, 999_999),
        (5, 5),
    ] {
        let got = r.window(t0, t1).unwrap();
        assert_eq!(got, window::by_time(&ev.t, t0, t1), "[{t0}, {t1})");
    }
    let official = r.window_official(200_000, 100_000, true).unwrap();
    assert_eq!(official, window::official(&ev.t, 200_000, 100_000, true));
    for (t_cur, quirk) in [(200_000, true), (200_000, false), (150, true), (10_000_000, true)] {
        let (range, events) = r.read_window_official(t_cur, 100_000, quirk).unwrap();
        assert_eq!(range, r.window_official(t_cur, 100_000, quirk).unwrap(), "{t_cur}");
        assert_eq!(events, ev.slice(range.clone()).to_owned(), "{t_cur}");
    }
    let mut streamed = Events::default();
    for chunk in r.chunks(7..r.len(), 40_000) {
        streamed.extend_from(chunk.unwrap().as_ref());
    }
    assert_eq!(streamed, ev.slice(7..ev.len()).to_owned());
}

#[test]
fn dsec_layout_with_t_offset_and_blosc() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("events.h5");
    let ev = stream(30_001, 640, 480, 0);
    let t_offset = 1_234_567_890_123i64;
    {
        let f = H5File::create(&path).unwrap();
        let o = DatasetOptions::dsec_events();
        f.write_1d("/events/x", &ev.x, &o).unwrap();
        f.write_1d("/events/y", &ev.y, &o).unwrap();
        f.write_1d(
            "/events/t",
            &ev.t.iter().map(|&t| t as u32).collect::<Vec<_>>(),
            &o,
        )
        .unwrap();
        f.write_1d("/events/p", &ev.p, &o).unwrap();
        let last = *ev.t.last().unwrap();
        f.write_1d(
            "/ms_to_idx",
            &ms_index(&ev.t, (last / 1000) as usize + 1),
            &DatasetOptions::default(),
        )
        .unwrap();
        f.write_scalar("/t_offset", &t_offset).unwrap();
    }
    let f = H5File::open(&path).unwrap();
    assert_eq!(f.compression("/events/p").unwrap(), vec![Compression::DSEC]);
    assert_eq!(f.dtype("/events/t").unwrap().to_string(), "u4");
    drop(f);
    let r = H5EventReader::open(&path, None).unwrap();
    assert_eq!(
        (r.layout(), r.size(), r.t_offset_us()),
        (&Layout::Dsec, (640, 480), t_offset)
    );
    let got = r.read(0..r.len()).unwrap();
    assert_eq!(
        got.t,
        ev.t.iter().map(|&t| t + t_offset).collect::<Vec<_>>()
    );
    assert_eq!((&got.x, &got.y, &got.p), (&ev.x, &ev.y, &ev.p));
    let range = r.window(t_offset + 50_000, t_offset + 60_000).unwrap();
    assert_eq!(range, window::by_time(&ev.t, 50_000, 60_000));
}

#[test]
fn writers_round_trip_both_layouts_and_write_the_ms_index() {
    let dir = tempfile::tempdir().unwrap();
    let ev = stream(90_000, 640, 480, 5003);
    for dsec in [false, true] {
        let path = dir.path().join(if dsec { "d.h5" } else { "m.h5" });
        let mut w = if dsec {
            H5EventWriter::create_dsec(&path, 1000).unwrap()
        } else {
            H5EventWriter::create_m3ed(&path, "right", 640, 480).unwrap()
        };
        w.append(ev.slice(0..12_345)).unwrap();
        w.append(ev.slice(12_345..ev.len())).unwrap();
        w.finish().unwrap();
        let r = H5EventReader::open(&path, if dsec { None } else { Some("right") }).unwrap();
        assert_eq!(r.read(0..r.len()).unwrap(), ev);
        let f = H5File::open(&path).unwrap();
        let (ms_name, entries) = if dsec {
            ("/ms_to_idx", (ev.t[ev.len() - 1] - 1000) / 1000 + 1)
        } else {
            ("/prophesee/right/ms_map_idx", ev.t[ev.len() - 1] / 1000)
        };
        let ms = f.read_1d::<u64>(ms_name).unwrap();
        let file_t: Vec<i64> =
            ev.t.iter()
                .map(|&t| if dsec { t - 1000 } else { t })
                .collect();
        assert_eq!(ms, ms_index(&file_t, entries as usize));
        if !dsec {
            assert_eq!(
                f.compression("/prophesee/right/t").unwrap(),
                vec![Compression::Lzf]
            );
            assert_eq!(
                f.read_1d::<i64>("/prophesee/right/calib/resolution")
                    .unwrap(),
                vec![640, 480]
            );
        }
    }
}

#[test]
fn bad_files_give_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    // No event datasets at all.
    let empty = dir.path().join("empty.h5");
    H5File::create(&empty)
        .unwrap()
        .write_1d("/other", &[1i64], &DatasetOptions::default())
        .unwrap();
    let e = H5EventReader::open(&empty, None).err().unwrap().to_string();
    assert!(
        e.contains("empty.h5") && e.contains("/prophesee/left/{x,y,t,p}") && e.contains("/events/"),
        "{e}"
    );
    // A missing column.
    let partial = dir.path().join("partial.h5");
    {
        let f = H5File::create(&partial).unwrap();
        f.write_1d("/events/t", &[1u32, 2], &DatasetOptions::default())
            .unwrap();
        f.write_1d("/events/x", &[1u16, 2], &DatasetOptions::default())
            .unwrap();
        f.write_1d("/events/y", &[1u16, 2], &DatasetOptions::default())
            .unwrap();
    }
    let e = H5EventReader::open(&partial, None).err().unwrap();
    let chain = format!(
        "{e}: {}",
        std::error::Error::source(&e)
            .map(|s| s.to_string())
            .unwrap_or_default()
    );
    assert!(
        chain.contains("partial.h5") && chain.contains("/events/p"),
        "{chain}"
    );
    // Columns of different lengths; float timestamps.
    let ragged = dir.path().join("ragged.h5");
    {
        let f = H5File::create(&ragged).unwrap();
        f.write_1d("/events/t", &[1u32, 2], &DatasetOptions::default())
            .unwrap();
        f.write_1d("/events/x", &[1u16], &DatasetOptions::default())
            .unwrap();
        f.write_1d("/events/y", &[1u16, 2], &DatasetOptions::default())
            .unwrap();
        f.write_1d("/events/p", &[1u8, 0], &DatasetOptions::default())
            .unwrap();
    }
    let e = H5EventReader::open(&ragged, None)
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("/events/x") && e.contains("1 values"), "{e}");
    // Out-of-range pixels, polarity 2, unsorted timestamps.
    for (case, t, x, p, want) in [
        (
            "x",
            vec![1u32, 2],
            vec![1u16, 640],
            vec![0u8, 1],
            "event 1 has x = 640, outside the sensor's 640 px",
        ),
        ("p", vec![1, 2], vec![1, 2], vec![0, 2], "field `p` is 2"),
        (
            "t",
            vec![5, 2],
            vec![1, 2],
            vec![0, 1],
            "goes backwards (5 µs then 2 µs)",
        ),
    ] {
        let path = dir.path().join(format!("bad_{case}.h5"));
        let f = H5File::create(&path).unwrap();
        f.write_1d("/events/t", &t, &DatasetOptions::default())
            .unwrap();
        f.write_1d("/events/x", &x, &DatasetOptions::default())
            .unwrap();
        f.write_1d("/events/y", &[0u16, 0], &DatasetOptions::default())
            .unwrap();
        f.write_1d("/events/p", &p, &DatasetOptions::default())
            .unwrap();
        drop(f);
        let r = H5EventReader::open(&path, None).unwrap();
        let e = r.read(0..2).unwrap_err().to_string();
        assert!(
            e.contains(&format!("bad_{case}.h5")) && e.contains(want),
            "{case}: {e}"
        );
        let streamed: Vec<_> = r.chunks(0..2, 1).collect();
        assert!(
            streamed.iter().any(|c| c.is_err()),
            "{case}: streaming must fail too"
        );
    }
    // Polarities in other integer types: M3ED's i1 holding −1, an i64 column holding 300.
    let path = dir.path().join("bad_p_i1.h5");
    let wide = dir.path().join("bad_p_i8.h5");
    for (path, p) in [(&path, None), (&wide, Some([300i64, 1]))] {
        let f = H5File::create(path).unwrap();
        f.write_1d("/events/t", &[1u32, 2], &DatasetOptions::default()).unwrap();
        f.write_1d("/events/x", &[1u16, 2], &DatasetOptions::default()).unwrap();
        f.write_1d("/events/y", &[0u16, 0], &DatasetOptions::default()).unwrap();
        match p {
            None => f.write_1d("/events/p", &[1i8, -1], &DatasetOptions::default()).unwrap(),
            Some(p) => f.write_1d("/events/p", &p, &DatasetOptions::default()).unwrap(),
        }
    }
    let e = H5EventReader::open(&path, None).unwrap().read(0..2).unwrap_err().to_string();
    assert!(e.contains("event 1") && e.contains("field `p` is -1"), "{e}");
    let e = H5EventReader::open(&wide, None).unwrap().read(0..2).unwrap_err().to_string();
    assert!(e.contains("event 0") && e.contains("field `p` is 300"), "{e}");
    // A writer refuses time going backwards across appends.
    let path = dir.path().join("w.h5");
    let mut w = H5EventWriter::create_m3ed(&path, "left", 1280, 720).unwrap();
    w.append(stream(10, 1280, 720, 1000).as_ref()).unwrap();
    let e = w
        .append(stream(10, 1280, 720, 0).as_ref())
        .unwrap_err()
        .to_string();
    assert!(e.contains("w.h5") && e.contains("goes backwards"), "{e}");
}

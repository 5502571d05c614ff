//! Round trips through the M3ED and DSEC layouts (data-formats.md §1.2, §2.2): appended LZF
//! chunks, Blosc+zstd, n-D calibration arrays, strings, attributes, determinism and errors.

use lear_h5::{Compression, DatasetOptions, H5File};

fn ramp_t(n: usize) -> Vec<i64> {
    (0..n as i64).map(|i| i * 7 + (i % 5)).collect()
}

#[test]
fn m3ed_events_appended_in_uneven_chunks_read_back_whole_and_sliced() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("seq_data.h5");
    let n = 100_003; // deliberately not a multiple of the 40 000 chunk
    let t = ramp_t(n);
    let x: Vec<u16> = (0..n).map(|i| (i * 31 % 1280) as u16).collect();
    let p: Vec<i8> = (0..n).map(|i| (i % 2) as i8).collect();
    {
        let f = H5File::create(&path).unwrap();
        let mut at = f
            .create_appendable::<i64>("/prophesee/left/t", &[], &DatasetOptions::m3ed_events())
            .unwrap();
        let mut ax = f
            .create_appendable::<u16>("/prophesee/left/x", &[], &DatasetOptions::m3ed_events())
            .unwrap();
        let mut ap = f
            .create_appendable::<i8>("/prophesee/left/p", &[], &DatasetOptions::m3ed_events())
            .unwrap();
        let mut start = 0;
        for len in [1, 39_999, 50_000, 3, 10_000].iter().cycle() {
            let end = (start + len).min(n);
            at.append(&t[start..end]).unwrap();
            ax.append(&x[start..end]).unwrap();
            ap.append(&p[start..end]).unwrap();
            start = end;
            if start == n {
                break;
            }
        }
        assert_eq!(at.rows(), n);
        f.close().unwrap();
    }
    let f = H5File::open(&path).unwrap();
    assert_eq!(f.len_1d("/prophesee/left/t").unwrap(), n);
    assert_eq!(f.dtype("/prophesee/left/t").unwrap().to_string(), "i8");
    assert_eq!(f.dtype("/prophesee/left/x").unwrap().to_string(), "u2");
    assert_eq!(f.dtype("/prophesee/left/p").unwrap().to_string(), "i1");
    assert_eq!(
        f.chunk_shape("/prophesee/left/t").unwrap(),
        Some(vec![40_000])
    );
    assert_eq!(
        f.compression("/prophesee/left/x").unwrap(),
        vec![Compression::Lzf]
    );
    assert_eq!(f.read_1d::<i64>("/prophesee/left/t").unwrap(), t);
    assert_eq!(f.read_1d::<u16>("/prophesee/left/x").unwrap(), x);
    assert_eq!(f.read_1d::<i8>("/prophesee/left/p").unwrap(), p);
    assert_eq!(
        f.read_slice_1d::<i64>("/prophesee/left/t", 39_990, 40_010)
            .unwrap(),
        t[39_990..40_010]
    );
    assert!(
        f.read_slice_1d::<i64>("/prophesee/left/t", 5, 5)
            .unwrap()
            .is_empty()
    );
    // Streaming in chunks concatenates to the whole.
    let mut streamed = Vec::new();
    let mut expected_start = 10;
    for item in f.chunks::<i64>("/prophesee/left/t", 10, n, 40_000).unwrap() {
        let (start, values) = item.unwrap();
        assert_eq!(start, expected_start);
        expected_start += values.len();
        streamed.extend(values);
    }
    assert_eq!(streamed, t[10..]);
    assert_eq!(f.members("/prophesee/left").unwrap(), vec!["p", "t", "x"]);
}

#[test]
fn dsec_blosc_zstd_layout_round_trips() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("events.h5");
    let n = 50_001;
    let t: Vec<u32> = (0..n as u32).map(|i| i * 3).collect();
    let y: Vec<u16> = (0..n).map(|i| (i % 480) as u16).collect();
    let ms: Vec<u64> = (0..150u64).map(|k| (k * 1000).div_ceil(3)).collect();
    {
        let f = H5File::create(&path).unwrap();
        f.write_1d("/events/t", &t, &DatasetOptions::dsec_events())
            .unwrap();
        f.write_1d("/events/y", &y, &DatasetOptions::dsec_events())
            .unwrap();
        f.write_1d("/ms_to_idx", &ms, &DatasetOptions::default())
            .unwrap();
        f.write_scalar("/t_offset", &123_456_789i64).unwrap();
    }
    let f = H5File::open(&path).unwrap();
    assert_eq!(f.compression("/events/t").unwrap(), vec![Compression::DSEC]);
    assert_eq!(f.dtype("/events/t").unwrap().to_string(), "u4");
    assert_eq!(f.read_1d::<u32>("/events/t").unwrap(), t);
    // Widening on read is exact (u4 → i64).
    let t64 = f.read_slice_1d::<i64>("/events/t", 100, 200).unwrap();
    assert_eq!(
        t64,
        t[100..200].iter().map(|&v| v as i64).collect::<Vec<_>>()
    );
    assert_eq!(f.read_1d::<u16>("/events/y").unwrap(), y);
    assert_eq!(f.read_1d::<u64>("/ms_to_idx").unwrap(), ms);
    assert_eq!(f.chunk_shape("/ms_to_idx").unwrap(), None);
    assert_eq!(f.read_scalar::<i64>("/t_offset").unwrap(), 123_456_789);
}

#[test]
fn calibration_arrays_strings_and_attributes() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("calib.h5");
    let eye: Vec<f64> = (0..16)
        .map(|i| if i % 5 == 0 { 1.0 } else { 0.0 })
        .collect();
    let poses: Vec<f64> = (0..3 * 16).map(|i| i as f64 * 0.5).collect();
    let images: Vec<f32> = (0..2 * 3 * 4).map(|i| i as f32 - 0.25).collect();
    {
        let f = H5File::create(&path).unwrap();
        f.write_nd(
            "/prophesee/left/calib/T_to_prophesee_left",
            &[4, 4],
            &eye,
            &DatasetOptions::default(),
        )
        .unwrap();
        f.write_nd("/Cn_T_C0", &[3, 4, 4], &poses, &DatasetOptions::default())
            .unwrap();
        f.write_nd(
            "/prophesee/left/calib/resolution",
            &[2],
            &[1280i64, 720],
            &DatasetOptions::default(),
        )
        .unwrap();
        f.write_nd(
            "/depth/prophesee/left",
            &[2, 3, 4],
            &images,
            &DatasetOptions::chunked(1, Compression::Lzf),
        )
        .unwrap();
        f.write_string("/prophesee/left/calib/camera_model", "pinhole")
            .unwrap();
        f.set_attr_str("/", "version", "v1.2-3-gabc").unwrap();
        f.set_attr_str("/", "version", "v1.2-4-gdef").unwrap(); // replaces
        f.set_attr_i64("/prophesee/left/calib/resolution", "n", 2)
            .unwrap();
        let mut app = f
            .create_appendable::<f32>(
                "/stack",
                &[3, 4],
                &DatasetOptions::chunked(1, Compression::Lzf),
            )
            .unwrap();
        app.append(&images[..12]).unwrap();
        app.append(&images[12..]).unwrap();
        let e = app.append(&images[..5]).unwrap_err().to_string();
        assert!(e.contains("calib.h5") && e.contains("/stack"), "{e}");
    }
    let f = H5File::open(&path).unwrap();
    assert_eq!(
        f.read_nd_shape::<f64>("/prophesee/left/calib/T_to_prophesee_left", &[4, 4])
            .unwrap(),
        eye
    );
    let p = f.read_nd::<f64>("/Cn_T_C0").unwrap();
    assert_eq!((p.shape, p.data), (vec![3, 4, 4], poses));
    assert_eq!(
        f.read_1d::<i64>("/prophesee/left/calib/resolution")
            .unwrap(),
        vec![1280, 720]
    );
    let d = f.read_nd::<f32>("/depth/prophesee/left").unwrap();
    assert_eq!(
        (d.shape.clone(), d.data.clone()),
        (vec![2, 3, 4], images.clone())
    );
    assert_eq!(
        f.chunk_shape("/depth/prophesee/left").unwrap(),
        Some(vec![1, 3, 4])
    );
    let s = f.read_nd::<f32>("/stack").unwrap();
    assert_eq!((s.shape, s.data), (vec![2, 3, 4], images));
    assert_eq!(
        f.read_string("/prophesee/left/calib/camera_model").unwrap(),
        "pinhole"
    );
    assert_eq!(f.attr_str("/", "version").unwrap(), "v1.2-4-gdef");
    assert_eq!(
        f.attr_i64("/prophesee/left/calib/resolution", "n").unwrap(),
        2
    );
    assert_eq!(f.attr_names("/").unwrap(), vec!["version"]);
    let e = f
        .read_nd_shape::<f64>("/Cn_T_C0", &[4, 4])
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("calib.h5") && e.contains("/Cn_T_C0") && e.contains("[3, 4, 4]"),
        "{e}"
    );
    let e = f.attr_str("/", "creation_date").unwrap_err().to_string();
    assert!(e.contains("calib.h5") && e.contains("creation_date"), "{e}");
}

fn write_sample(path: &std::path::Path) {
    let f = H5File::create(path).unwrap();
    f.set_attr_str("/", "creation_date", "fixed").unwrap();
    let mut a = f
        .create_appendable::<i64>("/prophesee/left/t", &[], &DatasetOptions::m3ed_events())
        .unwrap();
    a.append(&ramp_t(50_000)).unwrap();
    a.append(&ramp_t(7)).unwrap();
    f.write_1d("/events/x", &[1u16, 2, 3], &DatasetOptions::dsec_events())
        .unwrap();
    f.write_nd(
        "/calib/T",
        &[4, 4],
        &[0.5f64; 16],
        &DatasetOptions::default(),
    )
    .unwrap();
    f.write_string("/calib/camera_model", "pinhole").unwrap();
    f.close().unwrap();
}

#[test]
fn same_data_gives_byte_identical_files() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = (dir.path().join("a.h5"), dir.path().join("b.h5"));
    write_sample(&a);
    // Object timestamps have one-second resolution: make sure a second passes.
    std::thread::sleep(std::time::Duration::from_millis(1100));
    write_sample(&b);
    let (ba, bb) = (std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());
    assert_eq!(ba.len(), bb.len());
    assert!(
        ba == bb,
        "files differ at byte {:?}",
        ba.iter().zip(&bb).position(|(x, y)| x != y)
    );
}

#[test]
fn bad_requests_name_the_file_and_the_dataset() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bad.h5");
    let f = H5File::create(&path).unwrap();
    f.write_1d("/events/t", &[1i64, 2, 3], &DatasetOptions::default())
        .unwrap();
    f.write_nd("/m", &[2, 2], &[1.0f64; 4], &DatasetOptions::default())
        .unwrap();
    let msg = |e: lear_h5::H5Error| e.to_string();
    let e = msg(f.read_1d::<i64>("/events/x").unwrap_err());
    assert!(
        e.contains("bad.h5") && e.contains("/events/x") && e.contains("does not exist"),
        "{e}"
    );
    let e = msg(f.read_1d::<i64>("/nope/deeper/x").unwrap_err());
    assert!(e.contains("/nope/deeper/x"), "{e}");
    let e = msg(f.read_slice_1d::<i64>("/events/t", 2, 4).unwrap_err());
    assert!(e.contains("/events/t") && e.contains("[2, 4)"), "{e}");
    let e = msg(f.read_slice_1d::<i64>("/events/t", 3, 2).unwrap_err());
    assert!(e.contains("[3, 2)"), "{e}");
    let e = msg(f.len_1d("/m").unwrap_err());
    assert!(e.contains("/m") && e.contains("1-D"), "{e}");
    let e = msg(f.read_string("/events/t").unwrap_err());
    assert!(e.contains("/events/t") && e.contains("string"), "{e}");
    let e = msg(f
        .write_nd("/n", &[3], &[1.0f64; 2], &DatasetOptions::default())
        .unwrap_err());
    assert!(e.contains("/n"), "{e}");
    let e = msg(f.chunks::<i64>("/events/t", 0, 3, 0).err().unwrap());
    assert!(e.contains("chunk length"), "{e}");
    let e = msg(f
        .write_1d("/events/t", &[1i64], &DatasetOptions::default())
        .unwrap_err());
    assert!(e.contains("/events/t") && e.contains("create"), "{e}");
    // Not an HDF5 file at all.
    let junk = dir.path().join("junk.h5");
    std::fs::write(&junk, b"not hdf5").unwrap();
    let e = H5File::open(&junk).err().unwrap().to_string();
    assert!(e.contains("junk.h5"), "{e}");
}

#[test]
fn empty_and_tiny_datasets_with_compression() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("tiny.h5");
    let f = H5File::create(&path).unwrap();
    f.write_1d::<i64>("/empty", &[], &DatasetOptions::m3ed_events())
        .unwrap();
    f.write_1d("/tiny", &[5u16, 6], &DatasetOptions::dsec_events())
        .unwrap();
    f.create_appendable::<u8>("/never", &[], &DatasetOptions::m3ed_events())
        .unwrap();
    assert!(f.read_1d::<i64>("/empty").unwrap().is_empty());
    assert!(f.read_1d::<u8>("/never").unwrap().is_empty());
    assert_eq!(f.read_1d::<u16>("/tiny").unwrap(), vec![5, 6]);
    assert!(f.is_dataset("/tiny") && !f.is_dataset("/") && !f.is_dataset("/zzz"));
}

mod props {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(24))]
        #[test]
        fn any_slice_matches_the_vector(n in 1usize..3000, a in 0usize..3000, b in 0usize..3000, chunk in 1usize..700) {
            let dir = tempfile::tempdir().unwrap();
            let path = dir.path().join("p.h5");
            let v: Vec<i64> = (0..n as i64).map(|i| i * i - 3).collect();
            let f = H5File::create(&path).unwrap();
            f.write_1d("/v", &v, &DatasetOptions::chunked(chunk, Compression::Lzf)).unwrap();
            let (s, e) = (a.min(b), a.max(b));
            match f.read_slice_1d::<i64>("/v", s, e) {
                Ok(got) => { prop_assert!(e <= n); prop_assert_eq!(&got[..], &v[s..e]); }
                Err(err) => { prop_assert!(e > n); prop_assert!(err.to_string().contains("p.h5")); }
            }
        }
    }
}

#[test]
fn a_resumed_appendable_drops_rows_past_the_checkpoint_and_goes_on() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("resume.h5");
    let t = ramp_t(150_000);
    {
        let f = H5File::create(&path).unwrap();
        let mut at = f
            .create_appendable::<i64>("/t", &[], &DatasetOptions::m3ed_events())
            .unwrap();
        at.append(&t[..100_000]).unwrap();
        // Rows a killed run wrote after its checkpoint at 90 000: garbage to be cut off.
        at.append(&vec![-1i64; 7_000]).unwrap();
        f.close().unwrap();
    }
    {
        let f = H5File::open_rw(&path).unwrap();
        let mut at = f.resume_appendable::<i64>("/t", &[], 90_000).unwrap();
        assert_eq!(at.rows(), 90_000);
        at.append(&t[90_000..]).unwrap();
        let wrong_type = f.resume_appendable::<u16>("/t", &[], 10).err().unwrap().to_string();
        assert!(wrong_type.contains("resume.h5") && wrong_type.contains("/t"), "{wrong_type}");
        let too_many = f.resume_appendable::<i64>("/t", &[], 10_000_000).err().unwrap().to_string();
        assert!(too_many.contains("at least 10000000 rows"), "{too_many}");
        f.close().unwrap();
    }
    let f = H5File::open(&path).unwrap();
    assert_eq!(f.read_1d::<i64>("/t").unwrap(), t);
}

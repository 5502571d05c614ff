//! Readers and the binary PCD writer on small hand-made files.

use super::*;
use npyz::WriterBuilder;

fn tmp() -> tempfile::TempDir {
    tempfile::tempdir().expect("temp dir")
}

fn pts(v: &[[f32; 3]]) -> Vec<Point3<f32>> {
    v.iter().map(|p| Point3::new(p[0], p[1], p[2])).collect()
}

#[test]
fn pcd_binary_round_trip_xyz_and_m3ed_fields() {
    let dir = tmp();
    let points = pts(&[[1.0, 2.0, 3.0], [-4.5, 0.25, 1e-3], [7.0, 8.0, 9.0]]);
    let xyz = dir.path().join("xyz.pcd");
    write_pcd_binary(&xyz, &points, PcdFields::Xyz).expect("write xyz");
    assert_eq!(
        read_pcd(&xyz).expect("read"),
        PointMap {
            points: points.clone(),
            skipped_non_finite: 0
        }
    );

    let attrs = PcdAttributes {
        intensity: vec![10.0, 20.0, 30.0],
        normals: vec![[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
        curvature: vec![0.1, 0.2, 0.3],
    };
    let full = dir.path().join("0_global.pcd");
    write_pcd_binary(&full, &points, PcdFields::M3edGlobalMap(&attrs)).expect("write full");
    let bytes = std::fs::read(&full).expect("bytes");
    let header_len = bytes.len() - 3 * 32;
    let text = String::from_utf8_lossy(&bytes[..header_len]);
    assert!(text.contains("FIELDS x y z intensity normal_x normal_y normal_z curvature\nSIZE 4 4 4 4 4 4 4 4\nTYPE F F F F F F F F"));
    assert!(text.contains("POINTS 3\nDATA binary\n"));
    // 8 float32 fields per point after the header; intensity of point 1 at offset 3·4.
    let intensity1 = f32::from_le_bytes(
        bytes[header_len + 32 + 12..header_len + 32 + 16]
            .try_into()
            .expect("4 bytes"),
    );
    assert_eq!(intensity1, 20.0);
    assert_eq!(read_point_map(&full).expect("read").points, points);

    let short = PcdAttributes {
        intensity: vec![1.0],
        ..attrs.clone()
    };
    let err =
        write_pcd_binary(&full, &points, PcdFields::M3edGlobalMap(&short)).expect_err("length");
    assert!(err.to_string().contains("intensity"), "{err}");
}

#[test]
fn pcd_ascii_with_extra_fields_and_non_finite_points() {
    let dir = tmp();
    let path = dir.path().join("a.pcd");
    std::fs::write(
        &path,
        "# comment\nVERSION .7\nFIELDS rgb x y z normal\nSIZE 4 4 4 4 4\nTYPE U F F F F\nCOUNT 1 1 1 1 3\n\
         WIDTH 4\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 4\nDATA ascii\n\
         7 1 2 3 0 0 1\n7 nan nan nan 0 0 1\n7 4 inf 6 0 0 1\n7 -1 -2 -3.5 0 0 1\n",
    )
    .expect("write");
    let map = read_pcd(&path).expect("read");
    assert_eq!(map.points, pts(&[[1.0, 2.0, 3.0], [-1.0, -2.0, -3.5]]));
    assert_eq!(map.skipped_non_finite, 2);
}

#[test]
fn pcd_binary_f64_with_padding_field() {
    let dir = tmp();
    let path = dir.path().join("b.pcd");
    let mut bytes = b"VERSION 0.7\nFIELDS x y z _\nSIZE 8 8 8 1\nTYPE F F F U\nCOUNT 1 1 1 4\nWIDTH 2\nHEIGHT 1\nPOINTS 2\nDATA binary\n".to_vec();
    for p in [[1.5f64, 2.5, 3.5], [f64::NAN, 0.0, 0.0]] {
        for c in p {
            bytes.extend_from_slice(&c.to_le_bytes());
        }
        bytes.extend_from_slice(&[0, 0, 0, 0]);
    }
    std::fs::write(&path, &bytes).expect("write");
    let map = read_pcd(&path).expect("read");
    assert_eq!(map.points, pts(&[[1.5, 2.5, 3.5]]));
    assert_eq!(map.skipped_non_finite, 1);
    // Truncated data names the file.
    std::fs::write(&path, &bytes[..bytes.len() - 5]).expect("write");
    let err = read_pcd(&path).expect_err("truncated").to_string();
    assert!(err.contains("b.pcd") && err.contains("truncated"), "{err}");
}

#[test]
fn pcd_bad_headers_are_errors() {
    let dir = tmp();
    let path = dir.path().join("c.pcd");
    for (text, needle) in [
        (
            "FIELDS x y\nSIZE 4 4\nTYPE F F\nPOINTS 1\nDATA ascii\n1 2\n",
            "no field `z`",
        ),
        (
            "FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nPOINTS 1\nDATA binary_compressed\n",
            "binary_compressed",
        ),
        (
            "FIELDS x y z\nSIZE 4 4\nTYPE F F F\nPOINTS 1\nDATA ascii\n",
            "SIZE 2",
        ),
        (
            "FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nPOINTS 2\nDATA ascii\n1 2 3\n",
            "truncated",
        ),
        ("FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nPOINTS 1\n", "no end"),
        (
            "FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nPOINTS 1\nDATA ascii\n1 x 3\n",
            "`y`",
        ),
    ] {
        std::fs::write(&path, text).expect("write");
        let err = read_pcd(&path).expect_err(needle).to_string();
        assert!(
            err.contains("c.pcd") && err.contains(needle),
            "{needle}: {err}"
        );
    }
    let err = read_point_map(&dir.path().join("missing.pcd"))
        .expect_err("missing")
        .to_string();
    assert!(err.contains("missing.pcd"), "{err}");
    let err = read_point_map(&dir.path().join("map.xyz"))
        .expect_err("extension")
        .to_string();
    assert!(err.contains("map.xyz"), "{err}");
}

#[test]
fn empty_pcd_is_an_empty_map() {
    let dir = tmp();
    let path = dir.path().join("e.pcd");
    write_pcd_binary(&path, &[], PcdFields::Xyz).expect("write");
    assert_eq!(read_pcd(&path).expect("read"), PointMap::default());
}

#[test]
fn ply_ascii_and_binary() {
    let dir = tmp();
    let ascii = dir.path().join("a.ply");
    std::fs::write(
        &ascii,
        "ply\nformat ascii 1.0\ncomment x\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n\
         property uchar red\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n\
         1 2 3 255\n4 5 nan 0\n-1 -2 -3 9\n3 0 1 2\n",
    )
    .expect("write");
    let map = read_ply(&ascii).expect("ascii");
    assert_eq!(map.points, pts(&[[1.0, 2.0, 3.0], [-1.0, -2.0, -3.0]]));
    assert_eq!(map.skipped_non_finite, 1);

    // Binary little endian, with an element before the vertices that has a list property,
    // and double coordinates.
    let bin = dir.path().join("b.ply");
    let mut bytes = b"ply\nformat binary_little_endian 1.0\nelement camera 1\nproperty list uchar float k\n\
        element vertex 2\nproperty double z\nproperty float intensity\nproperty double x\nproperty double y\nend_header\n"
        .to_vec();
    bytes.push(2);
    bytes.extend_from_slice(&1f32.to_le_bytes());
    bytes.extend_from_slice(&2f32.to_le_bytes());
    for (z, i, x, y) in [(3.0f64, 0.5f32, 1.0f64, 2.0f64), (6.0, 0.1, 4.0, 5.0)] {
        bytes.extend_from_slice(&z.to_le_bytes());
        bytes.extend_from_slice(&i.to_le_bytes());
        bytes.extend_from_slice(&x.to_le_bytes());
        bytes.extend_from_slice(&y.to_le_bytes());
    }
    std::fs::write(&bin, &bytes).expect("write");
    assert_eq!(
        read_point_map(&bin).expect("binary").points,
        pts(&[[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]])
    );
    std::fs::write(&bin, &bytes[..bytes.len() - 3]).expect("write");
    let err = read_ply(&bin).expect_err("truncated").to_string();
    assert!(err.contains("b.ply") && err.contains("truncated"), "{err}");
    std::fs::write(
        &bin,
        "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nend_header\n1\n",
    )
    .expect("write");
    assert!(
        read_ply(&bin)
            .expect_err("no y")
            .to_string()
            .contains("`y`")
    );
}

fn write_npy<T: npyz::Serialize + npyz::AutoSerialize + Copy>(
    path: &Path,
    shape: &[u64],
    data: &[T],
    fortran: bool,
) {
    let mut out = Vec::new();
    let order = if fortran {
        npyz::Order::Fortran
    } else {
        npyz::Order::C
    };
    let mut w = npyz::WriteOptions::new()
        .default_dtype()
        .shape(shape)
        .order(order)
        .writer(&mut out)
        .begin_nd()
        .expect("npy header");
    w.extend(data.iter().copied()).expect("npy data");
    w.finish().expect("npy finish");
    std::fs::write(path, out).expect("write npy");
}

#[test]
fn npy_layouts() {
    let dir = tmp();
    let path = dir.path().join("p.npy");
    // N×3 float32.
    write_npy(&path, &[2, 3], &[1f32, 2., 3., 4., 5., 6.], false);
    assert_eq!(
        read_npy(&path).expect("n x 3").points,
        pts(&[[1., 2., 3.], [4., 5., 6.]])
    );
    // N×4 float64 with a NaN point.
    write_npy(
        &path,
        &[2, 4],
        &[1f64, 2., 3., 1., f64::NAN, 5., 6., 1.],
        false,
    );
    let map = read_npy(&path).expect("n x 4");
    assert_eq!(
        (map.points, map.skipped_non_finite),
        (pts(&[[1., 2., 3.]]), 1)
    );
    // 4×N (official homogeneous layout), N = 5.
    let cols: Vec<f32> = (0..5)
        .flat_map(|i| [i as f32, 10. + i as f32, 20. + i as f32, 1.])
        .collect();
    let mut rows4 = vec![0f32; 20];
    for i in 0..5 {
        for k in 0..4 {
            rows4[k * 5 + i] = cols[i * 4 + k];
        }
    }
    write_npy(&path, &[4, 5], &rows4, false);
    let map = read_npy(&path).expect("4 x N");
    assert_eq!(map.points.len(), 5);
    assert_eq!(map.points[3], Point3::new(3., 13., 23.));
    // The same 4×N array in Fortran order.
    write_npy(&path, &[4, 5], &cols, true);
    assert_eq!(
        read_npy(&path).expect("fortran").points[3],
        Point3::new(3., 13., 23.)
    );
    // Wrong shape and dtype are errors naming the file.
    write_npy(&path, &[2, 5], &[0f32; 10], false);
    assert!(
        read_npy(&path)
            .expect_err("shape")
            .to_string()
            .contains("p.npy")
    );
    write_npy(&path, &[2, 3], &[0i32; 6], false);
    assert!(
        read_npy(&path)
            .expect_err("dtype")
            .to_string()
            .contains("dtype")
    );
}

proptest::proptest! {
    /// The PCD reader never panics on arbitrary bytes after a plausible header.
    #[test]
    fn pcd_reader_never_panics(body in proptest::collection::vec(proptest::num::u8::ANY, 0..200), ascii in proptest::bool::ANY) {
        let dir = tmp();
        let path = dir.path().join("r.pcd");
        let mut bytes = format!(
            "FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nPOINTS 5\nDATA {}\n",
            if ascii { "ascii" } else { "binary" }
        ).into_bytes();
        bytes.extend_from_slice(&body);
        std::fs::write(&path, &bytes).expect("write");
        if let Err(e) = read_pcd(&path) {
            proptest::prop_assert!(e.to_string().contains("r.pcd"));
        }
    }
}

/// PCL's `binary_compressed`: fields column by column, LZF-compressed (here literal runs and
/// one back reference); the reader gives the same points as the binary form.
#[test]
fn pcd_binary_compressed_reads_column_major_lzf() {
    let dir = tmp();
    let path = dir.path().join("c.pcd");
    let pts = [[1.0f32, 2.0, 3.0], [4.0, 5.0, 6.0], [-1.5, 0.25, 8.0]];
    let intensity = [7u8, 7, 7];
    let mut raw = Vec::new();
    for c in 0..3 {
        for p in &pts {
            raw.extend_from_slice(&p[c].to_le_bytes());
        }
    }
    let mut lzf = Vec::new();
    for run in raw.chunks(32) {
        lzf.push((run.len() - 1) as u8);
        lzf.extend_from_slice(run);
    }
    // The intensity column, one more literal run.
    lzf.extend_from_slice(&[0x02, intensity[0], intensity[1], intensity[2]]);
    raw.extend_from_slice(&intensity);
    let header = "VERSION 0.7\nFIELDS x y z intensity\nSIZE 4 4 4 1\nTYPE F F F U\nCOUNT 1 1 1 1\nWIDTH 3\nHEIGHT 1\nPOINTS 3\nDATA binary_compressed\n";
    let mut bytes = header.as_bytes().to_vec();
    bytes.extend_from_slice(&(lzf.len() as u32).to_le_bytes());
    bytes.extend_from_slice(&(raw.len() as u32).to_le_bytes());
    bytes.extend_from_slice(&lzf);
    std::fs::write(&path, &bytes).expect("write");
    let map = read_pcd(&path).expect("read");
    let got: Vec<[f32; 3]> = map.points.iter().map(|p| [p.x, p.y, p.z]).collect();
    assert_eq!(got, pts.to_vec());

    // Sizes that disagree, a stream that lies, and counts no file could hold: errors.
    let mut wrong = bytes.clone();
    let at = header.len() + 4;
    wrong[at..at + 4].copy_from_slice(&999u32.to_le_bytes());
    std::fs::write(&path, &wrong).expect("write");
    assert!(read_pcd(&path).unwrap_err().to_string().contains("999 uncompressed bytes"));
    let mut cut = bytes.clone();
    cut.truncate(bytes.len() - 5);
    std::fs::write(&path, &cut).expect("write");
    assert!(read_pcd(&path).unwrap_err().to_string().contains("compressed bytes stated"));
    let huge = "FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nPOINTS 18446744073709551615\nDATA binary\n";
    std::fs::write(&path, huge).expect("write");
    assert!(read_pcd(&path).unwrap_err().to_string().contains("overflow"));
    let many = "FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nPOINTS 4294967296\nDATA ascii\n1 2 3\n";
    std::fs::write(&path, many).expect("write");
    assert!(read_pcd(&path).unwrap_err().to_string().contains("4294967296 points"));
}

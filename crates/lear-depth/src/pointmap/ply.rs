//! PLY reading (ascii, binary little / big endian): the `vertex` element's x, y, z.

use std::path::Path;

use super::{PointMap, PointMapError, Scalar, format_err, header_lines, read_bytes};

/// One property of a PLY element: a scalar, or a list (count type, item type).
#[derive(Clone, Copy, Debug)]
enum PlyProperty {
    Scalar(Scalar),
    List(Scalar, Scalar),
}

/// Reads the `vertex` element of a PLY file (ascii, binary_little_endian or binary_big_endian),
/// keeping the `x`, `y`, `z` properties. Elements before `vertex` are skipped.
pub fn read_ply(path: &Path) -> Result<PointMap, PointMapError> {
    let bytes = read_bytes(path)?;
    let (lines, data_start) = header_lines(path, &bytes, |l| l == "end_header")?;
    if lines.first() != Some(&"ply") {
        return Err(format_err(path, "not a PLY file (first line is not `ply`)"));
    }
    let mut format = "";
    // (element name, count, properties with names)
    let mut elements: Vec<PlyElement> = Vec::new();
    for (i, line) in lines.iter().enumerate() {
        let parts: Vec<&str> = line.split_whitespace().collect();
        let bad = |what: &str| format_err(path, format!("header line {}: {what}: {line:?}", i + 1));
        match parts.first().copied() {
            Some("format") => format = parts.get(1).copied().unwrap_or(""),
            Some("element") => {
                let (Some(name), Some(count)) =
                    (parts.get(1), parts.get(2).and_then(|c| c.parse().ok()))
                else {
                    return Err(bad("bad element"));
                };
                elements.push((name.to_string(), count, Vec::new()));
            }
            Some("property") => {
                let Some(element) = elements.last_mut() else {
                    return Err(bad("property before any element"));
                };
                let prop = if parts.get(1) == Some(&"list") {
                    match (
                        parts.get(2).and_then(|t| Scalar::from_ply(t)),
                        parts.get(3).and_then(|t| Scalar::from_ply(t)),
                        parts.get(4),
                    ) {
                        (Some(c), Some(t), Some(name)) => {
                            (name.to_string(), PlyProperty::List(c, t))
                        }
                        _ => return Err(bad("bad list property")),
                    }
                } else {
                    match (parts.get(1).and_then(|t| Scalar::from_ply(t)), parts.get(2)) {
                        (Some(t), Some(name)) => (name.to_string(), PlyProperty::Scalar(t)),
                        _ => return Err(bad("bad property")),
                    }
                };
                element.2.push(prop);
            }
            _ => {} // ply, comment, obj_info, end_header
        }
    }
    let little_endian = match format {
        "ascii" => None,
        "binary_little_endian" => Some(true),
        "binary_big_endian" => Some(false),
        other => {
            return Err(format_err(
                path,
                format!("header: unknown format {other:?}"),
            ));
        }
    };
    let vertex_at = elements
        .iter()
        .position(|e| e.0 == "vertex")
        .ok_or_else(|| format_err(path, "header: no `vertex` element"))?;
    let props = &elements[vertex_at].2;
    let find = |name: &str| {
        props
            .iter()
            .position(|p| p.0 == name)
            .ok_or_else(|| format_err(path, format!("vertex: no property `{name}`")))
    };
    let xyz = [find("x")?, find("y")?, find("z")?];
    let count = elements[vertex_at].1;
    let mut map = PointMap {
        points: Vec::with_capacity(count.min(1 << 26)),
        skipped_non_finite: 0,
    };
    let body = &bytes[data_start..];
    match little_endian {
        None => read_ply_ascii(path, body, &elements, vertex_at, xyz, &mut map)?,
        Some(le) => read_ply_binary(path, body, le, &elements, vertex_at, xyz, &mut map)?,
    }
    Ok(map)
}

/// A header element: name, item count, named properties.
type PlyElement = (String, usize, Vec<(String, PlyProperty)>);
type PlyElements = [PlyElement];

fn read_ply_ascii(
    path: &Path,
    body: &[u8],
    elements: &PlyElements,
    vertex_at: usize,
    xyz: [usize; 3],
    map: &mut PointMap,
) -> Result<(), PointMapError> {
    let text = std::str::from_utf8(body).map_err(|_| format_err(path, "ascii data is not text"))?;
    let mut rows = text.lines().filter(|l| !l.trim().is_empty());
    let truncated = |what: String| PointMapError::Truncated {
        path: path.into(),
        what,
    };
    // Elements before `vertex`: one line per item.
    for (name, count, _) in &elements[..vertex_at] {
        for i in 0..*count {
            rows.next()
                .ok_or_else(|| truncated(format!("element `{name}` item {i} missing")))?;
        }
    }
    let (_, count, props) = &elements[vertex_at];
    for i in 0..*count {
        let row = rows
            .next()
            .ok_or_else(|| truncated(format!("vertex {i} of {count} missing")))?;
        let vals: Vec<&str> = row.split_whitespace().collect();
        // Map property index to value index (lists take 1 + n values).
        let mut at = 0usize;
        let mut found = [f64::NAN; 3];
        for (k, (pname, prop)) in props.iter().enumerate() {
            let take = |at: usize| {
                vals.get(at)
                    .ok_or_else(|| {
                        format_err(path, format!("vertex {i}: property `{pname}` missing"))
                    })
                    .and_then(|t| {
                        t.parse::<f64>().map_err(|_| {
                            format_err(
                                path,
                                format!("vertex {i}: property `{pname}`: cannot parse {t:?}"),
                            )
                        })
                    })
            };
            match prop {
                PlyProperty::Scalar(_) => {
                    let v = take(at)?;
                    if let Some(slot) = xyz.iter().position(|&x| x == k) {
                        found[slot] = v;
                    }
                    at += 1;
                }
                PlyProperty::List(..) => {
                    let n = take(at)? as usize;
                    at += 1 + n;
                }
            }
        }
        map.push_checked(found[0], found[1], found[2]);
    }
    Ok(())
}

fn read_ply_binary(
    path: &Path,
    body: &[u8],
    le: bool,
    elements: &PlyElements,
    vertex_at: usize,
    xyz: [usize; 3],
    map: &mut PointMap,
) -> Result<(), PointMapError> {
    let mut pos = 0usize;
    let mut take = |size: usize, what: &dyn Fn() -> String| -> Result<&[u8], PointMapError> {
        let end = pos.checked_add(size).filter(|&e| e <= body.len());
        let end = end.ok_or_else(|| PointMapError::Truncated {
            path: path.into(),
            what: what(),
        })?;
        let slice = &body[pos..end];
        pos = end;
        Ok(slice)
    };
    for (e, (name, count, props)) in elements[..=vertex_at].iter().enumerate() {
        for i in 0..*count {
            let mut found = [f64::NAN; 3];
            for (k, (pname, prop)) in props.iter().enumerate() {
                let what = || format!("element `{name}` item {i} property `{pname}`");
                match *prop {
                    PlyProperty::Scalar(s) => {
                        let v = s.decode(take(s.size(), &what)?, le);
                        if e == vertex_at
                            && let Some(slot) = xyz.iter().position(|&x| x == k)
                        {
                            found[slot] = v;
                        }
                    }
                    PlyProperty::List(c, t) => {
                        let n = c.decode(take(c.size(), &what)?, le);
                        if !(0.0..=1e9).contains(&n) {
                            return Err(format_err(path, format!("{}: list length {n}", what())));
                        }
                        take(n as usize * t.size(), &what)?;
                    }
                }
            }
            if e == vertex_at {
                map.push_checked(found[0], found[1], found[2]);
            }
        }
    }
    Ok(())
}

//! Structure-aware mutations of HDF5 files (issue #21 §1). Byte-level mutations of an HDF5 file
//! mostly break its metadata or its compressed chunks, so a reader rarely sees a valid file whose
//! *contents* are wrong. These mutations read the seed's tree through lear-h5 (groups,
//! datasets with their shape, type, chunking and compression, integer and string attributes),
//! change it as a bad writer would, and write a new, well-formed file: a dataset missing, of
//! another type, of another shape, shorter or longer than its siblings, empty or scalar;
//! NaN, ±∞, extreme and negative values; timestamps out of order or constant; attributes
//! missing or hostile (empty, control characters, 70 000 characters). One input is a function of (seed, index), like [`crate::mutate`].

use std::path::Path;

use anyhow::bail;
use lear_h5::{Compression, DType, DatasetOptions, H5File};
use rand::{Rng, RngExt, SeedableRng};
use rand_pcg::Pcg64Mcg;

use crate::mutate::Mutation;

/// A dataset's elements, row-major, in their stored type.
#[derive(Clone, Debug, PartialEq)]
enum Values {
    I8(Vec<i8>),
    I16(Vec<i16>),
    I32(Vec<i32>),
    I64(Vec<i64>),
    U8(Vec<u8>),
    U16(Vec<u16>),
    U32(Vec<u32>),
    U64(Vec<u64>),
    F32(Vec<f32>),
    F64(Vec<f64>),
    /// A scalar string.
    Str(String),
}

/// Applies `$body` to the vector of any numeric variant as `$v`.
macro_rules! numeric {
    ($values:expr, $v:ident => $body:expr, str $s:ident => $other:expr) => {
        match $values {
            Values::I8($v) => $body,
            Values::I16($v) => $body,
            Values::I32($v) => $body,
            Values::I64($v) => $body,
            Values::U8($v) => $body,
            Values::U16($v) => $body,
            Values::U32($v) => $body,
            Values::U64($v) => $body,
            Values::F32($v) => $body,
            Values::F64($v) => $body,
            Values::Str($s) => $other,
        }
    };
}

/// An attribute lear-h5 reads and writes.
#[derive(Clone, Debug, PartialEq)]
enum Attr {
    Str(String),
    Int(i64),
}

/// One dataset of the tree.
#[derive(Clone, Debug, PartialEq)]
struct Dataset {
    path: String,
    /// `[]` for a scalar.
    shape: Vec<usize>,
    values: Values,
    options: DatasetOptions,
    attrs: Vec<(String, Attr)>,
}

/// What lear-h5 sees of a file: its groups (with their attributes) and datasets.
#[derive(Clone, Debug, PartialEq)]
pub struct Tree {
    groups: Vec<(String, Vec<(String, Attr)>)>,
    datasets: Vec<Dataset>,
}

fn child(parent: &str, name: &str) -> String {
    if parent == "/" { format!("/{name}") } else { format!("{parent}/{name}") }
}

/// The string and integer attributes of `object` (others, which no reader here uses, are left
/// out of the tree).
fn read_attrs(f: &H5File, object: &str) -> anyhow::Result<Vec<(String, Attr)>> {
    let mut attrs = Vec::new();
    for name in f.attr_names(object)? {
        if let Ok(s) = f.attr_str(object, &name) {
            attrs.push((name, Attr::Str(s)));
        } else if let Ok(i) = f.attr_i64(object, &name) {
            attrs.push((name, Attr::Int(i)));
        }
    }
    Ok(attrs)
}

fn read_values(f: &H5File, path: &str, dtype: &DType) -> anyhow::Result<(Vec<usize>, Values)> {
    macro_rules! nd {
        ($t:ty, $variant:ident) => {{
            let a = f.read_nd::<$t>(path)?;
            (a.shape, Values::$variant(a.data))
        }};
    }
    Ok(match dtype {
        DType::Int(1) => nd!(i8, I8),
        DType::Int(2) => nd!(i16, I16),
        DType::Int(4) => nd!(i32, I32),
        DType::Int(8) => nd!(i64, I64),
        DType::UInt(1) | DType::Bool => nd!(u8, U8),
        DType::UInt(2) => nd!(u16, U16),
        DType::UInt(4) => nd!(u32, U32),
        DType::UInt(8) => nd!(u64, U64),
        DType::Float(4) => nd!(f32, F32),
        DType::Float(8) => nd!(f64, F64),
        DType::String => (Vec::new(), Values::Str(f.read_string(path)?)),
        other => bail!("{path}: cannot model a dataset of {other}"),
    })
}

impl Tree {
    /// Reads every group and dataset of the file at `path`.
    pub fn read(path: &Path) -> anyhow::Result<Tree> {
        let f = H5File::open(path)?;
        let mut tree = Tree { groups: Vec::new(), datasets: Vec::new() };
        let mut pending = vec!["/".to_owned()];
        while let Some(group) = pending.pop() {
            tree.groups.push((group.clone(), read_attrs(&f, &group)?));
            for name in f.members(&group)? {
                let path = child(&group, &name);
                if !f.is_dataset(&path) {
                    pending.push(path);
                    continue;
                }
                let (shape, values) = read_values(&f, &path, &f.dtype(&path)?)?;
                let compression = f.compression(&path)?.into_iter().next().unwrap_or(Compression::None);
                // As rewritten: a fixed-size dataset's chunks are no longer than it.
                let rows = shape.first().copied().unwrap_or(1).max(1);
                let chunk_rows = f.chunk_shape(&path)?.and_then(|c| c.first().copied()).map(|c| c.min(rows));
                let compression = if matches!(compression, Compression::Other(_)) { Compression::None } else { compression };
                let options = DatasetOptions { chunk_rows, compression, resizable: false };
                tree.datasets.push(Dataset { path: path.clone(), shape, values, options, attrs: read_attrs(&f, &path)? });
            }
        }
        tree.groups.sort_by(|a, b| a.0.cmp(&b.0));
        Ok(tree)
    }

    /// Writes the tree as a new file at `path`.
    pub fn write(&self, path: &Path) -> anyhow::Result<()> {
        let f = H5File::create(path)?;
        let set_attrs = |object: &str, attrs: &[(String, Attr)]| -> anyhow::Result<()> {
            for (name, value) in attrs {
                match value {
                    Attr::Str(s) => f.set_attr_str(object, name, s)?,
                    Attr::Int(i) => f.set_attr_i64(object, name, *i)?,
                }
            }
            Ok(())
        };
        for (group, attrs) in &self.groups {
            f.create_group(group)?;
            set_attrs(group, attrs)?;
        }
        for d in &self.datasets {
            let (p, shape, o) = (d.path.as_str(), d.shape.as_slice(), &d.options);
            // A chunk cannot be larger than a fixed dataset, nor a scalar chunked.
            let options = if shape.is_empty() { DatasetOptions::default() } else { o.clone() };
            numeric!(&d.values, v => {
                if let (true, Some(first)) = (shape.is_empty(), v.first()) {
                    f.write_scalar(p, first)?
                } else {
                    f.write_nd(p, shape, v, &options)?
                }
            }, str s => f.write_string(p, s)?);
            set_attrs(p, &d.attrs)?;
        }
        f.close()?;
        Ok(())
    }

    /// A mutated copy (one to three changes) for input `index` of campaign `seed`.
    pub fn mutated(&self, seed: u64, index: u64) -> (Tree, Mutation) {
        let mut rng = Pcg64Mcg::seed_from_u64(seed ^ index.wrapping_mul(0xD6E8_FEB8_6659_FD93) ^ 0x5354_5255_4354);
        let mut tree = self.clone();
        let mut ops = Vec::new();
        for _ in 0..1 + rng.random_range(0..3usize) {
            ops.push(format!("h5:{}", tree.mutate_once(&mut rng)));
        }
        (tree, Mutation { ops })
    }

    fn mutate_once(&mut self, rng: &mut impl Rng) -> String {
        let has_attrs = self.groups.iter().any(|g| !g.1.is_empty()) || self.datasets.iter().any(|d| !d.attrs.is_empty());
        if self.datasets.is_empty() || (has_attrs && rng.random_range(0..8u32) == 0) {
            return self.mutate_attr(rng);
        }
        let i = rng.random_range(0..self.datasets.len());
        let d = &mut self.datasets[i];
        let path = d.path.clone();
        match rng.random_range(0..8u32) {
            0 => {
                self.datasets.remove(i);
                format!("drop {path}")
            }
            1 => format!("retype {path} {}", retype(d, rng)),
            2 => format!("reshape {path} {}", reshape(d, rng)),
            3 => format!("rows {path} {}", rows(d, rng)),
            4 | 5 => format!("values {path} {}", special_values(d, rng)),
            6 => format!("order {path} {}", reorder(d, rng)),
            _ => format!("constant {path} {}", constant(d, rng)),
        }
    }

    fn mutate_attr(&mut self, rng: &mut impl Rng) -> String {
        let mut owners: Vec<&mut Vec<(String, Attr)>> =
            self.groups.iter_mut().map(|g| &mut g.1).chain(self.datasets.iter_mut().map(|d| &mut d.attrs)).filter(|a| !a.is_empty()).collect();
        if owners.is_empty() {
            return "attr none".into();
        }
        let k = rng.random_range(0..owners.len());
        let attrs = &mut owners[k];
        let j = rng.random_range(0..attrs.len());
        let name = attrs[j].0.clone();
        if rng.random_range(0..3u32) == 0 {
            attrs.remove(j);
            return format!("attr drop {name}");
        }
        match &mut attrs[j].1 {
            Attr::Int(v) => {
                *v = [0, -1, i64::MIN, i64::MAX, 1 << 40][rng.random_range(0..5usize)];
                format!("attr {name} = {v}")
            }
            Attr::Str(s) => {
                *s = ["", "\u{7f}\u{fffd}", "nan", "-1", &"x".repeat(70_000)][rng.random_range(0..5usize)].to_owned();
                format!("attr {name} = {:?}", s.chars().take(8).collect::<String>())
            }
        }
    }
}

fn len(values: &Values) -> usize {
    numeric!(values, v => v.len(), str _s => 1)
}

/// The same numbers in another element type (floats truncated, integers wrapped as `as` does).
fn retype(d: &mut Dataset, rng: &mut impl Rng) -> &'static str {
    let as_f64: Vec<f64> = numeric!(&d.values, v => v.iter().map(|&x| x as f64).collect(), str s => vec![s.len() as f64]);
    if let Values::Str(_) = d.values {
        d.shape = vec![1];
    }
    let (values, name) = match rng.random_range(0..6u32) {
        0 => (Values::F64(as_f64), "f8"),
        1 => (Values::F32(as_f64.iter().map(|&x| x as f32).collect()), "f4"),
        2 => (Values::I64(as_f64.iter().map(|&x| x as i64).collect()), "i8"),
        3 => (Values::I32(as_f64.iter().map(|&x| x as i64 as i32).collect()), "i4"),
        4 => (Values::U16(as_f64.iter().map(|&x| x as i64 as u16).collect()), "u2"),
        _ => (Values::Str(format!("{:?}", as_f64.first())), "str"),
    };
    if let Values::Str(_) = values {
        d.shape = Vec::new();
    }
    d.values = values;
    name
}

/// Another shape for the same elements: flattened, a trailing axis added, or the axes swapped.
fn reshape(d: &mut Dataset, rng: &mut impl Rng) -> String {
    if matches!(d.values, Values::Str(_)) {
        return "skipped (a string)".into();
    }
    let n = len(&d.values);
    d.shape = match (rng.random_range(0..3u32), d.shape.as_slice()) {
        (0, _) => vec![n],
        (1, _) => {
            let mut s = d.shape.clone();
            s.push(1);
            s
        }
        (_, [a, rest @ ..]) if !rest.is_empty() => {
            let mut s = rest.to_vec();
            s.push(*a);
            s
        }
        _ => vec![1, n],
    };
    d.options.chunk_rows = d.options.chunk_rows.map(|_| 1024);
    format!("{:?}", d.shape)
}

/// Axis 0 cut to 0, 1 or half its rows, one row dropped, or the last row repeated.
fn rows(d: &mut Dataset, rng: &mut impl Rng) -> String {
    let Some(&n) = d.shape.first() else { return "skipped (a scalar)".into() };
    let row = d.shape[1..].iter().product::<usize>().max(1);
    let keep = match rng.random_range(0..5u32) {
        0 => 0,
        1 => n.min(1),
        2 => n / 2,
        3 => n.saturating_sub(1),
        _ => n + 1,
    };
    numeric!(&mut d.values, v => {
        if keep <= n {
            v.truncate(keep * row);
        } else if v.len() >= row {
            let last = v[v.len() - row..].to_vec();
            v.extend(last);
        }
    }, str _s => {});
    d.shape[0] = len(&d.values) / row;
    format!("{n} → {}", d.shape[0])
}

/// A few elements (or all) set to NaN, ±∞, the type's extremes, −1 or 0.
fn special_values(d: &mut Dataset, rng: &mut impl Rng) -> String {
    let n = len(&d.values);
    if n == 0 {
        return "skipped (empty)".into();
    }
    let all = rng.random_range(0..4u32) == 0;
    let picks: Vec<usize> = if all { (0..n).collect() } else { (0..1 + rng.random_range(0..3usize)).map(|_| rng.random_range(0..n)).collect() };
    let which = rng.random_range(0..6u32);
    macro_rules! int {
        ($v:expr, $t:ty) => {{
            let value: $t = match which {
                0 => <$t>::MAX,
                1 => <$t>::MIN,
                2 => (0 as $t).wrapping_sub(1),
                3 => 0,
                _ => <$t>::MAX / 2,
            };
            for &k in &picks {
                $v[k] = value;
            }
            format!("{value}")
        }};
    }
    macro_rules! float {
        ($v:expr, $t:ty) => {{
            let value: $t = [<$t>::NAN, <$t>::INFINITY, <$t>::NEG_INFINITY, <$t>::MAX, -1.0, 0.0][which as usize];
            for &k in &picks {
                $v[k] = value;
            }
            format!("{value}")
        }};
    }
    let value = match &mut d.values {
        Values::I8(v) => int!(v, i8),
        Values::I16(v) => int!(v, i16),
        Values::I32(v) => int!(v, i32),
        Values::I64(v) => int!(v, i64),
        Values::U8(v) => int!(v, u8),
        Values::U16(v) => int!(v, u16),
        Values::U32(v) => int!(v, u32),
        Values::U64(v) => int!(v, u64),
        Values::F32(v) => float!(v, f32),
        Values::F64(v) => float!(v, f64),
        Values::Str(s) => {
            *s = String::new();
            "\"\"".into()
        }
    };
    if all { format!("all = {value}") } else { format!("{picks:?} = {value}") }
}

/// Elements out of order: two swapped, a span reversed, or the whole dataset reversed.
fn reorder(d: &mut Dataset, rng: &mut impl Rng) -> String {
    let n = len(&d.values);
    if n < 2 || matches!(d.values, Values::Str(_)) {
        return "skipped (fewer than 2 elements)".into();
    }
    let (a, b) = (rng.random_range(0..n), rng.random_range(0..n));
    let (lo, hi) = (a.min(b), a.max(b).max(a.min(b) + 1));
    let kind = rng.random_range(0..3u32);
    numeric!(&mut d.values, v => match kind {
        0 => v.swap(lo, hi.min(n - 1)),
        1 => v[lo..=hi.min(n - 1)].reverse(),
        _ => v.reverse(),
    }, str _s => {});
    match kind {
        0 => format!("swap {lo} {hi}"),
        1 => format!("reverse {lo}..={hi}"),
        _ => "reverse all".into(),
    }
}

/// Every element equal to the first (timestamps that never advance, a map of one point).
fn constant(d: &mut Dataset, _rng: &mut impl Rng) -> String {
    numeric!(&mut d.values, v => {
        if let Some(&first) = v.first() {
            v.iter_mut().for_each(|x| *x = first);
        }
    }, str _s => {});
    "= first".into()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(path: &Path) {
        let f = H5File::create(path).unwrap();
        f.create_group("/prophesee/left").unwrap();
        f.set_attr_str("/", "version", "1.0").unwrap();
        f.write_1d("/prophesee/left/t", &(0..5000i64).collect::<Vec<_>>(), &DatasetOptions::m3ed_events()).unwrap();
        f.write_nd("/Cn_T_C0", &[3, 4, 4], &[0.5f64; 48], &DatasetOptions::default()).unwrap();
        f.write_scalar("/t_offset", &7i64).unwrap();
        f.write_string("/name", "seq").unwrap();
        f.set_attr_i64("/Cn_T_C0", "n", 3).unwrap();
        f.close().unwrap();
    }

    #[test]
    fn a_tree_round_trips_and_mutations_are_reproducible_and_writable() {
        let dir = tempfile::tempdir().unwrap();
        let (seed, copy) = (dir.path().join("seed.h5"), dir.path().join("copy.h5"));
        sample(&seed);
        let tree = Tree::read(&seed).unwrap();
        tree.write(&copy).unwrap();
        assert_eq!(Tree::read(&copy).unwrap(), tree);
        assert_eq!(H5File::open(&copy).unwrap().compression("/prophesee/left/t").unwrap(), vec![Compression::Lzf]);

        let mut kinds = std::collections::BTreeSet::new();
        for index in 0..300 {
            let (a, ma) = tree.mutated(9, index);
            let (b, mb) = tree.mutated(9, index);
            // (Debug text, since NaN ≠ NaN.)
            assert!(format!("{a:?}") == format!("{b:?}") && ma == mb, "input {index} differs between two draws: {ma:?}");
            a.write(&copy).unwrap_or_else(|e| panic!("{ma:?}: {e:#}"));
            kinds.extend(ma.ops.iter().map(|op| op.trim_start_matches("h5:").split(' ').next().unwrap().to_owned()));
        }
        for kind in ["drop", "retype", "reshape", "rows", "values", "order", "constant", "attr"] {
            assert!(kinds.contains(kind), "{kind} never drawn: {kinds:?}");
        }
    }
}

//! [`H5File`]: opening and creating files, groups, membership, dtypes and shapes.
//!
//! Files are created with object timestamps off (`H5Pset_obj_track_times(false)` on the root group,
//! every group and every dataset), so the same data gives a byte-identical file (HDF5 otherwise
//! writes access/modification/change/birth times into each object header). The format bounds are
//! HDF5's default "earliest", readable by HDF5 1.8 and h5py alike (data-formats.md §3.4).

use std::fmt;
use std::path::{Path, PathBuf};

use hdf5::types::{FloatSize, IntSize, TypeDescriptor};

use crate::error::{H5Error, Result};
use crate::write::Compression;

/// An open HDF5 file, remembering its path for error messages.
pub struct H5File {
    pub(crate) inner: hdf5::File,
    pub(crate) path: PathBuf,
}

/// The element type of a dataset, in numpy's short notation when displayed (`i8` = int64,
/// `u2` = uint16, `f4` = float32), as in the tables of data-formats.md §1.2 and §2.2.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum DType {
    /// Signed integer of this many bytes.
    Int(usize),
    /// Unsigned integer of this many bytes.
    UInt(usize),
    /// IEEE float of this many bytes.
    Float(usize),
    /// Boolean (HDF5 enum of i1).
    Bool,
    /// A string, fixed- or variable-length, ASCII or UTF-8.
    String,
    /// Anything else (compound, array, enum, reference), described.
    Other(String),
}

impl fmt::Display for DType {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            DType::Int(n) => write!(f, "i{n}"),
            DType::UInt(n) => write!(f, "u{n}"),
            DType::Float(n) => write!(f, "f{n}"),
            DType::Bool => write!(f, "bool"),
            DType::String => write!(f, "str"),
            DType::Other(s) => write!(f, "{s}"),
        }
    }
}

fn int_bytes(size: IntSize) -> usize {
    match size {
        IntSize::U1 => 1,
        IntSize::U2 => 2,
        IntSize::U4 => 4,
        IntSize::U8 => 8,
    }
}

impl From<&TypeDescriptor> for DType {
    fn from(td: &TypeDescriptor) -> Self {
        match td {
            TypeDescriptor::Integer(s) => DType::Int(int_bytes(*s)),
            TypeDescriptor::Unsigned(s) => DType::UInt(int_bytes(*s)),
            TypeDescriptor::Float(FloatSize::U4) => DType::Float(4),
            TypeDescriptor::Float(FloatSize::U8) => DType::Float(8),
            TypeDescriptor::Boolean => DType::Bool,
            TypeDescriptor::FixedAscii(_)
            | TypeDescriptor::FixedUnicode(_)
            | TypeDescriptor::VarLenAscii
            | TypeDescriptor::VarLenUnicode => DType::String,
            other => DType::Other(format!("{other}")),
        }
    }
}

/// Splits `/a/b/c` into its non-empty components.
pub(crate) fn components(object: &str) -> impl Iterator<Item = &str> {
    object.split('/').filter(|c| !c.is_empty())
}

/// `/a/b/c` → (`/a/b`, `c`).
pub(crate) fn split_parent(object: &str) -> (String, &str) {
    let parts: Vec<&str> = components(object).collect();
    match parts.split_last() {
        Some((last, parent)) => (format!("/{}", parent.join("/")), last),
        None => ("/".to_owned(), ""),
    }
}

impl H5File {
    /// Opens an existing file read-only.
    pub fn open(path: impl AsRef<Path>) -> Result<Self> {
        let path = path.as_ref().to_path_buf();
        let inner = hdf5::File::open(&path).map_err(|source| H5Error::Open {
            path: path.clone(),
            source,
        })?;
        Ok(Self { inner, path })
    }

    /// Opens an existing file for reading and writing.
    pub fn open_rw(path: impl AsRef<Path>) -> Result<Self> {
        let path = path.as_ref().to_path_buf();
        let inner = hdf5::File::open_rw(&path).map_err(|source| H5Error::Open {
            path: path.clone(),
            source,
        })?;
        Ok(Self { inner, path })
    }

    /// Creates (truncates) a file, with object timestamps off so that its bytes depend only on
    /// what is written into it.
    pub fn create(path: impl AsRef<Path>) -> Result<Self> {
        let path = path.as_ref().to_path_buf();
        let inner = hdf5::File::with_options()
            .with_fcpl(|p| p.obj_track_times(false))
            .create(&path)
            .map_err(|source| H5Error::Create {
                path: path.clone(),
                source,
            })?;
        Ok(Self { inner, path })
    }

    /// The path the file was opened or created with.
    pub fn path(&self) -> &Path {
        &self.path
    }

    pub(crate) fn op_err(
        &self,
        object: &str,
        action: &'static str,
    ) -> impl FnOnce(hdf5::Error) -> H5Error {
        let path = self.path.clone();
        let object = object.to_owned();
        move |source| H5Error::Op {
            path,
            object,
            action,
            source,
        }
    }

    pub(crate) fn missing(&self, object: &str) -> H5Error {
        H5Error::Missing {
            path: self.path.clone(),
            object: object.to_owned(),
        }
    }

    /// Whether a group, dataset or other link exists at `object` (every intermediate group too).
    /// The root `/` always exists.
    pub fn exists(&self, object: &str) -> bool {
        let mut group: hdf5::Group = (*self.inner).clone();
        let parts: Vec<&str> = components(object).collect();
        for (i, part) in parts.iter().enumerate() {
            if !group.link_exists(part) {
                return false;
            }
            if i + 1 < parts.len() {
                match group.group(part) {
                    Ok(g) => group = g,
                    Err(_) => return false,
                }
            }
        }
        true
    }

    /// Whether `object` exists and is a dataset.
    pub fn is_dataset(&self, object: &str) -> bool {
        self.exists(object)
            && matches!(
                self.inner.loc_type_by_name(object),
                Ok(hdf5::LocationType::Dataset)
            )
    }

    /// Opens a group, naming the file and path if it is missing.
    pub(crate) fn group(&self, object: &str) -> Result<hdf5::Group> {
        if components(object).next().is_none() {
            return Ok((*self.inner).clone());
        }
        if !self.exists(object) {
            return Err(self.missing(object));
        }
        self.inner
            .group(object)
            .map_err(self.op_err(object, "open it as a group"))
    }

    /// Opens a dataset, naming the file and path if it is missing.
    pub(crate) fn dataset(&self, object: &str) -> Result<hdf5::Dataset> {
        if !self.exists(object) {
            return Err(self.missing(object));
        }
        self.inner
            .dataset(object)
            .map_err(self.op_err(object, "open it as a dataset"))
    }

    /// The names of the members (groups, datasets) of a group, sorted.
    pub fn members(&self, group: &str) -> Result<Vec<String>> {
        let mut names = self
            .group(group)?
            .member_names()
            .map_err(self.op_err(group, "list its members"))?;
        names.sort();
        Ok(names)
    }

    /// Creates a group and any missing parents (timestamps off); an existing group is kept.
    pub fn create_group(&self, object: &str) -> Result<()> {
        let mut group: hdf5::Group = (*self.inner).clone();
        for part in components(object) {
            group = if group.link_exists(part) {
                group
                    .group(part)
                    .map_err(self.op_err(object, "open it as a group"))?
            } else {
                group
                    .create_group_builder()
                    .obj_track_times(false)
                    .create(part)
                    .map_err(self.op_err(object, "create the group"))?
            };
        }
        Ok(())
    }

    /// The element type of a dataset.
    pub fn dtype(&self, dataset: &str) -> Result<DType> {
        let ds = self.dataset(dataset)?;
        let dt = ds
            .dtype()
            .map_err(self.op_err(dataset, "read its datatype"))?;
        let td = dt
            .to_descriptor()
            .map_err(self.op_err(dataset, "describe its datatype"))?;
        Ok(DType::from(&td))
    }

    /// The shape of a dataset (`[]` for a scalar).
    pub fn shape(&self, dataset: &str) -> Result<Vec<usize>> {
        let ds = self.dataset(dataset)?;
        ds.get_shape()
            .map_err(self.op_err(dataset, "read its shape"))
    }

    /// The length of a 1-D dataset; an error for any other rank.
    pub fn len_1d(&self, dataset: &str) -> Result<usize> {
        let shape = self.shape(dataset)?;
        match shape.as_slice() {
            [n] => Ok(*n),
            _ => Err(H5Error::Shape {
                path: self.path.clone(),
                object: dataset.to_owned(),
                found: shape,
                expected: "a 1-D dataset".to_owned(),
            }),
        }
    }

    /// The chunk shape of a dataset, `None` if it is contiguous.
    pub fn chunk_shape(&self, dataset: &str) -> Result<Option<Vec<usize>>> {
        Ok(self.dataset(dataset)?.chunk())
    }

    /// The compression filters on a dataset's pipeline, in order (empty if none).
    pub fn compression(&self, dataset: &str) -> Result<Vec<Compression>> {
        let ds = self.dataset(dataset)?;
        let dcpl = ds
            .create_plist()
            .map_err(self.op_err(dataset, "read its creation properties"))?;
        Ok(dcpl
            .filters()
            .iter()
            .map(Compression::from_filter)
            .collect())
    }

    /// Writes buffered data to disk.
    pub fn flush(&self) -> Result<()> {
        self.inner
            .flush()
            .map_err(self.op_err("/", "flush the file"))
    }

    /// Flushes and closes the file, reporting any error (dropping closes silently).
    pub fn close(self) -> Result<()> {
        let path = self.path.clone();
        self.inner.close().map_err(|source| H5Error::Op {
            path,
            object: "/".into(),
            action: "close the file",
            source,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn split_parent_handles_root_and_nesting() {
        assert_eq!(split_parent("/a/b/c"), ("/a/b".to_owned(), "c"));
        assert_eq!(split_parent("c"), ("/".to_owned(), "c"));
        assert_eq!(split_parent("/"), ("/".to_owned(), ""));
    }

    #[test]
    fn groups_exist_and_list_members() {
        let dir = tempfile::tempdir().unwrap();
        let f = H5File::create(dir.path().join("g.h5")).unwrap();
        f.create_group("/prophesee/left").unwrap();
        f.create_group("/prophesee/right").unwrap();
        f.create_group("/prophesee/left").unwrap(); // idempotent
        assert!(f.exists("/prophesee/left"));
        assert!(f.exists("prophesee"));
        assert!(f.exists("/"));
        assert!(!f.exists("/prophesee/left/x"));
        assert!(!f.exists("/nothing/at/all"));
        assert_eq!(f.members("/prophesee").unwrap(), vec!["left", "right"]);
        let e = f.members("/nope").unwrap_err().to_string();
        assert!(e.contains("g.h5") && e.contains("/nope"), "{e}");
    }

    #[test]
    fn opening_a_missing_file_names_it() {
        let e = H5File::open("/definitely/not/here.h5")
            .err()
            .unwrap()
            .to_string();
        assert!(e.contains("/definitely/not/here.h5"), "{e}");
    }
}

//! Reading datasets: whole, `[start, end)` hyperslabs (for files of billions of events),
//! chunked streaming ([`Chunks`]), n-D arrays, scalars and strings (data-formats.md §1.6).
//!
//! Element conversion is HDF5's: reading a `u4` dataset as `i64` widens exactly; reading
//! into a narrower type clips, so callers check [`H5File::dtype`] first where that matters.

use std::path::PathBuf;

use hdf5::H5Type;
use hdf5::types::{FixedAscii, FixedUnicode, TypeDescriptor, VarLenAscii, VarLenUnicode};

use crate::error::{H5Error, Result};
use crate::file::H5File;

/// A plain n-D array read from a file: row-major `data` of `shape`.
#[derive(Clone, Debug, PartialEq)]
pub struct NdArray<T> {
    /// The dataset's shape.
    pub shape: Vec<usize>,
    /// The values, row-major (C order), `shape.iter().product()` of them.
    pub data: Vec<T>,
}

/// Streams `[start, end)` of a 1-D dataset as consecutive slices of at most `chunk_len`
/// elements, each item `(first index, values)`. Made by [`H5File::chunks`].
pub struct Chunks<T> {
    ds: hdf5::Dataset,
    file: PathBuf,
    object: String,
    next: usize,
    end: usize,
    chunk_len: usize,
    _t: std::marker::PhantomData<T>,
}

impl<T: H5Type> Iterator for Chunks<T> {
    type Item = Result<(usize, Vec<T>)>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.next >= self.end {
            return None;
        }
        let start = self.next;
        let stop = (start + self.chunk_len).min(self.end);
        self.next = stop;
        Some(
            self.ds
                .read_slice_1d::<T, _>(start..stop)
                .map(|a| (start, a.into_raw_vec_and_offset().0))
                .map_err(|source| H5Error::Op {
                    path: self.file.clone(),
                    object: self.object.clone(),
                    action: "read a slice",
                    source,
                }),
        )
    }
}

impl H5File {
    fn check_range(&self, object: &str, start: usize, end: usize) -> Result<()> {
        let len = self.len_1d(object)?;
        if start > end || end > len {
            return Err(H5Error::Range {
                path: self.path.clone(),
                object: object.to_owned(),
                start,
                end,
                len,
            });
        }
        Ok(())
    }

    /// Reads a whole 1-D dataset.
    pub fn read_1d<T: H5Type>(&self, object: &str) -> Result<Vec<T>> {
        let len = self.len_1d(object)?;
        self.read_slice_1d(object, 0, len)
    }

    /// Reads elements `[start, end)` of a 1-D dataset with a hyperslab selection (only the
    /// chunks overlapping it are read and decompressed).
    pub fn read_slice_1d<T: H5Type>(
        &self,
        object: &str,
        start: usize,
        end: usize,
    ) -> Result<Vec<T>> {
        self.check_range(object, start, end)?;
        if start == end {
            return Ok(Vec::new());
        }
        let ds = self.dataset(object)?;
        let a = ds
            .read_slice_1d::<T, _>(start..end)
            .map_err(self.op_err(object, "read a slice"))?;
        Ok(a.into_raw_vec_and_offset().0)
    }

    /// Streams `[start, end)` of a 1-D dataset in slices of `chunk_len` elements (use a
    /// multiple of the dataset's chunk size to decompress each chunk once).
    pub fn chunks<T: H5Type>(
        &self,
        object: &str,
        start: usize,
        end: usize,
        chunk_len: usize,
    ) -> Result<Chunks<T>> {
        self.check_range(object, start, end)?;
        if chunk_len == 0 {
            return Err(H5Error::Invalid {
                path: self.path.clone(),
                object: object.to_owned(),
                what: "chunk length",
                detail: "0 elements".into(),
            });
        }
        Ok(Chunks {
            ds: self.dataset(object)?,
            file: self.path.clone(),
            object: object.to_owned(),
            next: start,
            end,
            chunk_len,
            _t: std::marker::PhantomData,
        })
    }

    /// Reads a whole dataset of any rank as a plain [`NdArray`].
    pub fn read_nd<T: H5Type>(&self, object: &str) -> Result<NdArray<T>> {
        let ds = self.dataset(object)?;
        let a = ds
            .read_dyn::<T>()
            .map_err(self.op_err(object, "read the data"))?;
        let shape = a.shape().to_vec();
        // read_dyn allocates a fresh C-order array, so the raw vector is row-major.
        Ok(NdArray {
            shape,
            data: a.into_raw_vec_and_offset().0,
        })
    }

    /// Reads an n-D dataset and checks its shape (`expected` in the message on mismatch).
    pub fn read_nd_shape<T: H5Type>(&self, object: &str, shape: &[usize]) -> Result<Vec<T>> {
        let a = self.read_nd::<T>(object)?;
        if a.shape != shape {
            return Err(H5Error::Shape {
                path: self.path.clone(),
                object: object.to_owned(),
                found: a.shape,
                expected: format!("{shape:?}"),
            });
        }
        Ok(a.data)
    }

    /// Reads a scalar dataset (a 1-element 1-D dataset is accepted too, as some writers do).
    pub fn read_scalar<T: H5Type>(&self, object: &str) -> Result<T> {
        let ds = self.dataset(object)?;
        let shape = ds
            .get_shape()
            .map_err(self.op_err(object, "read its shape"))?;
        match shape.as_slice() {
            [] => ds
                .read_scalar::<T>()
                .map_err(self.op_err(object, "read the scalar")),
            [1] => {
                let mut v = self.read_1d::<T>(object)?;
                v.pop().ok_or_else(|| self.missing(object))
            }
            _ => Err(H5Error::Shape {
                path: self.path.clone(),
                object: object.to_owned(),
                found: shape,
                expected: "a scalar".to_owned(),
            }),
        }
    }

    /// Reads a scalar string dataset: variable-length (h5py's `str`) or fixed-length,
    /// ASCII or UTF-8.
    pub fn read_string(&self, object: &str) -> Result<String> {
        let ds = self.dataset(object)?;
        let td = ds
            .dtype()
            .and_then(|d| d.to_descriptor())
            .map_err(self.op_err(object, "read its datatype"))?;
        let read = |e: hdf5::Error| self.op_err(object, "read the string")(e);
        match td {
            TypeDescriptor::VarLenUnicode => Ok(self
                .read_scalar::<VarLenUnicode>(object)?
                .as_str()
                .to_owned()),
            TypeDescriptor::VarLenAscii => {
                Ok(self.read_scalar::<VarLenAscii>(object)?.as_str().to_owned())
            }
            TypeDescriptor::FixedAscii(n) if n <= 256 => ds
                .read_scalar::<FixedAscii<256>>()
                .map(|s| s.as_str().to_owned())
                .map_err(read),
            TypeDescriptor::FixedUnicode(n) if n <= 256 => ds
                .read_scalar::<FixedUnicode<256>>()
                .map(|s| s.as_str().to_owned())
                .map_err(read),
            other => Err(H5Error::DType {
                path: self.path.clone(),
                object: object.to_owned(),
                found: format!("{other}"),
                expected: "a string".to_owned(),
            }),
        }
    }
}

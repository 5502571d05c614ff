//! Reading datasets: whole, `[start, end)` hyperslabs (for files of billions of events),
//! chunked streaming ([`Chunks`]), n-D arrays, scalars and strings (data-formats.md §1.6).
//!
//! Element conversion is HDF5's: reading a `u4` dataset as `i64` widens exactly; reading
//! into a narrower type clips, so callers check [`H5File::dtype`] first where that matters.

use std::path::PathBuf;

use hdf5::{H5Type, Hyperslab, SliceOrIndex};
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
    /// Refuses a read of `elements` values of `T` that no file of this size can hold: shapes
    /// come from the file, and a corrupt one may claim petabytes. The bound allows compression
    /// ratios far beyond LZF's and Blosc-zstd's on real data (4096×), and at least 1 GiB.
    fn check_alloc<T>(&self, object: &str, elements: Option<usize>) -> Result<()> {
        let file_bytes = std::fs::metadata(&self.path).map(|m| m.len()).unwrap_or(0);
        let limit = file_bytes.saturating_mul(4096).max(1 << 30);
        let bytes = elements.and_then(|n| n.checked_mul(std::mem::size_of::<T>().max(1)));
        match bytes {
            Some(b) if (b as u64) <= limit => Ok(()),
            _ => Err(H5Error::Invalid {
                path: self.path.clone(),
                object: object.to_owned(),
                what: "size",
                detail: format!(
                    "{} values of {} bytes cannot come from a file of {file_bytes} bytes (a corrupt shape?)",
                    elements.map_or("more than usize::MAX".to_string(), |n| n.to_string()),
                    std::mem::size_of::<T>()
                ),
            }),
        }
    }

    /// The dataset `object`, with its filter pipeline checked: hdf5-metno 0.15's Blosc filter
    /// dereferences a null name when a (corrupt) pipeline names a compressor that does not
    /// exist, a segmentation fault inside the read. Its pipeline parser refuses such a code,
    /// so a pipeline it cannot parse is an error here, before any chunk is decoded.
    pub(crate) fn readable_dataset(&self, object: &str) -> Result<hdf5::Dataset> {
        let ds = self.dataset(object)?;
        let pipeline = ds.dcpl().and_then(|p| p.get_filters());
        if let Err(e) = pipeline {
            return Err(H5Error::Invalid { path: self.path.clone(), object: object.to_owned(), what: "filter pipeline", detail: e.to_string() });
        }
        Ok(ds)
    }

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
        self.check_alloc::<T>(object, Some(end - start))?;
        let ds = self.readable_dataset(object)?;
        let a = ds
            .read_slice_1d::<T, _>(start..end)
            .map_err(self.op_err(object, "read a slice"))?;
        Ok(a.into_raw_vec_and_offset().0)
    }

    /// Reads rows `[start, end)` (along axis 0) of a dataset of rank ≥ 1 with a hyperslab
    /// selection, row-major: `(end − start) · (product of the trailing dimensions)` values (e.g.
    /// one LiDAR scan of MVSEC's `(S, max_pts, 4)` `velodyne/scans`). Errors name the file, the
    /// object and the range.
    pub fn read_rows<T: H5Type>(&self, object: &str, start: usize, end: usize) -> Result<Vec<T>> {
        let shape = self.shape(object)?;
        let Some(&rows) = shape.first() else {
            return Err(H5Error::Shape {
                path: self.path.clone(),
                object: object.to_owned(),
                found: shape,
                expected: "a dataset with at least one axis".to_owned(),
            });
        };
        if start > end || end > rows {
            return Err(H5Error::Range {
                path: self.path.clone(),
                object: object.to_owned(),
                start,
                end,
                len: rows,
            });
        }
        if start == end || shape[1..].contains(&0) {
            return Ok(Vec::new());
        }
        let row: Option<usize> = shape[1..].iter().try_fold(1usize, |a, &d| a.checked_mul(d));
        self.check_alloc::<T>(object, row.and_then(|r| r.checked_mul(end - start)))?;
        let ds = self.readable_dataset(object)?;
        let mut sel = vec![SliceOrIndex::from(start..end)];
        sel.extend(shape[1..].iter().map(|_| SliceOrIndex::from(..)));
        let a = ds
            .read_slice::<T, _, ndarray::IxDyn>(Hyperslab::from(sel))
            .map_err(self.op_err(object, "read a row slice"))?;
        // A fresh C-order array: the raw vector is row-major.
        Ok(a.into_raw_vec_and_offset().0)
    }

    /// Reads rows `[start, end)` of a 2-D dataset (e.g. MVSEC's `(N, 4)` `davis/left/events`)
    /// through a hyperslab: `(end − start) · columns` values, row-major. Errors name the file,
    /// the object and the range, or the rank if the dataset is not 2-D.
    pub fn read_rows_2d<T: H5Type>(&self, object: &str, start: usize, end: usize) -> Result<Vec<T>> {
        let shape = self.shape(object)?;
        if shape.len() != 2 {
            return Err(H5Error::Shape {
                path: self.path.clone(),
                object: object.to_owned(),
                found: shape,
                expected: "a 2-D dataset".to_owned(),
            });
        }
        self.read_rows(object, start, end)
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
            ds: self.readable_dataset(object)?,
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
        let shape = self.shape(object)?;
        self.check_alloc::<T>(object, shape.iter().try_fold(1usize, |a, &d| a.checked_mul(d)))?;
        let ds = self.readable_dataset(object)?;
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
        let ds = self.readable_dataset(object)?;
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
        let ds = self.readable_dataset(object)?;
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

#[cfg(test)]
mod tests {
    use crate::{DatasetOptions, H5File};

    #[test]
    fn row_slices_of_2d_and_3d_datasets() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("rows.h5");
        let f = H5File::create(&path).unwrap();
        let m: Vec<f64> = (0..40).map(f64::from).collect();
        f.write_nd("/davis/left/events", &[10, 4], &m, &DatasetOptions::chunked(3, crate::Compression::None)).unwrap();
        let c: Vec<f32> = (0..24).map(|v| v as f32).collect();
        f.write_nd("/scans", &[2, 3, 4], &c, &DatasetOptions::default()).unwrap();
        f.write_1d("/flat", &[1i64, 2, 3], &DatasetOptions::default()).unwrap();
        f.close().unwrap();

        let f = H5File::open(&path).unwrap();
        assert_eq!(f.read_rows_2d::<f64>("/davis/left/events", 2, 5).unwrap(), m[8..20].to_vec());
        assert_eq!(f.read_rows_2d::<f64>("/davis/left/events", 9, 10).unwrap(), m[36..40].to_vec());
        assert!(f.read_rows_2d::<f64>("/davis/left/events", 4, 4).unwrap().is_empty());
        assert_eq!(f.read_rows::<f32>("/scans", 1, 2).unwrap(), c[12..24].to_vec());
        assert_eq!(f.read_rows::<i64>("/flat", 1, 3).unwrap(), vec![2, 3]);

        let e = f.read_rows_2d::<f64>("/davis/left/events", 8, 11).unwrap_err().to_string();
        assert!(e.contains("rows.h5") && e.contains("/davis/left/events") && e.contains("[8, 11)"), "{e}");
        let e = f.read_rows_2d::<f64>("/davis/left/events", 5, 3).unwrap_err().to_string();
        assert!(e.contains("[5, 3)"), "{e}");
        let e = f.read_rows_2d::<f32>("/scans", 0, 1).unwrap_err().to_string();
        assert!(e.contains("rows.h5") && e.contains("/scans") && e.contains("2-D"), "{e}");
        let e = f.read_rows_2d::<f64>("/nope", 0, 1).unwrap_err().to_string();
        assert!(e.contains("rows.h5") && e.contains("/nope"), "{e}");
    }
}

#[cfg(test)]
mod size_limits {
    use crate::H5File;

    /// A dataset whose shape claims far more than its file holds (what a corrupt header
    /// looks like) is refused before anything is allocated for it.
    #[test]
    fn a_shape_no_file_can_hold_is_refused_before_allocation() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("claims.h5");
        {
            let f = H5File::create(&path).unwrap();
            // Chunked and never written: the file stays small while the shape says 8 TiB.
            f.inner.new_dataset::<f64>().chunk(1024).shape([1usize << 40]).create("/huge").unwrap();
            f.inner.new_dataset::<f32>().chunk([1024, 4]).shape([1usize << 38, 4]).create("/rows").unwrap();
        }
        let f = H5File::open(&path).unwrap();
        for e in [
            f.read_1d::<f64>("/huge").unwrap_err(),
            f.read_slice_1d::<f64>("/huge", 10, 1 << 39).unwrap_err(),
            f.read_rows::<f32>("/rows", 0, 1 << 37).unwrap_err(),
            f.read_nd::<f32>("/rows").map(|_| ()).unwrap_err(),
        ] {
            let e = e.to_string();
            assert!(e.contains("claims.h5") && e.contains("cannot come from a file of"), "{e}");
        }
        // Small reads of the same datasets still work (the fill value).
        assert_eq!(f.read_slice_1d::<f64>("/huge", 5, 8).unwrap(), vec![0.0; 3]);
    }
}

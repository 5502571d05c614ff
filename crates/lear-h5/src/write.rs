//! Creating datasets: chunking, [`Compression`], written in one go or appended along axis 0
//! ([`Appender`], maxshape unlimited, as M3ED's event datasets: data-formats.md §1.2).

use std::marker::PhantomData;

use hdf5::filters::{Blosc, BloscShuffle, Filter};
use hdf5::{Extent, Extents, H5Type, Hyperslab, SliceOrIndex};
use ndarray::{ArrayView1, ArrayViewD, IxDyn};

use crate::error::{H5Error, Result};
use crate::file::{H5File, split_parent};

/// A dataset's compression filter.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Compression {
    /// No filter.
    None,
    /// LZF (filter 32000) with h5py's client data `[4, 261, chunk_bytes]`: M3ED's only filter
    /// (data-formats.md §1.2).
    Lzf,
    /// Blosc (filter 32001) with the zstd codec: DSEC's `events.h5` uses `clevel = 1` and bit
    /// shuffle, client data `(0, 0, 0, 0, 1, 2, 5)` (data-formats.md §2.2).
    BloscZstd {
        /// Compression level 0–9.
        clevel: u8,
        /// Bit shuffle (`true`, as DSEC) or byte shuffle (`false`).
        bitshuffle: bool,
    },
    /// A filter this crate does not write (gzip, shuffle, other Blosc codecs…), as read from a
    /// file: its description.
    Other(String),
}

impl Compression {
    /// DSEC's setting: Blosc + zstd, clevel 1, bit shuffle (data-formats.md §2.2).
    pub const DSEC: Compression = Compression::BloscZstd {
        clevel: 1,
        bitshuffle: true,
    };

    pub(crate) fn from_filter(filter: &Filter) -> Self {
        match filter {
            Filter::LZF => Compression::Lzf,
            Filter::Blosc(
                Blosc::ZStd,
                clevel,
                shuffle @ (BloscShuffle::Bit | BloscShuffle::Byte),
            ) => Compression::BloscZstd {
                clevel: *clevel,
                bitshuffle: *shuffle == BloscShuffle::Bit,
            },
            other => Compression::Other(format!("{other:?}")),
        }
    }
}

/// How a dataset is laid out: its chunking (in rows of axis 0), compression and growability.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct DatasetOptions {
    /// Rows of axis 0 per chunk (a chunk spans the full trailing dimensions); `None` =
    /// contiguous. Compression needs chunks; it defaults to 65 536 rows then.
    pub chunk_rows: Option<usize>,
    /// The compression filter.
    pub compression: Compression,
    /// Axis 0 unlimited (maxshape `(None, …)`), as M3ED's event datasets; implied by
    /// [`H5File::create_appendable`].
    pub resizable: bool,
}

impl Default for DatasetOptions {
    /// Contiguous, uncompressed, fixed size (M3ED's `ms_map_idx`, calibration arrays).
    fn default() -> Self {
        Self {
            chunk_rows: None,
            compression: Compression::None,
            resizable: false,
        }
    }
}

impl DatasetOptions {
    /// M3ED's event columns: chunks of 40 000, LZF, maxshape unlimited (data-formats.md §1.2).
    pub fn m3ed_events() -> Self {
        Self {
            chunk_rows: Some(40_000),
            compression: Compression::Lzf,
            resizable: true,
        }
    }

    /// DSEC's event columns: Blosc + zstd (clevel 1, bit shuffle). DSEC lets h5py choose the
    /// chunk size (`chunks=True`); we use 16 384 rows (data-formats.md §2.2).
    pub fn dsec_events() -> Self {
        Self {
            chunk_rows: Some(16_384),
            compression: Compression::DSEC,
            resizable: false,
        }
    }

    /// The given chunking and compression, fixed size.
    pub fn chunked(chunk_rows: usize, compression: Compression) -> Self {
        Self {
            chunk_rows: Some(chunk_rows),
            compression,
            resizable: false,
        }
    }
}

/// A dataset being written by appending rows along axis 0 (see [`H5File::create_appendable`]).
pub struct Appender<T> {
    ds: hdf5::Dataset,
    file: std::path::PathBuf,
    object: String,
    row_shape: Vec<usize>,
    row_len: usize,
    rows: usize,
    _t: PhantomData<T>,
}

impl<T: H5Type> Appender<T> {
    /// Appends `data`, a whole number of rows (row-major), growing the dataset.
    pub fn append(&mut self, data: &[T]) -> Result<()> {
        let err = |action| {
            let (file, object) = (self.file.clone(), self.object.clone());
            move |source| H5Error::Op {
                path: file,
                object,
                action,
                source,
            }
        };
        if self.row_len == 0 || !data.len().is_multiple_of(self.row_len) {
            return Err(H5Error::RowSize {
                path: self.file.clone(),
                object: self.object.clone(),
                len: data.len(),
                row: self.row_len,
            });
        }
        let new_rows = data.len() / self.row_len;
        if new_rows == 0 {
            return Ok(());
        }
        let end = self.rows + new_rows;
        let mut shape = vec![end];
        shape.extend_from_slice(&self.row_shape);
        self.ds
            .resize(shape.as_slice())
            .map_err(err("grow the dataset"))?;
        let mut view_shape = vec![new_rows];
        view_shape.extend_from_slice(&self.row_shape);
        let view =
            ArrayViewD::from_shape(IxDyn(&view_shape), data).map_err(|e| H5Error::Invalid {
                path: self.file.clone(),
                object: self.object.clone(),
                what: "row shape",
                detail: e.to_string(),
            })?;
        let mut sel = vec![SliceOrIndex::from(self.rows..end)];
        sel.extend(self.row_shape.iter().map(|_| SliceOrIndex::from(..)));
        self.ds
            .write_slice(view, Hyperslab::from(sel))
            .map_err(err("write appended rows"))?;
        self.rows = end;
        Ok(())
    }

    /// Rows written so far.
    pub fn rows(&self) -> usize {
        self.rows
    }
}

impl H5File {
    fn build_dataset<T: H5Type>(
        &self,
        object: &str,
        shape: &[usize],
        opts: &DatasetOptions,
        growable: bool,
    ) -> Result<hdf5::Dataset> {
        let (parent, name) = split_parent(object);
        if name.is_empty() {
            return Err(H5Error::Invalid {
                path: self.path.clone(),
                object: object.to_owned(),
                what: "dataset path",
                detail: "empty name".into(),
            });
        }
        self.create_group(&parent)?;
        let group = self.group(&parent)?;
        let resizable = growable || opts.resizable;
        let rows = shape.first().copied().unwrap_or(1);
        let needs_chunks = resizable || opts.compression != Compression::None;
        let chunk_rows = match opts.chunk_rows {
            Some(0) => {
                return Err(H5Error::Invalid {
                    path: self.path.clone(),
                    object: object.to_owned(),
                    what: "chunk size",
                    detail: "0 rows".into(),
                });
            }
            Some(c) => Some(c),
            None if needs_chunks => Some(65_536),
            None => None,
        };
        // A fixed-size dataset cannot have chunks longer than itself; an empty one is made
        // growable instead, since HDF5 rejects zero-sized chunks.
        let resizable = resizable || (chunk_rows.is_some() && rows == 0);
        let chunk_rows = chunk_rows.map(|c| if resizable { c } else { c.min(rows.max(1)) });
        let extents: Extents = if shape.is_empty() {
            Extents::Scalar
        } else {
            let mut ext = vec![if resizable {
                Extent::resizable(rows)
            } else {
                Extent::fixed(rows)
            }];
            ext.extend(shape[1..].iter().map(|&d| Extent::fixed(d)));
            Extents::Simple(ext.into())
        };
        let mut builder = group.new_dataset::<T>().obj_track_times(false);
        if let Some(c) = chunk_rows {
            let mut chunk = vec![c];
            chunk.extend(shape.iter().skip(1).map(|&d| d.max(1)));
            builder = builder.chunk(chunk);
        }
        builder = match &opts.compression {
            Compression::None => builder,
            Compression::Lzf => builder.lzf(),
            Compression::BloscZstd { clevel, bitshuffle } => builder.blosc_zstd(
                *clevel,
                if *bitshuffle {
                    BloscShuffle::Bit
                } else {
                    BloscShuffle::Byte
                },
            ),
            Compression::Other(desc) => {
                return Err(H5Error::Invalid {
                    path: self.path.clone(),
                    object: object.to_owned(),
                    what: "compression",
                    detail: format!("cannot write filter {desc}"),
                });
            }
        };
        builder
            .shape(extents)
            .create(name)
            .map_err(self.op_err(object, "create the dataset"))
    }

    /// Creates a dataset of `T` growing along axis 0, each row of `row_shape` (`&[]` for 1-D),
    /// maxshape unlimited on axis 0; write it with [`Appender::append`].
    pub fn create_appendable<T: H5Type>(
        &self,
        object: &str,
        row_shape: &[usize],
        opts: &DatasetOptions,
    ) -> Result<Appender<T>> {
        let mut shape = vec![0];
        shape.extend_from_slice(row_shape);
        let ds = self.build_dataset::<T>(object, &shape, opts, true)?;
        Ok(self.appender(ds, object, row_shape, 0))
    }

    /// The appender of `ds` (`object` of this file), after its first `rows` rows.
    fn appender<T: H5Type>(&self, ds: hdf5::Dataset, object: &str, row_shape: &[usize], rows: usize) -> Appender<T> {
        Appender {
            ds,
            file: self.path.clone(),
            object: object.to_owned(),
            row_shape: row_shape.to_vec(),
            row_len: row_shape.iter().product(),
            rows,
            _t: PhantomData,
        }
    }

    /// Reopens a dataset made by [`H5File::create_appendable`] (a file opened with
    /// [`H5File::open_rw`]) to go on appending after its first `rows` rows: rows past them
    /// (written after a checkpoint by a run that was then killed) are cut off. Errors when the
    /// dataset is not growable, holds another type or row shape, or has fewer than `rows` rows.
    pub fn resume_appendable<T: H5Type>(
        &self,
        object: &str,
        row_shape: &[usize],
        rows: usize,
    ) -> Result<Appender<T>> {
        // Its filter pipeline is checked like a read's: cutting it back decodes the edge chunk.
        let ds = self.readable_dataset(object)?;
        let found = ds
            .dtype()
            .and_then(|dt| dt.to_descriptor())
            .map_err(self.op_err(object, "read its datatype"))?;
        let expected = T::type_descriptor();
        if found != expected {
            return Err(H5Error::DType {
                path: self.path.clone(),
                object: object.to_owned(),
                found: format!("{found}"),
                expected: format!("{expected}"),
            });
        }
        let shape = ds.shape();
        if !ds.is_resizable() || shape.len() != row_shape.len() + 1 || shape[1..] != *row_shape || shape[0] < rows {
            return Err(H5Error::Shape {
                path: self.path.clone(),
                object: object.to_owned(),
                found: shape,
                expected: format!("a growable dataset of at least {rows} rows of {row_shape:?}"),
            });
        }
        let mut kept = vec![rows];
        kept.extend_from_slice(row_shape);
        ds.resize(kept.as_slice())
            .map_err(self.op_err(object, "cut the dataset back"))?;
        Ok(self.appender(ds, object, row_shape, rows))
    }

    /// Writes a whole 1-D dataset in one go.
    pub fn write_1d<T: H5Type>(
        &self,
        object: &str,
        data: &[T],
        opts: &DatasetOptions,
    ) -> Result<()> {
        let ds = self.build_dataset::<T>(object, &[data.len()], opts, false)?;
        if !data.is_empty() {
            ds.write_slice(ArrayView1::from(data), 0..data.len())
                .map_err(self.op_err(object, "write the data"))?;
        }
        Ok(())
    }

    /// Writes a whole n-D dataset (row-major `data` of `shape`), e.g. a 4×4 `f64` transform,
    /// K×4×4 poses, the `(2,)` resolution or a stack of `f32` images.
    pub fn write_nd<T: H5Type>(
        &self,
        object: &str,
        shape: &[usize],
        data: &[T],
        opts: &DatasetOptions,
    ) -> Result<()> {
        let n: usize = shape.iter().product();
        if n != data.len() || shape.is_empty() {
            return Err(H5Error::Shape {
                path: self.path.clone(),
                object: object.to_owned(),
                found: vec![data.len()],
                expected: format!("{n} values of a shape {shape:?} with at least one axis"),
            });
        }
        let ds = self.build_dataset::<T>(object, shape, opts, false)?;
        if n > 0 {
            let view =
                ArrayViewD::from_shape(IxDyn(shape), data).map_err(|e| H5Error::Invalid {
                    path: self.path.clone(),
                    object: object.to_owned(),
                    what: "shape",
                    detail: e.to_string(),
                })?;
            ds.write(view)
                .map_err(self.op_err(object, "write the data"))?;
        }
        Ok(())
    }

    /// Writes a scalar dataset (e.g. DSEC's `t_offset`, i64).
    pub fn write_scalar<T: H5Type>(&self, object: &str, value: &T) -> Result<()> {
        let ds = self.build_dataset::<T>(object, &[], &DatasetOptions::default(), false)?;
        ds.write_scalar(value)
            .map_err(self.op_err(object, "write the scalar"))
    }

    /// Writes a scalar variable-length UTF-8 string dataset, as h5py writes a Python `str`
    /// (M3ED's `calib/camera_model = "pinhole"`).
    pub fn write_string(&self, object: &str, value: &str) -> Result<()> {
        let v: hdf5::types::VarLenUnicode =
            value
                .parse()
                .map_err(|e: hdf5::types::StringError| H5Error::Invalid {
                    path: self.path.clone(),
                    object: object.to_owned(),
                    what: "string",
                    detail: e.to_string(),
                })?;
        self.write_scalar(object, &v)
    }
}

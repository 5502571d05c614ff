//! The one HDF5 module: typed, chunked reads and writes of M3ED/DSEC-layout files (hdf5-metno)
#![warn(missing_docs)]

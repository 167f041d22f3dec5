//! Input/output at the edge: HDF5 run files (written to a temporary name, then renamed).
//! The only module that knows HDF5.

mod h5;

pub use h5::{H5Error, H5Writer};

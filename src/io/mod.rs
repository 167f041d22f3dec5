//! Input/output at the edge: HDF5 run files (written to a temporary name, then renamed).
//! The only module that knows HDF5 and Rerun.

mod atomic;
mod compact;
mod h5;
pub mod plots;
#[cfg(feature = "rerun")]
pub mod rerun_sink;
mod run_file;

pub use atomic::{temp_path, write_atomic};
pub use compact::{BackgroundCompressor, CompactSeries, Precompressed};
pub use h5::{
    FileKind, H5Error, H5Writer, file_kind, read_attr_f64, read_attr_string, read_attr_u64,
    read_complex, read_vector, run_status,
};
pub use run_file::{RunFileInfo, read_run};

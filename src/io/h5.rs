//! A small HDF5 writer: nested groups on demand, `units` on every dataset, complex data
//! as h5py stores it (compound {r, i}), atomic commit by rename.

use super::compact::{CompactSeries, DEFLATE_LEVEL, Precompressed, compress_all};
use hdf5::types::VarLenUnicode;
use ndarray::Array2;
use num_complex::Complex64;
use std::path::{Path, PathBuf};
use std::str::FromStr;
use thiserror::Error;

#[derive(Debug, Error)]
pub enum H5Error {
    #[error("HDF5 error writing {file}: {source}")]
    Hdf5 {
        file: String,
        #[source]
        source: hdf5::Error,
    },
    #[error("cannot create {file}: {source}")]
    Io {
        file: String,
        #[source]
        source: std::io::Error,
    },
    #[error("{file}: {message}")]
    Other { file: String, message: String },
    /// An input file that is not there (bad input).
    #[error("{file}: no such file")]
    Missing { file: String },
    /// An input that is not a regular file: HDF5 opening a FIFO waited for a writer
    /// forever, deaf to SIGTERM (bad input).
    #[error("{file}: not a regular file (a device, FIFO or socket is not read)")]
    NotRegular { file: String },
    /// An input file that is not HDF5, or lacks what is asked of it (bad input).
    #[error("cannot read {file} (not an HDF5 file written by bench, or it lacks this item)")]
    Read {
        file: String,
        #[source]
        source: hdf5::Error,
    },
}

/// The `storage` attribute of compact datasets.
const COMPACT_STORAGE: &str = "float32 + shuffle + deflate 1";

/// Rows × samples as one array (rows shorter than `n` are zero-padded).
fn rows_array(rows: &[Vec<f64>], n: usize) -> Array2<f64> {
    let mut a = Array2::<f64>::zeros((rows.len(), n));
    for (i, r) in rows.iter().enumerate() {
        for (j, v) in r.iter().take(n).enumerate() {
            a[(i, j)] = *v;
        }
    }
    a
}

mod chunk_io {
    //! Direct chunk writes (HDF5 ≥ 1.10.3, main library).
    use std::ffi::{c_int, c_void};
    unsafe extern "C" {
        pub fn H5Dwrite_chunk(
            dset_id: i64,
            dxpl_id: i64,
            filters: u32,
            offset: *const u64,
            data_size: usize,
            buf: *const c_void,
        ) -> c_int;
    }
}

#[cfg(not(no_hdf5_hl))]
mod ds {
    //! HDF5 dimension scales (high-level library, linked by `build.rs`).
    use std::ffi::{c_char, c_int, c_uint};
    unsafe extern "C" {
        pub fn H5DSset_scale(dsid: i64, dimname: *const c_char) -> c_int;
        pub fn H5DSattach_scale(did: i64, dsid: i64, idx: c_uint) -> c_int;
    }
}

/// Writes one HDF5 file under a temporary name; [`H5Writer::commit`] renames it into
/// place. Dropped without commit, the temporary file is removed.
pub struct H5Writer {
    file: Option<hdf5::File>,
    tmp: PathBuf,
    dest: PathBuf,
}

impl H5Writer {
    /// Start writing `dest` (parent folders are created).
    pub fn create(dest: &Path) -> Result<Self, H5Error> {
        let name = dest.display().to_string();
        if let Some(parent) = dest.parent().filter(|p| !p.as_os_str().is_empty()) {
            std::fs::create_dir_all(parent).map_err(|source| H5Error::Io {
                file: name.clone(),
                source,
            })?;
        }
        if dest.file_name().is_none() {
            return Err(H5Error::Other {
                file: name,
                message: "not a file name".into(),
            });
        }
        let tmp = super::temp_path(dest, "");
        let file =
            hdf5::File::create(&tmp).map_err(|source| H5Error::Hdf5 { file: name, source })?;
        Ok(Self {
            file: Some(file),
            tmp,
            dest: dest.to_path_buf(),
        })
    }

    fn err(&self, source: hdf5::Error) -> H5Error {
        H5Error::Hdf5 {
            file: self.dest.display().to_string(),
            source,
        }
    }

    fn file(&self) -> Result<&hdf5::File, H5Error> {
        self.file.as_ref().ok_or_else(|| H5Error::Other {
            file: self.dest.display().to_string(),
            message: "already committed".into(),
        })
    }

    /// The group at `path` ("/a/b"), created as needed.
    fn group(&self, path: &str) -> Result<hdf5::Group, H5Error> {
        let f = self.file()?;
        let mut g: hdf5::Group = f.group("/").map_err(|e| self.err(e))?;
        for part in path.split('/').filter(|s| !s.is_empty()) {
            g = match g.group(part) {
                Ok(x) => x,
                Err(_) => g.create_group(part).map_err(|e| self.err(e))?,
            };
        }
        Ok(g)
    }

    fn split(path: &str) -> (&str, &str) {
        match path.rfind('/') {
            Some(i) => (&path[..i], &path[i + 1..]),
            None => ("", path),
        }
    }

    fn units(&self, ds: &hdf5::Dataset, units: &str) -> Result<(), H5Error> {
        let u = VarLenUnicode::from_str(units).map_err(|e| H5Error::Other {
            file: self.dest.display().to_string(),
            message: format!("bad units string: {e}"),
        })?;
        ds.new_attr::<VarLenUnicode>()
            .create("units")
            .and_then(|a| a.write_scalar(&u))
            .map_err(|e| self.err(e))
    }

    /// 1-D float dataset with units.
    pub fn vector(&self, path: &str, data: &[f64], units: &str) -> Result<(), H5Error> {
        let (g, name) = Self::split(path);
        let grp = self.group(g)?;
        let ds = grp
            .new_dataset_builder()
            .with_data(data)
            .create(name)
            .map_err(|e| self.err(e))?;
        self.units(&ds, units)
    }

    /// 1-D float dataset stored compactly: as float32 (24-bit mantissa, 6e-8 relative:
    /// below every transducer's ADC step and far below anything measurable on the model
    /// channels), chunked (64 Ki samples), byte-shuffled and deflated (zlib level 1).
    /// HDF5 readers convert it back to float64 on request (h5py `astype`, MATLAB
    /// `h5read` returns single). Measured on a 40 s Kobe 3story run: smaller than HDF5's
    /// scale-offset filter at the same decimals, in about half the time (that filter calls
    /// `pow` per value).
    pub fn vector_compact(&self, path: &str, data: &[f64], units: &str) -> Result<(), H5Error> {
        self.compact(&[CompactSeries {
            path,
            rows: vec![data],
            n: data.len(),
            units,
            matrix: false,
        }])
    }

    /// 2-D float dataset (rows × samples), stored as [`H5Writer::vector_compact`].
    pub fn matrix_compact(
        &self,
        path: &str,
        rows: &[Vec<f64>],
        n: usize,
        units: &str,
    ) -> Result<(), H5Error> {
        self.compact(&[CompactSeries {
            path,
            rows: rows.iter().map(|r| r.as_slice()).collect(),
            n,
            units,
            matrix: true,
        }])
    }

    /// Several compact datasets at once (as [`H5Writer::vector_compact`]): their chunks are
    /// compressed on every core, then written in order. The file does not depend on the
    /// thread count.
    pub fn compact(&self, series: &[CompactSeries]) -> Result<(), H5Error> {
        self.compact_with(series, None)
    }

    /// As [`H5Writer::compact`], taking the chunks `pre` made ahead from the same bytes
    /// (see [`BackgroundCompressor`]); the file is the same either way.
    ///
    /// [`BackgroundCompressor`]: super::BackgroundCompressor
    pub fn compact_with(
        &self,
        series: &[CompactSeries],
        pre: Option<Precompressed>,
    ) -> Result<(), H5Error> {
        let (empty, full): (Vec<&CompactSeries>, Vec<&CompactSeries>) =
            series.iter().partition(|x| x.n == 0 || x.rows.is_empty());
        for x in empty {
            let owned: Vec<Vec<f64>> = x.rows.iter().map(|r| r.to_vec()).collect();
            match x.matrix {
                true => self.matrix(x.path, &owned, x.n, x.units)?,
                false => self.vector(x.path, &[], x.units)?,
            }
        }
        let chunks = compress_all(&full, pre).map_err(|source| H5Error::Io {
            file: self.dest.display().to_string(),
            source,
        })?;
        for (x, ch) in full.iter().zip(chunks) {
            self.write_chunks(x, &ch)?;
        }
        Ok(())
    }

    /// Create `x`'s dataset with the shuffle + deflate pipeline and store its finished
    /// chunks directly.
    fn write_chunks(&self, x: &CompactSeries, chunks: &[Vec<u8>]) -> Result<(), H5Error> {
        let (g, name) = Self::split(x.path);
        let grp = self.group(g)?;
        let len = x.chunk_len();
        let b = grp.new_dataset::<f32>();
        let ds = match x.matrix {
            true => b.shape((x.rows.len(), x.n)).chunk((1, len)),
            false => b.shape(x.n).chunk(len),
        }
        .shuffle()
        .deflate(DEFLATE_LEVEL as u8)
        .create(name)
        .map_err(|e| self.err(e))?;
        let per = x.chunks_per_row();
        for (j, bytes) in chunks.iter().enumerate() {
            let (r, c) = ((j / per) as u64, ((j % per) * len) as u64);
            let offset: Vec<u64> = if x.matrix { vec![r, c] } else { vec![c] };
            // SAFETY: `ds` is a live chunked dataset of the open file whose rank equals
            // `offset.len()`; `bytes` is one whole chunk passed through the dataset's own
            // filters (filter mask 0) and outlives the call, which is serialised with the
            // rest of the HDF5 library through hdf5-metno's global lock.
            let rc = hdf5::sync::sync(|| unsafe {
                chunk_io::H5Dwrite_chunk(
                    ds.id(),
                    0,
                    0,
                    offset.as_ptr(),
                    bytes.len(),
                    bytes.as_ptr().cast(),
                )
            });
            if rc < 0 {
                return Err(H5Error::Other {
                    file: self.dest.display().to_string(),
                    message: format!("cannot write chunk {j} of {}", x.path),
                });
            }
        }
        self.attr_on(&ds, "storage", COMPACT_STORAGE)?;
        self.units(&ds, x.units)
    }

    /// Make the 1-D dataset `scale` (e.g. `/time_s`) a dimension scale and attach it to
    /// dimension `dim` of each dataset in `targets`, so netCDF-aware readers (xarray)
    /// get the axis. Without HDF5's high-level library this writes nothing.
    pub fn attach_scale(
        &self,
        scale: &str,
        name: &str,
        targets: &[(&str, u32)],
    ) -> Result<(), H5Error> {
        #[cfg(not(no_hdf5_hl))]
        {
            let f = self.file()?;
            let sc = f.dataset(scale).map_err(|e| self.err(e))?;
            let cname = std::ffi::CString::new(name).map_err(|e| H5Error::Other {
                file: self.dest.display().to_string(),
                message: format!("dimension name {name}: {e}"),
            })?;
            let fail = |what: &str| H5Error::Other {
                file: self.dest.display().to_string(),
                message: format!("cannot {what}"),
            };
            // SAFETY: both ids are live datasets of the open file (held by `sc` and `d`
            // for the duration of the call); calls are serialised with the rest of the
            // HDF5 library through hdf5-metno's global lock.
            let rc = hdf5::sync::sync(|| unsafe { ds::H5DSset_scale(sc.id(), cname.as_ptr()) });
            if rc < 0 {
                return Err(fail(&format!("make {scale} a dimension scale")));
            }
            for (t, dim) in targets {
                let d = f.dataset(t).map_err(|e| self.err(e))?;
                let rc =
                    hdf5::sync::sync(|| unsafe { ds::H5DSattach_scale(d.id(), sc.id(), *dim) });
                if rc < 0 {
                    return Err(fail(&format!("attach {scale} to {t}")));
                }
            }
        }
        #[cfg(no_hdf5_hl)]
        let _ = (scale, name, targets);
        Ok(())
    }

    fn attr_on(&self, ds: &hdf5::Dataset, key: &str, value: &str) -> Result<(), H5Error> {
        let v = VarLenUnicode::from_str(value).map_err(|e| H5Error::Other {
            file: self.dest.display().to_string(),
            message: format!("attribute {key}: {e}"),
        })?;
        ds.new_attr::<VarLenUnicode>()
            .create(key)
            .and_then(|a| a.write_scalar(&v))
            .map_err(|e| self.err(e))
    }

    /// 2-D float dataset (rows × samples) with units; an empty list gives shape (0, n).
    pub fn matrix(
        &self,
        path: &str,
        rows: &[Vec<f64>],
        n: usize,
        units: &str,
    ) -> Result<(), H5Error> {
        let (g, name) = Self::split(path);
        let grp = self.group(g)?;
        let a = rows_array(rows, n);
        let ds = grp
            .new_dataset_builder()
            .with_data(&a)
            .create(name)
            .map_err(|e| self.err(e))?;
        self.units(&ds, units)
    }

    /// 1-D complex dataset (compound {r, i}, as h5py) with units.
    pub fn complex(&self, path: &str, data: &[Complex64], units: &str) -> Result<(), H5Error> {
        let (g, name) = Self::split(path);
        let grp = self.group(g)?;
        let ds = grp
            .new_dataset_builder()
            .with_data(data)
            .create(name)
            .map_err(|e| self.err(e))?;
        self.units(&ds, units)
    }

    /// String attribute on the group at `path`.
    pub fn attr_str(&self, path: &str, key: &str, value: &str) -> Result<(), H5Error> {
        let g = self.group(path)?;
        let v = VarLenUnicode::from_str(value).map_err(|e| H5Error::Other {
            file: self.dest.display().to_string(),
            message: format!("attribute {key}: {e}"),
        })?;
        g.new_attr::<VarLenUnicode>()
            .create(key)
            .and_then(|a| a.write_scalar(&v))
            .map_err(|e| self.err(e))
    }

    /// Scalar attribute of any HDF5 type on the group at `path`.
    fn attr_scalar<T: hdf5::H5Type>(&self, path: &str, key: &str, value: T) -> Result<(), H5Error> {
        let g = self.group(path)?;
        g.new_attr::<T>()
            .create(key)
            .and_then(|a| a.write_scalar(&value))
            .map_err(|e| self.err(e))
    }

    /// Float attribute on the group at `path`.
    pub fn attr_f64(&self, path: &str, key: &str, value: f64) -> Result<(), H5Error> {
        self.attr_scalar(path, key, value)
    }

    /// Integer attribute on the group at `path`.
    pub fn attr_u64(&self, path: &str, key: &str, value: u64) -> Result<(), H5Error> {
        self.attr_scalar(path, key, value)
    }

    /// 1-D float array attribute on the group at `path`.
    pub fn attr_f64_array(&self, path: &str, key: &str, values: &[f64]) -> Result<(), H5Error> {
        let g = self.group(path)?;
        g.new_attr::<f64>()
            .shape(values.len())
            .create(key)
            .and_then(|a| a.write(values))
            .map_err(|e| self.err(e))
    }

    /// Flatten a JSON object into attributes of `path` (numbers → f64, arrays of numbers →
    /// f64 arrays, rest → strings).
    pub fn attrs_json(&self, path: &str, obj: &serde_json::Value) -> Result<(), H5Error> {
        if let Some(m) = obj.as_object() {
            for (k, v) in m {
                match v {
                    serde_json::Value::Number(n) => {
                        self.attr_f64(path, k, n.as_f64().unwrap_or(f64::NAN))?
                    }
                    serde_json::Value::String(s) => self.attr_str(path, k, s)?,
                    serde_json::Value::Array(a) if a.iter().all(|x| x.is_number()) => {
                        let v: Vec<f64> = a.iter().filter_map(|x| x.as_f64()).collect();
                        self.attr_f64_array(path, k, &v)?
                    }
                    other => self.attr_str(path, k, &other.to_string())?,
                }
            }
        }
        Ok(())
    }

    /// Close and rename into place.
    pub fn commit(mut self) -> Result<PathBuf, H5Error> {
        if let Some(f) = self.file.take() {
            let name = self.dest.display().to_string();
            f.close().map_err(|source| H5Error::Hdf5 {
                file: name.clone(),
                source,
            })?;
            // On disk before it gets its name: a crash after the rename never leaves a
            // truncated file under it.
            std::fs::File::open(&self.tmp)
                .and_then(|f| f.sync_all())
                .map_err(|source| H5Error::Io {
                    file: name.clone(),
                    source,
                })?;
            std::fs::rename(&self.tmp, &self.dest)
                .map_err(|source| H5Error::Io { file: name, source })?;
        }
        Ok(self.dest.clone())
    }
}

impl Drop for H5Writer {
    fn drop(&mut self) {
        if let Some(f) = self.file.take() {
            drop(f);
            let _ = std::fs::remove_file(&self.tmp);
        }
    }
}

/// Open an input file: a missing one is named as missing, not as "not HDF5", and anything
/// but a regular file is refused before HDF5 opens it (a FIFO would block the open).
pub(crate) fn open_input(path: &Path) -> Result<hdf5::File, H5Error> {
    let name = path.display().to_string();
    if !path.exists() {
        return Err(H5Error::Missing { file: name });
    }
    if !path.is_file() {
        return Err(H5Error::NotRegular { file: name });
    }
    hdf5::File::open(path).map_err(|source| H5Error::Read { file: name, source })
}

/// What a bench HDF5 file holds, by its groups.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FileKind {
    /// A run (`bench run --out`, `compare`, `sweep`, `iterate`'s runs, which hold their drive).
    Run,
    /// A drive (`bench iterate`'s DIR/drive.h5).
    Drive,
    /// An identification (`bench identify`).
    Identification,
    /// HDF5 that bench did not write.
    Foreign,
}

impl FileKind {
    /// "a run file", "an identification file (from `bench identify`)", ….
    pub fn describe(self) -> &'static str {
        match self {
            FileKind::Run => "a run file",
            FileKind::Drive => "a drive file (from `bench iterate`)",
            FileKind::Identification => "an identification file (from `bench identify`)",
            FileKind::Foreign => "an HDF5 file bench did not write",
        }
    }
}

/// What the file at `path` holds; `None` when it cannot be opened as HDF5 at all.
pub fn file_kind(path: &Path) -> Option<FileKind> {
    open_input(path).ok().map(|f| kind_of(&f))
}

/// What an open file holds.
pub(crate) fn kind_of(f: &hdf5::File) -> FileKind {
    let has = |g: &str| f.group(g).is_ok();
    if has("/metrics") || has("/reference") {
        FileKind::Run
    } else if has("/drive") {
        FileKind::Drive
    } else if has("/identification") {
        FileKind::Identification
    } else {
        FileKind::Foreign
    }
}

/// Read a 1-D dataset of any HDF5 element type.
fn read_dataset<T: hdf5::H5Type>(path: &Path, dataset: &str) -> Result<Vec<T>, H5Error> {
    let name = path.display().to_string();
    let f = open_input(path)?;
    f.dataset(dataset)
        .and_then(|d| d.read_raw())
        .map_err(|source| H5Error::Read {
            file: format!("{name}:{dataset}"),
            source,
        })
}

/// Read a float vector dataset.
pub fn read_vector(path: &Path, dataset: &str) -> Result<Vec<f64>, H5Error> {
    read_dataset(path, dataset)
}

/// Read a complex vector dataset (h5py compound {r, i}).
pub fn read_complex(path: &Path, dataset: &str) -> Result<Vec<Complex64>, H5Error> {
    read_dataset(path, dataset)
}

/// The `status` attribute of a run file (`completed`, `tripped`, `interrupted`), if the
/// file is an HDF5 file that has one.
pub fn run_status(path: &Path) -> Option<String> {
    open_input(path)
        .ok()?
        .attr("status")
        .and_then(|a| a.read_scalar::<VarLenUnicode>())
        .ok()
        .map(|s| s.as_str().to_string())
}

/// Read a float attribute of a group.
pub fn read_attr_f64(path: &Path, group: &str, key: &str) -> Result<f64, H5Error> {
    read_attr(path, group, key)
}

/// Read a string attribute of a group.
pub fn read_attr_string(path: &Path, group: &str, key: &str) -> Result<String, H5Error> {
    read_attr::<VarLenUnicode>(path, group, key).map(|s| s.as_str().to_string())
}

/// Read an integer attribute of a group.
pub fn read_attr_u64(path: &Path, group: &str, key: &str) -> Result<u64, H5Error> {
    read_attr(path, group, key)
}

fn read_attr<T: hdf5::H5Type>(path: &Path, group: &str, key: &str) -> Result<T, H5Error> {
    let name = path.display().to_string();
    let f = open_input(path)?;
    f.group(group)
        .and_then(|g| g.attr(key))
        .and_then(|a| a.read_scalar())
        .map_err(|source| H5Error::Read {
            file: format!("{name}:{group}@{key}"),
            source,
        })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A committed file appears under its name; an uncommitted one leaves nothing behind.
    #[test]
    fn commit_renames_and_drop_cleans_up() {
        let dir = tempfile::tempdir().expect("tmp");
        let p = dir.path().join("a.h5");
        let w = H5Writer::create(&p).expect("create");
        w.vector("/x/y", &[1.0, 2.0], "m").expect("write");
        w.complex("/z", &[Complex64::new(1.0, -1.0)], "m/V")
            .expect("complex");
        w.commit().expect("commit");
        assert!(p.exists());
        let f = hdf5::File::open(&p).expect("open");
        let v: Vec<f64> = f.dataset("x/y").and_then(|d| d.read_raw()).expect("read");
        assert_eq!(v, vec![1.0, 2.0]);
        let q = dir.path().join("b.h5");
        {
            let w = H5Writer::create(&q).expect("create");
            w.vector("/x", &[1.0], "m").expect("write");
        }
        assert!(!q.exists());
        assert_eq!(
            std::fs::read_dir(dir.path()).expect("ls").count(),
            1,
            "no temp file left"
        );
    }
}

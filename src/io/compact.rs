//! The chunks of compact datasets, made outside HDF5: each chunk of 64 Ki samples is
//! converted to float32, byte-shuffled and zlib-compressed exactly as HDF5's shuffle and
//! deflate filters store it, on every core at once; the writer then hands the finished
//! chunks to `H5Dwrite_chunk`. HDF5's own pipeline compresses one chunk at a time with
//! zlib, which took a third of a whole `bench run` (README, "Performance").

use rayon::prelude::*;
use std::collections::HashMap;
use std::io::Write;
use std::sync::mpsc;

/// Samples per chunk (the last one is zero-padded, as HDF5 stores edge chunks).
pub(crate) const CHUNK_SAMPLES: usize = 1 << 14;

/// zlib level of compact datasets: 1 writes a whole Kobe 3story run (160 s) about as small
/// as 4 does, in a fraction of the time (README, "Run files").
pub(crate) const DEFLATE_LEVEL: u32 = 1;

/// One compact dataset: `rows` series of `n` samples (rows shorter than `n` are
/// zero-padded). A vector is one row written as a 1-D dataset.
pub struct CompactSeries<'a> {
    pub path: &'a str,
    pub rows: Vec<&'a [f64]>,
    pub n: usize,
    pub units: &'a str,
    pub matrix: bool,
}

impl CompactSeries<'_> {
    /// Samples per chunk along the time axis.
    pub fn chunk_len(&self) -> usize {
        self.n.min(CHUNK_SAMPLES)
    }

    /// Chunks per row.
    pub fn chunks_per_row(&self) -> usize {
        self.n.div_ceil(self.chunk_len().max(1))
    }
}

/// The bytes HDF5's shuffle filter makes of `chunk_len` float32 samples of `row` from
/// `start` (zero past the row's end): byte k of every sample, for k = 0..4 in turn.
fn shuffled_chunk(row: &[f64], start: usize, chunk_len: usize) -> Vec<u8> {
    let mut out = vec![0u8; 4 * chunk_len];
    let end = row.len().min(start + chunk_len);
    for (i, &x) in row.get(start..end).unwrap_or(&[]).iter().enumerate() {
        let b = (x as f32).to_le_bytes();
        for (k, byte) in b.iter().enumerate() {
            out[k * chunk_len + i] = *byte;
        }
    }
    out
}

/// A zlib stream (what HDF5's deflate filter stores) of `data`.
fn deflate(data: &[u8]) -> std::io::Result<Vec<u8>> {
    let mut e = flate2::write::ZlibEncoder::new(
        Vec::with_capacity(data.len() / 2),
        flate2::Compression::new(DEFLATE_LEVEL),
    );
    e.write_all(data)?;
    // Kept until the write, for a run's whole length: hold only what the stream takes.
    let mut out = e.finish()?;
    out.shrink_to_fit();
    Ok(out)
}

/// A chunk: dataset path, row, chunk index.
type ChunkKey = (String, usize, usize);

/// Two 64-bit hashes and the sample count.
type Fingerprint = (u64, u64, usize);

/// A 128-bit fingerprint of the float32 samples a chunk is made of (`len` samples of `row`
/// from `start`, zero past the row's end): two SipHash streams with different keys. The
/// background compressor keeps this instead of the chunk's input bytes (which were half the
/// size of the run's recorded data again, for a run's whole length).
fn fingerprint(row: &[f64], start: usize, len: usize) -> Fingerprint {
    use std::hash::Hasher;
    let mut a = std::hash::DefaultHasher::new();
    let mut b = std::hash::DefaultHasher::new();
    b.write_u8(0x5a);
    for i in 0..len {
        let bits = row.get(start + i).map_or(0u32, |&x| (x as f32).to_bits());
        a.write_u32(bits);
        b.write_u32(bits);
    }
    (a.finish(), b.finish(), len)
}

/// Chunks compressed ahead of the write: each with the fingerprint of the samples it was
/// made from.
#[derive(Default)]
pub struct Precompressed {
    chunks: HashMap<ChunkKey, (Fingerprint, Vec<u8>)>,
}

/// Compresses the whole chunks of series while they are still being recorded, on a thread
/// of its own (the tick loop uses one core; this uses the other). [`H5Writer::compact`]
/// takes a finished chunk only if the final series' samples there have its fingerprint,
/// so a series changed after it was offered is simply compressed again.
///
/// [`H5Writer::compact`]: super::H5Writer::compact
pub struct BackgroundCompressor {
    tx: Option<mpsc::Sender<(ChunkKey, Vec<f64>)>>,
    worker: Option<std::thread::JoinHandle<Precompressed>>,
    /// Next chunk to offer, per series (in the order offered) and row.
    next: Vec<Vec<usize>>,
}

impl BackgroundCompressor {
    /// Start the compressing thread.
    pub fn start() -> Self {
        let (tx, rx) = mpsc::channel::<(ChunkKey, Vec<f64>)>();
        // Without a thread (the system gives none) nothing is compressed ahead: the write
        // compresses every chunk itself.
        let worker = std::thread::Builder::new()
            .name("chunk-compressor".into())
            .spawn(move || {
                let mut done = Precompressed::default();
                for (key, samples) in rx {
                    let input = shuffled_chunk(&samples, 0, samples.len());
                    // A chunk that fails here is compressed again at the write, which
                    // reports.
                    if let Ok(out) = deflate(&input) {
                        let made_from = fingerprint(&samples, 0, samples.len());
                        done.chunks.insert(key, (made_from, out));
                    }
                }
                done
            })
            .ok();
        Self {
            tx: worker.is_some().then_some(tx),
            worker,
            next: Vec::new(),
        }
    }

    /// Offer the series as recorded so far: their whole chunks not offered yet are copied
    /// here (a memcpy, so the tick loop hardly notices) and shuffled and compressed on the
    /// thread.
    pub fn offer(&mut self, series: &[CompactSeries]) {
        let Some(tx) = &self.tx else { return };
        // The series come in the same order at every offer (one run's columns).
        self.next
            .resize(self.next.len().max(series.len()), Vec::new());
        for (x, nexts) in series.iter().zip(self.next.iter_mut()) {
            nexts.resize(nexts.len().max(x.rows.len()), 0);
            for (r, (row, next)) in x.rows.iter().zip(nexts.iter_mut()).enumerate() {
                while row.len() >= (*next + 1) * CHUNK_SAMPLES {
                    let start = *next * CHUNK_SAMPLES;
                    let samples = row[start..start + CHUNK_SAMPLES].to_vec();
                    if tx.send(((x.path.to_string(), r, *next), samples)).is_err() {
                        return;
                    }
                    *next += 1;
                }
            }
        }
    }

    /// Wait for the thread and take what it made.
    pub fn finish(mut self) -> Precompressed {
        self.tx = None;
        self.worker
            .take()
            .and_then(|w| w.join().ok())
            .unwrap_or_default()
    }
}

impl Drop for BackgroundCompressor {
    fn drop(&mut self) {
        // Closing the channel ends the thread; it is not waited for.
        self.tx = None;
    }
}

/// Every chunk of every series, compressed in parallel (or taken from `pre` where it was
/// made from the same bytes): `result[s][r * chunks_per_row + c]` is chunk `c` of row `r`
/// of series `s`. The bytes do not depend on the thread count or on `pre`.
pub(crate) fn compress_all(
    series: &[&CompactSeries],
    mut pre: Option<Precompressed>,
) -> std::io::Result<Vec<Vec<Vec<u8>>>> {
    let jobs: Vec<(usize, usize, usize)> = series
        .iter()
        .enumerate()
        .flat_map(|(s, x)| {
            let per = x.chunks_per_row();
            (0..x.rows.len()).flat_map(move |r| (0..per).map(move |c| (s, r, c)))
        })
        .collect();
    let done: Vec<std::io::Result<Vec<u8>>> = match pre.as_mut() {
        None => jobs
            .par_iter()
            .map(|&(s, r, c)| {
                let x = &series[s];
                let len = x.chunk_len();
                deflate(&shuffled_chunk(x.rows[r], c * len, len))
            })
            .collect(),
        Some(pre) => {
            // Take the chunks made ahead from the same bytes, compress the rest.
            let key = |&(s, r, c): &(usize, usize, usize)| (series[s].path.to_string(), r, c);
            let same: Vec<bool> = jobs
                .par_iter()
                .map(|j| {
                    let x = &series[j.0];
                    let len = x.chunk_len();
                    pre.chunks
                        .get(&key(j))
                        .is_some_and(|(from, _)| *from == fingerprint(x.rows[j.1], j.2 * len, len))
                })
                .collect();
            let taken: Vec<Option<Vec<u8>>> = jobs
                .iter()
                .zip(same)
                .map(|(j, ok)| ok.then(|| pre.chunks.remove(&key(j))).flatten())
                .map(|t| t.map(|(_, out)| out))
                .collect();
            jobs.par_iter()
                .zip(taken)
                .map(|(&(s, r, c), taken)| match taken {
                    Some(out) => Ok(out),
                    None => {
                        let x = &series[s];
                        let len = x.chunk_len();
                        deflate(&shuffled_chunk(x.rows[r], c * len, len))
                    }
                })
                .collect()
        }
    };
    let mut out: Vec<Vec<Vec<u8>>> = series.iter().map(|_| Vec::new()).collect();
    for ((s, _, _), bytes) in jobs.into_iter().zip(done) {
        out[s].push(bytes?);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Read;

    /// The shuffled chunk holds byte k of sample i at k·len + i, zeros past the row.
    #[test]
    fn shuffle_places_byte_planes_and_pads_with_zeros() {
        let row = [1.0f64, -2.5];
        let b = shuffled_chunk(&row, 0, 3);
        for (i, x) in row.iter().enumerate() {
            let le = (*x as f32).to_le_bytes();
            for k in 0..4 {
                assert_eq!(b[k * 3 + i], le[k]);
            }
        }
        for k in 0..4 {
            assert_eq!(b[k * 3 + 2], 0, "padding");
        }
    }

    /// Chunks made in the background are the ones the write makes itself, and a series
    /// changed after it was offered is compressed afresh rather than taken stale.
    #[test]
    fn background_chunks_equal_fresh_ones_and_stale_ones_are_redone() {
        let n = 3 * CHUNK_SAMPLES + 100;
        let a: Vec<f64> = (0..n).map(|i| (i as f64 * 1e-3).sin()).collect();
        let mut b: Vec<f64> = (0..n).map(|i| (i as f64 * 2e-3).cos()).collect();
        let series = |a: &[f64], b: &[f64]| -> Vec<Vec<Vec<u8>>> {
            let x = CompactSeries {
                path: "/a",
                rows: vec![a, b],
                n,
                units: "m",
                matrix: true,
            };
            compress_all(&[&x], None).expect("fresh")
        };
        let mut bg = BackgroundCompressor::start();
        for len in [CHUNK_SAMPLES / 2, 2 * CHUNK_SAMPLES + 7, n] {
            bg.offer(&[CompactSeries {
                path: "/a",
                rows: vec![&a[..len], &b[..len]],
                n: len,
                units: "m",
                matrix: true,
            }]);
        }
        b[5] += 1.0;
        let pre = bg.finish();
        assert_eq!(pre.chunks.len(), 6, "three whole chunks per row offered");
        let x = CompactSeries {
            path: "/a",
            rows: vec![&a, &b],
            n,
            units: "m",
            matrix: true,
        };
        let with_pre = compress_all(&[&x], Some(pre)).expect("with pre");
        assert_eq!(with_pre, series(&a, &b));
    }

    /// Why: the fingerprint stands for the chunk's bytes; it must tell apart a change of one
    /// sample's float32 (and not see a change below float32's resolution, which the stored
    /// bytes do not hold either), and treat the zero padding as zeros.
    #[test]
    fn a_fingerprint_changes_with_any_stored_sample() {
        let row: Vec<f64> = (0..64).map(|i| (i as f64 * 0.1).sin()).collect();
        let f = fingerprint(&row, 0, 64);
        let mut r2 = row.clone();
        r2[37] = f64::from(f32::from_bits((r2[37] as f32).to_bits() + 1));
        assert_ne!(fingerprint(&r2, 0, 64), f);
        let mut r3 = row.clone();
        r3[37] += 1e-12;
        assert_eq!(fingerprint(&r3, 0, 64), f, "below float32's resolution");
        let mut padded = row[..60].to_vec();
        padded.extend([0.0; 4]);
        assert_eq!(fingerprint(&row[..60], 0, 64), fingerprint(&padded, 0, 64));
    }

    /// A compressed chunk inflates back to the shuffled bytes.
    #[test]
    fn deflated_chunk_inflates_to_its_input() {
        let row: Vec<f64> = (0..1000).map(|i| (i as f64 * 0.01).sin()).collect();
        let raw = shuffled_chunk(&row, 0, 1000);
        let z = deflate(&raw).expect("deflate");
        let mut back = Vec::new();
        flate2::read::ZlibDecoder::new(&z[..])
            .read_to_end(&mut back)
            .expect("inflate");
        assert_eq!(back, raw);
    }
}

//! The chunks of compact datasets, made outside HDF5: each chunk of 64 Ki samples is
//! converted to float32, byte-shuffled and zlib-compressed exactly as HDF5's shuffle and
//! deflate filters store it, on every core at once; the writer then hands the finished
//! chunks to `H5Dwrite_chunk`. HDF5's own pipeline compresses one chunk at a time with
//! zlib, which took a third of a whole `bench run` (README, "Performance").

use rayon::prelude::*;
use std::io::Write;

/// Samples per chunk (the last one is zero-padded, as HDF5 stores edge chunks).
pub(crate) const CHUNK_SAMPLES: usize = 1 << 16;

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
    e.finish()
}

/// Every chunk of every series, compressed in parallel: `result[s][r * chunks_per_row + c]`
/// is chunk `c` of row `r` of series `s`. The bytes do not depend on the thread count.
pub(crate) fn compress_all(series: &[&CompactSeries]) -> std::io::Result<Vec<Vec<Vec<u8>>>> {
    let jobs: Vec<(usize, usize, usize)> = series
        .iter()
        .enumerate()
        .flat_map(|(s, x)| {
            let per = x.chunks_per_row();
            (0..x.rows.len()).flat_map(move |r| (0..per).map(move |c| (s, r, c)))
        })
        .collect();
    let done: Vec<std::io::Result<Vec<u8>>> = jobs
        .par_iter()
        .map(|&(s, r, c)| {
            let x = &series[s];
            let len = x.chunk_len();
            deflate(&shuffled_chunk(x.rows[r], c * len, len))
        })
        .collect();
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

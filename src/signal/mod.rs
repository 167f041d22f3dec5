//! Signal processing: seeded noise, spectra, filters, integration and tracking metrics.
//! Pure functions on slices; nothing here knows the plant or the scheduler.

mod fft;
mod filters;
mod metrics;
mod number;
mod rng;
mod welch;

pub use fft::{irfft, next_fast_len, rfft, rfft_freqs};
pub use filters::{
    butterworth_highpass_gain, butterworth_lowpass_gain, cosine_taper, lowpass_zero_phase,
    smooth_sign,
};
pub use metrics::{
    CONTENT_FLOOR, J2_BANDS_HZ, ReferenceAnalysis, TrackingMetrics, band_rms, j2_nrmse_pct,
    log_space, median, psd_error_db, response_spectrum, std_dev, tracking_metrics,
    tracking_metrics_with, xcorr_lag,
};
pub use number::{num, num_sig};
pub use rng::{NoiseRng, derive_seed};
pub use welch::{CrossSpectra, Window, cross_spectra, hann, psd};

//! The spectrum of the dilation's fluctuations, S(f) of δ − ⟨δ⟩ on the averaging window (the
//! paper's Fig. of the Fourier transform of δ(t)), its average over realizations, and the
//! dominant frequency to better than a bin.
//!
//! The series is Hann-windowed (the window's edges would otherwise leak the transient into every
//! bin) and normalised so that a sinusoid of amplitude A shows a peak of height A. The paper's
//! S(f) = (1/T)∫(δ − ⟨δ⟩) e^{i2πft} dt is the same up to the window and a factor 2.

use rustfft::num_complex::Complex;
use serde::Serialize;

use crate::error::{AnalysisError, Result};

/// A one-sided amplitude spectrum.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Spectrum {
    /// Bin spacing, Hz.
    pub resolution_hz: f64,
    /// Amplitude at k × resolution_hz, k = 0, 1, …, in the series' unit.
    pub amplitude: Vec<f64>,
}

/// The dominant frequency.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Peak {
    /// Frequency, Hz (interpolated between bins).
    pub frequency_hz: f64,
    /// Amplitude at the highest bin.
    pub amplitude: f64,
}

/// The amplitude spectrum of `samples` (uniform at `rate_hz`) after removing their mean.
pub fn amplitude_spectrum(samples: &[f64], rate_hz: f64) -> Result<Spectrum> {
    let what = "spectrum of δ";
    let n = samples.len();
    if n < 8 {
        return Err(AnalysisError::TooFewPoints {
            what: what.to_string(),
            needed: 8,
            got: n,
        });
    }
    if !(rate_hz.is_finite() && rate_hz > 0.0) || samples.iter().any(|v| !v.is_finite()) {
        return Err(AnalysisError::Degenerate {
            what: what.to_string(),
            why: "non-finite samples or sampling rate".to_string(),
        });
    }
    let mean = samples.iter().sum::<f64>() / n as f64;
    let window: Vec<f64> = (0..n)
        .map(|k| 0.5 - 0.5 * (std::f64::consts::TAU * k as f64 / n as f64).cos())
        .collect();
    let gain: f64 = window.iter().sum();
    let mut buffer: Vec<Complex<f64>> = samples
        .iter()
        .zip(&window)
        .map(|(v, w)| Complex::new((v - mean) * w, 0.0))
        .collect();
    rustfft::FftPlanner::new()
        .plan_fft_forward(n)
        .process(&mut buffer);
    let amplitude = buffer[..n / 2 + 1]
        .iter()
        .enumerate()
        .map(|(k, c)| {
            // One-sided: every bin but DC (and Nyquist) holds half the power.
            let one_sided = if k == 0 || 2 * k == n { 1.0 } else { 2.0 };
            one_sided * c.norm() / gain
        })
        .collect();
    Ok(Spectrum {
        resolution_hz: rate_hz / n as f64,
        amplitude,
    })
}

/// The longest segment of a [`Welch`] estimate: 2^18 samples (26 s at 10 kHz, bins of 0.04 Hz).
pub const MAX_SEGMENT: usize = 1 << 18;

/// A spectrum estimated in bounded memory as samples stream in (Welch's method): Hann-windowed
/// segments of a fixed length, half overlapping, each less its own mean; their powers averaged,
/// the amplitude reported. A window no longer than [`MAX_SEGMENT`] is one segment: exactly
/// [`amplitude_spectrum`] of the window.
#[derive(Debug, Clone)]
pub struct Welch {
    segment: usize,
    rate_hz: f64,
    buffer: Vec<f64>,
    power: Vec<f64>,
    segments: usize,
}

impl Welch {
    /// An estimate over segments of `segment` samples at `rate_hz`.
    pub fn new(segment: usize, rate_hz: f64) -> Welch {
        Welch {
            segment: segment.max(8),
            rate_hz,
            buffer: Vec::with_capacity(segment.max(8)),
            power: Vec::new(),
            segments: 0,
        }
    }

    /// Add a sample.
    pub fn push(&mut self, v: f64) -> Result<()> {
        self.buffer.push(v);
        if self.buffer.len() == self.segment {
            let s = amplitude_spectrum(&self.buffer, self.rate_hz)?;
            if self.power.is_empty() {
                self.power = vec![0.0; s.amplitude.len()];
            }
            for (p, a) in self.power.iter_mut().zip(&s.amplitude) {
                *p += a * a;
            }
            self.segments += 1;
            // Half overlap.
            self.buffer.drain(..self.segment / 2);
        }
        Ok(())
    }

    /// The estimate, if at least one segment was complete.
    pub fn finish(&self) -> Option<Spectrum> {
        (self.segments > 0).then(|| Spectrum {
            resolution_hz: self.rate_hz / self.segment as f64,
            amplitude: self
                .power
                .iter()
                .map(|p| (p / self.segments as f64).sqrt())
                .collect(),
        })
    }
}

/// The mean of spectra on the same grid (realizations of one measurement).
pub(crate) fn average(spectra: &[Spectrum]) -> Result<Spectrum> {
    let Some(first) = spectra.first() else {
        return Err(AnalysisError::TooFewPoints {
            what: "average spectrum".to_string(),
            needed: 1,
            got: 0,
        });
    };
    if let Some(other) = spectra.iter().find(|s| {
        s.amplitude.len() != first.amplitude.len()
            || (s.resolution_hz - first.resolution_hz).abs() > 1e-9 * first.resolution_hz
    }) {
        return Err(AnalysisError::Degenerate {
            what: "average spectrum".to_string(),
            why: format!(
                "spectra on different grids ({} bins of {} Hz against {} of {} Hz): the runs' windows or rates differ",
                first.amplitude.len(),
                first.resolution_hz,
                other.amplitude.len(),
                other.resolution_hz
            ),
        });
    }
    let k = spectra.len() as f64;
    let amplitude = (0..first.amplitude.len())
        .map(|i| spectra.iter().map(|s| s.amplitude[i]).sum::<f64>() / k)
        .collect();
    Ok(Spectrum {
        resolution_hz: first.resolution_hz,
        amplitude,
    })
}

/// The highest peak above DC, its frequency refined by a parabola through the logarithms of the
/// three bins around it (exact for a Gaussian peak; the Hann window's main lobe is close to one,
/// leaving a bias of a few hundredths of a bin).
pub fn dominant_frequency(s: &Spectrum) -> Result<Peak> {
    let a = &s.amplitude;
    let what = "dominant frequency";
    if a.len() < 4 {
        return Err(AnalysisError::TooFewPoints {
            what: what.to_string(),
            needed: 4,
            got: a.len(),
        });
    }
    let (k, &peak) = a[1..a.len() - 1]
        .iter()
        .enumerate()
        .map(|(i, v)| (i + 1, v))
        .max_by(|x, y| x.1.total_cmp(y.1))
        .ok_or_else(|| AnalysisError::Degenerate {
            what: what.to_string(),
            why: "empty spectrum".to_string(),
        })?;
    if peak.is_nan() || peak <= 0.0 {
        return Err(AnalysisError::Degenerate {
            what: what.to_string(),
            why: "the series is constant: no fluctuation to analyse".to_string(),
        });
    }
    let (l, c, r) = (
        a[k - 1].max(1e-300).ln(),
        peak.ln(),
        a[k + 1].max(1e-300).ln(),
    );
    let curvature = l - 2.0 * c + r;
    let shift = if curvature < 0.0 {
        (0.5 * (l - r) / curvature).clamp(-0.5, 0.5)
    } else {
        0.0
    };
    Ok(Peak {
        frequency_hz: (k as f64 + shift) * s.resolution_hz,
        amplitude: peak,
    })
}

//! Zero-phase low-pass filtering and differentiation of logged signals.
//!
//! The filter is a second-order Butterworth low-pass (the `biquad` crate's bilinear-transform
//! coefficients with Q = 1/√2) run forward and then backward over the signal (filtfilt):
//! no phase lag, magnitude |H(f)|² = 1 / (1 + (f/fc)⁴), −6 dB at the cut-off fc. Each pass
//! starts in the steady state of the first value it sees, over an odd reflection of the
//! signal about its end points, so the edges start without a step; the samples near the
//! edges are still dropped afterwards ([`Filter::trim`]).

use biquad::{Biquad, Coefficients, DirectForm2Transposed, ToHertz, Type, Q_BUTTERWORTH_F64};

/// Default cut-off of the zero-phase filter, Hz. Measured on the live daemon's logs
/// (docs/identification.md, "Choosing the cut-off"): 30 Hz predicted the validation torque
/// best; lower cut-offs take away the feedback torque's content, higher ones let the
/// encoder noise through the second difference.
pub const DEFAULT_CUTOFF_HZ: f64 = 30.0;

/// The zero-phase Butterworth low-pass for one sampling rate.
#[derive(Debug, Clone, Copy)]
pub struct Filter {
    coeffs: Coefficients<f64>,
    /// Sampling rate, Hz.
    pub fs_hz: f64,
    /// Cut-off, Hz.
    pub cutoff_hz: f64,
}

/// Why [`Filter::new`] cannot make a filter.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum FilterError {
    /// The sampling rate is not a positive number.
    #[error("the sampling rate must be positive, got {fs_hz} Hz")]
    Rate {
        /// The rate given, Hz.
        fs_hz: f64,
    },
    /// The cut-off is not inside (0, 0.45 fs).
    #[error(
        "the filter's cut-off must be in (0, {:.1}) Hz (0.45 × the sampling rate {fs_hz:.1} Hz), \
         got {cutoff_hz} Hz",
        0.45 * fs_hz
    )]
    Cutoff {
        /// The sampling rate, Hz.
        fs_hz: f64,
        /// The cut-off given, Hz.
        cutoff_hz: f64,
    },
    /// The `biquad` crate refused the coefficients (its reason, in words).
    #[error("cannot design the filter: {0}")]
    Design(&'static str),
}

impl FilterError {
    /// The `biquad` crate's reason in words (its error type has no `Display`).
    fn design(e: biquad::Errors) -> Self {
        Self::Design(match e {
            biquad::Errors::OutsideNyquist => "the cut-off is above the Nyquist frequency",
            biquad::Errors::NegativeQ => "the quality factor is negative",
            biquad::Errors::NegativeFrequency => "a frequency is negative",
        })
    }
}

impl Filter {
    /// The filter for sampling rate `fs_hz` and cut-off `cutoff_hz` (0 < fc < 0.45 fs).
    pub fn new(fs_hz: f64, cutoff_hz: f64) -> Result<Self, FilterError> {
        if !(fs_hz.is_finite() && fs_hz > 0.0) {
            return Err(FilterError::Rate { fs_hz });
        }
        if !(cutoff_hz > 0.0 && cutoff_hz < 0.45 * fs_hz) {
            return Err(FilterError::Cutoff { fs_hz, cutoff_hz });
        }
        let coeffs = Coefficients::<f64>::from_params(
            Type::LowPass,
            fs_hz.hz(),
            cutoff_hz.hz(),
            Q_BUTTERWORTH_F64,
        )
        .map_err(FilterError::design)?;
        Ok(Self {
            coeffs,
            fs_hz,
            cutoff_hz,
        })
    }

    /// Samples dropped at each end of a filtered segment: 2 fs / fc (67 at 1 kHz and
    /// 30 Hz, about nine time constants of the filter's slowest pole pair).
    pub fn trim(&self) -> usize {
        (2.0 * self.fs_hz / self.cutoff_hz).ceil() as usize
    }

    /// Samples of odd reflection added at each end before filtering (the same length as
    /// [`Filter::trim`], at most the signal's length − 1).
    fn pad(&self, n: usize) -> usize {
        self.trim().min(n.saturating_sub(1))
    }

    /// One causal pass, starting in the steady state of the first input.
    fn pass(&self, x: impl Iterator<Item = f64>, out: &mut Vec<f64>) {
        let mut f = DirectForm2Transposed::<f64>::new(self.coeffs);
        let c = self.coeffs;
        let mut first = true;
        for v in x {
            if first {
                // DC gain 1: the state of a filter that has seen `v` forever.
                f.s1 = v * (1.0 - c.b0);
                f.s2 = v * (c.b2 - c.a2);
                first = false;
            }
            out.push(f.run(v));
        }
    }

    /// Forward–backward filtering of `x` (same length out).
    pub fn filtfilt(&self, x: &[f64]) -> Vec<f64> {
        let n = x.len();
        if n == 0 {
            return Vec::new();
        }
        let pad = self.pad(n);
        let (a, b) = (x[0], x[n - 1]);
        let ext = (1..=pad)
            .rev()
            .map(|i| 2.0 * a - x[i])
            .chain(x.iter().copied())
            .chain((1..=pad).map(|i| 2.0 * b - x[n - 1 - i]));
        let mut fwd = Vec::with_capacity(n + 2 * pad);
        self.pass(ext, &mut fwd);
        let mut back = Vec::with_capacity(fwd.len());
        self.pass(fwd.iter().rev().copied(), &mut back);
        back.reverse();
        back[pad..pad + n].to_vec()
    }
}

/// Central difference (x[k+1] − x[k−1]) / 2dt, one-sided at both ends.
pub fn derivative(x: &[f64], dt: f64) -> Vec<f64> {
    let n = x.len();
    if n < 2 {
        return vec![0.0; n];
    }
    (0..n)
        .map(|k| match k {
            0 => (x[1] - x[0]) / dt,
            k if k == n - 1 => (x[n - 1] - x[n - 2]) / dt,
            k => (x[k + 1] - x[k - 1]) / (2.0 * dt),
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    fn sine(f: f64, fs: f64, n: usize) -> Vec<f64> {
        (0..n)
            .map(|k| (2.0 * PI * f * k as f64 / fs).sin())
            .collect()
    }

    /// Amplitude of the middle part (away from the edges).
    fn amplitude(x: &[f64]) -> f64 {
        x[x.len() / 4..3 * x.len() / 4]
            .iter()
            .fold(0.0f64, |m, v| m.max(v.abs()))
    }

    #[test]
    fn the_magnitude_is_the_squared_butterworth_and_there_is_no_lag() {
        let fs = 1000.0;
        let filter = Filter::new(fs, 20.0).unwrap();
        for f in [1.0, 10.0, 20.0, 40.0] {
            let x = sine(f, fs, 4000);
            let y = filter.filtfilt(&x);
            // The bilinear transform warps frequencies: compare with the analogue
            // prototype at the pre-warped frequency.
            let warp = |f: f64| (PI * f / fs).tan();
            let want = 1.0 / (1.0 + (warp(f) / warp(20.0)).powi(4));
            let got = amplitude(&y);
            assert!((got - want).abs() < 2e-3, "{f} Hz: {got} vs {want}");
            // Zero phase: the peaks stay where they were.
            let k = 2000 + (fs / f / 4.0) as usize;
            if f <= 20.0 {
                assert!(
                    (y[k] - want * x[k]).abs() < 5e-3,
                    "{f} Hz: {} {}",
                    y[k],
                    x[k]
                );
            }
        }
    }

    #[test]
    fn a_ramp_passes_unchanged_to_the_edges() {
        // Odd reflection keeps a straight line straight: within 1e-5 of the slope's step
        // at the very edges, exact past the trimmed samples.
        let filter = Filter::new(1000.0, 20.0).unwrap();
        let x: Vec<f64> = (0..500).map(|k| 0.3 + 0.002 * k as f64).collect();
        let y = filter.filtfilt(&x);
        for (k, (a, b)) in x.iter().zip(&y).enumerate() {
            let bound = if (100..400).contains(&k) { 1e-9 } else { 1e-5 };
            assert!((a - b).abs() < bound, "{k}: {a} {b}");
        }
    }

    #[test]
    fn central_differences_are_exact_on_a_parabola() {
        let x: Vec<f64> = (0..10).map(|k| (k as f64 * 0.1).powi(2)).collect();
        let d = derivative(&x, 0.1);
        for (k, v) in d.iter().enumerate().take(9).skip(1) {
            assert!((v - 2.0 * k as f64 * 0.1).abs() < 1e-12);
        }
    }

    #[test]
    fn bad_cut_offs_are_refused() {
        assert!(Filter::new(1000.0, 0.0).is_err());
        assert!(Filter::new(1000.0, 480.0).is_err());
        assert!(Filter::new(0.0, 10.0).is_err());
        // The typed error says what the string did.
        assert_eq!(
            Filter::new(1000.0, 480.0).unwrap_err().to_string(),
            "the filter's cut-off must be in (0, 450.0) Hz (0.45 × the sampling rate 1000.0 Hz), \
             got 480 Hz"
        );
        assert_eq!(Filter::new(1000.0, 20.0).unwrap().trim(), 100);
    }
}

//! The filtering step of 5.5: a median filter (5.5.1) followed by a 2nd-order IIR low-pass (5.5.2),
//! one channel per intention.

/// Median over the last `depth` values of each channel (eq. 5.1); `depth` is odd.
///
/// Until `depth` values have arrived the median runs over what is there, so the first cycles pass
/// values through rather than inventing zeros.
#[derive(Debug, Clone)]
pub struct MedianFilter {
    depth: usize,
    /// `channels x depth` ring buffer.
    ring: Vec<f64>,
    filled: usize,
    next: usize,
    scratch: Vec<f64>,
}

impl MedianFilter {
    pub fn new(channels: usize, depth: usize) -> MedianFilter {
        let depth = depth.max(1);
        MedianFilter {
            depth,
            ring: vec![0.0; channels * depth],
            filled: 0,
            next: 0,
            scratch: Vec::with_capacity(depth),
        }
    }

    /// Pushes one sample per channel and writes the medians to `out`.
    pub fn step(&mut self, x: &[f64], out: &mut [f64]) {
        let d = self.depth;
        for (c, v) in x.iter().enumerate() {
            self.ring[c * d + self.next] = *v;
        }
        self.next = (self.next + 1) % d;
        self.filled = (self.filled + 1).min(d);
        for (c, o) in out.iter_mut().enumerate().take(x.len()) {
            self.scratch.clear();
            let row = &self.ring[c * d..c * d + d];
            if self.filled == d {
                self.scratch.extend_from_slice(row);
            } else {
                // The ring is written from slot 0, so the filled part is its prefix.
                self.scratch.extend_from_slice(&row[..self.filled]);
            }
            self.scratch.sort_by(f64::total_cmp);
            let k = self.scratch.len();
            *o = if k % 2 == 1 {
                self.scratch[k / 2]
            } else {
                0.5 * (self.scratch[k / 2 - 1] + self.scratch[k / 2])
            };
        }
    }
}

/// Coefficients of the all-pole low-pass of eq. 5.2, `H(z) = b0 / (1 + a1 z^-1 + a2 z^-2)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Biquad {
    pub b0: f64,
    pub a1: f64,
    pub a2: f64,
}

impl Biquad {
    /// Butterworth poles for cutoff `fc` at sample rate `fs` (bilinear transform, Q = 1/sqrt 2).
    ///
    /// SPEC-NOTES 5.5.2: the thesis names no design; the poles are Butterworth and the gain is
    /// `b0 = 1 + a1 + a2`, which makes `H(1) = 1`, so a constant PDFI passes unchanged.
    pub fn butterworth(fc: f64, fs: f64) -> Biquad {
        let fc = fc.clamp(1e-6, 0.499 * fs);
        let k = (std::f64::consts::PI * fc / fs).tan();
        let norm = 1.0 / (1.0 + std::f64::consts::SQRT_2 * k + k * k);
        let a1 = 2.0 * (k * k - 1.0) * norm;
        let a2 = (1.0 - std::f64::consts::SQRT_2 * k + k * k) * norm;
        Biquad {
            b0: 1.0 + a1 + a2,
            a1,
            a2,
        }
    }
}

/// The IIR low-pass of eq. 5.3 over several channels, with coefficients that may change between
/// cycles (the cutoff adapts to the success rate).
#[derive(Debug, Clone)]
pub struct IirLowPass {
    coeff: Biquad,
    /// Per channel: `y[n-1], y[n-2]`.
    state: Vec<[f64; 2]>,
    primed: bool,
}

impl IirLowPass {
    pub fn new(channels: usize, coeff: Biquad) -> IirLowPass {
        IirLowPass {
            coeff,
            state: vec![[0.0; 2]; channels],
            primed: false,
        }
    }

    pub fn set_coefficients(&mut self, coeff: Biquad) {
        self.coeff = coeff;
    }

    pub fn coefficients(&self) -> Biquad {
        self.coeff
    }

    /// `y_n = -a1 y_{n-1} - a2 y_{n-2} + b0 x_n` (eq. 5.3) per channel.
    ///
    /// The state starts at the first input (not at zero), so the estimate does not need a second
    /// to climb from zero at start-up.
    pub fn step(&mut self, x: &[f64], out: &mut [f64]) {
        if !self.primed {
            for (s, v) in self.state.iter_mut().zip(x) {
                *s = [*v, *v];
            }
            self.primed = true;
        }
        let Biquad { b0, a1, a2 } = self.coeff;
        for ((s, v), o) in self.state.iter_mut().zip(x).zip(out.iter_mut()) {
            let y = -a1 * s[0] - a2 * s[1] + b0 * v;
            *s = [y, s[0]];
            *o = y;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn median_removes_a_single_outlier() {
        let mut m = MedianFilter::new(1, 3);
        let mut out = [0.0];
        let mut seen = vec![];
        for x in [0.1, 0.1, 0.9, 0.1, 0.1] {
            m.step(&[x], &mut out);
            seen.push(out[0]);
        }
        // Start-up: median of {0.1} then of {0.1, 0.1}; the spike 0.9 never gets through.
        assert_eq!(seen, vec![0.1, 0.1, 0.1, 0.1, 0.1]);
    }

    #[test]
    fn median_of_three_by_hand() {
        let mut m = MedianFilter::new(2, 3);
        let mut out = [0.0; 2];
        m.step(&[3.0, 1.0], &mut out);
        m.step(&[1.0, 2.0], &mut out);
        assert_eq!(out, [2.0, 1.5]);
        m.step(&[2.0, 9.0], &mut out);
        assert_eq!(out, [2.0, 2.0]);
        m.step(&[7.0, 0.0], &mut out);
        // windows {1, 2, 7} and {2, 9, 0}
        assert_eq!(out, [2.0, 2.0]);
    }

    #[test]
    fn butterworth_coefficients_by_hand() {
        // fc = fs/4: K = tan(pi/4) = 1, norm = 1/(2 + sqrt 2), a1 = 0, a2 = (2 - sqrt 2) norm.
        let c = Biquad::butterworth(2.5, 10.0);
        let s2 = std::f64::consts::SQRT_2;
        assert!(c.a1.abs() < 1e-12);
        assert!((c.a2 - (2.0 - s2) / (2.0 + s2)).abs() < 1e-12);
        assert!((c.b0 - (1.0 + c.a2)).abs() < 1e-12);
    }

    #[test]
    fn difference_equation_by_hand() {
        let c = Biquad {
            b0: 0.5,
            a1: -0.7,
            a2: 0.2,
        };
        let mut f = IirLowPass::new(1, c);
        let mut y = [0.0];
        f.step(&[0.0], &mut y); // primes the state at 0
        f.step(&[1.0], &mut y);
        assert!((y[0] - 0.5).abs() < 1e-12);
        f.step(&[1.0], &mut y);
        // -(-0.7)(0.5) - 0.2 (0) + 0.5 = 0.85
        assert!((y[0] - 0.85).abs() < 1e-12);
    }

    proptest! {
        #[test]
        fn unity_dc_gain_and_stability(fc in 0.05f64..4.9, level in 0.0f64..1.0) {
            let c = Biquad::butterworth(fc, 10.0);
            prop_assert!((c.b0 - (1.0 + c.a1 + c.a2)).abs() < 1e-12);
            let mut f = IirLowPass::new(1, c);
            let mut y = [0.0];
            f.step(&[0.0], &mut y);
            for _ in 0..2000 {
                f.step(&[level], &mut y);
            }
            prop_assert!((y[0] - level).abs() < 1e-6);
        }

        #[test]
        fn median_lies_within_the_window(xs in proptest::collection::vec(0.0f64..1.0, 3..40)) {
            let mut m = MedianFilter::new(1, 3);
            let mut out = [0.0];
            for (i, x) in xs.iter().enumerate() {
                m.step(&[*x], &mut out);
                let w = &xs[i.saturating_sub(2)..=i];
                let lo = w.iter().copied().fold(f64::INFINITY, f64::min);
                let hi = w.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                prop_assert!(out[0] >= lo && out[0] <= hi);
            }
        }
    }
}

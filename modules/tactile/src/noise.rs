//! The false-alarm rate of the contact detection under white Gaussian cell noise: what the
//! noise threshold and the tracker's confirmation buy on an untouched sensor.
//!
//! Model: every cell of every frame reads `round(n)` with `n ~ N(0, sigma^2)`, independent
//! of the other cells and frames (the simulated DSAMOD-6 exactly; a real array roughly, once
//! its offsets are subtracted). A cell is taken for contact when its value exceeds the
//! threshold `T`, i.e. when `n >= floor(T) + 0.5`, with probability `p = Q((floor(T) + 0.5) /
//! sigma)`. Such a blip starts a tentative track; it is confirmed when in each of the next
//! `confirm_frames - 1` frames some cell within the tracking gate blips too, probability
//! `q = 1 - (1 - p)^k` per frame for the `k` cells of the gate. So on `cells` cells at
//! `frame_rate` frames/s the phantom contacts per hour are at most
//! `3600 * frame_rate * cells * p * q^(confirm_frames - 1)` (an upper bound: border cells
//! have fewer neighbours, and blips in touching cells merge into one contact).

use crate::track::TrackerParams;

/// White Gaussian noise on a cell array read at a fixed frame rate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NoiseModel {
    /// Standard deviation of a cell's noise, raw units.
    pub sigma: f64,
    /// Number of cells.
    pub cells: usize,
    /// Frames per second.
    pub frame_rate: f64,
}

impl NoiseModel {
    /// Probability that a noise-only cell reads above `threshold` in one frame.
    pub fn cell_exceedance(&self, threshold: f64) -> f64 {
        if self.sigma <= 0.0 {
            return if threshold < 0.0 { 1.0 } else { 0.0 };
        }
        // Values are integer counts: above T means at least floor(T) + 1, reached from
        // floor(T) + 0.5 by rounding.
        upper_tail((threshold.floor() + 0.5) / self.sigma)
    }

    /// Phantom contacts per hour reported on an untouched sensor before tracking (every blip).
    pub fn blips_per_hour(&self, threshold: f64) -> f64 {
        3600.0 * self.frame_rate * self.cells as f64 * self.cell_exceedance(threshold)
    }

    /// Upper bound of the phantom contacts per hour that pass the tracker's confirmation.
    pub fn false_contacts_per_hour(&self, threshold: f64, tracker: &TrackerParams) -> f64 {
        let p = self.cell_exceedance(threshold);
        let k = gate_cells(tracker.gate_cells) as f64;
        // 1 - (1 - p)^k without the cancellation of a tiny p.
        let q = -(k * (-p).ln_1p()).exp_m1();
        let repeats = tracker.confirm_frames.saturating_sub(1);
        self.blips_per_hour(threshold) * q.powi(repeats.min(i32::MAX as u32) as i32)
    }
}

/// Cells whose centre lies within `gate` cells of a cell's centre, itself included.
pub fn gate_cells(gate: f64) -> usize {
    let r = gate.max(0.0).floor() as i64;
    let g2 = gate * gate;
    let mut n = 0;
    for dy in -r..=r {
        for dx in -r..=r {
            if ((dx * dx + dy * dy) as f64) <= g2 {
                n += 1;
            }
        }
    }
    n
}

/// Q(z) = P(Z > z) for a standard normal Z.
pub fn upper_tail(z: f64) -> f64 {
    0.5 * erfc(z / std::f64::consts::SQRT_2)
}

/// The complementary error function, Chebyshev fit with a relative error below 1.2e-7
/// everywhere (Press et al., Numerical Recipes, `erfcc`). std has no stable erfc.
fn erfc(x: f64) -> f64 {
    let z = x.abs();
    let t = 1.0 / (1.0 + 0.5 * z);
    let poly = -1.265_512_23
        + t * (1.000_023_68
            + t * (0.374_091_96
                + t * (0.096_784_18
                    + t * (-0.186_288_06
                        + t * (0.278_868_07
                            + t * (-1.135_203_98
                                + t * (1.488_515_87 + t * (-0.822_152_23 + t * 0.170_872_77))))))));
    let r = t * (-z * z + poly).exp();
    if x >= 0.0 { r } else { 2.0 - r }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_tail_matches_tabulated_values() {
        // Q(1), Q(3), Q(5) from standard tables.
        for (z, q) in [
            (1.0, 0.158_655_25),
            (3.0, 1.349_898e-3),
            (5.0, 2.866_516e-7),
        ] {
            let got = upper_tail(z);
            assert!((got / q - 1.0).abs() < 1e-6, "Q({z}) = {got}, table {q}");
        }
        assert!((upper_tail(0.0) - 0.5).abs() < 1e-7);
        assert!((upper_tail(-1.0) - (1.0 - 0.158_655_25)).abs() < 1e-7);
    }

    #[test]
    fn the_gate_counts_cells_in_a_disc() {
        assert_eq!(gate_cells(0.0), 1);
        assert_eq!(gate_cells(1.0), 5);
        assert_eq!(gate_cells(1.5), 9);
        assert_eq!(gate_cells(3.0), 29);
    }

    #[test]
    fn confirmation_multiplies_by_the_chance_of_a_repeat_in_the_gate() {
        let m = NoiseModel {
            sigma: 8.0,
            cells: 192,
            frame_rate: 50.0,
        };
        let p = m.cell_exceedance(40.0);
        assert!((p / upper_tail(40.5 / 8.0) - 1.0).abs() < 1e-12);
        let once = TrackerParams {
            confirm_frames: 1,
            ..TrackerParams::default()
        };
        let twice = TrackerParams {
            confirm_frames: 2,
            ..TrackerParams::default()
        };
        assert_eq!(
            m.false_contacts_per_hour(40.0, &once),
            m.blips_per_hour(40.0)
        );
        let ratio = m.false_contacts_per_hour(40.0, &twice) / m.blips_per_hour(40.0);
        assert!((ratio / (29.0 * p) - 1.0).abs() < 1e-5, "{ratio}");
        // A higher threshold and more confirmation frames only lower the rate.
        assert!(m.blips_per_hour(48.0) < m.blips_per_hour(40.0));
        assert!(m.false_contacts_per_hour(40.0, &twice) < m.blips_per_hour(40.0));
    }
}

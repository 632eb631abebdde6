//! Criterion 2, the valence V (5.8.3): static value plus the inhibitory gain.

/// The inhibitory gains `ig(a_i)`, zero at start.
#[derive(Debug, Clone)]
pub struct InhibitoryGain {
    alpha: f64,
    beta: f64,
    ig: Vec<f64>,
}

impl InhibitoryGain {
    pub fn new(m: usize, alpha: f64, beta: f64) -> InhibitoryGain {
        InhibitoryGain {
            alpha,
            beta,
            ig: vec![0.0; m],
        }
    }

    /// Eq. 5.16 at the start of action `a_k`:
    /// `ig_{n+1}(a_i) = (alpha ae(a_k, a_i) + beta ig_n(a_i)) / (alpha + beta)`.
    pub fn on_start(&mut self, k: usize, energization: &[Vec<f64>]) {
        let Some(row) = energization.get(k) else {
            return;
        };
        let s = self.alpha + self.beta;
        for (g, ae) in self.ig.iter_mut().zip(row) {
            *g = (self.alpha * ae + self.beta * *g) / s;
        }
    }

    pub fn values(&self) -> &[f64] {
        &self.ig
    }
}

/// Eq. 5.17 as SPEC-NOTES corrects it: `V = max(0, min(v + ig, 1))` (the thesis prints an outer
/// `min(0, ..)`, which would make V never positive).
pub fn valence(v: f64, ig: f64) -> f64 {
    (v + ig).clamp(0.0, 1.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn eq_5_16_by_hand() {
        let ae = vec![vec![0.0, 1.0], vec![-1.0, 0.0]];
        let mut g = InhibitoryGain::new(2, 1.0, 2.0);
        g.on_start(0, &ae);
        assert!((g.values()[1] - 1.0 / 3.0).abs() < 1e-12);
        g.on_start(0, &ae);
        // (1 + 2/3)/3 = 5/9
        assert!((g.values()[1] - 5.0 / 9.0).abs() < 1e-12);
        g.on_start(1, &ae);
        assert!((g.values()[0] + 1.0 / 3.0).abs() < 1e-12);
        assert!((g.values()[1] - 10.0 / 27.0).abs() < 1e-12);
    }

    #[test]
    fn eq_5_17_clamps_to_unit_interval() {
        assert_eq!(valence(0.5, 0.25), 0.75);
        assert_eq!(valence(1.0, 0.5), 1.0);
        assert_eq!(valence(0.5, -1.0), 0.0);
    }
}

//! Bayesian filtering (5.6): the learned base probability of the PDFI (eq. 5.4) and the
//! a-posteriori PDFI (eq. 5.5).

/// The base ("a priori") probability `P_n(î_j)`, learned recursively from every PDFI.
#[derive(Debug, Clone)]
pub struct BaseProbability {
    alpha: f64,
    beta: f64,
    base: Vec<f64>,
}

impl BaseProbability {
    /// All `P_0(î_j) = 1/N` (5.6).
    pub fn new(n: usize, alpha: f64, beta: f64) -> BaseProbability {
        BaseProbability {
            alpha,
            beta,
            base: vec![1.0 / n.max(1) as f64; n],
        }
    }

    /// Eq. 5.4: `P_n(î_j) = (alpha P_n(i_j) + beta P_{n-1}(î_j)) / (alpha + beta)`.
    pub fn update(&mut self, pdfi: &[f64]) {
        let s = self.alpha + self.beta;
        for (b, p) in self.base.iter_mut().zip(pdfi) {
            *b = (self.alpha * p + self.beta * *b) / s;
        }
    }

    pub fn values(&self) -> &[f64] {
        &self.base
    }
}

/// Eq. 5.5: `p_post(I|Î) = c p(Î|I) p(I)`, `c` normalising the result to sum 1.
///
/// When every product is zero (a PDFI that is zero where the base is not) the PDFI itself,
/// normalised, is the answer: the observation wins over a prior that cannot explain it. A PDFI
/// that is zero everywhere gives the uniform distribution.
pub fn a_posteriori(base: &[f64], pdfi: &[f64], out: &mut [f64]) {
    let mut sum = 0.0;
    for ((o, b), p) in out.iter_mut().zip(base).zip(pdfi) {
        *o = b * p;
        sum += *o;
    }
    if sum <= f64::MIN_POSITIVE {
        sum = 0.0;
        for (o, p) in out.iter_mut().zip(pdfi) {
            *o = p.max(0.0);
            sum += *o;
        }
    }
    if sum <= f64::MIN_POSITIVE {
        let u = 1.0 / out.len().max(1) as f64;
        out.iter_mut().for_each(|o| *o = u);
    } else {
        out.iter_mut().for_each(|o| *o /= sum);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn eq_5_4_by_hand() {
        let mut b = BaseProbability::new(2, 1.0, 3.0);
        assert_eq!(b.values(), &[0.5, 0.5]);
        b.update(&[1.0, 0.0]);
        // (1*1 + 3*0.5)/4 = 0.625, (0 + 1.5)/4 = 0.375
        assert_eq!(b.values(), &[0.625, 0.375]);
    }

    #[test]
    fn eq_5_5_by_hand() {
        let mut out = [0.0; 3];
        a_posteriori(&[0.5, 0.25, 0.25], &[0.2, 0.4, 0.4], &mut out);
        // products 0.1, 0.1, 0.1 -> uniform
        for o in out {
            assert!((o - 1.0 / 3.0).abs() < 1e-12);
        }
        a_posteriori(&[0.6, 0.4, 0.0], &[0.5, 0.5, 0.0], &mut out);
        assert!((out[0] - 0.6).abs() < 1e-12 && (out[1] - 0.4).abs() < 1e-12);
    }

    #[test]
    fn eq_5_5_degenerate_inputs() {
        let mut out = [0.0; 2];
        a_posteriori(&[1.0, 0.0], &[0.0, 1.0], &mut out);
        assert_eq!(out, [0.0, 1.0]);
        a_posteriori(&[1.0, 0.0], &[0.0, 0.0], &mut out);
        assert_eq!(out, [0.5, 0.5]);
    }
}

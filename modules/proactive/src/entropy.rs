//! Criterion 1 of proactive execution (5.8.2): the conditional entropy `H(I|a_k)`.
//!
//! Both estimates are kept per action as the `k`-th summand of eqs. 5.10 and 5.12, that is
//! `p(a_k) H(I|a_k)`. Keeping the weight `p(a_k)` is what makes the criterion favour uncommon
//! actions, as 5.8.6 says it does; each summand is still within `[0, lg N]`, so eq. 5.13 keeps its
//! range `[0, 1]`.

/// `p(a_k) = sum_j p(a_k|i_j) p(i_j)` for every action.
pub fn action_probabilities(selection: &[Vec<f64>], p: &[f64], out: &mut [f64]) {
    for (o, row) in out.iter_mut().zip(selection) {
        *o = row.iter().zip(p).map(|(s, q)| s * q).sum();
    }
}

/// Eq. 5.10, the `k`-th summand: `-sum_j p(a_k|i_j) p(i_j) lg(p(a_k|i_j) p(i_j) / p(a_k))`,
/// with `p(i_j|a_k)` from Bayes' rule over the expert table.
pub fn h1(selection: &[Vec<f64>], p: &[f64], p_action: &[f64], out: &mut [f64]) {
    for ((o, row), pa) in out.iter_mut().zip(selection).zip(p_action) {
        let mut h = 0.0;
        if *pa > 0.0 {
            for (s, q) in row.iter().zip(p) {
                let x = s * q;
                if x > 0.0 {
                    h -= x * (x / pa).log2();
                }
            }
        }
        *o = h.max(0.0);
    }
}

/// `H(X) = -sum p lg p` (eq. 5.7), with `0 lg 0 = 0`.
pub fn entropy(p: &[f64]) -> f64 {
    -p.iter()
        .filter(|x| **x > 0.0)
        .map(|x| x * x.log2())
        .sum::<f64>()
}

/// The learned estimate `p(I|â_k)` of eq. 5.11 and the entropy of eq. 5.12 built on it.
///
/// Each row starts uniform (nothing learned yet, maximal entropy). While an action runs, the
/// PDFI is averaged with a weight that declines by `decay` per cycle, so the reaction right after
/// the start counts most; when the execution ends (done or aborted) eq. 5.11 folds the average in.
#[derive(Debug, Clone)]
pub struct LearnedIntentions {
    alpha: f64,
    beta: f64,
    decay: f64,
    /// `M x N`, row `k` is `p(I|â_k)`.
    est: Vec<Vec<f64>>,
    /// Row entropies `H(I|â_k)`, kept in step with `est`.
    row_entropy: Vec<f64>,
    running: Option<Running>,
}

#[derive(Debug, Clone)]
struct Running {
    action: usize,
    weight: f64,
    weight_sum: f64,
    sum: Vec<f64>,
}

impl LearnedIntentions {
    pub fn new(n: usize, m: usize, alpha: f64, beta: f64, decay: f64) -> LearnedIntentions {
        let u = 1.0 / n.max(1) as f64;
        LearnedIntentions {
            alpha,
            beta,
            decay,
            est: vec![vec![u; n]; m],
            row_entropy: vec![(n.max(1) as f64).log2(); m],
            running: None,
        }
    }

    /// An execution of `action` started; a running one is closed first.
    pub fn begin(&mut self, action: usize) {
        self.end();
        let n = self.est.first().map_or(0, Vec::len);
        self.running = Some(Running {
            action,
            weight: 1.0,
            weight_sum: 0.0,
            sum: vec![0.0; n],
        });
    }

    /// One cycle's PDFI while an action runs.
    pub fn observe(&mut self, p: &[f64]) {
        if let Some(r) = &mut self.running {
            for (s, q) in r.sum.iter_mut().zip(p) {
                *s += r.weight * q;
            }
            r.weight_sum += r.weight;
            r.weight *= self.decay;
        }
    }

    /// The execution ended: eq. 5.11 `p_new = (alpha p̄ + beta p_old) / (alpha + beta)`.
    pub fn end(&mut self) {
        let Some(r) = self.running.take() else { return };
        if r.weight_sum <= 0.0 {
            return;
        }
        let (a, b) = (self.alpha, self.beta);
        if let Some(row) = self.est.get_mut(r.action) {
            for (e, s) in row.iter_mut().zip(&r.sum) {
                *e = (a * s / r.weight_sum + b * *e) / (a + b);
            }
            let total: f64 = row.iter().sum();
            if total > 0.0 {
                row.iter_mut().for_each(|e| *e /= total);
            }
            self.row_entropy[r.action] = entropy(row);
        }
    }

    /// Eq. 5.12, the `k`-th summand `p(a_k) H(I|â_k)`.
    pub fn h2(&self, p_action: &[f64], out: &mut [f64]) {
        for ((o, pa), h) in out.iter_mut().zip(p_action).zip(&self.row_entropy) {
            *o = pa * h;
        }
    }

    /// `H(I|â_k)`, the entropy of row `k`.
    pub fn row_entropy(&self, k: usize) -> f64 {
        self.row_entropy.get(k).copied().unwrap_or(0.0)
    }

    /// Row `k` of the estimate.
    pub fn estimate(&self, k: usize) -> &[f64] {
        &self.est[k]
    }
}

/// Eq. 5.13: `H(I|a_k) = (H1 + H2) / (2 lg N)`.
pub fn combined(h1: f64, h2: f64, n: usize) -> f64 {
    let d = 2.0 * (n.max(2) as f64).log2();
    ((h1 + h2) / d).clamp(0.0, 1.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn entropy_maximum_is_lg_n() {
        assert!((entropy(&[1.0 / 3.0; 3]) - 3f64.log2()).abs() < 1e-12);
        assert_eq!(entropy(&[1.0, 0.0]), 0.0);
        // the maximum of -p lg p is at 1/e with value 1/(e ln 2) (5.8.2)
        let e = std::f64::consts::E;
        assert!((entropy(&[1.0 / e]) - 1.0 / (e * 2f64.ln())).abs() < 1e-12);
    }

    #[test]
    fn eq_5_10_by_hand() {
        // Two intentions, one action that both intentions select with 0.5.
        let sel = vec![vec![0.5, 0.5], vec![1.0, 0.0]];
        let p = [0.25, 0.75];
        let mut pa = [0.0; 2];
        action_probabilities(&sel, &p, &mut pa);
        assert_eq!(pa, [0.5, 0.25]);
        let mut h = [0.0; 2];
        h1(&sel, &p, &pa, &mut h);
        // action 0: p(i|a) = (0.25, 0.75); summand = 0.5 * H(0.25, 0.75) = 0.5 * 0.811278...
        let h_025 = -(0.25f64 * 0.25f64.log2() + 0.75 * 0.75f64.log2());
        assert!((h[0] - 0.5 * h_025).abs() < 1e-12);
        // action 1 selects only intention 0: no uncertainty left
        assert_eq!(h[1], 0.0);
    }

    #[test]
    fn eq_5_11_and_5_12_by_hand() {
        let mut l = LearnedIntentions::new(2, 1, 1.0, 2.0, 0.5);
        let mut h = [0.0];
        l.h2(&[0.5], &mut h);
        assert!((h[0] - 0.5).abs() < 1e-12); // 0.5 * lg 2
        l.begin(0);
        l.observe(&[1.0, 0.0]); // weight 1
        l.observe(&[0.0, 1.0]); // weight 0.5
        l.end();
        // p̄ = (1, 0.5)/1.5 = (2/3, 1/3); p_new = (1 * p̄ + 2 * 0.5)/3 = (5/9, 4/9)
        assert!((l.estimate(0)[0] - 5.0 / 9.0).abs() < 1e-12);
        assert!((l.estimate(0)[1] - 4.0 / 9.0).abs() < 1e-12);
        l.h2(&[1.0], &mut h);
        assert!((h[0] - entropy(&[5.0 / 9.0, 4.0 / 9.0])).abs() < 1e-12);
    }

    #[test]
    fn eq_5_13_by_hand() {
        // N = 4: 2 lg 4 = 4
        assert!((combined(1.0, 2.0, 4) - 0.75).abs() < 1e-12);
    }
}

//! Success bookkeeping: expected success E (eq. 5.15), and the success rate that adapts the IIR
//! cutoff (5.5.2) and phi (5.8.6).
//!
//! The thesis says E averages three success probabilities from "the overall history of the
//! actions and the history depending on the possible intentions", without naming them. This
//! implementation chooses, for action `a_k`:
//!
//! * `e1`: the success rate of `a_k` over all its executions,
//! * `e2`: the success rate of `a_k` over executions started with the same set Γ as now,
//! * `e3`: the success rate of `a_k` over executions started when the most probable intention
//!   was the one that is most probable now.
//!
//! Each is Laplace-smoothed, `(done + 1) / (done + aborted + 2)`, so an action with no history
//! has `e = 0.5` rather than 0 or 1.

use std::collections::HashMap;

#[derive(Debug, Clone, Copy, Default, PartialEq)]
struct Count {
    done: f64,
    aborted: f64,
}

impl Count {
    fn laplace(self) -> f64 {
        (self.done + 1.0) / (self.done + self.aborted + 2.0)
    }
    fn add(&mut self, success: bool) {
        if success {
            self.done += 1.0;
        } else {
            self.aborted += 1.0;
        }
    }
}

/// What was true when an execution started, so its outcome is booked under the right history.
#[derive(Debug, Clone, PartialEq)]
pub struct StartContext {
    pub action: usize,
    /// Γ at the start, sorted ascending.
    pub gamma: Vec<u16>,
    /// The most probable intention at the start.
    pub top: usize,
}

/// Execution outcomes, per action and overall.
#[derive(Debug, Clone)]
pub struct SuccessStats {
    m: usize,
    per_action: Vec<Count>,
    by_gamma: HashMap<Vec<u16>, Vec<Count>>,
    /// `N x M`, by most probable intention.
    by_top: Vec<Count>,
    overall: Count,
    prior_rate: f64,
    prior_weight: f64,
}

impl SuccessStats {
    /// `prior_rate` and `prior_weight` seed the overall rate: it starts at `prior_rate` and
    /// moves away as if `prior_weight` executions had already happened at that rate.
    pub fn new(n: usize, m: usize, prior_rate: f64, prior_weight: f64) -> SuccessStats {
        SuccessStats {
            m,
            per_action: vec![Count::default(); m],
            by_gamma: HashMap::new(),
            by_top: vec![Count::default(); n * m],
            overall: Count::default(),
            prior_rate,
            prior_weight,
        }
    }

    /// Books the outcome of one execution.
    pub fn record(&mut self, start: &StartContext, success: bool) {
        let a = start.action;
        if a >= self.m {
            return;
        }
        self.per_action[a].add(success);
        self.by_gamma
            .entry(start.gamma.clone())
            .or_insert_with(|| vec![Count::default(); self.m])[a]
            .add(success);
        if let Some(c) = self.by_top.get_mut(start.top * self.m + a) {
            c.add(success);
        }
        self.overall.add(success);
    }

    /// Eq. 5.15 for every action, `E = (e1 + e2 + e3) / 3`, given the current (sorted) Γ and
    /// most probable intention.
    pub fn expected_success(&self, gamma: &[u16], top: usize, out: &mut [f64]) {
        let by_gamma = self.by_gamma.get(gamma);
        for (a, o) in out.iter_mut().enumerate().take(self.m) {
            let e1 = self.per_action[a].laplace();
            let e2 = by_gamma.map_or(0.5, |v| v[a].laplace());
            let e3 = self
                .by_top
                .get(top * self.m + a)
                .map_or(0.5, |c| c.laplace());
            *o = (e1 + e2 + e3) / 3.0;
        }
    }

    /// Completed versus human-aborted executions, in [0, 1].
    pub fn success_rate(&self) -> f64 {
        let c = self.overall;
        (c.done + self.prior_weight * self.prior_rate)
            / (c.done + c.aborted + self.prior_weight).max(1e-12)
    }

    /// (done, aborted) over all actions.
    pub fn totals(&self) -> (u64, u64) {
        (self.overall.done as u64, self.overall.aborted as u64)
    }
}

/// Maps the success rate into `[lo, hi]` linearly (phi in 5.8.6, the cutoff in 5.5.2).
pub fn adapt(rate: f64, lo: f64, hi: f64) -> f64 {
    lo + (hi - lo) * rate.clamp(0.0, 1.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ctx(action: usize, gamma: &[u16], top: usize) -> StartContext {
        StartContext {
            action,
            gamma: gamma.to_vec(),
            top,
        }
    }

    #[test]
    fn eq_5_15_by_hand() {
        let mut s = SuccessStats::new(3, 2, 0.0, 4.0);
        let mut e = [0.0; 2];
        s.expected_success(&[0, 1], 0, &mut e);
        assert_eq!(e, [0.5, 0.5]);
        s.record(&ctx(0, &[0, 1], 0), true);
        s.record(&ctx(0, &[1, 2], 1), false);
        s.expected_success(&[0, 1], 0, &mut e);
        // e1 = (1+1)/(2+2) = 0.5; e2 (Γ={0,1}: 1 done) = 2/3; e3 (top 0: 1 done) = 2/3
        assert!((e[0] - (0.5 + 2.0 / 3.0 + 2.0 / 3.0) / 3.0).abs() < 1e-12);
        s.expected_success(&[1, 2], 1, &mut e);
        // e1 = 0.5; e2 = 1/3; e3 = 1/3
        assert!((e[0] - (0.5 + 1.0 / 3.0 + 1.0 / 3.0) / 3.0).abs() < 1e-12);
        assert_eq!(e[1], 0.5);
    }

    #[test]
    fn success_rate_starts_at_the_prior() {
        let mut s = SuccessStats::new(2, 1, 0.0, 4.0);
        assert_eq!(s.success_rate(), 0.0);
        for _ in 0..4 {
            s.record(&ctx(0, &[0], 0), true);
        }
        assert_eq!(s.success_rate(), 0.5);
        s.record(&ctx(0, &[0], 0), false);
        assert!((s.success_rate() - 4.0 / 9.0).abs() < 1e-12);
        assert!((adapt(0.5, 0.1, 0.9) - 0.5).abs() < 1e-12);
    }
}

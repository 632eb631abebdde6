//! The "psycho-hydraulic" action selection filter (5.8, Fig. 5.7).

/// One reservoir per action, filled by its tendency and drained by a constant outflow.
///
/// SPEC-NOTES 5.8: `level = max(0, level + t(a_k) - outflow)`; all levels reset when an action
/// finishes, and the finished action is blocked for FINISHED_BLOCK_TIME. Levels are capped at
/// `level_max` (a reservoir has a rim) so a long-held tendency drains in bounded time.
#[derive(Debug, Clone)]
pub struct Reservoirs {
    outflow: f64,
    level_max: f64,
    levels: Vec<f64>,
    blocked_until: Vec<f64>,
}

impl Reservoirs {
    pub fn new(m: usize, outflow: f64, level_max: f64) -> Reservoirs {
        Reservoirs {
            outflow,
            level_max,
            levels: vec![0.0; m],
            blocked_until: vec![f64::NEG_INFINITY; m],
        }
    }

    /// One cycle of inflow and outflow.
    pub fn step(&mut self, tendencies: &[f64]) {
        for (l, t) in self.levels.iter_mut().zip(tendencies) {
            *l = (*l + t - self.outflow).clamp(0.0, self.level_max);
        }
    }

    /// The action with the highest level (lowest index on a tie) when any reservoir is not
    /// empty, or `None`. When that action is blocked at `now` the answer is `None`: the
    /// thesis shows "no action" while a blocked action's tendency rises again (5.9.3), rather
    /// than falling through to the next reservoir.
    pub fn select(&self, now: f64) -> Option<usize> {
        let mut best: Option<usize> = None;
        for (k, l) in self.levels.iter().enumerate() {
            if *l > 0.0 && best.is_none_or(|b| *l > self.levels[b]) {
                best = Some(k);
            }
        }
        best.filter(|k| !self.is_blocked(*k, now))
    }

    /// An action finished at `now`: empty every reservoir, block the action until `until`.
    pub fn finished(&mut self, action: usize, until: f64) {
        self.levels.iter_mut().for_each(|l| *l = 0.0);
        if let Some(b) = self.blocked_until.get_mut(action) {
            *b = until;
        }
    }

    /// An action was aborted at `now`: empty its reservoir only, block it until `until`.
    pub fn aborted(&mut self, action: usize, until: f64) {
        if let Some(l) = self.levels.get_mut(action) {
            *l = 0.0;
        }
        if let Some(b) = self.blocked_until.get_mut(action) {
            *b = until;
        }
    }

    pub fn is_blocked(&self, action: usize, now: f64) -> bool {
        self.blocked_until.get(action).is_some_and(|b| now < *b)
    }

    pub fn levels(&self) -> &[f64] {
        &self.levels
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inflow_outflow_by_hand() {
        let mut r = Reservoirs::new(3, 0.25, 1.0);
        r.step(&[1.0, 0.5, 0.1]);
        assert_eq!(r.levels(), &[0.75, 0.25, 0.0]);
        r.step(&[1.0, 0.5, 0.1]);
        assert_eq!(r.levels(), &[1.0, 0.5, 0.0]);
        assert_eq!(r.select(0.0), Some(0));
        r.step(&[0.0, 0.5, 0.0]);
        r.step(&[0.0, 0.5, 0.0]);
        assert_eq!(r.levels(), &[0.5, 1.0, 0.0]);
        assert_eq!(r.select(0.0), Some(1));
    }

    #[test]
    fn empty_reservoirs_select_nothing() {
        let r = Reservoirs::new(2, 0.1, 1.0);
        assert_eq!(r.select(0.0), None);
    }

    #[test]
    fn finished_resets_and_blocks() {
        let mut r = Reservoirs::new(2, 0.0, 10.0);
        r.step(&[1.0, 0.5]);
        r.finished(0, 5.0);
        assert_eq!(r.levels(), &[0.0, 0.0]);
        r.step(&[1.0, 0.5]);
        assert_eq!(r.select(4.9), None);
        assert_eq!(r.select(5.0), Some(0));
    }
}

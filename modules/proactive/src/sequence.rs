//! Criterion 4, action sequences (5.8.5): a FIFO episodic memory of completed actions and the
//! score `seq(a_k)` of eq. 5.18.

use std::collections::VecDeque;

/// The last `L` successfully completed actions (Table 5.5), oldest first.
#[derive(Debug, Clone)]
pub struct EpisodicMemory {
    capacity: usize,
    decay: f64,
    fifo: VecDeque<usize>,
    seq: Vec<f64>,
    dirty: bool,
    scratch: Vec<usize>,
}

impl EpisodicMemory {
    pub fn new(m: usize, capacity: usize, decay: f64) -> EpisodicMemory {
        EpisodicMemory {
            capacity: capacity.max(1),
            decay,
            fifo: VecDeque::with_capacity(capacity.max(1)),
            seq: vec![0.0; m],
            dirty: false,
            scratch: Vec::new(),
        }
    }

    /// An action completed successfully.
    pub fn push(&mut self, action: usize) {
        if self.fifo.len() == self.capacity {
            self.fifo.pop_front();
        }
        self.fifo.push_back(action);
        self.dirty = true;
    }

    pub fn len(&self) -> usize {
        self.fifo.len()
    }

    pub fn is_empty(&self) -> bool {
        self.fifo.is_empty()
    }

    /// `seq(a_k)` normalised to [0, 1] by its maximum over the actions (0 everywhere when no
    /// match exists). It only changes when the memory does, so it is recomputed lazily.
    pub fn scores(&mut self) -> &[f64] {
        if self.dirty {
            self.recompute();
            self.dirty = false;
        }
        &self.seq
    }

    /// Eq. 5.18: for every earlier position `e` whose preceding actions equal the most recent
    /// ones, `seq(m[e]) += w * length`, with the longest such match per position and
    /// `w = decay^age` where `age` counts completed actions between `m[e]` and now.
    fn recompute(&mut self) {
        self.seq.iter_mut().for_each(|s| *s = 0.0);
        self.scratch.clear();
        self.scratch.extend(self.fifo.iter().copied());
        let m = &self.scratch;
        let n = m.len();
        for e in 1..n {
            let mut len = 0;
            while len < e && m[e - 1 - len] == m[n - 1 - len] {
                len += 1;
            }
            if len > 0
                && let Some(s) = self.seq.get_mut(m[e])
            {
                *s += self.decay.powi((n - 1 - e) as i32) * len as f64;
            }
        }
        let max = self.seq.iter().copied().fold(0.0, f64::max);
        if max > 0.0 {
            self.seq.iter_mut().for_each(|s| *s /= max);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn eq_5_18_by_hand() {
        let mut mem = EpisodicMemory::new(4, 16, 0.5);
        // history 0 1 2 | 0 1 3 | 0 1: "0 1" was followed by 2 (age 5) and by 3 (age 2).
        for a in [0, 1, 2, 0, 1, 3, 0, 1] {
            mem.push(a);
        }
        let s = mem.scores().to_vec();
        // e = 2 (m[2] = 2): match length 2, age 8-1-2 = 5 -> 2 * 0.5^5 = 0.0625
        // e = 5 (m[5] = 3): length 2 (m[3..5] = 0 1, and m[2] = 2 != m[5] = 3), age 2 -> 0.5
        // e = 3 (m[3] = 0): m[2] = 2 vs m[7] = 1, no match; e = 6 (m[6] = 0): m[5] = 3, no.
        // e = 1, 4, 7 (m[e] = 1): m[e-1] = 0 vs m[7] = 1, no match.
        assert_eq!(s[0], 0.0);
        assert_eq!(s[1], 0.0);
        assert!((s[2] - 0.0625 / 0.5).abs() < 1e-12);
        assert!((s[3] - 1.0).abs() < 1e-12);
    }

    #[test]
    fn fifo_forgets_the_oldest() {
        let mut mem = EpisodicMemory::new(3, 3, 1.0);
        for a in [2, 0, 1, 0] {
            mem.push(a);
        }
        assert_eq!(mem.len(), 3);
        // memory 0 1 0: "0" followed by 1 at e = 1
        assert_eq!(mem.scores(), &[0.0, 1.0, 0.0]);
    }
}

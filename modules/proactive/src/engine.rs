//! The proactive execution loop of 5.4: one [`ProactiveEngine::step`] per cycle.
//!
//! Order within a cycle: the supervisor's signals of the previous cycle are booked first, then the
//! PDFI is filtered (median, IIR), the base probability is learned and the a-posteriori PDFI
//! formed, Γ determined, the case chosen, tendencies computed, accumulated and an action selected.

use std::collections::VecDeque;

use crate::bayes::{BaseProbability, a_posteriori};
use crate::entropy::{self, LearnedIntentions};
use crate::filter::{Biquad, IirLowPass, MedianFilter};
use crate::hydraulic::Reservoirs;
use crate::possible::possible_intentions;
use crate::sequence::EpisodicMemory;
use crate::success::{StartContext, SuccessStats, adapt};
use crate::tables::Tables;
use crate::valence::{InhibitoryGain, valence};

/// The action selection case of 5.8 (Fig. 5.6).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Case {
    /// 1a: Γ is empty, no intention prevails.
    NoIntention,
    /// 1b: more than PE_MAX possible intentions.
    TooMany,
    /// 2: exactly one possible intention; its column of Table 5.1 is the tendency.
    Unique,
    /// 3: 2..=PE_MAX possible intentions, proactive execution.
    Proactive,
}

impl Case {
    pub fn label(self) -> &'static str {
        match self {
            Case::NoIntention => "1a",
            Case::TooMany => "1b",
            Case::Unique => "2",
            Case::Proactive => "3",
        }
    }
}

/// What the execution supervisor reports about a task instance (the suggestion's `instance`).
///
/// SPEC-NOTES 5.9.4: every signal names its instance; one for an instance the engine does not
/// know, or already closed, is ignored (the thesis' bug took the previous action's `finished`
/// for the current one).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Signal {
    Started(u64),
    Done(u64),
    Aborted(u64),
}

/// The output to the task planner.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Suggestion {
    /// The suggested action, `None` for "no action".
    pub action: Option<usize>,
    /// This cycle is a proactive execution case (case 3).
    pub pe_flag: bool,
    /// Task instance id of the suggestion: a new one for every newly suggested action, from 1;
    /// kept while the same action stays suggested and while no action is.
    pub instance: u64,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum InstanceState {
    Suggested,
    Running,
}

#[derive(Debug, Clone)]
struct Instance {
    id: u64,
    state: InstanceState,
    /// PE_Flag when it was suggested: the supervisor may preempt a proactively started task.
    pe_flag: bool,
    ctx: StartContext,
}

/// Eq. 5.19: `t = phi/2 (1 - H) + E V / 4 + (1 - phi)/2 (1 - risk) + seq / 4`, in [0, 1] when
/// every criterion is.
pub fn tendency(phi: f64, h: f64, e: f64, v: f64, risk: f64, seq: f64) -> f64 {
    0.5 * phi * (1.0 - h) + 0.25 * e * v + 0.5 * (1.0 - phi) * (1.0 - risk) + 0.25 * seq
}

/// How many suggested-but-unresolved instances are remembered; older ones are forgotten, and a
/// late signal for them is ignored.
const OPEN_INSTANCES: usize = 32;

/// Proactive execution over one set of [`Tables`].
pub struct ProactiveEngine {
    tables: Tables,
    n: usize,
    m: usize,
    /// Table 5.1 by action: the intentions with `p(a_k|i_j) > 0`.
    sel_by_action: Vec<Vec<(usize, f64)>>,
    /// Table 5.1 by intention: the actions it can select.
    actions_of: Vec<Vec<usize>>,
    median: MedianFilter,
    iir: IirLowPass,
    base: BaseProbability,
    learned: LearnedIntentions,
    stats: SuccessStats,
    ig: InhibitoryGain,
    memory: EpisodicMemory,
    reservoirs: Reservoirs,
    // per-cycle values, kept for inspection and the RUN file
    raw: Vec<f64>,
    median_out: Vec<f64>,
    filtered: Vec<f64>,
    posterior: Vec<f64>,
    possible: Vec<f64>,
    gamma: Vec<usize>,
    gamma_key: Vec<u16>,
    order: Vec<usize>,
    in_gamma_a: Vec<bool>,
    p_action: Vec<f64>,
    expected: Vec<f64>,
    tendencies: Vec<f64>,
    case: Case,
    phi: f64,
    cutoff_hz: f64,
    suggestion: Suggestion,
    next_instance: u64,
    open: VecDeque<Instance>,
    executing: Option<u64>,
    ignored_signals: u64,
}

impl ProactiveEngine {
    pub fn new(tables: Tables) -> ProactiveEngine {
        let n = tables.n_intentions();
        let m = tables.n_actions();
        let p = &tables.params;
        let tu = &tables.tuning;
        let sel_by_action: Vec<Vec<(usize, f64)>> = tables
            .action_selection
            .iter()
            .map(|row| {
                row.iter()
                    .enumerate()
                    .filter(|(_, s)| **s > 0.0)
                    .map(|(j, s)| (j, *s))
                    .collect()
            })
            .collect();
        let mut actions_of = vec![Vec::new(); n];
        for (k, row) in sel_by_action.iter().enumerate() {
            for (j, _) in row {
                actions_of[*j].push(k);
            }
        }
        let span = p.phi_max - p.phi_min;
        let prior_rate = if span > 0.0 {
            (p.phi_initial - p.phi_min) / span
        } else {
            0.0
        };
        let stats = SuccessStats::new(n, m, prior_rate, tu.success_prior_weight);
        let rate = stats.success_rate();
        let cutoff_hz = adapt(rate, tu.iir_cutoff_min_hz, tu.iir_cutoff_max_hz);
        let fs = 1.0 / p.cycle_s;
        ProactiveEngine {
            n,
            m,
            sel_by_action,
            actions_of,
            median: MedianFilter::new(n, p.filter_depth_median),
            iir: IirLowPass::new(n, Biquad::butterworth(cutoff_hz, fs)),
            base: BaseProbability::new(n, tu.base_alpha, tu.base_beta),
            learned: LearnedIntentions::new(n, m, tu.h2_alpha, tu.h2_beta, tu.h2_decay),
            ig: InhibitoryGain::new(m, p.inhibitory_gain_alpha, p.inhibitory_gain_beta),
            memory: EpisodicMemory::new(m, tu.fifo_length, tu.seq_decay),
            reservoirs: Reservoirs::new(m, tu.outflow, tu.level_max),
            phi: adapt(rate, p.phi_min, p.phi_max),
            stats,
            raw: vec![0.0; n],
            median_out: vec![0.0; n],
            filtered: vec![0.0; n],
            posterior: vec![1.0 / n as f64; n],
            possible: vec![0.0; n],
            gamma: Vec::with_capacity(n),
            gamma_key: Vec::with_capacity(n),
            order: Vec::with_capacity(n),
            in_gamma_a: vec![false; m],
            p_action: vec![0.0; m],
            expected: vec![0.0; m],
            tendencies: vec![0.0; m],
            case: Case::NoIntention,
            cutoff_hz,
            suggestion: Suggestion {
                action: None,
                pe_flag: false,
                instance: 0,
            },
            next_instance: 1,
            open: VecDeque::with_capacity(OPEN_INSTANCES),
            executing: None,
            ignored_signals: 0,
            tables,
        }
    }

    /// One cycle at time `t` (seconds) with this cycle's PDFI (one value per intention, in the
    /// order of the tables) and the supervisor's signals since the last cycle.
    pub fn step(&mut self, t: f64, pdfi: &[f64], signals: &[Signal]) -> Suggestion {
        for s in signals {
            self.signal(t, *s);
        }
        self.filter(pdfi);
        self.base.update(&self.filtered);
        a_posteriori(self.base.values(), &self.filtered, &mut self.posterior);
        if self.executing.is_some() {
            self.learned.observe(&self.posterior);
        }
        possible_intentions(
            &self.posterior,
            self.tables.params.thresh_max_diff,
            &mut self.order,
            &mut self.gamma,
        );
        self.possible.iter_mut().for_each(|v| *v = 0.0);
        for j in &self.gamma {
            self.possible[*j] = self.posterior[*j];
        }
        self.gamma_key.clear();
        self.gamma_key.extend(self.gamma.iter().map(|j| *j as u16));
        self.gamma_key.sort_unstable();

        self.case = match self.gamma.len() {
            0 => Case::NoIntention,
            1 => Case::Unique,
            g if g > self.tables.params.pe_max => Case::TooMany,
            _ => Case::Proactive,
        };
        self.tendencies.iter_mut().for_each(|v| *v = 0.0);
        match self.case {
            Case::NoIntention | Case::TooMany => {}
            Case::Unique => {
                let j = self.gamma[0];
                for (k, row) in self.tables.action_selection.iter().enumerate() {
                    self.tendencies[k] = row[j];
                }
            }
            Case::Proactive => self.proactive_tendencies(),
        }
        self.reservoirs.step(&self.tendencies);
        let selected = self.reservoirs.select(t);
        let pe_flag = self.case == Case::Proactive;
        if selected != self.suggestion.action
            && let Some(a) = selected
        {
            self.new_instance(a, pe_flag);
        }
        self.suggestion.action = selected;
        self.suggestion.pe_flag = pe_flag;
        self.suggestion
    }

    fn filter(&mut self, pdfi: &[f64]) {
        for (r, p) in self.raw.iter_mut().zip(pdfi) {
            *r = if p.is_finite() {
                p.clamp(0.0, 1.0)
            } else {
                0.0
            };
        }
        self.median.step(&self.raw, &mut self.median_out);
        self.iir.step(&self.median_out, &mut self.filtered);
        // A Butterworth step response overshoots by a few percent; probabilities stay in [0, 1].
        self.filtered
            .iter_mut()
            .for_each(|v| *v = v.clamp(0.0, 1.0));
    }

    /// Case 3: eq. 5.19 for the actions in Γ_A (those some intention of Γ selects), 0 elsewhere.
    fn proactive_tendencies(&mut self) {
        self.in_gamma_a.iter_mut().for_each(|b| *b = false);
        for j in &self.gamma {
            for k in &self.actions_of[*j] {
                self.in_gamma_a[*k] = true;
            }
        }
        for (o, row) in self.p_action.iter_mut().zip(&self.sel_by_action) {
            *o = row.iter().map(|(j, s)| s * self.posterior[*j]).sum();
        }
        let top = self.gamma[0];
        self.stats
            .expected_success(&self.gamma_key, top, &mut self.expected);
        let phi = self.phi;
        let ig = self.ig.values();
        let seq = self.memory.scores();
        for k in 0..self.m {
            if !self.in_gamma_a[k] {
                continue;
            }
            let pa = self.p_action[k];
            // eq. 5.10, k-th summand, over the non-zero entries of row k
            let mut h1 = 0.0;
            if pa > 0.0 {
                for (j, s) in &self.sel_by_action[k] {
                    let x = s * self.posterior[*j];
                    if x > 0.0 {
                        h1 -= x * (x / pa).log2();
                    }
                }
            }
            let h2 = pa * self.learned.row_entropy(k);
            let h = entropy::combined(h1.max(0.0), h2, self.n);
            let v = valence(self.tables.static_value[k], ig[k]);
            let risk = self.tables.risk[k];
            self.tendencies[k] = tendency(phi, h, self.expected[k], v, risk, seq[k]);
        }
    }

    fn new_instance(&mut self, action: usize, pe_flag: bool) {
        let id = self.next_instance;
        self.next_instance += 1;
        if self.open.len() == OPEN_INSTANCES
            && let Some(pos) = self
                .open
                .iter()
                .position(|i| i.state == InstanceState::Suggested)
        {
            self.open.remove(pos);
        }
        if self.open.len() == OPEN_INSTANCES {
            self.open.pop_front();
        }
        self.open.push_back(Instance {
            id,
            state: InstanceState::Suggested,
            pe_flag,
            ctx: StartContext {
                action,
                gamma: self.gamma_key.clone(),
                top: self.gamma.first().copied().unwrap_or(0),
            },
        });
        self.suggestion.instance = id;
    }

    fn signal(&mut self, t: f64, s: Signal) {
        let id = match s {
            Signal::Started(id) | Signal::Done(id) | Signal::Aborted(id) => id,
        };
        let Some(pos) = self.open.iter().position(|i| i.id == id) else {
            self.ignored_signals += 1;
            return;
        };
        match s {
            Signal::Started(_) => {
                if self.open[pos].state == InstanceState::Running {
                    return;
                }
                if let Some(prev) = self.executing {
                    // The supervisor started another task without closing this one: it was
                    // replaced, which counts as an abort.
                    self.close(t, prev, false);
                }
                let Some(pos) = self.open.iter().position(|i| i.id == id) else {
                    return;
                };
                self.open[pos].state = InstanceState::Running;
                let a = self.open[pos].ctx.action;
                self.ig.on_start(a, &self.tables.energization);
                self.learned.begin(a);
                self.executing = Some(id);
            }
            Signal::Done(_) => self.close(t, id, true),
            Signal::Aborted(_) => self.close(t, id, false),
        }
    }

    /// Books the outcome of an instance and forgets it.
    fn close(&mut self, t: f64, id: u64, success: bool) {
        let Some(pos) = self.open.iter().position(|i| i.id == id) else {
            return;
        };
        let Some(inst) = self.open.remove(pos) else {
            return;
        };
        let a = inst.ctx.action;
        if self.executing == Some(id) {
            self.learned.end();
            self.executing = None;
        }
        self.stats.record(&inst.ctx, success);
        let until = t + self.tables.params.finished_block_time_s;
        if success {
            self.memory.push(a);
            self.reservoirs.finished(a, until);
        } else {
            // Not in the thesis: an aborted action would refill and restart at once; it is
            // drained and blocked like a finished one, the others keep their levels so a
            // replacement that is already running is not interrupted.
            self.reservoirs.aborted(a, until);
        }
        // A new instance is needed before the same action can be suggested again.
        if self.suggestion.instance == id {
            self.suggestion.action = None;
        }
        let rate = self.stats.success_rate();
        let p = &self.tables.params;
        let tu = &self.tables.tuning;
        self.phi = adapt(rate, p.phi_min, p.phi_max);
        self.cutoff_hz = adapt(rate, tu.iir_cutoff_min_hz, tu.iir_cutoff_max_hz);
        self.iir
            .set_coefficients(Biquad::butterworth(self.cutoff_hz, 1.0 / p.cycle_s));
    }

    pub fn tables(&self) -> &Tables {
        &self.tables
    }
    /// The PDFI as received (clamped to [0, 1]).
    pub fn raw(&self) -> &[f64] {
        &self.raw
    }
    /// After median and IIR filter.
    pub fn filtered(&self) -> &[f64] {
        &self.filtered
    }
    /// The a-posteriori PDFI (eq. 5.5).
    pub fn posterior(&self) -> &[f64] {
        &self.posterior
    }
    /// The base probability (eq. 5.4).
    pub fn base(&self) -> &[f64] {
        self.base.values()
    }
    /// The a-posteriori value of each possible intention, 0 for the others (as the thesis plots).
    pub fn possible(&self) -> &[f64] {
        &self.possible
    }
    /// Γ, most probable first.
    pub fn gamma(&self) -> &[usize] {
        &self.gamma
    }
    pub fn tendencies(&self) -> &[f64] {
        &self.tendencies
    }
    /// The psycho-hydraulic levels `t_f(a_k)`.
    pub fn accumulated(&self) -> &[f64] {
        self.reservoirs.levels()
    }
    pub fn case(&self) -> Case {
        self.case
    }
    pub fn phi(&self) -> f64 {
        self.phi
    }
    pub fn cutoff_hz(&self) -> f64 {
        self.cutoff_hz
    }
    pub fn suggestion(&self) -> Suggestion {
        self.suggestion
    }
    /// The instance the supervisor reported as running.
    pub fn executing(&self) -> Option<u64> {
        self.executing
    }
    /// PE_Flag at the time instance `id` was suggested, while it is open.
    pub fn instance_pe_flag(&self, id: u64) -> Option<bool> {
        self.open.iter().find(|i| i.id == id).map(|i| i.pe_flag)
    }
    /// Signals that named no open instance.
    pub fn ignored_signals(&self) -> u64 {
        self.ignored_signals
    }
    /// (done, aborted) executions so far.
    pub fn outcomes(&self) -> (u64, u64) {
        self.stats.totals()
    }
    pub fn is_blocked(&self, action: usize, t: f64) -> bool {
        self.reservoirs.is_blocked(action, t)
    }
    pub fn inhibitory_gains(&self) -> &[f64] {
        self.ig.values()
    }
}

#[cfg(test)]
#[path = "engine_tests.rs"]
mod tests;

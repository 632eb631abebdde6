//! Offline runs: the engine over a PDFI series with a simulated execution supervisor, producing
//! the RUN table (one row per cycle) that `mca proactive plot` draws.
//!
//! The simulated supervisor follows 5.9.5: a task runs for its duration from the tables file and
//! then reports done; a newly suggested task replaces the running one only when that one was
//! started proactively (PE_Flag set) — a task started from a clear intention, or an explicit MMI
//! command, is never preempted by a suggestion.

use std::fmt::Write as _;

use crate::engine::{ProactiveEngine, Signal, Suggestion};
use crate::pdfi::PdfiSeries;
use crate::tables::Tables;

#[derive(Debug, Clone, PartialEq)]
struct Task {
    /// Engine instance id; 0 for an explicit MMI task (the engine did not suggest it).
    instance: u64,
    action: usize,
    started: f64,
    preemptible: bool,
}

/// What the simulated supervisor did in a cycle, for the RUN file.
#[derive(Debug, Clone, PartialEq)]
pub enum SupervisorEvent {
    Started { action: usize, proactive: bool },
    Done { action: usize },
    Replaced { old: usize, new: usize },
    Command { action: usize },
}

/// A minimal execution supervisor for offline runs.
#[derive(Debug, Clone)]
pub struct SimSupervisor {
    durations: Vec<f64>,
    running: Option<Task>,
    last_started: u64,
}

impl SimSupervisor {
    pub fn new(durations: Vec<f64>) -> SimSupervisor {
        SimSupervisor {
            durations,
            running: None,
            last_started: 0,
        }
    }

    /// The running action, if any.
    pub fn running(&self) -> Option<usize> {
        self.running.as_ref().map(|t| t.action)
    }

    /// An explicit command from an MMI at time `t`: it has priority over whatever runs (a
    /// suggested task it displaces is reported aborted) and is never preempted by suggestions.
    pub fn command(&mut self, t: f64, action: usize, signals: &mut Vec<Signal>) -> SupervisorEvent {
        if let Some(old) = self.running.take()
            && old.instance != 0
        {
            signals.push(Signal::Aborted(old.instance));
        }
        self.running = Some(Task {
            instance: 0,
            action,
            started: t,
            preemptible: false,
        });
        SupervisorEvent::Command { action }
    }

    /// One cycle at `t` with this cycle's suggestion; signals for the engine go to `signals`
    /// (delivered the next cycle, as over an edge).
    pub fn cycle(
        &mut self,
        t: f64,
        s: Suggestion,
        signals: &mut Vec<Signal>,
        events: &mut Vec<SupervisorEvent>,
    ) {
        if let Some(task) = &self.running {
            let d = self.durations.get(task.action).copied().unwrap_or(0.0);
            // Small tolerance: cycle times are sums of 0.1 s steps.
            if t - task.started >= d - 1e-9 {
                if task.instance != 0 {
                    signals.push(Signal::Done(task.instance));
                }
                events.push(SupervisorEvent::Done {
                    action: task.action,
                });
                self.running = None;
            }
        }
        let Some(a) = s.action else { return };
        if s.instance <= self.last_started {
            return;
        }
        let start = |sup: &mut SimSupervisor, signals: &mut Vec<Signal>| {
            signals.push(Signal::Started(s.instance));
            sup.running = Some(Task {
                instance: s.instance,
                action: a,
                started: t,
                preemptible: s.pe_flag,
            });
            sup.last_started = s.instance;
        };
        let replace = match &self.running {
            None => None,
            Some(task) if task.preemptible && task.action != a => {
                Some((task.instance, task.action))
            }
            Some(_) => return,
        };
        if let Some((instance, old)) = replace {
            signals.push(Signal::Aborted(instance));
            events.push(SupervisorEvent::Replaced { old, new: a });
        } else {
            events.push(SupervisorEvent::Started {
                action: a,
                proactive: s.pe_flag,
            });
        }
        start(self, signals);
    }
}

/// One cycle of a run.
#[derive(Debug, Clone, PartialEq)]
pub struct RunRow {
    pub t: f64,
    pub raw: Vec<f64>,
    pub filtered: Vec<f64>,
    pub posterior: Vec<f64>,
    pub possible: Vec<f64>,
    pub tendencies: Vec<f64>,
    pub accumulated: Vec<f64>,
    pub selected: Option<usize>,
    pub pe_flag: bool,
    pub instance: u64,
    pub case: &'static str,
    pub executing: Option<usize>,
    pub events: Vec<SupervisorEvent>,
    pub phi: f64,
    pub cutoff_hz: f64,
}

/// An explicit MMI command injected into an offline run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MmiCommand {
    pub t: f64,
    pub action: usize,
}

/// Runs the engine over every row of `series`.
pub fn run(tables: &Tables, series: &PdfiSeries, commands: &[MmiCommand]) -> Vec<RunRow> {
    let mut engine = ProactiveEngine::new(tables.clone());
    let mut sup = SimSupervisor::new(tables.durations_s.clone());
    let mut inbox: Vec<Signal> = Vec::new();
    let mut outbox: Vec<Signal> = Vec::new();
    let mut out = Vec::with_capacity(series.rows.len());
    let mut next_cmd = 0;
    let mut cmds: Vec<MmiCommand> = commands.to_vec();
    cmds.sort_by(|a, b| a.t.total_cmp(&b.t));
    for r in &series.rows {
        let s = engine.step(r.t, &r.p, &inbox);
        inbox.clear();
        let mut events = Vec::new();
        while next_cmd < cmds.len() && cmds[next_cmd].t <= r.t + 1e-9 {
            events.push(sup.command(r.t, cmds[next_cmd].action, &mut outbox));
            next_cmd += 1;
        }
        sup.cycle(r.t, s, &mut outbox, &mut events);
        std::mem::swap(&mut inbox, &mut outbox);
        out.push(row_from_engine(r.t, &engine, sup.running(), events));
    }
    out
}

fn event_text(tables: &Tables, e: &SupervisorEvent) -> String {
    let name = |a: &usize| {
        tables
            .actions
            .get(*a)
            .map_or("?", String::as_str)
            .to_string()
    };
    match e {
        SupervisorEvent::Started { action, proactive } => {
            format!(
                "start {}{}",
                name(action),
                if *proactive { " (PE)" } else { "" }
            )
        }
        SupervisorEvent::Done { action } => format!("done {}", name(action)),
        SupervisorEvent::Replaced { old, new } => format!("replace {} by {}", name(old), name(new)),
        SupervisorEvent::Command { action } => format!("command {}", name(action)),
    }
}

/// The header line of a RUN file (with newline).
pub fn csv_header(tables: &Tables) -> String {
    let mut s = String::from("t");
    for prefix in ["raw", "filtered", "posterior", "possible"] {
        for i in &tables.intentions {
            let _ = write!(s, ",{prefix}_{i}");
        }
    }
    for prefix in ["tendency", "accumulated"] {
        for a in &tables.actions {
            let _ = write!(s, ",{prefix}_{a}");
        }
    }
    s.push_str(",selected_action,pe_flag,instance,case,executing_action,event,phi,cutoff_hz\n");
    s
}

/// Appends one RUN line (with newline) to `s`.
pub fn csv_row(tables: &Tables, r: &RunRow, s: &mut String) {
    let name = |a: Option<usize>| {
        a.and_then(|a| tables.actions.get(a))
            .map_or("", String::as_str)
    };
    let _ = write!(s, "{:.1}", r.t);
    for v in r
        .raw
        .iter()
        .chain(&r.filtered)
        .chain(&r.posterior)
        .chain(&r.possible)
    {
        let _ = write!(s, ",{v:.4}");
    }
    for v in r.tendencies.iter().chain(&r.accumulated) {
        let _ = write!(s, ",{v:.4}");
    }
    let events: Vec<String> = r.events.iter().map(|e| event_text(tables, e)).collect();
    let _ = writeln!(
        s,
        ",{},{},{},{},{},{},{:.3},{:.3}",
        name(r.selected),
        u8::from(r.pe_flag),
        r.instance,
        r.case,
        name(r.executing),
        events.join("; "),
        r.phi,
        r.cutoff_hz
    );
}

/// The RUN file: header and one line per cycle.
pub fn to_csv(tables: &Tables, rows: &[RunRow]) -> String {
    let mut s = csv_header(tables);
    for r in rows {
        csv_row(tables, r, &mut s);
    }
    s
}

/// A RUN row from the engine's state after a step (the running system records these).
pub fn row_from_engine(
    t: f64,
    engine: &ProactiveEngine,
    executing: Option<usize>,
    events: Vec<SupervisorEvent>,
) -> RunRow {
    let s = engine.suggestion();
    RunRow {
        t,
        raw: engine.raw().to_vec(),
        filtered: engine.filtered().to_vec(),
        posterior: engine.posterior().to_vec(),
        possible: engine.possible().to_vec(),
        tendencies: engine.tendencies().to_vec(),
        accumulated: engine.accumulated().to_vec(),
        selected: s.action,
        pe_flag: s.pe_flag,
        instance: s.instance,
        case: engine.case().label(),
        executing,
        events,
        phi: engine.phi(),
        cutoff_hz: engine.cutoff_hz(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sugg(action: Option<usize>, pe: bool, instance: u64) -> Suggestion {
        Suggestion {
            action,
            pe_flag: pe,
            instance,
        }
    }

    #[test]
    fn proactive_task_is_replaced_but_a_clear_one_is_not() {
        let mut sup = SimSupervisor::new(vec![10.0; 3]);
        let (mut sig, mut ev) = (vec![], vec![]);
        sup.cycle(0.0, sugg(Some(0), true, 1), &mut sig, &mut ev);
        assert_eq!(sig, vec![Signal::Started(1)]);
        sig.clear();
        sup.cycle(0.1, sugg(Some(1), false, 2), &mut sig, &mut ev);
        assert_eq!(sig, vec![Signal::Aborted(1), Signal::Started(2)]);
        sig.clear();
        sup.cycle(0.2, sugg(Some(2), true, 3), &mut sig, &mut ev);
        assert!(sig.is_empty());
        assert_eq!(sup.running(), Some(1));
        sup.cycle(10.1, sugg(Some(2), true, 3), &mut sig, &mut ev);
        assert_eq!(sig, vec![Signal::Done(2), Signal::Started(3)]);
    }

    #[test]
    fn mmi_command_is_never_preempted() {
        let mut sup = SimSupervisor::new(vec![10.0; 3]);
        let (mut sig, mut ev) = (vec![], vec![]);
        sup.command(0.0, 2, &mut sig);
        for n in 1..50 {
            sup.cycle(
                n as f64 * 0.1,
                sugg(Some(n % 2), true, n as u64),
                &mut sig,
                &mut ev,
            );
        }
        assert_eq!(sup.running(), Some(2));
        assert!(sig.is_empty(), "{sig:?}");
    }
}

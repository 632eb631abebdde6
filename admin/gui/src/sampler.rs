//! The sampler: one thread that owns the connection to the running system, reads every bound
//! signal at the layout's rate into one frame, and carries out the page's controls between
//! samples. HTTP threads only read the latest frame ([`Shared`]), so a slow page never slows
//! the sampling and the server holds one frame, however long a page stays open.

use std::sync::mpsc::{Receiver, RecvTimeoutError, Sender};
use std::sync::{Arc, Condvar, Mutex};
use std::time::{Duration, Instant};

use serde_json::{Value, json};

use crate::layout::{Kind, Layout};
use crate::resolve::{BoardField, Resolved, Schema, Source, resolve};

/// Values of one blackboard.
#[derive(Debug, Clone, Copy, Default)]
pub struct BoardValues {
    pub version: Option<f64>,
    pub age_ms: Option<f64>,
    pub size: Option<f64>,
}

/// What the sampler needs from the running system (the live [`crate::Live`] or a fake).
pub trait Backend: Schema {
    /// True when at least one part answers.
    fn alive(&self) -> bool;
    /// Current values of one edge, in edge order.
    fn values(&self, module: &str, edge: &str) -> Result<Vec<f64>, String>;
    /// Current parameter values of a module in list order (NaN for text parameters).
    fn param_values(&self, module: &str) -> Result<Vec<f64>, String>;
    fn board(&self, name: &str) -> Result<BoardValues, String>;
    /// Sets a parameter, returning the value the module now has.
    fn set(&self, module: &str, param: &str, value: &str) -> Result<Value, String>;
    /// Sends a text request, returning the module's answer.
    fn request(&self, module: &str, text: &str) -> Result<String, String>;
    /// The module graph with each part's live state.
    fn graph(&self) -> Result<Value, String>;
}

/// Work the HTTP threads hand to the sampler thread.
pub enum Job {
    /// Act on a slider (`value`) or button widget.
    Control {
        widget: usize,
        value: Option<f64>,
        reply: Sender<Result<Value, String>>,
    },
    Graph {
        reply: Sender<Result<Value, String>>,
    },
}

/// What the page sees: the latest frame, the status line and the bound layout.
#[derive(Debug, Clone, Default)]
pub struct Snapshot {
    /// Increments with every frame.
    pub seq: u64,
    /// `{"t": seconds, "v": [values or null]}`.
    pub frame: String,
    /// `{"state": "running"|"waiting", "message": ..., "layout": version}`.
    pub status: String,
    pub status_seq: u64,
    /// Increments whenever the bindings change (the page then fetches the layout again).
    pub layout_version: u64,
    /// The layout with its bindings, as served at /api/layout.
    pub layout: String,
}

/// The latest snapshot plus a condition variable the event streams wait on.
#[derive(Default)]
pub struct Shared {
    pub latest: Mutex<Snapshot>,
    pub changed: Condvar,
}

impl Shared {
    pub fn snapshot(&self) -> Snapshot {
        self.latest.lock().map(|s| s.clone()).unwrap_or_default()
    }
    fn update(&self, f: impl FnOnce(&mut Snapshot)) {
        if let Ok(mut s) = self.latest.lock() {
            f(&mut s);
        }
        self.changed.notify_all();
    }
}

struct EdgeRead {
    module: String,
    edge: String,
    /// (index in the edge, signal index)
    slots: Vec<(usize, usize)>,
    retry_at: Option<Instant>,
}

struct ParamRead {
    module: String,
    slots: Vec<(usize, usize)>,
    retry_at: Option<Instant>,
}

struct BoardRead {
    board: String,
    slots: Vec<(BoardField, usize)>,
}

/// The reads one sample makes, grouped so that each edge is asked for once.
struct Plan {
    edges: Vec<EdgeRead>,
    params: Vec<ParamRead>,
    boards: Vec<BoardRead>,
    width: usize,
}

impl Plan {
    fn new(r: &Resolved) -> Plan {
        let mut p = Plan {
            edges: Vec::new(),
            params: Vec::new(),
            boards: Vec::new(),
            width: r.signals.len(),
        };
        for (i, s) in r.signals.iter().enumerate() {
            match &s.source {
                Source::Element {
                    module,
                    edge,
                    index,
                } => match p
                    .edges
                    .iter_mut()
                    .find(|e| &e.module == module && &e.edge == edge)
                {
                    Some(e) => e.slots.push((*index, i)),
                    None => p.edges.push(EdgeRead {
                        module: module.clone(),
                        edge: edge.clone(),
                        slots: vec![(*index, i)],
                        retry_at: None,
                    }),
                },
                Source::Param { module, index } => {
                    match p.params.iter_mut().find(|e| &e.module == module) {
                        Some(e) => e.slots.push((*index, i)),
                        None => p.params.push(ParamRead {
                            module: module.clone(),
                            slots: vec![(*index, i)],
                            retry_at: None,
                        }),
                    }
                }
                Source::Board { board, field } => {
                    match p.boards.iter_mut().find(|b| &b.board == board) {
                        Some(b) => b.slots.push((*field, i)),
                        None => p.boards.push(BoardRead {
                            board: board.clone(),
                            slots: vec![(*field, i)],
                        }),
                    }
                }
            }
        }
        p
    }
}

/// How long a read that failed is left alone: a part that died would otherwise cost the admin
/// timeout on every sample.
const RETRY_AFTER: Duration = Duration::from_secs(1);
/// Parameters change only when someone sets them: read them every this many samples.
const PARAM_EVERY: u64 = 5;
/// Blackboard figures (peeked once a second on the backend's own thread) are taken over every
/// this many samples.
const BOARD_EVERY: u64 = 10;
/// How often bindings are tried again while some widget is not (fully) bound.
const REBIND_EVERY: Duration = Duration::from_secs(2);

/// Renders a number compactly: the page needs about 7 digits, not 17.
fn num(v: f64, out: &mut String) {
    use std::fmt::Write;
    if !v.is_finite() {
        out.push_str("null");
    } else if v == v.trunc() && v.abs() < 1e15 {
        let _ = write!(out, "{}", v as i64);
    } else if v.abs() < 1e30 && v.abs() > 1e-30 {
        let _ = write!(out, "{}", v as f32);
    } else {
        let _ = write!(out, "{v:e}");
    }
}

/// The sampler's state; `run` drives it on its own thread, tests call `step` directly.
pub struct Sampler<B: Backend> {
    backend: B,
    layout: Layout,
    shared: Arc<Shared>,
    resolved: Option<Resolved>,
    plan: Option<Plan>,
    values: Vec<f64>,
    started: Instant,
    samples: u64,
    last_bind: Option<Instant>,
    errors: Vec<String>,
    status: (String, String),
}

impl<B: Backend> Sampler<B> {
    pub fn new(backend: B, layout: Layout, shared: Arc<Shared>) -> Sampler<B> {
        let s = Sampler {
            backend,
            layout,
            shared,
            resolved: None,
            plan: None,
            values: Vec::new(),
            started: Instant::now(),
            samples: 0,
            last_bind: None,
            errors: Vec::new(),
            status: (String::new(), String::new()),
        };
        s.publish_layout(0);
        s
    }

    pub fn resolved(&self) -> Option<&Resolved> {
        self.resolved.as_ref()
    }

    fn publish_layout(&self, version: u64) {
        let empty = Resolved::default();
        let r = self.resolved.as_ref().unwrap_or(&empty);
        let extras: Vec<Value> = self.layout.widgets.iter().map(widget_extras).collect();
        let text = json!({
            "version": version,
            "origin": self.layout.origin,
            "page": self.layout.page,
            "widgets": self.layout.widgets,
            "bound": r.widgets,
            "extras": extras,
            "signals": r.signals,
        })
        .to_string();
        self.shared.update(|s| {
            s.layout_version = version;
            s.layout = text;
        });
    }

    /// Binds the layout again when it is not bound yet or some widget is not fully bound.
    fn bind(&mut self) {
        let complete = self
            .resolved
            .as_ref()
            .is_some_and(|r| r.widgets.iter().all(|w| w.error.is_none()));
        if complete || self.last_bind.is_some_and(|t| t.elapsed() < REBIND_EVERY) {
            return;
        }
        self.last_bind = Some(Instant::now());
        if !self.backend.alive() {
            return;
        }
        let r = resolve(&self.layout, &self.backend);
        if self.resolved.as_ref() == Some(&r) {
            return;
        }
        for p in r.problems(&self.layout) {
            eprintln!("warning: {p}");
        }
        self.plan = Some(Plan::new(&r));
        self.values = vec![f64::NAN; r.signals.len()];
        self.resolved = Some(r);
        let version = self.shared.snapshot().layout_version + 1;
        self.publish_layout(version);
    }

    /// Takes one sample of every bound signal and publishes it.
    pub fn step(&mut self) {
        self.bind();
        let n = self.samples;
        self.samples += 1;
        let mut errors = Vec::new();
        if let Some(plan) = &mut self.plan {
            let now = Instant::now();
            for e in &mut plan.edges {
                if e.retry_at.is_some_and(|t| now < t) {
                    continue;
                }
                match self.backend.values(&e.module, &e.edge) {
                    Ok(v) => {
                        e.retry_at = None;
                        for &(k, i) in &e.slots {
                            self.values[i] = v.get(k).copied().unwrap_or(f64::NAN);
                        }
                    }
                    Err(msg) => {
                        e.retry_at = Some(now + RETRY_AFTER);
                        for &(_, i) in &e.slots {
                            self.values[i] = f64::NAN;
                        }
                        errors.push(format!("{}.{}: {msg}", e.module, e.edge));
                    }
                }
            }
            if n.is_multiple_of(PARAM_EVERY) {
                for p in &mut plan.params {
                    if p.retry_at.is_some_and(|t| now < t) {
                        continue;
                    }
                    match self.backend.param_values(&p.module) {
                        Ok(v) => {
                            p.retry_at = None;
                            for &(k, i) in &p.slots {
                                self.values[i] = v.get(k).copied().unwrap_or(f64::NAN);
                            }
                        }
                        Err(msg) => {
                            p.retry_at = Some(now + RETRY_AFTER);
                            errors.push(format!("{} parameters: {msg}", p.module));
                        }
                    }
                }
            }
            if n.is_multiple_of(BOARD_EVERY) {
                for b in &plan.boards {
                    let got = self.backend.board(&b.board);
                    if let Err(msg) = &got {
                        errors.push(format!("blackboard {}: {msg}", b.board));
                    }
                    let v = got.unwrap_or_default();
                    for &(f, i) in &b.slots {
                        let x = match f {
                            BoardField::Version => v.version,
                            BoardField::AgeMs => v.age_ms,
                            BoardField::Size => v.size,
                        };
                        self.values[i] = x.unwrap_or(f64::NAN);
                    }
                }
            }
            if plan.width != self.values.len() {
                self.values.resize(plan.width, f64::NAN);
            }
        }
        // Keep the last errors of reads that are being retried later, so the status does not
        // flicker between samples.
        if !errors.is_empty() || n.is_multiple_of(PARAM_EVERY * 4) {
            self.errors = errors;
        }
        let mut frame = String::with_capacity(16 + self.values.len() * 8);
        frame.push_str("{\"t\":");
        num(
            (self.started.elapsed().as_secs_f64() * 1e3).round() / 1e3,
            &mut frame,
        );
        frame.push_str(",\"v\":[");
        for (i, v) in self.values.iter().enumerate() {
            if i > 0 {
                frame.push(',');
            }
            num(*v, &mut frame);
        }
        frame.push_str("]}");
        let status = if self.resolved.is_none() {
            (
                "waiting".to_string(),
                "no parts of the system answer yet".to_string(),
            )
        } else if self.errors.is_empty() {
            ("running".to_string(), String::new())
        } else {
            ("degraded".to_string(), self.errors.join("; "))
        };
        let status_changed = status != self.status;
        if status_changed {
            self.status = status.clone();
        }
        self.shared.update(|s| {
            s.seq += 1;
            s.frame = frame;
            if status_changed {
                s.status_seq += 1;
                s.status = json!({"state": status.0, "message": status.1}).to_string();
            }
        });
    }

    /// Carries out a slider or button of the layout (nothing else can be set from the page).
    pub fn control(&self, widget: usize, value: Option<f64>) -> Result<Value, String> {
        let w = self
            .layout
            .widgets
            .get(widget)
            .ok_or_else(|| format!("no widget {widget}"))?;
        let split = |p: &str| {
            p.split_once('.')
                .map(|(m, n)| (m.to_string(), n.to_string()))
                .ok_or_else(|| format!("param '{p}' is not MODULE.PARAM"))
        };
        match w.kind {
            Kind::Slider => {
                let v = value
                    .filter(|v| v.is_finite())
                    .ok_or("a slider needs a value")?;
                let (lo, hi) = (w.min.unwrap_or(v), w.max.unwrap_or(v));
                let v = v.clamp(lo, hi);
                let v = match w.step {
                    Some(s) => (lo + ((v - lo) / s).round() * s).clamp(lo, hi),
                    None => v,
                };
                let (m, n) = split(w.param.as_deref().unwrap_or_default())?;
                let mut text = String::new();
                num(v, &mut text);
                self.backend
                    .set(&m, &n, &text)
                    .map(|got| json!({ "set": format!("{m}.{n}"), "value": got["value"] }))
            }
            Kind::Button => match (&w.param, &w.value, &w.module, &w.text) {
                (Some(p), Some(v), _, _) => {
                    let (m, n) = split(p)?;
                    self.backend
                        .set(&m, &n, v)
                        .map(|got| json!({ "set": p, "value": got["value"] }))
                }
                (_, _, Some(m), Some(t)) => self
                    .backend
                    .request(m, t)
                    .map(|a| json!({ "request": m, "text": t, "answer": a })),
                _ => Err("button without an action".into()),
            },
            _ => Err(format!("widget {widget} is not a control")),
        }
    }

    /// Samples at the layout's rate until `jobs` closes, serving jobs between samples.
    pub fn run(mut self, jobs: Receiver<Job>) {
        let period = Duration::from_secs_f64(1.0 / self.layout.page.rate_hz);
        let mut next = Instant::now();
        loop {
            self.step();
            next += period;
            let now = Instant::now();
            if next < now {
                // Behind (the system was slow to answer): start afresh rather than burst.
                next = now;
            }
            loop {
                let wait = next.saturating_duration_since(Instant::now());
                match jobs.recv_timeout(wait) {
                    Ok(Job::Control {
                        widget,
                        value,
                        reply,
                    }) => {
                        let _ = reply.send(self.control(widget, value));
                    }
                    Ok(Job::Graph { reply }) => {
                        let _ = reply.send(self.backend.graph());
                    }
                    Err(RecvTimeoutError::Timeout) => break,
                    Err(RecvTimeoutError::Disconnected) => return,
                }
            }
        }
    }
}

/// Data a widget needs besides signals: the DFA's button fields and state descriptions.
fn widget_extras(w: &crate::layout::Widget) -> Value {
    let load = |which: &str| -> Result<mca_language::Dfa, String> {
        let loaded = if which == "builtin" {
            mca_language::Dfa::parse(
                mca_language::modules::PROJECT_DFA,
                "config/language/tactile.dfa (built in)",
            )
        } else {
            mca_language::Dfa::load(std::path::Path::new(which))
        };
        loaded.map(|l| l.dfa).map_err(|e| e.to_string())
    };
    let mut out = json!({});
    if let Some(d) = &w.dfa {
        match load(d) {
            Ok(dfa) => {
                out["fields"] = dfa
                    .fields()
                    .iter()
                    .map(|f| json!({"label": f.label, "word": f.word, "x": f.x, "y": f.y, "size": f.size}))
                    .collect();
            }
            Err(e) => out["error"] = json!(e),
        }
    }
    if let Some(d) = &w.describe_dfa {
        match load(d) {
            Ok(dfa) => {
                out["descriptions"] = dfa
                    .descriptions()
                    .iter()
                    .map(|(k, v)| (k.to_string(), json!(v)))
                    .collect::<serde_json::Map<_, _>>()
                    .into();
            }
            Err(e) => out["error"] = json!(e),
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use std::cell::RefCell;

    use super::*;
    use crate::resolve::tests::Fake;

    struct FakeBackend {
        up: bool,
        tick: RefCell<f64>,
        sets: RefCell<Vec<String>>,
    }

    impl Schema for FakeBackend {
        fn elements(&self, module: &str, edge: &str) -> Result<Vec<String>, String> {
            Fake.elements(module, edge)
        }
        fn params(&self, module: &str) -> Result<Vec<String>, String> {
            Fake.params(module)
        }
    }

    impl Backend for FakeBackend {
        fn alive(&self) -> bool {
            self.up
        }
        fn values(&self, module: &str, edge: &str) -> Result<Vec<f64>, String> {
            let t = *self.tick.borrow();
            *self.tick.borrow_mut() += 1.0;
            let n = self.elements(module, edge)?.len();
            Ok((0..n).map(|i| t + i as f64 * 0.5).collect())
        }
        fn param_values(&self, _: &str) -> Result<Vec<f64>, String> {
            Ok(vec![2.0, 0.25])
        }
        fn board(&self, _: &str) -> Result<BoardValues, String> {
            Err("no blackboard".into())
        }
        fn set(&self, module: &str, param: &str, value: &str) -> Result<Value, String> {
            self.sets
                .borrow_mut()
                .push(format!("{module}.{param}={value}"));
            Ok(json!({ "value": value }))
        }
        fn request(&self, module: &str, text: &str) -> Result<String, String> {
            Ok(format!("{module} heard {text}"))
        }
        fn graph(&self) -> Result<Value, String> {
            Ok(json!({}))
        }
    }

    fn sampler(up: bool) -> (Sampler<FakeBackend>, Arc<Shared>) {
        let text = "[[widget]]\nkind = \"plot\"\nsignals = [\"m.sensor_out.*\", \"m.rate\"]\n\
                    [[widget]]\nkind = \"slider\"\nparam = \"m.gain\"\nmin = 0\nmax = 10\nstep = 0.5\n\
                    [[widget]]\nkind = \"button\"\nmodule = \"d\"\ntext = \"stop\"\n";
        let layout = match Layout::parse(text, "t.toml") {
            Ok(l) => l,
            Err(e) => panic!("{e}"),
        };
        let shared = Arc::new(Shared::default());
        let b = FakeBackend {
            up,
            tick: RefCell::new(0.0),
            sets: RefCell::new(vec![]),
        };
        (Sampler::new(b, layout, shared.clone()), shared)
    }

    #[test]
    fn frames_carry_every_signal_in_table_order() {
        let (mut s, shared) = sampler(true);
        s.step();
        let snap = shared.snapshot();
        assert_eq!(snap.layout_version, 1);
        let f: Value = serde_json::from_str(&snap.frame).unwrap_or_default();
        // a_x a_y b from one read of m.sensor_out, then m.rate, then m.gain.
        assert_eq!(f["v"], json!([0, 0.5, 1, 0.25, 2]));
        s.step();
        let f: Value = serde_json::from_str(&shared.snapshot().frame).unwrap_or_default();
        assert_eq!(f["v"][0], json!(1));
        assert_eq!(shared.snapshot().seq, 2);
        let layout: Value = serde_json::from_str(&snap.layout).unwrap_or_default();
        assert_eq!(layout["signals"].as_array().map(Vec::len), Some(5));
        assert_eq!(layout["bound"][1]["param"], 4);
    }

    #[test]
    fn nothing_binds_while_the_system_is_down() {
        let (mut s, shared) = sampler(false);
        s.step();
        let snap = shared.snapshot();
        assert!(s.resolved().is_none());
        let f: Value = serde_json::from_str(&snap.frame).unwrap_or_default();
        assert_eq!(f["v"], json!([]));
        assert!(snap.status.contains("waiting"), "{}", snap.status);
    }

    #[test]
    fn controls_clamp_snap_and_act_only_as_the_layout_says() {
        let (s, _) = sampler(true);
        assert_eq!(
            s.control(1, Some(3.7)).map(|v| v["value"].clone()),
            Ok(json!("3.5"))
        );
        assert!(s.control(1, Some(99.0)).is_ok());
        assert_eq!(
            s.backend.sets.borrow().as_slice(),
            ["m.gain=3.5", "m.gain=10"]
        );
        assert_eq!(
            s.control(2, None).map(|v| v["answer"].clone()),
            Ok(json!("d heard stop"))
        );
        assert_eq!(
            s.control(0, Some(1.0)),
            Err("widget 0 is not a control".into())
        );
        assert_eq!(s.control(9, None), Err("no widget 9".into()));
        assert_eq!(
            s.control(1, Some(f64::NAN)),
            Err("a slider needs a value".into())
        );
    }

    #[test]
    fn numbers_are_compact() {
        let mut out = String::new();
        for v in [1.0, 0.1 + 0.2, f64::NAN, -3.5, 1e-40] {
            num(v, &mut out);
            out.push(' ');
        }
        assert_eq!(out, "1 0.3 null -3.5 1e-40 ");
    }
}

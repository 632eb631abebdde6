//! The scripted demonstration `mca launch` plays on the default system: a simulated user acting
//! on the running parts through the admin interface only (pad requests, utterances, the person
//! the trackers see), a progress display on the terminal, and a summary and run folder at the
//! end. The system itself does not know it is being demonstrated: the same requests work from
//! `mca admin request` and `mca say`.

pub mod interactive;
pub mod pad;
pub mod script;
mod user;

use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use anyhow::Context;
use mca_admin::Admin;
use serde_json::{Value, json};

use script::{Cond, Script};

/// How often conditions and event counters are polled.
const POLL: Duration = Duration::from_millis(50);

/// What one check found.
#[derive(Debug, Clone)]
pub struct CheckResult {
    pub name: String,
    pub passed: bool,
    pub detail: String,
}

/// Everything the summary reports, gathered while the system still runs.
#[derive(Debug, Default)]
pub struct Outcome {
    pub title: String,
    pub elapsed_s: f64,
    pub steps_done: usize,
    pub steps_total: usize,
    pub failed_step: Option<String>,
    /// The step the run stopped at when the launcher stopped it (`--duration`, Ctrl-C): cut
    /// short, which is not a failure; the launcher appends why.
    pub interrupted: Option<String>,
    pub checks: Vec<CheckResult>,
    pub counters: BTreeMap<String, f64>,
    pub events: BTreeMap<String, u64>,
    pub stop: Option<Value>,
    /// Per part and thread: cycles, overruns, lateness p99.
    pub timing: Vec<Value>,
}

impl Outcome {
    /// Every step ran and every check passed.
    pub fn all_passed(&self) -> bool {
        self.interrupted.is_none() && !self.failed()
    }

    /// A step or a check failed (a run cut short by the launcher did not fail).
    pub fn failed(&self) -> bool {
        self.failed_step.is_some() || self.checks.iter().any(|c| !c.passed)
    }
}

/// Counts how often an element takes a new non-zero value (events such as an aborted PE task,
/// whose element names the instance).
struct EventCounter {
    path: String,
    last: Option<f64>,
    count: u64,
}

pub struct Director<'a> {
    pub(crate) admin: Admin,
    script: &'a Script,
    stop: &'a AtomicBool,
    t0: Instant,
    out: Box<dyn Write + Send + 'a>,
    start_counters: BTreeMap<String, f64>,
    events: BTreeMap<String, EventCounter>,
    checks: Vec<CheckResult>,
}

impl<'a> Director<'a> {
    pub fn new(
        prefix: &str,
        script: &'a Script,
        stop: &'a AtomicBool,
        out: Box<dyn Write + Send + 'a>,
    ) -> anyhow::Result<Director<'a>> {
        Ok(Director {
            admin: Admin::new(prefix)?,
            script,
            stop,
            t0: Instant::now(),
            out,
            start_counters: BTreeMap::new(),
            events: script
                .events
                .iter()
                .map(|(k, v)| {
                    (
                        k.clone(),
                        EventCounter {
                            path: v.clone(),
                            last: None,
                            count: 0,
                        },
                    )
                })
                .collect(),
            checks: Vec::new(),
        })
    }

    fn show(&mut self, text: &str) {
        let t = self.t0.elapsed().as_secs_f64();
        let _ = writeln!(self.out, "[{t:7.1} s] {text}");
        let _ = self.out.flush();
    }

    /// Reads one element (`MODULE.EDGE.ELEMENT`).
    pub fn value(&self, path: &str) -> anyhow::Result<f64> {
        let p = mca_admin::Path::parse(path).map_err(anyhow::Error::msg)?;
        let v = self.admin.values(&p)?;
        v["element"]["value"]
            .as_f64()
            .with_context(|| format!("{path}: no value in the answer"))
    }

    fn poll_events(&mut self) {
        let paths: Vec<(String, String)> = self
            .events
            .iter()
            .map(|(k, e)| (k.clone(), e.path.clone()))
            .collect();
        for (k, path) in paths {
            let Ok(v) = self.value(&path) else { continue };
            if let Some(e) = self.events.get_mut(&k) {
                if e.last.is_some_and(|l| l != v) && v != 0.0 {
                    e.count += 1;
                }
                e.last = Some(v);
            }
        }
    }

    /// Sleeps `d`, polling the event counters, unless the user stops the run.
    pub(crate) fn pause(&mut self, d: Duration) -> bool {
        let until = Instant::now() + d;
        while Instant::now() < until {
            if self.stop.load(Ordering::Relaxed) {
                return false;
            }
            self.poll_events();
            std::thread::sleep(POLL.min(until.saturating_duration_since(Instant::now())));
        }
        true
    }

    /// Waits until every part of the system answers.
    pub fn wait_ready(&mut self, parts: &[String], timeout: Duration) -> anyhow::Result<()> {
        wait_ready(&self.admin, parts, self.stop, timeout)
    }

    fn wait_for(&mut self, c: &Cond, start: f64) -> Result<f64, String> {
        let timeout = Duration::from_secs_f64(c.timeout.unwrap_or(30.0));
        let until = Instant::now() + timeout;
        let mut last = None;
        loop {
            match self.value(&c.value) {
                Ok(v) if c.holds(v, start) => return Ok(v),
                Ok(v) => last = Some(v),
                Err(e) => tracing::debug!("{}: {e}", c.value),
            }
            if Instant::now() > until {
                return Err(format!(
                    "timed out after {:.0} s waiting for {} (last value {})",
                    timeout.as_secs_f64(),
                    c.describe(),
                    last.map_or("unreadable".to_string(), |v| format!("{v}"))
                ));
            }
            if !self.pause(POLL) {
                return Err("stopped by the user".into());
            }
        }
    }

    fn start_of(&self, c: &Cond) -> f64 {
        if c.delta {
            self.value(&c.value).unwrap_or(0.0)
        } else {
            0.0
        }
    }

    /// Plays the script. Stops at the first step that fails (a request refused, a condition
    /// that never came true): what happened so far still goes into the outcome.
    pub fn play(&mut self) -> Outcome {
        let script = self.script;
        self.t0 = Instant::now();
        for (name, path) in &script.counters {
            let v = self.value(path).unwrap_or(0.0);
            self.start_counters.insert(name.clone(), v);
        }
        self.poll_events();
        let total = script.steps.len();
        let mut outcome = Outcome {
            title: script.demo.title.clone(),
            steps_total: total,
            ..Outcome::default()
        };
        self.show(&format!("demonstration: {}", script.demo.title));
        for (k, step) in script.steps.iter().enumerate() {
            if self.stop.load(Ordering::Relaxed) {
                outcome.interrupted = Some(format!("step {}/{total} not reached", k + 1));
                break;
            }
            match self.step(step) {
                Ok(()) => outcome.steps_done = k + 1,
                // The launcher stopped the run while this step waited: cut short, not failed.
                Err(_) if self.stop.load(Ordering::Relaxed) => {
                    let at = format!("step {}/{total} (line {})", k + 1, step.line);
                    self.show(&format!("  stopped during {at}"));
                    outcome.interrupted = Some(format!("{at} not finished"));
                    break;
                }
                Err(e) => {
                    let msg = format!("step {}/{total} (line {}) failed: {e}", k + 1, step.line);
                    self.show(&format!("  FAILED {msg}"));
                    outcome.failed_step = Some(msg);
                    break;
                }
            }
        }
        self.poll_events();
        outcome.elapsed_s = self.t0.elapsed().as_secs_f64();
        for (name, path) in &script.counters {
            let start = self.start_counters.get(name).copied().unwrap_or(0.0);
            if let Ok(v) = self.value(path) {
                outcome.counters.insert(name.clone(), v - start);
            }
        }
        outcome.events = self
            .events
            .iter()
            .map(|(k, e)| (k.clone(), e.count))
            .collect();
        if let Some(g) = &script.demo.guard {
            let get = |el: &str| self.value(&format!("{g}.sensor_out.{el}")).ok();
            outcome.stop = Some(json!({
                "stops": get("stops"),
                "halt_cycles": get("halt_cycles"),
                "stopped_now": get("stopped"),
            }));
        }
        for (part, stats) in self.admin.stats() {
            if let Ok(Value::Array(threads)) = stats {
                for t in threads {
                    outcome.timing.push(json!({
                        "part": part.name,
                        "thread": t["thread"],
                        "cycle_us": t["cycle_us"],
                        "cycles": t["cycles"],
                        "overruns": t["overruns"],
                        "lateness_p99_us": t["lateness_p99_us"],
                        "rate_hz": t["rate_hz"],
                    }));
                }
            }
        }
        outcome.checks = std::mem::take(&mut self.checks);
        outcome
    }

    fn step(&mut self, step: &script::Step) -> Result<(), String> {
        if let Some(s) = &step.section {
            self.show(s);
        }
        if let Some(n) = &step.note {
            self.show(&format!("  {n}"));
        }
        if let Some(s) = &step.set {
            let (m, p) = s.param.split_once('.').unwrap_or((&s.param, ""));
            self.admin
                .set(m, p, &s.value)
                .map_err(|e| format!("set {} = {}: {e}", s.param, s.value))?;
        }
        // Conditions with `delta` compare against the value from before the step acted.
        let until_start = step.until.as_ref().map(|c| self.start_of(c));
        let check_start = step.check.as_ref().map(|c| self.start_of(&c.cond));
        if let Some(r) = &step.request {
            let answer = self
                .admin
                .request(&r.module, &r.text)
                .map_err(|e| format!("request to {} `{}`: {e}", r.module, r.text))?;
            tracing::info!("{} <- {}: {answer}", r.module, r.text);
        }
        if let Some(text) = &step.say {
            let dialog = self.script.demo.dialog.clone();
            self.show(&format!("  user says: \"{text}\""));
            let answer = self
                .admin
                .request(&dialog, text)
                .map_err(|e| format!("saying `{text}`: {e}"))?;
            self.show(&format!("  robot: {answer}"));
        }
        if let Some(w) = step.wait
            && !self.pause(Duration::from_secs_f64(w))
        {
            return Err("stopped by the user".into());
        }
        if let (Some(c), Some(start)) = (&step.until, until_start) {
            let began = Instant::now();
            match self.wait_for(c, start) {
                Ok(v) => self.show(&format!(
                    "  ok: {} ({v}) after {:.1} s",
                    c.describe(),
                    began.elapsed().as_secs_f64()
                )),
                Err(e) if c.optional && !self.stop.load(Ordering::Relaxed) => {
                    self.show(&format!("  did not happen: {e}; the demonstration goes on"))
                }
                Err(e) => return Err(e),
            }
        }
        if let Some(st) = &step.steer {
            let began = Instant::now();
            let what = self.steer(st)?;
            self.show(&format!(
                "  the user's hand on the pad: {what} ({:.1} s)",
                began.elapsed().as_secs_f64()
            ));
        }
        if let (Some(c), Some(start)) = (&step.check, check_start) {
            // A check may name a condition that takes a moment to show (a count that is about to
            // go up): give it its timeout, default 2 s, before it counts as failed.
            let mut cond = c.cond.clone();
            cond.timeout = Some(c.cond.timeout.unwrap_or(2.0));
            let result = self.wait_for(&cond, start);
            let passed = result.is_ok();
            let detail = match &result {
                Ok(v) => format!("{} ({v})", cond.describe()),
                Err(e) => e.clone(),
            };
            self.show(&format!(
                "  {} {}: {detail}",
                if passed { "PASS" } else { "FAIL" },
                c.name
            ));
            self.checks.push(CheckResult {
                name: c.name.clone(),
                passed,
                detail,
            });
        }
        Ok(())
    }
}

/// Waits until every part of the system answers its admin service (or the user stops the run).
pub fn wait_ready(
    admin: &Admin,
    parts: &[String],
    stop: &AtomicBool,
    timeout: Duration,
) -> anyhow::Result<()> {
    let until = Instant::now() + timeout;
    loop {
        let live = admin.parts();
        let missing: Vec<&str> = parts
            .iter()
            .filter(|p| !live.iter().any(|l| &l.name == *p && l.state == "running"))
            .map(String::as_str)
            .collect();
        if missing.is_empty() {
            return Ok(());
        }
        if Instant::now() > until || stop.load(Ordering::Relaxed) {
            anyhow::bail!(
                "parts not running after {} s: {}",
                timeout.as_secs(),
                missing.join(", ")
            );
        }
        std::thread::sleep(Duration::from_millis(100));
    }
}

/// The summary as text.
pub fn summary_text(o: &Outcome, folder: &Path, part_lines: &[String]) -> String {
    let mut s = String::new();
    let mut line = |t: String| {
        s.push_str(&t);
        s.push('\n');
    };
    line(format!(
        "summary of '{}': {:.1} s, {} of {} steps",
        o.title, o.elapsed_s, o.steps_done, o.steps_total
    ));
    if let Some(f) = &o.failed_step {
        line(format!("  {f}"));
    }
    if let Some(i) = &o.interrupted {
        line(format!("  cut short: {i}"));
    }
    for c in &o.checks {
        line(format!(
            "  [{}] {} — {}",
            if c.passed { "ok" } else { "FAILED" },
            c.name,
            c.detail
        ));
    }
    for (k, v) in &o.counters {
        line(format!("  {:<28} {v}", k.replace('_', " ")));
    }
    for (k, v) in &o.events {
        line(format!("  {:<28} {v}", k.replace('_', " ")));
    }
    if let Some(st) = &o.stop {
        line(format!(
            "  {:<28} {} stop(s); arm at rest {} robot cycle(s) after the last stop reached the robot part",
            "stop",
            st["stops"].as_f64().map_or("?".into(), |v| v.to_string()),
            st["halt_cycles"]
                .as_f64()
                .map_or("?".into(), |v| v.to_string()),
        ));
    }
    let overruns: Vec<String> = o
        .timing
        .iter()
        .map(|t| {
            format!(
                "{} {}/{} cycles",
                t["part"].as_str().unwrap_or("?"),
                t["overruns"].as_u64().unwrap_or(0),
                t["cycles"].as_u64().unwrap_or(0)
            )
        })
        .collect();
    line(format!(
        "  {:<28} {}",
        "cycle overruns",
        overruns.join(", ")
    ));
    for l in part_lines {
        line(format!("  {l}"));
    }
    line(format!("  run folder: {}", folder.display()));
    s
}

pub fn summary_json(o: &Outcome, folder: &Path) -> Value {
    json!({
        "title": o.title,
        "elapsed_s": o.elapsed_s,
        "steps_done": o.steps_done,
        "steps_total": o.steps_total,
        "failed_step": o.failed_step,
        "interrupted": o.interrupted,
        "passed": o.all_passed(),
        "checks": o.checks.iter().map(|c| json!({"name": c.name, "passed": c.passed, "detail": c.detail})).collect::<Vec<_>>(),
        "counters": o.counters,
        "events": o.events,
        "stop": o.stop,
        "timing": o.timing,
        "folder": folder.display().to_string(),
    })
}

/// Draws the proactive plots from the RUN file the `record` module wrote.
pub fn plot_proactive(run: &Path, folder: &Path) -> anyhow::Result<Vec<PathBuf>> {
    use mca_proactive::plot::{self, Figure};
    let data = plot::RunData::read(run)?;
    let mut written = Vec::new();
    for (name, fig) in [
        ("proactive-intentions.png", Figure::Intentions),
        ("proactive-actions.png", Figure::Actions),
    ] {
        let out = folder.join(name);
        plot::draw(&data, &out, fig, None, None)
            .with_context(|| format!("cannot draw {}", out.display()))?;
        written.push(out);
    }
    Ok(written)
}

//! The demonstration script: a TOML file of steps the launcher plays against the running system
//! through the admin interface, as a simulated user would act (write on the pad, speak, walk up
//! to the robot), with conditions to wait for and checks that make the summary.
//!
//! ```toml
//! [demo]
//! title = "..."
//! record = "proactive"          # proactive.execution module whose RUN file the run folder keeps
//!
//! [counters]                    # summary figures: name = "MODULE.EDGE.ELEMENT" (counted as increase)
//! commands_recognised = "dfa.control_out.command_seq"
//!
//! [events]                      # counted while it plays: each new non-zero value is one event
//! proactive_corrected = "supervisor.sensor_out.pe_abort_instance"
//!
//! [[step]]
//! section = "1. The bottle mission"            # a heading
//! note = "The user drags the hand to the bottle" # narration
//! request = { module = "sensor", text = "play prismatic5" }
//! say = "bring me the cup"                      # to the [demo] dialog module
//! set = { param = "planner.idle_after", value = "30" }
//! wait = 1.5                                    # seconds
//! until = { value = "planner.sensor_out.finished", ge = 1, delta = true, timeout = 30 }
//! steer = { pad = "sensor", direct = "direct", tcp = ["sim.sensor_out.x", ...], target = [...], offset = [-0.12, 0, 0], tol = 0.01 }
//! check = { name = "bottle in hand", value = "sim.sensor_out.held", eq = 4 }
//! ```
//!
//! A step's fields run in this order: section, note, set, request, say, wait, until, steer, check.

use std::path::Path;

use serde::Deserialize;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Script {
    pub demo: Header,
    #[serde(default)]
    pub counters: std::collections::BTreeMap<String, String>,
    /// Events counted while the script plays: name = element that takes a new non-zero value
    /// per event (e.g. the instance of each aborted proactive task).
    #[serde(default)]
    pub events: std::collections::BTreeMap<String, String>,
    #[serde(default, rename = "step")]
    pub steps: Vec<Step>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Header {
    pub title: String,
    /// The `planner.dialog` module utterances (`say`) go to.
    #[serde(default = "default_dialog")]
    pub dialog: String,
    /// A `proactive.execution` module whose RUN file is written into the run folder and plotted.
    pub record: Option<String>,
    /// The `robot.guard` module whose stop figures go into the summary.
    pub guard: Option<String>,
}

fn default_dialog() -> String {
    "dialog".into()
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Step {
    pub section: Option<String>,
    pub note: Option<String>,
    pub set: Option<SetParam>,
    pub request: Option<Request>,
    pub say: Option<String>,
    pub wait: Option<f64>,
    pub until: Option<Cond>,
    pub steer: Option<Steer>,
    pub check: Option<Check>,
    /// Filled in by [`parse`]: the line of the step in its file, for messages.
    #[serde(skip)]
    pub line: usize,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SetParam {
    /// `MODULE.PARAM`
    pub param: String,
    pub value: String,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Request {
    pub module: String,
    pub text: String,
}

/// A condition on one element's value.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Cond {
    /// `MODULE.EDGE.ELEMENT`
    pub value: String,
    pub eq: Option<f64>,
    pub ne: Option<f64>,
    pub ge: Option<f64>,
    pub le: Option<f64>,
    pub gt: Option<f64>,
    pub lt: Option<f64>,
    /// Compare the change since the step began instead of the value.
    #[serde(default)]
    pub delta: bool,
    /// Tolerance of `eq`/`ne`.
    #[serde(default = "default_tol")]
    pub tol: f64,
    /// Seconds `until` waits before the step fails (default 30).
    pub timeout: Option<f64>,
    /// `until` only: something the demonstration waits for but does not need (what the robot
    /// decides on its own); when it does not happen in time the display says so and the
    /// script goes on. Checks are never optional.
    #[serde(default)]
    pub optional: bool,
}

fn default_tol() -> f64 {
    1e-6
}

/// The simulated user steering the hand in direct mode, as a person watching the robot would:
/// middle-finger strokes on the pad for x-y, a second finger beside it for z, repeated until the
/// tool is within `tol` of the target. The pad must be in direct hand mode already.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Steer {
    /// The pad module (`tactile.sensor`).
    pub pad: String,
    /// The `language.direct` module, whose `xy_scale` and `z_speed_scale` the user knows.
    pub direct: String,
    /// Tool position: three `MODULE.EDGE.ELEMENT` paths (x, y, z).
    pub tcp: [String; 3],
    /// Target: three paths (e.g. an object's position) ...
    pub target: [String; 3],
    /// ... plus this offset, m.
    #[serde(default)]
    pub offset: [f64; 3],
    /// How close is close enough, m.
    pub tol: f64,
    /// Strokes before the step fails (default 20: a person steering keeps at it; 7-12 are usual).
    pub max_strokes: Option<u32>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Check {
    /// What the check shows, as the summary lists it (e.g. "bottle mission completed").
    pub name: String,
    #[serde(flatten)]
    pub cond: Cond,
}

impl Cond {
    /// Whether `v` (or `v - start` with `delta`) satisfies every comparison given.
    pub fn holds(&self, v: f64, start: f64) -> bool {
        let x = if self.delta { v - start } else { v };
        self.eq.is_none_or(|e| (x - e).abs() <= self.tol)
            && self.ne.is_none_or(|e| (x - e).abs() > self.tol)
            && self.ge.is_none_or(|e| x >= e)
            && self.le.is_none_or(|e| x <= e)
            && self.gt.is_none_or(|e| x > e)
            && self.lt.is_none_or(|e| x < e)
    }

    pub fn describe(&self) -> String {
        let mut s = if self.delta {
            format!("change of {}", self.value)
        } else {
            self.value.clone()
        };
        for (op, v) in [
            ("==", self.eq),
            ("!=", self.ne),
            (">=", self.ge),
            ("<=", self.le),
            (">", self.gt),
            ("<", self.lt),
        ] {
            if let Some(v) = v {
                s.push_str(&format!(" {op} {v}"));
            }
        }
        s
    }

    fn validate(&self) -> Result<(), String> {
        if [self.eq, self.ne, self.ge, self.le, self.gt, self.lt]
            .iter()
            .all(Option::is_none)
        {
            return Err(format!(
                "condition on {} compares nothing (give eq, ne, ge, le, gt or lt)",
                self.value
            ));
        }
        if self.value.split('.').count() != 3 {
            return Err(format!("value `{}` is not MODULE.EDGE.ELEMENT", self.value));
        }
        if self.timeout.is_some_and(|t| !(t.is_finite() && t > 0.0)) {
            return Err("timeout must be a positive number of seconds".into());
        }
        Ok(())
    }
}

/// The demonstration embedded in the binary (`config/demo/script.toml`).
pub const EMBEDDED: &str = include_str!("../../../../config/demo/script.toml");

/// Parses a script; errors name the file and line.
pub fn parse(text: &str, file: &str) -> Result<Script, String> {
    // Counted on bytes: a span next to a multi-byte character is no char boundary to slice at.
    let line_of = |offset: usize| 1 + text.bytes().take(offset).filter(|b| *b == b'\n').count();
    let mut script: Script = toml::from_str(text).map_err(|e| {
        let line = e.span().map_or(1, |s| line_of(s.start));
        format!("{file}:{line}: {}", e.message())
    })?;
    // serde does not keep spans of array-of-table entries: find each `[[step]]` header instead.
    let headers: Vec<usize> = text
        .lines()
        .enumerate()
        .filter(|(_, l)| l.trim() == "[[step]]")
        .map(|(i, _)| i + 1)
        .collect();
    for (k, step) in script.steps.iter_mut().enumerate() {
        step.line = headers.get(k).copied().unwrap_or(0);
        let at = |m: String| format!("{file}:{}: step {}: {m}", step.line, k + 1);
        if let Some(c) = &step.until {
            c.validate().map_err(at)?;
        }
        if let Some(c) = &step.check {
            c.cond.validate().map_err(at)?;
        }
        if let Some(st) = &step.steer {
            if !(st.tol.is_finite() && st.tol > 0.0) {
                return Err(at("steer: tol must be a positive distance in metres".into()));
            }
            if let Some(p) = st
                .tcp
                .iter()
                .chain(&st.target)
                .find(|p| p.split('.').count() != 3)
            {
                return Err(at(format!("steer: `{p}` is not MODULE.EDGE.ELEMENT")));
            }
        }
        if step.wait.is_some_and(|w| !(w.is_finite() && w >= 0.0)) {
            return Err(at("wait must be a non-negative number of seconds".into()));
        }
        if let Some(s) = &step.set
            && s.param.split('.').count() != 2
        {
            return Err(at(format!("set: `{}` is not MODULE.PARAM", s.param)));
        }
    }
    for (name, v) in script.counters.iter().chain(&script.events) {
        if v.split('.').count() != 3 {
            return Err(format!(
                "{file}: counters.{name}: `{v}` is not MODULE.EDGE.ELEMENT"
            ));
        }
    }
    Ok(script)
}

pub fn load(path: &Path) -> Result<Script, String> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| format!("{}: cannot read: {e}", path.display()))?;
    parse(&text, &path.display().to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_embedded_demonstration_parses() {
        let s = parse(EMBEDDED, "script.toml").expect("parses");
        assert!(s.steps.len() > 10);
        assert!(s.steps.iter().all(|st| st.line > 0));
    }

    #[test]
    fn errors_name_file_and_line() {
        let text = "[demo]\ntitle = \"t\"\n\n[[step]]\nwait = 1\n\n[[step]]\nuntil = { value = \"a.b.c\", timeout = 2 }\n";
        let e = parse(text, "s.toml").expect_err("refused");
        assert!(e.starts_with("s.toml:7: step 2:"), "{e}");
        assert!(e.contains("compares nothing"), "{e}");
        let e = parse("[demo]\ntitle = \"t\"\n[[step]]\nsay = 3\n", "s.toml").expect_err("refused");
        assert!(e.starts_with("s.toml:4:"), "{e}");
        let e =
            parse("[demo]\ntitle = \"t\"\n[[step]]\ndance = 1\n", "s.toml").expect_err("refused");
        assert!(e.contains("unknown field `dance`"), "{e}");
    }

    #[test]
    fn conditions_compare_value_or_change() {
        let c: Cond = toml::from_str("value = \"a.b.c\"\nge = 2\ndelta = true").expect("parses");
        assert!(c.holds(5.0, 3.0));
        assert!(!c.holds(4.0, 3.0));
        let c: Cond = toml::from_str("value = \"a.b.c\"\neq = 4").expect("parses");
        assert!(c.holds(4.0, 0.0) && !c.holds(4.1, 0.0));
    }
}

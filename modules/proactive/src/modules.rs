//! The `mca_core` modules of this crate: thin adapters over the plain algorithms.
//!
//! Element layouts (N intentions and M actions from the tables, in table order):
//!
//! * `proactive.human_sim` — sensor_out `person_distance` (m, 0 = nobody), `left_cup`,
//!   `left_plate`, `right_cup`, `right_plate` (hand-object distances, m), `context` (what the
//!   robot holds: 0 nothing, 1 cup or plate, 2 pot).
//! * `proactive.intention` — sensor_in the six elements above (from the simulation now, from
//!   real person and object trackers later; a stale or non-positive `person_distance` means no
//!   person is seen); sensor_out `p_<intention>` x N, the PDFI.
//! * `proactive.pdfi_replay` — sensor_out `p_<intention>` x N from a PDFI file, one row per
//!   cycle, then `file_t` (the row's `t`) and `finished` (1 after the last row).
//! * `proactive.execution` — sensor_in `p_<intention>` x N, then the execution supervisor's
//!   `running_instance`, `done_instance`, `abort_instance`. Each carries the task instance id
//!   (the `seq` of the suggestion the task came from); a change to a new non-zero value is one
//!   event, so a repeated value is not a second event, and a signal for an instance the engine
//!   does not know is ignored (SPEC-NOTES 5.9.4). control_out `action` (0 = no action, k+1 =
//!   action k of the tables), `pe_flag` (0/1), `seq` (the suggestion's task instance id: it
//!   increments for every newly suggested action). sensor_out for monitoring: `case` (1 = 1a,
//!   1.5 = 1b, 2, 3), `phi`, `cutoff_hz`, `possible_count`, then `tendency_<action>` x M and
//!   `accumulated_<action>` x M. With parameter `record` set, every cycle is appended to a RUN
//!   file in the format of `mca proactive replay`.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::Path;

use mca_core::{
    BuildError, ControlIo, Cycle, EdgeSpec, Interface, Module, ModuleDescriptor, ModuleError,
    ParamSet, ParamSpec, Registry, RegistryError, SenseIo,
};

use crate::engine::{Case, ProactiveEngine, Signal};
use crate::intention::{EstimatorParams, IntentionEstimator, Percept, RobotContext};
use crate::pdfi::{self, PdfiSeries};
use crate::replay;
use crate::scenario::{Keyframe, Noise, Script};
use crate::tables::Tables;

/// The percept elements, shared by `proactive.human_sim` (out) and `proactive.intention` (in).
pub const PERCEPT_ELEMENTS: [&str; 6] = [
    "person_distance",
    "left_cup",
    "left_plate",
    "right_cup",
    "right_plate",
    "context",
];

/// Registers every module type of this crate.
pub fn register(r: &mut Registry) -> Result<(), RegistryError> {
    let tables_param = || {
        ParamSpec::str(
            "tables",
            "",
            "tables file (TOML); empty = the embedded config/proactive-tables.toml",
        )
        .startup_only()
    };
    r.register(ModuleDescriptor {
        type_name: "proactive.intention",
        doc: "intention estimation (5.9.2): percepts in, PDFI over the intentions out",
        params: vec![
            tables_param(),
            ParamSpec::f64(
                "near_m",
                1.5,
                "distance at which the person counts as half close (m)",
            )
            .range(0.1, 10.0),
            ParamSpec::f64(
                "grasp_flat_m",
                0.2,
                "grasp probability is 1 up to this hand-object distance (m)",
            )
            .range(0.0, 2.0),
            ParamSpec::f64(
                "grasp_sigma_m",
                0.1,
                "width of the grasp probability tail (m)",
            )
            .range(0.001, 2.0),
            ParamSpec::f64(
                "rate",
                0.2,
                "fraction of the way to the new evidence per cycle",
            )
            .range(0.001, 1.0),
        ],
        build: build_intention,
    })?;
    r.register(ModuleDescriptor {
        type_name: "proactive.execution",
        doc: "proactive execution (5.4-5.8): PDFI and supervisor signals in, suggested action with PE_Flag out",
        params: vec![
            tables_param(),
            ParamSpec::str("record", "", "RUN file to append every cycle to; empty = none").startup_only(),
            ParamSpec::bool("enabled", true, "suggest actions to the task planner (off: estimate and record only)"),
        ],
        build: build_execution,
    })?;
    r.register(ModuleDescriptor {
        type_name: "proactive.human_sim",
        doc: "scripted human for the intention estimator (person distance, hand-object distances, context)",
        params: vec![
            ParamSpec::str("script", "", "script CSV (t,person_distance,cup,plate,context); empty = the serving scenario").startup_only(),
            ParamSpec::i64("seed", 1, "seed of the tracker noise").startup_only(),
            ParamSpec::bool("noise", true, "add tracker noise").startup_only(),
            ParamSpec::bool("loop", true, "restart the script at its end"),
            ParamSpec::str("mode", "script", "script: play the script; live: hold still until a `scene` request (see the module doc)"),
        ],
        build: build_human_sim,
    })?;
    r.register(ModuleDescriptor {
        type_name: "proactive.pdfi_replay",
        doc: "replays a PDFI CSV file, one row per cycle",
        params: vec![
            tables_param(),
            ParamSpec::str("file", "", "PDFI CSV file (header t,<intentions>)").startup_only(),
            ParamSpec::bool("loop", false, "restart at the end of the file"),
        ],
        build: build_pdfi_replay,
    })?;
    Ok(())
}

fn load_tables(p: &ParamSet) -> Result<Tables, BuildError> {
    let path = p.str("tables")?;
    let t = if path.is_empty() {
        Tables::default_tables()
    } else {
        Tables::load(Path::new(path))
    };
    t.map_err(|e| BuildError::Invalid(e.to_string()))
}

fn pdfi_edge(tables: &Tables) -> EdgeSpec {
    EdgeSpec::new(tables.intentions.iter().map(|i| format!("p_{i}")))
}

// ---------------------------------------------------------------------------------------------

struct IntentionModule {
    tables: Tables,
    estimator: IntentionEstimator,
}

fn build_intention(p: &ParamSet) -> Result<Box<dyn Module>, BuildError> {
    let tables = load_tables(p)?;
    let params = estimator_params(p)?;
    Ok(Box::new(IntentionModule {
        estimator: IntentionEstimator::new(&tables.intentions, params),
        tables,
    }))
}

fn estimator_params(p: &ParamSet) -> Result<EstimatorParams, mca_core::ParamError> {
    Ok(EstimatorParams {
        near_m: p.f64("near_m")?,
        grasp_flat_m: p.f64("grasp_flat_m")?,
        grasp_sigma_m: p.f64("grasp_sigma_m")?,
        rate: p.f64("rate")?,
        ..EstimatorParams::default()
    })
}

impl Module for IntentionModule {
    fn passes(&self) -> mca_core::Passes {
        mca_core::Passes::Sense
    }

    fn interface(&self) -> Interface {
        Interface::new()
            .sensor_in(EdgeSpec::new(PERCEPT_ELEMENTS))
            .sensor_out(pdfi_edge(&self.tables))
    }

    fn sense(&mut self, _cx: &Cycle, io: &mut SenseIo<'_>) -> Result<(), ModuleError> {
        let i = &io.sensor_in;
        let d = i.get(0);
        let person = (!i.is_stale(0) && d.is_finite() && d > 0.0).then_some(d);
        let dist = |k: usize| {
            let v = i.get(k);
            if i.is_stale(k) || !v.is_finite() || v < 0.0 {
                f64::INFINITY
            } else {
                v
            }
        };
        let percept = Percept {
            person_distance: person,
            hand_object: [[dist(1), dist(2)], [dist(3), dist(4)]],
            // An unknown or stale context is taken as "nothing in the hand", the safe reading.
            context: if i.is_stale(5) {
                RobotContext::Nothing
            } else {
                RobotContext::from_code(i.get(5)).unwrap_or(RobotContext::Nothing)
            },
        };
        io.sensor_out.copy_from(self.estimator.step(&percept));
        Ok(())
    }

    fn param_changed(
        &mut self,
        _n: &str,
        _v: &mca_core::ParamValue,
        p: &ParamSet,
    ) -> Result<(), ModuleError> {
        let params = estimator_params(p).map_err(|e| ModuleError::failed(e.to_string()))?;
        let mut e = IntentionEstimator::new(&self.tables.intentions, params);
        // Keep the current estimate: a parameter change must not restart the temporal model.
        let current = self.estimator.estimate().to_vec();
        e.seed(&current);
        self.estimator = e;
        Ok(())
    }
}

// ---------------------------------------------------------------------------------------------

struct ExecutionModule {
    engine: ProactiveEngine,
    n: usize,
    last: [f64; 3],
    signals: Vec<Signal>,
    record_path: String,
    record: Option<BufWriter<File>>,
    line: String,
    /// Off: the engine keeps estimating and recording, but suggests nothing to the planner
    /// (an operator's switch; the demonstration turns it on when the person comes).
    enabled: bool,
}

fn build_execution(p: &ParamSet) -> Result<Box<dyn Module>, BuildError> {
    let tables = load_tables(p)?;
    Ok(Box::new(ExecutionModule {
        n: tables.n_intentions(),
        engine: ProactiveEngine::new(tables),
        last: [0.0; 3],
        signals: Vec::with_capacity(8),
        record_path: p.str("record")?.to_string(),
        record: None,
        line: String::new(),
        enabled: p.bool("enabled")?,
    }))
}

impl Module for ExecutionModule {
    fn interface(&self) -> Interface {
        let t = self.engine.tables();
        let mut sensor_in = pdfi_edge(t);
        sensor_in.elements.extend(
            EdgeSpec::new(["running_instance", "done_instance", "abort_instance"]).elements,
        );
        let mut sensor_out = EdgeSpec::new(["case", "phi", "cutoff_hz", "possible_count"]);
        for prefix in ["tendency", "accumulated"] {
            sensor_out
                .elements
                .extend(EdgeSpec::new(t.actions.iter().map(|a| format!("{prefix}_{a}"))).elements);
        }
        Interface::new()
            .sensor_in(sensor_in)
            .sensor_out(sensor_out)
            .control_out(EdgeSpec::new(["action", "pe_flag", "seq"]))
    }

    fn init(&mut self) -> Result<(), ModuleError> {
        if !self.record_path.is_empty() {
            let f = File::create(&self.record_path).map_err(|e| {
                ModuleError::fatal(format!("cannot create RUN file {}: {e}", self.record_path))
            })?;
            let mut w = BufWriter::new(f);
            w.write_all(replay::csv_header(self.engine.tables()).as_bytes())
                .map_err(|e| ModuleError::fatal(format!("{}: {e}", self.record_path)))?;
            self.record = Some(w);
        }
        Ok(())
    }

    fn sense(&mut self, cx: &Cycle, io: &mut SenseIo<'_>) -> Result<(), ModuleError> {
        let i = &io.sensor_in;
        let n = self.n;
        self.signals.clear();
        for (k, last) in self.last.iter_mut().enumerate() {
            let v = i.get(n + k);
            if i.is_stale(n + k) || !v.is_finite() || v == *last {
                continue;
            }
            *last = v;
            if v >= 1.0 && v.fract() == 0.0 {
                let id = v as u64;
                self.signals.push(match k {
                    0 => Signal::Started(id),
                    1 => Signal::Done(id),
                    _ => Signal::Aborted(id),
                });
            }
        }
        let pdfi = &i.values()[..n.min(i.width())];
        self.engine.step(cx.t(), pdfi, &self.signals);
        let e = &self.engine;
        let out = &mut io.sensor_out;
        out.set(
            0,
            match e.case() {
                Case::NoIntention => 1.0,
                Case::TooMany => 1.5,
                Case::Unique => 2.0,
                Case::Proactive => 3.0,
            },
        );
        out.set(1, e.phi());
        out.set(2, e.cutoff_hz());
        out.set(3, e.gamma().len() as f64);
        let m = e.tables().n_actions();
        for k in 0..m {
            out.set(4 + k, e.tendencies()[k]);
            out.set(4 + m + k, e.accumulated()[k]);
        }
        if let Some(w) = &mut self.record {
            self.line.clear();
            let row = replay::row_from_engine(cx.t(), &self.engine, None, Vec::new());
            replay::csv_row(self.engine.tables(), &row, &mut self.line);
            if let Err(err) = w.write_all(self.line.as_bytes()) {
                self.record = None;
                return Err(ModuleError::failed(format!(
                    "RUN file {}: {err}; recording stopped",
                    self.record_path
                )));
            }
        }
        Ok(())
    }

    fn param_changed(
        &mut self,
        _n: &str,
        _v: &mca_core::ParamValue,
        p: &ParamSet,
    ) -> Result<(), ModuleError> {
        self.enabled = p
            .bool("enabled")
            .map_err(|e| ModuleError::failed(e.to_string()))?;
        Ok(())
    }

    fn control(&mut self, _cx: &Cycle, io: &mut ControlIo<'_>) -> Result<(), ModuleError> {
        let s = self.engine.suggestion();
        if !self.enabled {
            io.control_out.set(0, 0.0);
            io.control_out.set(1, 0.0);
            io.control_out.set(2, s.instance as f64);
            return Ok(());
        }
        io.control_out
            .set(0, s.action.map_or(0.0, |a| (a + 1) as f64));
        io.control_out.set(1, f64::from(u8::from(s.pe_flag)));
        io.control_out.set(2, s.instance as f64);
        Ok(())
    }

    fn shutdown(&mut self) {
        if let Some(w) = &mut self.record {
            let _ = w.flush();
        }
    }
}

// ---------------------------------------------------------------------------------------------

struct HumanSim {
    script: Script,
    noise: Option<Noise>,
    rng: rand_chacha::ChaCha8Rng,
    looped: bool,
    /// Live mode: what a driver (the demonstration script, an operator) sets by request, as a
    /// two-keyframe script on the module's own clock. `None` plays `script`.
    live: Option<Script>,
    /// The script restarts here (a `script` request rewinds it).
    script_t0: f64,
    /// Time of the last cycle, so a request (which runs between cycles) knows "now".
    now: f64,
    /// A request asked for the scripted playback to start over at the next cycle.
    rewind: bool,
}

/// Where the person is and what the robot holds, when nothing was said yet: nobody there.
const NOBODY: Keyframe = Keyframe {
    t: 0.0,
    person_distance: 0.0,
    cup: 1.0,
    plate: 1.0,
    context: RobotContext::Nothing,
};

fn parse_mode(s: &str) -> Result<bool, String> {
    match s {
        "script" => Ok(false),
        "live" => Ok(true),
        other => Err(format!("mode: `{other}` is neither `script` nor `live`")),
    }
}

impl HumanSim {
    fn live_script(k: Keyframe) -> Script {
        Script { keyframes: vec![k] }
    }

    /// The noise-free state at `now` in whatever mode is running.
    fn current(&self) -> Keyframe {
        let (s, t) = match &self.live {
            Some(s) => (s, self.now),
            None => (&self.script, self.script_time(self.now)),
        };
        let p = s.percept(t);
        let k = s.keyframes[s.keyframes.partition_point(|f| f.t <= t).saturating_sub(1)];
        Keyframe {
            t: self.now,
            person_distance: p.person_distance.unwrap_or(0.0),
            cup: p.hand_object[0][0],
            plate: p.hand_object[1][1],
            context: k.context,
        }
    }

    fn script_time(&self, now: f64) -> f64 {
        let t = (now - self.script_t0).max(0.0);
        let d = self.script.duration();
        if self.looped && d > 0.0 { t % d } else { t }
    }

    /// `scene PERSON_M CUP_M PLATE_M CONTEXT [OVER_S]`: move there over OVER_S seconds (1 s by
    /// default). The context (what the robot holds) changes at once; distances glide, as a person
    /// walks and reaches.
    fn scene(&mut self, args: &[&str]) -> Result<String, String> {
        if !(4..=5).contains(&args.len()) {
            return Err(
                "usage: scene PERSON_M CUP_M PLATE_M CONTEXT(0 nothing|1 cup/plate|2 pot) [OVER_S]"
                    .into(),
            );
        }
        let mut v = [0.0; 5];
        v[4] = 1.0;
        for (k, (a, name)) in args
            .iter()
            .zip([
                "person distance",
                "cup distance",
                "plate distance",
                "context",
                "duration",
            ])
            .enumerate()
        {
            v[k] = a
                .parse::<f64>()
                .ok()
                .filter(|x| x.is_finite() && *x >= 0.0)
                .ok_or_else(|| format!("{name}: `{a}` is not a non-negative number"))?;
        }
        let context = RobotContext::from_code(v[3])
            .filter(|_| v[3].fract() == 0.0)
            .ok_or_else(|| format!("context: `{}` is not 0, 1 or 2", args[3]))?;
        let mut from = self.current();
        from.context = context;
        let to = Keyframe {
            t: self.now + v[4].max(1e-3),
            person_distance: v[0],
            cup: v[1],
            plate: v[2],
            context,
        };
        self.live = Some(Script {
            keyframes: vec![from, to],
        });
        Ok(format!(
            "scene: person {:.2} m, cup {:.2} m, plate {:.2} m, context {} in {:.1} s",
            v[0], v[1], v[2], v[3], v[4]
        ))
    }
}

fn build_human_sim(p: &ParamSet) -> Result<Box<dyn Module>, BuildError> {
    use rand::SeedableRng;
    let path = p.str("script")?;
    let script = if path.is_empty() {
        Script::serving()
    } else {
        let text = std::fs::read_to_string(path)
            .map_err(|e| BuildError::Invalid(format!("{path}: cannot read: {e}")))?;
        Script::parse(&text, path)
    }
    .map_err(|e| BuildError::Invalid(e.to_string()))?;
    Ok(Box::new(HumanSim {
        script,
        noise: p.bool("noise")?.then(Noise::default),
        rng: rand_chacha::ChaCha8Rng::seed_from_u64(p.i64("seed")? as u64),
        looped: p.bool("loop")?,
        live: parse_mode(p.str("mode")?)
            .map_err(BuildError::Invalid)?
            .then(|| HumanSim::live_script(NOBODY)),
        script_t0: 0.0,
        now: 0.0,
        rewind: false,
    }))
}

impl Module for HumanSim {
    fn passes(&self) -> mca_core::Passes {
        mca_core::Passes::Sense
    }

    fn interface(&self) -> Interface {
        Interface::new().sensor_out(EdgeSpec::new(PERCEPT_ELEMENTS))
    }

    fn request(&mut self, text: &str) -> Result<String, ModuleError> {
        let words: Vec<&str> = text.split_whitespace().collect();
        match words.split_first() {
            Some((&"scene", args)) => self.scene(args).map_err(ModuleError::failed),
            Some((&"script", [])) => {
                self.live = None;
                self.rewind = true;
                Ok("playing the script from its start".into())
            }
            Some((&"status", [])) => {
                let k = self.current();
                Ok(format!(
                    "{} mode: person {:.2} m, cup {:.2} m, plate {:.2} m, context {}",
                    if self.live.is_some() {
                        "live"
                    } else {
                        "script"
                    },
                    k.person_distance,
                    k.cup,
                    k.plate,
                    k.context.code()
                ))
            }
            _ => Err(ModuleError::failed(
                "requests: scene PERSON_M CUP_M PLATE_M CONTEXT [OVER_S] | script | status",
            )),
        }
    }

    fn param_changed(
        &mut self,
        name: &str,
        _v: &mca_core::ParamValue,
        p: &ParamSet,
    ) -> Result<(), ModuleError> {
        self.looped = p
            .bool("loop")
            .map_err(|e| ModuleError::failed(e.to_string()))?;
        if name == "mode" {
            let live = parse_mode(
                p.str("mode")
                    .map_err(|e| ModuleError::failed(e.to_string()))?,
            )
            .map_err(ModuleError::failed)?;
            if live && self.live.is_none() {
                // Freeze where the script is now, so switching does not make the person jump.
                let mut k = self.current();
                k.t = self.now;
                self.live = Some(HumanSim::live_script(k));
            } else if !live && self.live.is_some() {
                self.live = None;
                self.rewind = true;
            }
        }
        Ok(())
    }

    fn sense(&mut self, cx: &Cycle, io: &mut SenseIo<'_>) -> Result<(), ModuleError> {
        use rand::Rng;
        self.now = cx.t();
        if std::mem::take(&mut self.rewind) {
            self.script_t0 = self.now;
        }
        let p = match &self.live {
            Some(s) => s.percept(self.now),
            None => self.script.percept(self.script_time(self.now)),
        };
        let mut noisy = |v: f64, sigma: f64| match &self.noise {
            Some(_) if v.is_finite() => {
                let u: f64 = 1.0 - self.rng.random::<f64>();
                let w: f64 = self.rng.random::<f64>();
                (v + sigma * (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * w).cos()).max(0.0)
            }
            _ => v,
        };
        let (ps, hs) = self
            .noise
            .map_or((0.0, 0.0), |n| (n.person_sigma_m, n.hand_sigma_m));
        let out = &mut io.sensor_out;
        // 0 means nobody is there: tracker noise must not make a person appear 3 cm away.
        let d = p.person_distance.unwrap_or(0.0);
        out.set(0, if d > 0.0 { noisy(d, ps) } else { 0.0 });
        // Untracked pairs are reported 10 m apart: edges carry finite numbers.
        let far = |v: f64| if v.is_finite() { v } else { 10.0 };
        out.set(1, noisy(far(p.hand_object[0][0]), hs));
        out.set(2, noisy(far(p.hand_object[0][1]), hs));
        out.set(3, noisy(far(p.hand_object[1][0]), hs));
        out.set(4, noisy(far(p.hand_object[1][1]), hs));
        out.set(5, p.context.code());
        Ok(())
    }
}

// ---------------------------------------------------------------------------------------------

struct PdfiReplay {
    tables: Tables,
    path: String,
    series: Option<PdfiSeries>,
    next: usize,
    looped: bool,
}

fn build_pdfi_replay(p: &ParamSet) -> Result<Box<dyn Module>, BuildError> {
    let path = p.str("file")?.to_string();
    if path.is_empty() {
        return Err(BuildError::Invalid(
            "parameter 'file' (the PDFI CSV) is required".into(),
        ));
    }
    Ok(Box::new(PdfiReplay {
        tables: load_tables(p)?,
        path,
        series: None,
        next: 0,
        looped: p.bool("loop")?,
    }))
}

impl Module for PdfiReplay {
    fn passes(&self) -> mca_core::Passes {
        mca_core::Passes::Sense
    }

    fn interface(&self) -> Interface {
        let mut out = pdfi_edge(&self.tables);
        out.elements
            .extend(EdgeSpec::new(["file_t", "finished"]).elements);
        Interface::new().sensor_out(out)
    }

    fn init(&mut self) -> Result<(), ModuleError> {
        let s = pdfi::read(Path::new(&self.path), &self.tables.intentions)
            .map_err(|e| ModuleError::fatal(e.to_string()))?;
        if s.rows.is_empty() {
            return Err(ModuleError::fatal(format!("{}: no data rows", self.path)));
        }
        self.series = Some(s);
        Ok(())
    }

    fn sense(&mut self, _cx: &Cycle, io: &mut SenseIo<'_>) -> Result<(), ModuleError> {
        let Some(s) = &self.series else {
            return Err(ModuleError::fatal("pdfi_replay: init did not run"));
        };
        let n = self.tables.n_intentions();
        if self.next >= s.rows.len() {
            if self.looped {
                self.next = 0;
            } else {
                io.sensor_out.set(n + 1, 1.0);
                return Ok(());
            }
        }
        let row = &s.rows[self.next];
        io.sensor_out.copy_from(&row.p);
        io.sensor_out.set(n, row.t);
        io.sensor_out.set(n + 1, 0.0);
        self.next += 1;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn build(r: &Registry, name: &str) -> Result<Box<dyn Module>, RegistryError> {
        let d = r.get(name)?;
        r.build(name, &ParamSet::defaults(&d.params))
    }

    fn cycle(n: u64) -> Cycle {
        Cycle {
            count: n,
            now: std::time::Duration::from_millis(100 * n),
            period: std::time::Duration::from_millis(100),
        }
    }

    #[test]
    fn all_types_register_and_execution_wires_by_table_size() -> Result<(), RegistryError> {
        let mut r = Registry::new();
        register(&mut r)?;
        let m = build(&r, "proactive.execution")?;
        let i = m.interface();
        assert_eq!(i.sensor_in.width(), 6 + 3);
        assert_eq!(
            i.control_out.names().collect::<Vec<_>>(),
            ["action", "pe_flag", "seq"]
        );
        assert_eq!(i.sensor_out.width(), 4 + 16);
        assert_eq!(
            build(&r, "proactive.intention")?
                .interface()
                .sensor_out
                .width(),
            6
        );
        assert_eq!(
            build(&r, "proactive.human_sim")?
                .interface()
                .sensor_out
                .width(),
            6
        );
        assert!(
            build(&r, "proactive.pdfi_replay").is_err(),
            "file is required"
        );
        Ok(())
    }

    #[test]
    fn sim_intention_execution_chain_shakes_hands() -> Result<(), Box<dyn std::error::Error>> {
        let mut r = Registry::new();
        register(&mut r)?;
        let mut sim = build(&r, "proactive.human_sim")?;
        let mut est = build(&r, "proactive.intention")?;
        let mut exe = build(&r, "proactive.execution")?;
        let mut percept = vec![0.0; 6];
        let mut pdfi = vec![0.0; 6];
        let mut exe_in = vec![0.0; 9];
        let mut exe_sense = vec![0.0; 20];
        let mut exe_out = vec![0.0; 3];
        let fresh6 = [false; 6];
        let fresh9 = [false; 9];
        let shake = 6.0; // action index 5 + 1
        let mut seen_shake = false;
        // The serving script: the person comes close empty-handed from t = 8 s.
        for n in 0..150 {
            let cx = cycle(n);
            let none: [f64; 0] = [];
            sim.sense(
                &cx,
                &mut SenseIo {
                    sensor_in: mca_core::EdgeIn::new(&none, &[]),
                    control_in: mca_core::EdgeIn::new(&none, &[]),
                    sensor_out: mca_core::EdgeOut::new(&mut percept),
                },
            )?;
            est.sense(
                &cx,
                &mut SenseIo {
                    sensor_in: mca_core::EdgeIn::new(&percept, &fresh6),
                    control_in: mca_core::EdgeIn::new(&none, &[]),
                    sensor_out: mca_core::EdgeOut::new(&mut pdfi),
                },
            )?;
            exe_in[..6].copy_from_slice(&pdfi);
            exe.sense(
                &cx,
                &mut SenseIo {
                    sensor_in: mca_core::EdgeIn::new(&exe_in, &fresh9),
                    control_in: mca_core::EdgeIn::new(&none, &[]),
                    sensor_out: mca_core::EdgeOut::new(&mut exe_sense),
                },
            )?;
            exe.control(
                &cx,
                &mut ControlIo {
                    control_in: mca_core::EdgeIn::new(&none, &[]),
                    sensor_in: mca_core::EdgeIn::new(&exe_in, &fresh9),
                    sensor_out: &exe_sense,
                    control_out: mca_core::EdgeOut::new(&mut exe_out),
                },
            )?;
            seen_shake |= exe_out[0] == shake;
        }
        assert!(seen_shake, "shake_hands was never suggested");
        assert!(exe_out[2] >= 1.0);
        Ok(())
    }

    #[test]
    fn live_human_glides_to_the_requested_scene_and_refuses_bad_ones()
    -> Result<(), Box<dyn std::error::Error>> {
        let mut r = Registry::new();
        register(&mut r)?;
        let d = r.get("proactive.human_sim")?;
        let mut p = ParamSet::defaults(&d.params);
        p.set("mode", mca_core::ParamValue::Str("live".into()))?;
        p.set("noise", mca_core::ParamValue::Bool(false))?;
        let mut sim = r.build("proactive.human_sim", &p)?;
        let none: [f64; 0] = [];
        let mut out = vec![0.0; 6];
        let step = |sim: &mut Box<dyn Module>, n: u64, out: &mut Vec<f64>| {
            sim.sense(
                &cycle(n),
                &mut SenseIo {
                    sensor_in: mca_core::EdgeIn::new(&none, &[]),
                    control_in: mca_core::EdgeIn::new(&none, &[]),
                    sensor_out: mca_core::EdgeOut::new(out),
                },
            )
        };
        step(&mut sim, 0, &mut out)?;
        assert_eq!(out[0], 0.0, "nobody there until told otherwise");
        sim.request("scene 0.9 0.1 1.0 2 2")?;
        step(&mut sim, 10, &mut out)?; // 1 s of 2 s
        assert!((out[0] - 0.45).abs() < 1e-9, "half way: {}", out[0]);
        assert_eq!(out[5], 2.0, "the context changes at once");
        step(&mut sim, 30, &mut out)?;
        assert!((out[0] - 0.9).abs() < 1e-9 && (out[1] - 0.1).abs() < 1e-9);
        for bad in ["scene 1 2 3", "scene 1 1 1 7", "scene -1 1 1 0", "dance"] {
            assert!(sim.request(bad).is_err(), "{bad} accepted");
        }
        assert!(
            sim.request("status")?
                .starts_with("live mode: person 0.90 m")
        );
        // With tracker noise, nobody stays nobody (a noisy 0 would be a person 3 cm away).
        p.set("noise", mca_core::ParamValue::Bool(true))?;
        let mut noisy = r.build("proactive.human_sim", &p)?;
        for n in 0..50 {
            step(&mut noisy, n, &mut out)?;
            assert_eq!(out[0], 0.0, "cycle {n}");
        }
        Ok(())
    }
}

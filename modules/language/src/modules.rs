//! The module adapters: `language.dfa` (the interpreter) and `language.direct` (direct mode).
//!
//! ## `language.dfa`
//!
//! sensor_in, from the recognisers (symbol block) and the tactile tracker (contact block):
//!
//! | element | meaning |
//! | ------- | ------- |
//! | `symbol` | recognised symbol id ([`crate::symbol`]: Latin-1 code point, or 1000+ custom) |
//! | `symbol_seq` | incremented by the recogniser for every new symbol; a change is an event |
//! | `pressure`, `speed`, `length`, `direction`, `angle` | the symbol's features ([`SymbolParams`]) |
//! | `contacts` | number of contacts touching now (0 = lifted) |
//! | `x`, `y`, `contact_pressure` | the primary (first) contact, sensor units |
//! | `letter` | a handwritten character's symbol id (from `language.from_handwriting`; -1 = rejected) |
//! | `letter_seq` | incremented for every ended handwriting gesture |
//!
//! The contact block lets this module see each entry as a stroke for the button and indirect
//! modes. A symbol and the stroke it was recognised from are paired: a symbol arriving while
//! fingers touch waits for the lift, a lift waits up to `pair_window` s for its symbol or
//! letter. A letter pairs only with a one-finger stroke: the handwriting recogniser also reads
//! the primary path of every multi-finger symbol and of the stop fist, and those letters are
//! dropped. `stop` is never held back. Unwired (stale) blocks are simply not used.
//!
//! control_out, to the task planner (the tactile MMI) and to `language.direct`:
//!
//! | element | meaning |
//! | ------- | ------- |
//! | `command` | command id ([`crate::command`]; 0 before the first) |
//! | `command_seq` | incremented for every command sent; one command per cycle |
//! | `a0`..`a5` | the command's arguments ([`crate::command`] table) |
//! | `priority` | the tactile MMI's priority (parameter `mmi_priority`) |
//! | `mode` | input mode id ([`Mode`]): 0 abstract, 1-3 direct tcp/head/orientation, 4-5 indirect |
//! | `state` | current DFA state |
//! | `error_seq`, `error_symbol` | incremented for every rejected input, and its symbol id (-1 = a stroke) |
//!
//! ## `language.direct`
//!
//! control_in `mode` (wire it to `language.dfa`'s `mode`); sensor_in per finger role
//! `thumb_touch, thumb_x, thumb_y, thumb_p`, then `index_*`, `middle_*`, `ring_*`, `little_*`;
//! (parameter `input = "fingers"`), or the `tactile.contacts` edge itself (`input = "contacts"`:
//! roles assigned here by [`crate::tactile::FingerRoles`]); control_out the [`DirectSetpoint`]:
//! `active, origin_seq, tcp_dx, tcp_dy, tcp_dz, tcp_vz, elbow, tcp_pan, tcp_tilt, head_pan,
//! head_tilt, push`, then `beat` (+1 per cycle, a heartbeat for the robot side).

use std::collections::VecDeque;
use std::path::PathBuf;

use mca_core::{
    BuildError, ControlIo, Cycle, EdgeSpec, Interface, Module, ModuleDescriptor, ModuleError,
    ParamSet, ParamSpec, ParamValue, Registry, RegistryError,
};

use crate::command::Command;
use crate::dfa::{Dfa, DfaError};
use crate::direct::{ContactSample, DirectMapper, DirectScales, DirectSetpoint, Finger, Target};
use crate::interpreter::{Event, Input, Interpreter, Mode, Scales};
use crate::stroke::{Stroke, StrokePoint, StrokeSummary};
use crate::symbol::{Symbol, SymbolId, SymbolKey, SymbolParams};

/// The project's DFA, compiled in as the default so a part runs from any directory; a `file`
/// parameter replaces it without recompiling.
pub const PROJECT_DFA: &str = include_str!("../../../config/language/tactile.dfa");

/// Registers `language.dfa`, `language.direct` and the translators of [`crate::bridge_modules`].
pub fn register(r: &mut Registry) -> Result<(), RegistryError> {
    crate::bridge_modules::register(r)?;
    r.register(ModuleDescriptor {
        type_name: "language.dfa",
        doc: "tactile language: recognised symbols and strokes in, robot commands out (DFA file)",
        params: vec![
            ParamSpec::str(
                "file",
                "",
                "the DFA file (empty = the built-in config/language/tactile.dfa); setting it re-reads it, keeping the old one if invalid",
            ),
            ParamSpec::i64("reload", 0, "change to re-read the DFA file"),
            ParamSpec::f64(
                "mmi_priority",
                2.0,
                "priority of the tactile MMI, sent with every command",
            )
            .range(0.0, 100.0),
            ParamSpec::f64(
                "pair_window",
                0.6,
                "s a lift waits for the symbol or letter recognised from it (more than the recognisers' own end-of-symbol times)",
            )
            .range(0.0, 5.0),
            ParamSpec::f64(
                "translate_scale",
                0.002,
                "m of robot motion per sensor unit of stroke",
            )
            .range(0.0, 1.0),
            ParamSpec::f64("rotate_scale", 1.0, "robot rotation per radian of arc")
                .range(-10.0, 10.0),
            ParamSpec::f64("pressure_scale", 1.0, "grip force per unit of pressure")
                .range(0.0, 1e6),
            ParamSpec::f64("speed_scale", 1.0, "robot speed per 1/s of symbol speed")
                .range(0.0, 1e3),
        ],
        build: |p| Ok(Box::new(DfaModule::new(p)?)),
    })?;
    r.register(ModuleDescriptor {
        type_name: "language.direct",
        doc: "tactile direct mode: finger contacts in, TCP/elbow/head offsets from touch-down out",
        params: vec![
            ParamSpec::str(
                "target",
                "follow",
                "follow (the mode on control_in), tcp, head or orientation",
            ),
            ParamSpec::f64(
                "xy_scale",
                0.002,
                "m of TCP motion per sensor unit of middle-finger motion",
            )
            .range(0.0, 1.0),
            ParamSpec::f64(
                "z_speed_scale",
                0.002,
                "m/s of z speed per sensor unit of index/ring-to-middle distance",
            )
            .range(0.0, 1.0),
            ParamSpec::f64(
                "elbow_scale",
                0.02,
                "rad of elbow motion per sensor unit of thumb motion",
            )
            .range(-1.0, 1.0),
            ParamSpec::f64(
                "angle_scale",
                0.02,
                "rad of pan/tilt per sensor unit of finger motion",
            )
            .range(-1.0, 1.0),
            ParamSpec::f64("pressure_scale", 1.0, "push force per unit of pressure")
                .range(0.0, 1e6),
            ParamSpec::str(
                "input",
                "fingers",
                "fingers (sensor_in per finger role) or contacts (the tactile.contacts edge; roles assigned here)",
            )
            .startup_only(),
            ParamSpec::i64("rows", 12, "sensor rows (input = contacts)")
                .range(1.0, 256.0)
                .startup_only(),
            ParamSpec::f64("pitch_mm", 6.0, "sensor pitch, mm (input = contacts)")
                .range(0.01, 100.0)
                .startup_only(),
            ParamSpec::i64("max_contacts", 5, "contact slots of the contacts edge (input = contacts)")
                .range(1.0, 64.0)
                .startup_only(),
        ],
        build: |p| Ok(Box::new(DirectModule::new(p)?)),
    })
}

/// The first 11 elements of [`DFA_IN`]: what `language.from_tactile` produces.
pub const SYMBOL_IN: [&str; 11] = [
    "symbol",
    "symbol_seq",
    "pressure",
    "speed",
    "length",
    "direction",
    "angle",
    "contacts",
    "x",
    "y",
    "contact_pressure",
];
/// The letter block of [`DFA_IN`]: what `language.from_handwriting` produces.
pub const LETTER_IN: [&str; 2] = ["letter", "letter_seq"];
/// The `language.dfa` sensor_in element names, in order: the symbol block, the contact
/// block ([`SYMBOL_IN`] is both, what `language.from_tactile` sends) and the letter block
/// ([`LETTER_IN`]); built from the two so they cannot drift apart.
pub const DFA_IN: [&str; 13] = concat_names(SYMBOL_IN, LETTER_IN);

/// `a` then `b`, at compile time (`C` must be their summed length).
const fn concat_names<const A: usize, const B: usize, const C: usize>(
    a: [&'static str; A],
    b: [&'static str; B],
) -> [&'static str; C] {
    assert!(A + B == C, "the concatenation has the wrong length");
    let mut out = [""; C];
    let mut i = 0;
    while i < A {
        out[i] = a[i];
        i += 1;
    }
    while i < C {
        out[i] = b[i - A];
        i += 1;
    }
    out
}
/// The `language.dfa` control_out element names, in order.
pub const DFA_OUT: [&str; 13] = [
    "command",
    "command_seq",
    "a0",
    "a1",
    "a2",
    "a3",
    "a4",
    "a5",
    "priority",
    "mode",
    "state",
    "error_seq",
    "error_symbol",
];

/// Element indices of the fixed `language.dfa` layout.
mod dix {
    pub const SYMBOL: usize = 0;
    pub const SEQ: usize = 1;
    pub const FEATURES: usize = 2; // pressure, speed, length, direction, angle
    pub const CONTACTS: usize = 7;
    pub const X: usize = 8;
    pub const Y: usize = 9;
    pub const CPRESS: usize = 10;
    pub const LETTER: usize = 11;
    pub const LETTER_SEQ: usize = 12;

    pub const COMMAND: usize = 0;
    pub const COMMAND_SEQ: usize = 1;
    pub const ARGS: usize = 2;
    pub const PRIORITY: usize = 8;
    pub const MODE: usize = 9;
    pub const STATE: usize = 10;
    pub const ERROR_SEQ: usize = 11;
    pub const ERROR_SYMBOL: usize = 12;
}

fn scales(p: &ParamSet) -> Result<Scales, mca_core::ParamError> {
    Ok(Scales {
        translate: p.f64("translate_scale")?,
        rotate: p.f64("rotate_scale")?,
        pressure: p.f64("pressure_scale")?,
        speed: p.f64("speed_scale")?,
    })
}

fn load(path: &str) -> Result<Dfa, DfaError> {
    let (loaded, origin) = if path.is_empty() {
        let origin = "config/language/tactile.dfa (built in)";
        (Dfa::parse(PROJECT_DFA, origin)?, origin)
    } else {
        (Dfa::load(&PathBuf::from(path))?, path)
    };
    for w in &loaded.warnings {
        tracing::info!("{}", w.render(origin));
    }
    Ok(loaded.dfa)
}

/// 40 s of samples at 100 Hz, far longer than any symbol.
const MAX_STROKE_POINTS: usize = 4096;

struct DfaModule {
    path: String,
    run: Interpreter,
    priority: f64,
    pair_window: f64,
    last_seq: f64,
    touching: bool,
    stroke: Stroke,
    /// The current stroke is the stop fist: it must not act again after the lift.
    discard: bool,
    finished: Option<(StrokeSummary, f64)>,
    held: Option<Symbol>,
    last_letter_seq: f64,
    /// Paths and lift time of the last stroke, to know whose recogniser a late symbol is from.
    last_stroke: Option<(usize, f64)>,
    events: Vec<Event>,
    queue: VecDeque<Command>,
    command_seq: f64,
    error_seq: f64,
    error_symbol: f64,
}

impl DfaModule {
    fn new(p: &ParamSet) -> Result<DfaModule, BuildError> {
        let path = p.str("file")?.to_string();
        let dfa = load(&path).map_err(|e| BuildError::Invalid(e.to_string()))?;
        Ok(DfaModule {
            path,
            run: Interpreter::new(dfa, scales(p)?),
            priority: p.f64("mmi_priority")?,
            pair_window: p.f64("pair_window")?,
            last_seq: 0.0,
            touching: false,
            stroke: Stroke::default(),
            discard: false,
            finished: None,
            held: None,
            last_letter_seq: 0.0,
            last_stroke: None,
            events: Vec::new(),
            queue: VecDeque::new(),
            command_seq: 0.0,
            error_seq: 0.0,
            error_symbol: 0.0,
        })
    }

    fn feed(&mut self, symbol: Option<Symbol>, stroke: Option<StrokeSummary>, t: f64) {
        let input = Input { symbol, stroke };
        self.run.feed(&input, t, &mut self.events);
    }

    /// A handwritten letter, recognised from a one-finger stroke. It pairs with that stroke
    /// when the stroke is still waiting; a letter read from a multi-finger symbol's path (the
    /// tactile recogniser speaks for those) or from the stop fist is dropped.
    fn letter(&mut self, sym: Symbol, t: f64) {
        let window = 2.0 * self.pair_window;
        let recent_multi = self
            .last_stroke
            .is_some_and(|(paths, lifted)| paths > 1 && t - lifted <= window);
        match self.finished {
            Some((stroke, _)) if stroke.paths == 1 => {
                self.finished = None;
                self.feed(Some(sym), Some(stroke), t);
            }
            Some(_) => tracing::debug!("letter from a multi-finger stroke dropped"),
            None if recent_multi => tracing::debug!("letter from a multi-finger stroke dropped"),
            None if self.touching => self.held = Some(sym),
            None => self.feed(Some(sym), None, t),
        }
    }

    fn drain(&mut self, input_id: f64) {
        for e in self.events.drain(..) {
            match e {
                Event::Command(c) => self.queue.push_back(c),
                Event::Rejected { state, input } => {
                    // The thesis' error message: one per rejected entry, never per cycle.
                    tracing::warn!(
                        state,
                        input = input.as_str(),
                        "no transition for this input; state unchanged"
                    );
                    self.error_seq += 1.0;
                    self.error_symbol = input_id;
                }
                _ => {}
            }
        }
    }
}

fn finite(v: f64) -> f64 {
    if v.is_finite() { v } else { 0.0 }
}

impl Module for DfaModule {
    fn passes(&self) -> mca_core::Passes {
        mca_core::Passes::Control
    }

    fn interface(&self) -> Interface {
        Interface::new()
            .sensor_in(EdgeSpec::new(DFA_IN))
            .control_out(EdgeSpec::new(DFA_OUT))
    }

    fn control(&mut self, cx: &Cycle, io: &mut ControlIo<'_>) -> Result<(), ModuleError> {
        let t = cx.t();
        let sin = io.sensor_in;
        let mut input_id = -1.0;

        if !sin.is_stale(dix::CONTACTS) {
            let n = finite(sin.get(dix::CONTACTS)).max(0.0) as usize;
            if n > 0 {
                if !self.touching {
                    self.touching = true;
                    self.stroke = Stroke::default();
                }
                self.stroke.paths = self.stroke.paths.max(n);
                let p = StrokePoint {
                    x: finite(sin.get(dix::X)),
                    y: finite(sin.get(dix::Y)),
                    pressure: finite(sin.get(dix::CPRESS)),
                    t,
                };
                // A contact that never lifts (a stuck sensor) must not grow memory without
                // bound: past the cap only the end point moves on, which keeps the vector right.
                if self.stroke.points.len() < MAX_STROKE_POINTS {
                    self.stroke.points.push(p);
                } else if let Some(last) = self.stroke.points.last_mut() {
                    *last = p;
                }
            } else if self.touching {
                self.touching = false;
                if std::mem::take(&mut self.discard) {
                    self.held = None;
                    // The fist's path reaches the handwriting recogniser too: its letter,
                    // coming later, must not act either.
                    self.last_stroke = Some((usize::MAX, t));
                } else if let Some(s) = self.stroke.summary() {
                    self.last_stroke = Some((s.paths, t));
                    self.finished = Some((s, t));
                }
            }
        }

        let seq = sin.get(dix::SEQ);
        if !sin.is_stale(dix::SEQ) && seq != self.last_seq {
            self.last_seq = seq;
            let raw = sin.get(dix::SYMBOL);
            input_id = raw;
            let f = |i: usize| finite(sin.get(dix::FEATURES + i));
            let params = SymbolParams {
                pressure: f(0),
                speed: f(1),
                length: f(2),
                direction: f(3),
                angle: f(4),
            };
            match SymbolId::from_f64(raw) {
                Some(id) => {
                    let sym = Symbol {
                        key: SymbolKey::Id(id),
                        params,
                    };
                    if sym.is_stop() {
                        self.discard = self.touching;
                        self.finished = None;
                        if let Some((_, lifted)) = self.last_stroke {
                            // The fist's stroke is spent: a letter read from it must not act.
                            self.last_stroke = Some((usize::MAX, lifted));
                        }
                        self.feed(Some(sym), None, t);
                    } else if self.touching {
                        self.held = Some(sym);
                    } else {
                        let stroke = self.finished.take().map(|(s, _)| s);
                        self.feed(Some(sym), stroke, t);
                    }
                }
                None => {
                    tracing::warn!(id = raw, "symbol id outside the symbol table; ignored");
                    self.error_seq += 1.0;
                    self.error_symbol = raw;
                }
            }
        }

        let lseq = sin.get(dix::LETTER_SEQ);
        if !sin.is_stale(dix::LETTER_SEQ) && lseq != self.last_letter_seq {
            self.last_letter_seq = lseq;
            let raw = sin.get(dix::LETTER);
            match SymbolId::from_f64(raw) {
                Some(id) => {
                    input_id = raw;
                    let sym = Symbol {
                        key: SymbolKey::Id(id),
                        params: SymbolParams::default(),
                    };
                    self.letter(sym, t);
                }
                // -1: the handwriting recogniser rejected the stroke; it stays a stroke.
                None if raw < 0.0 => {}
                None => {
                    tracing::warn!(id = raw, "letter id outside the symbol table; ignored");
                    self.error_seq += 1.0;
                    self.error_symbol = raw;
                }
            }
        }

        if let Some((stroke, lifted)) = self.finished {
            if let Some(sym) = self.held.take() {
                self.finished = None;
                self.feed(Some(sym), Some(stroke), t);
            } else if t - lifted >= self.pair_window {
                self.finished = None;
                self.feed(None, Some(stroke), t);
            }
        }

        self.run.tick(t, &mut self.events);
        self.drain(input_id);

        let out = &mut io.control_out;
        if let Some(c) = self.queue.pop_front() {
            self.command_seq += 1.0;
            out.set(dix::COMMAND, f64::from(c.kind.id()));
            out.set(dix::COMMAND_SEQ, self.command_seq);
            for (i, a) in c.args.iter().enumerate() {
                out.set(dix::ARGS + i, *a);
            }
        }
        out.set(dix::PRIORITY, self.priority);
        out.set(dix::MODE, f64::from(self.run.mode().id()));
        out.set(dix::STATE, self.run.state() as f64);
        out.set(dix::ERROR_SEQ, self.error_seq);
        out.set(dix::ERROR_SYMBOL, self.error_symbol);
        Ok(())
    }

    fn param_changed(
        &mut self,
        name: &str,
        value: &ParamValue,
        params: &ParamSet,
    ) -> Result<(), ModuleError> {
        match name {
            "file" | "reload" => {
                let path = match (name, value) {
                    ("file", ParamValue::Str(p)) => p.clone(),
                    _ => self.path.clone(),
                };
                match load(&path) {
                    Ok(dfa) => {
                        tracing::info!(file = path.as_str(), "DFA re-read: {dfa}");
                        self.run.replace(dfa);
                        self.path = path;
                        Ok(())
                    }
                    Err(e) => Err(ModuleError::failed(format!(
                        "keeping the DFA from {}: {e}",
                        if self.path.is_empty() {
                            "the built-in file"
                        } else {
                            self.path.as_str()
                        }
                    ))),
                }
            }
            "mmi_priority" => {
                self.priority = params
                    .f64(name)
                    .map_err(|e| ModuleError::failed(e.to_string()))?;
                Ok(())
            }
            "pair_window" => {
                self.pair_window = params
                    .f64(name)
                    .map_err(|e| ModuleError::failed(e.to_string()))?;
                Ok(())
            }
            _ => {
                let s = scales(params).map_err(|e| ModuleError::failed(e.to_string()))?;
                self.run.set_scales(s);
                Ok(())
            }
        }
    }
}

/// The `language.dfa`-independent direct setpoint, `language.direct`'s control_out; a robot
/// module that takes direct control declares these names (wire it `by_name`). `beat` counts
/// cycles, so a consumer can tell a live producer from a frozen one. One list with the robot's
/// reader, so the two cannot drift apart.
pub const DIRECT_OUT: [&str; 13] = mca_robot::direct::DIRECT_IN;

/// The tactile.contacts layout: `seq count`, then per slot `x y pressure area size id valid`.
const CONTACT_FIELDS: usize = 7;

struct ContactsInput {
    slots: usize,
    geometry: mca_tactile::Geometry,
    roles: crate::tactile::FingerRoles,
    tracked: Vec<mca_tactile::TrackedContact>,
}

struct DirectModule {
    map: DirectMapper,
    follow: bool,
    frame: [ContactSample; 5],
    contacts: Option<ContactsInput>,
    last_t: Option<f64>,
    beat: u64,
}

fn direct_scales(p: &ParamSet) -> Result<DirectScales, mca_core::ParamError> {
    Ok(DirectScales {
        xy: p.f64("xy_scale")?,
        z_speed: p.f64("z_speed_scale")?,
        elbow: p.f64("elbow_scale")?,
        angle: p.f64("angle_scale")?,
        pressure: p.f64("pressure_scale")?,
    })
}

fn parse_target(s: &str) -> Result<Option<Target>, String> {
    match s {
        "follow" => Ok(None),
        "tcp" => Ok(Some(Target::Tcp)),
        "head" => Ok(Some(Target::Head)),
        "orientation" => Ok(Some(Target::Orientation)),
        other => Err(format!(
            "target '{other}' is none of follow, tcp, head, orientation"
        )),
    }
}

impl DirectModule {
    fn new(p: &ParamSet) -> Result<DirectModule, BuildError> {
        let fixed = parse_target(p.str("target")?).map_err(BuildError::Invalid)?;
        let mut map = DirectMapper::new(direct_scales(p)?);
        map.set_target(fixed);
        let contacts = match p.str("input")? {
            "fingers" => None,
            "contacts" => Some(ContactsInput {
                slots: p.i64("max_contacts")? as usize,
                // Pressures arrive normalised to 0-1, so the full scale is 1.
                geometry: mca_tactile::Geometry {
                    rows: p.i64("rows")? as usize,
                    cols: 0,
                    pitch_mm: p.f64("pitch_mm")?,
                    max_value: 1.0,
                },
                roles: crate::tactile::FingerRoles::default(),
                tracked: Vec::new(),
            }),
            other => {
                return Err(BuildError::Invalid(format!(
                    "input '{other}' is not fingers or contacts"
                )));
            }
        };
        Ok(DirectModule {
            map,
            contacts,
            beat: 0,
            follow: fixed.is_none(),
            frame: Finger::ALL.map(|finger| ContactSample {
                finger,
                x: 0.0,
                y: 0.0,
                pressure: 0.0,
                touching: false,
            }),
            last_t: None,
        })
    }
}

fn write_setpoint(out: &mut mca_core::EdgeOut<'_>, s: &DirectSetpoint, beat: u64) {
    let v = [
        if s.active { 1.0 } else { 0.0 },
        s.origin_seq as f64,
        s.tcp[0],
        s.tcp[1],
        s.tcp[2],
        s.tcp_vz,
        s.elbow,
        s.tcp_pan,
        s.tcp_tilt,
        s.head_pan,
        s.head_tilt,
        s.push,
        beat as f64,
    ];
    out.copy_from(&v);
}

impl ContactsInput {
    fn spec(&self) -> EdgeSpec {
        let mut names = vec!["seq".to_string(), "count".to_string()];
        for i in 0..self.slots {
            for f in ["x", "y", "pressure", "area", "size", "id", "valid"] {
                names.push(format!("{f}{i}"));
            }
        }
        EdgeSpec::new(names)
    }

    /// The contacts edge as finger samples in the language's frame (mm, y up).
    fn read(&mut self, sin: &mca_core::EdgeIn<'_>, frame: &mut [ContactSample; 5]) {
        self.tracked.clear();
        if !sin.is_stale(0) {
            for k in 0..self.slots {
                let base = 2 + k * CONTACT_FIELDS;
                // Non-finite elements read as 0 (an id below 0 casts to 0 alike).
                self.tracked
                    .extend(mca_tactile::modules::contact_from_slot(|i| {
                        finite(sin.get(base + i))
                    }));
            }
        }
        for c in frame.iter_mut() {
            c.touching = false;
        }
        for s in self.roles.update(&self.tracked, &self.geometry) {
            let c = &mut frame[s.finger as usize];
            *c = *s;
        }
    }
}

impl Module for DirectModule {
    fn passes(&self) -> mca_core::Passes {
        mca_core::Passes::Control
    }

    fn interface(&self) -> Interface {
        let mut names = Vec::new();
        for f in Finger::ALL {
            for e in ["touch", "x", "y", "p"] {
                names.push(format!("{}_{e}", f.name()));
            }
        }
        let sensor_in = match &self.contacts {
            Some(c) => c.spec(),
            None => EdgeSpec::new(names),
        };
        Interface::new()
            .control_in(EdgeSpec::new(["mode"]))
            .sensor_in(sensor_in)
            .control_out(EdgeSpec::new(DIRECT_OUT))
    }

    fn control(&mut self, cx: &Cycle, io: &mut ControlIo<'_>) -> Result<(), ModuleError> {
        if self.follow {
            let target = match Mode::from_id(io.control_in.get(0)) {
                Some(Mode::DirectTcp) => Some(Target::Tcp),
                Some(Mode::DirectHead) => Some(Target::Head),
                Some(Mode::DirectOrientation) => Some(Target::Orientation),
                _ => None,
            };
            self.map.set_target(target);
        }
        let sin = io.sensor_in;
        if let Some(c) = self.contacts.as_mut() {
            c.read(&sin, &mut self.frame);
        } else {
            for (i, c) in self.frame.iter_mut().enumerate() {
                let base = 4 * i;
                c.touching = !sin.is_stale(base) && sin.get(base) > 0.5;
                c.x = finite(sin.get(base + 1));
                c.y = finite(sin.get(base + 2));
                c.pressure = finite(sin.get(base + 3));
            }
        }
        // An input-triggered thread has no period; then the time between cycles is the step.
        let t = cx.t();
        let dt = if cx.dt() > 0.0 {
            cx.dt()
        } else {
            self.last_t.map_or(0.0, |l| (t - l).max(0.0))
        };
        self.last_t = Some(t);
        let sp = *self.map.update(&self.frame, dt);
        self.beat += 1;
        write_setpoint(&mut io.control_out, &sp, self.beat);
        Ok(())
    }

    fn param_changed(
        &mut self,
        name: &str,
        value: &ParamValue,
        params: &ParamSet,
    ) -> Result<(), ModuleError> {
        if name == "target" {
            let s = match value {
                ParamValue::Str(s) => s.as_str(),
                _ => "follow",
            };
            let t = parse_target(s).map_err(ModuleError::failed)?;
            self.follow = t.is_none();
            self.map.set_target(t);
            return Ok(());
        }
        let s = direct_scales(params).map_err(|e| ModuleError::failed(e.to_string()))?;
        self.map.set_scales(s);
        Ok(())
    }
}

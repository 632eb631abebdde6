//! The translators that put the language between the tactile chain and the task planner
//! (issue 6, "Into the system"):
//!
//! ```text
//! tactile.recognizer --sensor--> language.from_tactile ------sensor (by_name)--> language.dfa
//! symbols.handwriting --sensor--> language.from_handwriting --sensor (by_name)--> language.dfa
//! language.dfa --control--> language.to_planner --control (by_name)--> planner.task_planner
//! ```
//!
//! ## `language.from_tactile`
//!
//! sensor_in: the `tactile.recognizer` sensor_out (`symbol seq active fingers pressure duration
//! speed length direction arc_angle spread_start spread_end size x y`, then the live primary
//! contact `touching cx cy cpressure`), wired whole; sensor_out: the symbol and contact blocks
//! of the `language.dfa` sensor_in (`symbol symbol_seq pressure speed length direction angle
//! contacts x y contact_pressure`), wired with `by_name = true`.
//!
//! The tactile symbol id ([`mca_tactile::SymbolKind`]) becomes the language's id by name
//! ([`crate::tactile::symbol_for_kind`]); the features are converted as
//! [`crate::tactile::params`] does (speed = 1 / duration, direction from +y). Every new
//! tactile `seq` carrying a symbol the language knows increments `symbol_seq` once; `unknown`
//! and `single_stroke` have no language symbol and are skipped (logged at debug level): a
//! one-finger stroke reaches the DFA as a stroke (button, indirect mode) and through the
//! handwriting recogniser as a letter.
//!
//! The contact block follows the recogniser's live primary contact every cycle: `contacts` =
//! `touching`, `x y` = `cx cy` converted from cells to the language's millimetres
//! ([`crate::tactile::SensorFrame`], parameters `rows` and `pitch_mm` of the sensor),
//! `contact_pressure` = `cpressure`. So the DFA sees every stroke while it is drawn.
//!
//! ## `language.from_handwriting`
//!
//! sensor_in: the `symbols.handwriting` sensor_out (`class_id score seq points strokes`),
//! wired whole; sensor_out: the letter block of `language.dfa` (`letter letter_seq`), wired
//! `by_name`. `class_id` indexes the template set's sorted class list (parameter `templates`,
//! empty = mca-symbols' built-in alphabet, the same as the handwriting module's); the class
//! becomes the language's character by [`crate::tactile::symbol_for_class`]. A rejected
//! gesture (class -1) or a class with no language character (`circle`, `star`) sends -1 (the
//! DFA keeps the stroke as a stroke). `letter_seq` increments for every ended gesture.
//!
//! ## `language.to_planner`
//!
//! control_in: the `language.dfa` control_out; control_out: the planner's tactile MMI ring
//! `tac0_seq tac0_kind tac0_task tac0_p1 tac0_p2 tac0_p3 tac0_answer` .. `tac3_*`
//! ([`mca_planner::modules::wire::tac_ring_spec`]), wired to `planner.control_in` with
//! `by_name = true`; sensor_out: `passed` (commands put on the ring), `dropped` (commands with
//! no planner meaning) and `last_command` (the language command id of the last one passed on).
//! The ring keeps every command even when the DFA sends two 1 ms apart and the planner reads
//! at 10 Hz (the latest-value channel this replaced lost the first of such a pair).
//!
//! | language command | planner | p1 p2 p3 |
//! | ---------------- | ------- | -------- |
//! | stop | kind 2 (stop) | |
//! | home | task `home` | |
//! | release | task `release` | |
//! | grasp prismatic2 | `gesture_prismatic2` | force, speed, object |
//! | grasp prismatic5 | `gesture_prismatic5` | force, speed, object |
//! | grasp rotate_up_prismatic | `gesture_rotup_prismatic4` | force, speed, object |
//! | grasp rotate_down_prismatic | `gesture_rotdown_prismatic` | force, speed, object |
//! | grasp hook | `gesture_hook` | force, speed, object |
//! | grasp tablet | `gesture_tablet` | force, speed, object |
//! | point | `gesture_point` | object |
//! | translate | `move_tcp` | dx, dy, 0 (m) |
//! | rotate | `rotate_hand` | angle (degrees), 1 (roll axis), 0 |
//!
//! Everything else is dropped and counted: the mode switches (`direct_*`, `indirect_*`,
//! `exit`) and `state_info` only concern the language itself (direct motion goes from
//! `language.direct` to the robot part), and `turn_hand_down`, grasp types `any`,
//! `prismatic3`, `prismatic4` have no task in `config/tasks.csv`. Task names are resolved to
//! [`mca_planner::TaskId`]s when the module is built (parameter `tasks`, empty = the planner's
//! built-in database); a table task missing from the database drops its command. The rotate
//! axis (roll) is our choice: the thesis' indirect rotation turns the hand about its own axis,
//! and `rotate_hand` takes degrees about pitch (0) or roll (1).

use mca_core::{
    BuildError, ControlIo, Cycle, EdgeSpec, Interface, Module, ModuleDescriptor, ModuleError,
    ParamSet, ParamSpec, Registry, RegistryError, SenseIo,
};
use mca_planner::modules::wire::{MMI_RING_FIELDS, MmiEvent, TAC_SLOTS, encode_mmi, tac_ring_spec};
use mca_planner::planner::MmiAction;
use mca_planner::{TaskDb, TaskId};
use mca_robot::ring::RingWriter;
use mca_tactile::SymbolKind;

use crate::command::{CommandKind, GRASP_TYPES};
use crate::symbol::SymbolId;
use crate::tactile::{SensorFrame, direction_to_language, symbol_for_class, symbol_for_kind};

/// Registers `language.from_tactile`, `language.from_handwriting` and `language.to_planner`.
pub fn register(r: &mut Registry) -> Result<(), RegistryError> {
    r.register(ModuleDescriptor {
        type_name: "language.from_tactile",
        doc: "tactile.recognizer symbols and live contact to language.dfa inputs (symbol ids by name)",
        params: vec![
            ParamSpec::i64("rows", 12, "cell rows of the sensor (to flip y into the language's frame)")
                .range(1.0, 256.0),
            ParamSpec::f64("pitch_mm", 6.0, "sensor pitch, mm (cells to the language's mm)")
                .range(0.01, 100.0),
        ],
        build: |p| Ok(Box::new(FromTactileModule::new(p)?)),
    })?;
    r.register(ModuleDescriptor {
        type_name: "language.from_handwriting",
        doc: "symbols.handwriting classes to language.dfa letters (by class name)",
        params: vec![
            ParamSpec::str(
                "templates",
                "",
                "the handwriting module's template directory; empty = the built-in alphabet",
            )
            .startup_only(),
        ],
        build: |p| Ok(Box::new(FromHandwritingModule::new(p)?)),
    })?;
    r.register(ModuleDescriptor {
        type_name: "language.to_planner",
        doc: "language.dfa commands to the task planner's tactile MMI ring tac0_*..tac3_* (tasks by name)",
        params: vec![
            ParamSpec::str(
                "tasks",
                "",
                "task database file; empty = the planner's built-in config/tasks.csv",
            )
            .startup_only(),
        ],
        build: |p| Ok(Box::new(ToPlannerModule::new(p)?)),
    })
}

/// `language.dfa` control_out, in its order: the DFA module's own declaration.
pub use crate::modules::DFA_OUT as COMMAND_IN;
/// What `language.from_tactile` sends: the symbol and contact blocks of `language.dfa`.
pub use crate::modules::SYMBOL_IN as LANGUAGE_IN;
/// `tactile.recognizer` sensor_out, in its order: the recogniser's own declaration.
pub use mca_tactile::modules::SYMBOL_OUT as TACTILE_IN;

/// Every kind the recogniser sends; it has no `from_id`, so the ids are matched here.
fn tactile_kind(id: f64) -> Option<SymbolKind> {
    SymbolKind::GESTURES
        .into_iter()
        .chain([SymbolKind::Unknown, SymbolKind::SingleStroke])
        .find(|k| f64::from(k.id()) == id)
}

/// The language symbol and its features (`pressure speed length direction angle`) for one
/// finished tactile symbol, given the recogniser's elements in [`TACTILE_IN`] order; `None`
/// when it names no language symbol.
pub fn translate_symbol(t: &[f64; 15]) -> Option<(SymbolId, [f64; 5])> {
    let id = symbol_for_kind(tactile_kind(t[0])?)?;
    let finite = |v: f64| if v.is_finite() { v } else { 0.0 };
    let duration = finite(t[5]);
    let features = [
        finite(t[4]),
        if duration > 0.0 { 1.0 / duration } else { 0.0 },
        finite(t[7]),
        direction_to_language(finite(t[8])),
        finite(t[9]),
    ];
    Some((id, features))
}

struct FromTactileModule {
    frame: SensorFrame,
    last_seq: f64,
    seq: f64,
}

impl FromTactileModule {
    fn new(p: &ParamSet) -> Result<FromTactileModule, BuildError> {
        let pitch_mm = p.f64("pitch_mm")?;
        Ok(FromTactileModule {
            frame: SensorFrame {
                pitch_mm,
                height_mm: p.i64("rows")? as f64 * pitch_mm,
            },
            last_seq: 0.0,
            seq: 0.0,
        })
    }
}

/// Indices of the live block in [`TACTILE_IN`] and of the contact block in [`LANGUAGE_IN`].
const LIVE: usize = 15;
const CONTACTS: usize = 7;

impl Module for FromTactileModule {
    fn passes(&self) -> mca_core::Passes {
        mca_core::Passes::Sense
    }

    fn interface(&self) -> Interface {
        Interface::new()
            .sensor_in(EdgeSpec::new(TACTILE_IN))
            .sensor_out(EdgeSpec::new(LANGUAGE_IN))
    }

    fn sense(&mut self, _cx: &Cycle, io: &mut SenseIo<'_>) -> Result<(), ModuleError> {
        let sin = &io.sensor_in;
        let finite = |v: f64| if v.is_finite() { v } else { 0.0 };
        let live = !sin.is_stale(LIVE);
        let touching = if live {
            finite(sin.get(LIVE)).max(0.0)
        } else {
            0.0
        };
        let (x, y) = self
            .frame
            .cell_to_language(finite(sin.get(LIVE + 1)), finite(sin.get(LIVE + 2)));
        let out = &mut io.sensor_out;
        out.set(CONTACTS, touching);
        if touching > 0.0 {
            out.set(CONTACTS + 1, x);
            out.set(CONTACTS + 2, y);
            out.set(CONTACTS + 3, finite(sin.get(LIVE + 3)));
        }
        // Indices 0 and 1 are `symbol` and `seq` of both layouts.
        let seq = sin.get(1);
        if sin.is_stale(1) || seq == self.last_seq {
            return Ok(());
        }
        self.last_seq = seq;
        let t: [f64; 15] = std::array::from_fn(|i| sin.get(i));
        match translate_symbol(&t) {
            Some((id, features)) => {
                self.seq += 1.0;
                out.set(0, f64::from(id.0));
                out.set(1, self.seq);
                for (i, f) in features.iter().enumerate() {
                    out.set(2 + i, *f);
                }
                tracing::info!(
                    tactile = t[0],
                    symbol = id.name().unwrap_or_default().as_str(),
                    seq = self.seq,
                    "tactile symbol passed to the language"
                );
            }
            None => tracing::debug!(tactile = t[0], "tactile symbol with no language symbol"),
        }
        Ok(())
    }
}

/// `language.from_handwriting`: handwriting class ids to language letters.
struct FromHandwritingModule {
    /// The language id of every class, by class id (-1: no language character).
    ids: Vec<f64>,
    last_seq: f64,
    seq: f64,
}

impl FromHandwritingModule {
    fn new(p: &ParamSet) -> Result<FromHandwritingModule, BuildError> {
        let dir = p.str("templates")?;
        let set = if dir.is_empty() {
            mca_symbols::builtin::templates()
        } else {
            mca_symbols::xml::read_template_set(std::path::Path::new(dir))
                .map(|(set, _)| set)
                .map_err(|e| BuildError::Invalid(format!("templates '{dir}': {e}")))?
        };
        let ids = set
            .classes()
            .iter()
            .map(|c| symbol_for_class(c).map_or(-1.0, |id| f64::from(id.0)))
            .collect();
        Ok(FromHandwritingModule {
            ids,
            last_seq: 0.0,
            seq: 0.0,
        })
    }

    /// The language id for a class id (`-1` for a rejected gesture or a shape).
    fn letter(&self, class_id: f64) -> f64 {
        if class_id.is_finite() && class_id >= 0.0 && class_id.fract() == 0.0 {
            self.ids.get(class_id as usize).copied().unwrap_or(-1.0)
        } else {
            -1.0
        }
    }
}

/// `symbols.handwriting`'s sensor_out.
const HANDWRITING_IN: [&str; 5] = ["class_id", "score", "seq", "points", "strokes"];

impl Module for FromHandwritingModule {
    fn passes(&self) -> mca_core::Passes {
        mca_core::Passes::Sense
    }

    fn interface(&self) -> Interface {
        Interface::new()
            .sensor_in(EdgeSpec::new(HANDWRITING_IN))
            .sensor_out(EdgeSpec::new(crate::modules::LETTER_IN))
    }

    fn sense(&mut self, _cx: &Cycle, io: &mut SenseIo<'_>) -> Result<(), ModuleError> {
        let sin = &io.sensor_in;
        let seq = sin.get(2);
        if sin.is_stale(2) || seq == self.last_seq {
            return Ok(());
        }
        self.last_seq = seq;
        let letter = self.letter(sin.get(0));
        self.seq += 1.0;
        io.sensor_out.set(0, letter);
        io.sensor_out.set(1, self.seq);
        tracing::info!(
            class = sin.get(0),
            letter = SymbolId::from_f64(letter)
                .and_then(|i| i.name())
                .unwrap_or_else(|| "-".into())
                .as_str(),
            score = sin.get(1),
            "handwriting passed to the language"
        );
        Ok(())
    }
}

/// What a language command becomes on the planner channel: a stop, or a task by name with
/// its three parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PlannerCommand {
    Stop,
    Task {
        name: &'static str,
        params: [f64; 3],
    },
}

/// The table of the module doc. `args` are `a0`..`a5` of the `language.dfa` edge.
pub fn planner_command(kind: CommandKind, args: &[f64; 6]) -> Option<PlannerCommand> {
    let task = |name, params| Some(PlannerCommand::Task { name, params });
    match kind {
        CommandKind::Stop => Some(PlannerCommand::Stop),
        CommandKind::Home => task("home", [0.0; 3]),
        CommandKind::Release => task("release", [0.0; 3]),
        CommandKind::Grasp => {
            let name = match GRASP_TYPES.get(args[0] as usize).copied()? {
                "prismatic2" => "gesture_prismatic2",
                "prismatic5" => "gesture_prismatic5",
                "rotate_up_prismatic" => "gesture_rotup_prismatic4",
                "rotate_down_prismatic" => "gesture_rotdown_prismatic",
                "hook" => "gesture_hook",
                "tablet" => "gesture_tablet",
                _ => return None,
            };
            task(name, [args[1], args[2], args[3]])
        }
        CommandKind::Point => task("gesture_point", [args[0], 0.0, 0.0]),
        CommandKind::Translate => task("move_tcp", [args[0], args[1], 0.0]),
        CommandKind::Rotate => task("rotate_hand", [args[0].to_degrees(), 1.0, 0.0]),
        _ => None,
    }
}

/// Every task name [`planner_command`] can produce, resolved at build.
const TABLE_TASKS: &[&str] = &[
    "home",
    "release",
    "gesture_prismatic2",
    "gesture_prismatic5",
    "gesture_rotup_prismatic4",
    "gesture_rotdown_prismatic",
    "gesture_hook",
    "gesture_tablet",
    "gesture_point",
    "move_tcp",
    "rotate_hand",
];

/// sensor_out of `language.to_planner`.
const TO_PLANNER_STATUS: [&str; 3] = ["passed", "dropped", "last_command"];

struct ToPlannerModule {
    tasks: Vec<(&'static str, TaskId)>,
    ring: RingWriter,
    last_seq: f64,
    dropped: f64,
    last_command: f64,
}

impl ToPlannerModule {
    fn new(p: &ParamSet) -> Result<ToPlannerModule, BuildError> {
        let path = p.str("tasks")?;
        let db = if path.is_empty() {
            TaskDb::builtin()
        } else {
            TaskDb::load(std::path::Path::new(path))
        }
        .map_err(|e| BuildError::Invalid(e.to_string()))?;
        let mut tasks = Vec::new();
        for name in TABLE_TASKS {
            match db.find(name) {
                Ok(id) => tasks.push((*name, id)),
                Err(e) => tracing::warn!("language.to_planner: {e}; its commands are dropped"),
            }
        }
        Ok(ToPlannerModule {
            tasks,
            ring: RingWriter::new(TAC_SLOTS, MMI_RING_FIELDS.len()),
            last_seq: 0.0,
            dropped: 0.0,
            last_command: 0.0,
        })
    }

    fn event(&self, c: PlannerCommand) -> Option<MmiEvent> {
        match c {
            PlannerCommand::Stop => Some(MmiEvent::Action(MmiAction::Stop)),
            PlannerCommand::Task { name, params } => {
                let task = self.tasks.iter().find(|(n, _)| *n == name)?.1;
                Some(MmiEvent::Action(MmiAction::Task { task, params }))
            }
        }
    }
}

fn command_kind(id: f64) -> Option<CommandKind> {
    CommandKind::all().find(|k| f64::from(k.id()) == id)
}

impl Module for ToPlannerModule {
    fn interface(&self) -> Interface {
        Interface::new()
            .control_in(EdgeSpec::new(COMMAND_IN))
            .control_out(tac_ring_spec())
            .sensor_out(EdgeSpec::new(TO_PLANNER_STATUS))
    }

    fn sense(&mut self, _cx: &Cycle, io: &mut SenseIo<'_>) -> Result<(), ModuleError> {
        io.sensor_out
            .copy_from(&[self.ring.seq() as f64, self.dropped, self.last_command]);
        Ok(())
    }

    fn control(&mut self, _cx: &Cycle, io: &mut ControlIo<'_>) -> Result<(), ModuleError> {
        let cin = &io.control_in;
        let seq = cin.get(1);
        if cin.is_stale(1) || seq == self.last_seq {
            return Ok(());
        }
        self.last_seq = seq;
        let id = cin.get(0);
        let args: [f64; 6] = std::array::from_fn(|i| {
            let v = cin.get(2 + i);
            if v.is_finite() { v } else { 0.0 }
        });
        let event = command_kind(id)
            .and_then(|k| planner_command(k, &args).map(|c| (k, c)))
            .and_then(|(k, c)| self.event(c).map(|e| (k, e)));
        match event {
            Some((kind, e)) => {
                self.last_command = id;
                let f = encode_mmi(&e);
                let n = self.ring.push(io.control_out.values_mut(), &f);
                tracing::info!(
                    command = kind.name(),
                    kind = f[0],
                    task = f[1],
                    seq = n,
                    "language command passed to the planner"
                );
            }
            None => {
                self.dropped += 1.0;
                tracing::info!(
                    command = id,
                    "language command with no planner meaning dropped"
                );
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mca_core::{EdgeIn, EdgeOut, ParamValue};
    use std::time::Duration;

    fn cycle(i: u64) -> Cycle {
        Cycle {
            count: i,
            now: Duration::from_millis(i),
            period: Duration::from_millis(1),
        }
    }

    fn registry() -> Registry {
        let mut r = Registry::new();
        register(&mut r).unwrap();
        r
    }

    #[test]
    fn every_tactile_gesture_translates_to_its_named_symbol() {
        for k in SymbolKind::GESTURES {
            let mut t = [0.0; 15];
            t[0] = f64::from(k.id());
            let (id, _) = translate_symbol(&t).unwrap();
            assert_eq!(id.name().as_deref(), Some(k.name()));
        }
        let mut t = [0.0; 15];
        t[0] = f64::from(SymbolKind::SingleStroke.id());
        assert_eq!(translate_symbol(&t), None);
        t[0] = 99.0;
        assert_eq!(translate_symbol(&t), None);
    }

    #[test]
    fn from_tactile_module_makes_one_input_per_finished_symbol() {
        let r = registry();
        let d = r.get("language.from_tactile").unwrap();
        let mut m = (d.build)(&ParamSet::defaults(&d.params)).unwrap();
        let stale = [false; 19];
        let mut out = [0.0; 11];
        let home = f64::from(SymbolKind::Home.id());
        let unknown = f64::from(SymbolKind::Unknown.id());
        // Three finished symbols (home, unknown, home) each held for 3 cycles.
        let mut seen = Vec::new();
        for (i, (sym, seq)) in [(home, 1.0), (unknown, 2.0), (home, 3.0)]
            .iter()
            .flat_map(|s| [*s; 3])
            .enumerate()
        {
            let mut sin = [0.0; 19];
            sin[0] = sym;
            sin[1] = seq;
            sin[5] = 0.5; // duration
            // One contact live at cell (0, 11), the lower-left cell.
            sin[15] = 1.0;
            sin[17] = 11.0;
            let mut io = SenseIo {
                sensor_in: EdgeIn::new(&sin, &stale),
                control_in: EdgeIn::new(&[], &[]),
                sensor_out: EdgeOut::new(&mut out),
            };
            m.sense(&cycle(i as u64), &mut io).unwrap();
            if seen.last().is_none_or(|(_, s)| *s != out[1]) && out[1] > 0.0 {
                seen.push((out[0], out[1]));
            }
        }
        let lang_home = f64::from(SymbolId::from_name("home").unwrap().0);
        assert_eq!(seen, vec![(lang_home, 1.0), (lang_home, 2.0)]);
        assert_eq!(out[3], 2.0, "speed is 1 / duration");
        assert_eq!(out[7], 1.0, "the live contact comes through");
        assert_eq!((out[8], out[9]), (3.0, 3.0), "in the language's mm, y up");
    }

    #[test]
    fn the_table_maps_grasps_and_drops_mode_switches() {
        let mut a = [0.0; 6];
        a[0] = 1.0; // prismatic2
        a[1] = 3.0;
        assert_eq!(
            planner_command(CommandKind::Grasp, &a),
            Some(PlannerCommand::Task {
                name: "gesture_prismatic2",
                params: [3.0, 0.0, 0.0]
            })
        );
        a[0] = 2.0; // prismatic3: no task
        assert_eq!(planner_command(CommandKind::Grasp, &a), None);
        assert_eq!(planner_command(CommandKind::DirectTcp, &a), None);
        assert_eq!(
            planner_command(CommandKind::Stop, &a),
            Some(PlannerCommand::Stop)
        );
        let db = TaskDb::builtin().unwrap();
        for name in TABLE_TASKS {
            assert!(db.find(name).is_ok(), "{name} not in config/tasks.csv");
        }
    }

    #[test]
    fn to_planner_module_rings_every_command_and_counts_the_dropped() {
        let r = registry();
        let d = r.get("language.to_planner").unwrap();
        let mut p = ParamSet::defaults(&d.params);
        p.set("tasks", ParamValue::Str(String::new())).unwrap();
        let mut m = (d.build)(&p).unwrap();
        let db = TaskDb::builtin().unwrap();
        let stale = [false; 13];
        let width = m.interface().control_out.width();
        let mut out = vec![0.0; width];
        let mut status = [0.0; 3];
        // Home, a mode switch and a stop, one cycle apart: faster than any planner reads.
        let cmds = [
            CommandKind::Home.id(),
            CommandKind::DirectTcp.id(),
            CommandKind::Stop.id(),
        ];
        for (i, (id, seq)) in cmds.iter().zip(1..).enumerate() {
            let mut cin = [0.0; 13];
            cin[0] = f64::from(*id);
            cin[1] = f64::from(seq);
            let mut io = ControlIo {
                control_in: EdgeIn::new(&cin, &stale),
                sensor_in: EdgeIn::new(&[], &[]),
                sensor_out: &[],
                control_out: EdgeOut::new(&mut out),
            };
            m.control(&cycle(i as u64), &mut io).unwrap();
        }
        let mut io = SenseIo {
            sensor_in: EdgeIn::new(&[], &[]),
            control_in: EdgeIn::new(&[], &[]),
            sensor_out: EdgeOut::new(&mut status),
        };
        m.sense(&cycle(3), &mut io).unwrap();
        // A reader that looks only now still gets both planner commands, in order.
        let mut reader = mca_robot::ring::RingReader::new(TAC_SLOTS, MMI_RING_FIELDS.len());
        let mut channel = Vec::new();
        reader.read(&out, |f| channel.push([f[0], f[1]]));
        let home = db.find("home").unwrap().to_f64();
        assert_eq!(channel, vec![[1.0, home], [2.0, 0.0]]);
        assert_eq!(reader.lost, 0);
        assert_eq!(status, [2.0, 1.0, f64::from(CommandKind::Stop.id())]);
        let names: Vec<&str> = m.interface().control_out.names().map(|_| "").collect();
        assert_eq!(names.len(), 28);
        assert_eq!(
            m.interface().control_out.index_of("tac0_seq"),
            Some(0),
            "the ring the planner reads"
        );
    }

    #[test]
    fn from_handwriting_maps_classes_by_name_and_rejects_shapes() {
        let r = registry();
        let d = r.get("language.from_handwriting").unwrap();
        let mut m = (d.build)(&ParamSet::defaults(&d.params)).unwrap();
        let set = mca_symbols::builtin::templates();
        let class = |n: &str| set.class_id(n).map_or(-9.0, |i| i as f64);
        let stale = [false; 5];
        let mut out = [0.0; 2];
        let mut seen = Vec::new();
        for (i, (c, seq)) in [
            (class("h"), 1.0),
            (class("star"), 2.0),
            (-1.0, 3.0),
            (class("at"), 4.0),
        ]
        .into_iter()
        .enumerate()
        {
            let sin = [c, 0.9, seq, 40.0, 1.0];
            let mut io = SenseIo {
                sensor_in: EdgeIn::new(&sin, &stale),
                control_in: EdgeIn::new(&[], &[]),
                sensor_out: EdgeOut::new(&mut out),
            };
            m.sense(&cycle(i as u64), &mut io).unwrap();
            seen.push(out);
        }
        assert_eq!(
            seen,
            vec![[104.0, 1.0], [-1.0, 2.0], [-1.0, 3.0], [64.0, 4.0]]
        );
    }
}

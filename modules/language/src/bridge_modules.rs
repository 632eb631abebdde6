//! The two translators that put the language between the tactile chain and the task planner
//! (issue 6, "Into the system"):
//!
//! ```text
//! tactile.recognizer --sensor--> language.from_tactile --sensor--> language.dfa
//! language.dfa --control--> language.to_planner --control--> planner.task_planner tac_*
//! ```
//!
//! ## `language.from_tactile`
//!
//! sensor_in: the `tactile.recognizer` sensor_out (`symbol seq active fingers pressure duration
//! speed length direction arc_angle spread_start spread_end size x y`); sensor_out: the
//! `language.dfa` sensor_in (`symbol symbol_seq pressure speed length direction angle contacts
//! x y contact_pressure`), so both edges are wired whole.
//!
//! The tactile symbol id ([`mca_tactile::SymbolKind`]) becomes the language's id by name
//! ([`crate::tactile::symbol_for_kind`]); the features are converted as
//! [`crate::tactile::params`] does (speed = 1 / duration, direction from +y). Every new
//! tactile `seq` carrying a symbol the language knows increments `symbol_seq` once; `unknown`
//! and `single_stroke` have no language symbol and are skipped (logged at debug level), since
//! feeding them would only make the DFA report an id outside its table.
//!
//! The contact block (`contacts x y contact_pressure`) is always 0: the recognizer's edge
//! carries finished symbols, not live contacts, so through this bridge the DFA sees symbols
//! only (abstract mode). The stroke-based button and indirect modes need the contact block
//! from a contact source in the language's frame, which this bridge does not provide.
//!
//! ## `language.to_planner`
//!
//! control_in: the `language.dfa` control_out; control_out: the planner's MMI channel
//! `kind task p1 p2 p3 answer seq` (wire each to `tac_*` of `planner.task_planner`), then
//! `dropped` (commands with no planner meaning, counted) and `last_command` (the language
//! command id of the last command passed on).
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
//! `exit`) and `state_info` only concern the language itself, and `turn_hand_down`, grasp types
//! `any`, `prismatic3`, `prismatic4` have no task in `config/tasks.csv`. Task names are
//! resolved to [`mca_planner::TaskId`]s when the module is built (parameter `tasks`, empty =
//! the planner's built-in database); a table task missing from the database drops its command.
//! The rotate axis (roll) is our choice: the thesis' indirect rotation turns the hand about
//! its own axis, and `rotate_hand` takes degrees about pitch (0) or roll (1).
//!
//! Between parts an edge holds the latest value only, so a planner part slower than the
//! language part sees only the newest of two commands passed within one of its cycles (one
//! input that makes the DFA send two commands, 1 ms apart, loses the first there).

use mca_core::{
    BuildError, ControlIo, Cycle, EdgeSpec, Interface, Module, ModuleDescriptor, ModuleError,
    ParamSet, ParamSpec, Registry, RegistryError, SenseIo,
};
use mca_planner::modules::wire::{MMI_FIELDS, MmiEvent, encode_mmi};
use mca_planner::planner::MmiAction;
use mca_planner::{TaskDb, TaskId};
use mca_tactile::SymbolKind;

use crate::command::{CommandKind, GRASP_TYPES};
use crate::symbol::SymbolId;
use crate::tactile::{direction_to_language, symbol_for_kind};

/// Registers `language.from_tactile` and `language.to_planner`.
pub fn register(r: &mut Registry) -> Result<(), RegistryError> {
    r.register(ModuleDescriptor {
        type_name: "language.from_tactile",
        doc: "tactile.recognizer symbols to language.dfa inputs (symbol ids by name)",
        params: vec![],
        build: |_| Ok(Box::new(FromTactileModule::new())),
    })?;
    r.register(ModuleDescriptor {
        type_name: "language.to_planner",
        doc: "language.dfa commands to the task planner's tac_* MMI channel (tasks by name)",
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

/// `language.dfa` sensor_in, in its order: the DFA module's own declaration.
pub use crate::modules::DFA_IN as LANGUAGE_IN;
/// `language.dfa` control_out, in its order: the DFA module's own declaration.
pub use crate::modules::DFA_OUT as COMMAND_IN;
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
    last_seq: f64,
    seq: f64,
}

impl FromTactileModule {
    fn new() -> FromTactileModule {
        FromTactileModule {
            last_seq: 0.0,
            seq: 0.0,
        }
    }
}

impl Module for FromTactileModule {
    fn interface(&self) -> Interface {
        Interface::new()
            .sensor_in(EdgeSpec::new(TACTILE_IN))
            .sensor_out(EdgeSpec::new(LANGUAGE_IN))
    }

    fn sense(&mut self, _cx: &Cycle, io: &mut SenseIo<'_>) -> Result<(), ModuleError> {
        let sin = &io.sensor_in;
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
                let out = &mut io.sensor_out;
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

/// control_out elements after the MMI channel.
const DROPPED: usize = 7;
const LAST_COMMAND: usize = 8;

struct ToPlannerModule {
    tasks: Vec<(&'static str, TaskId)>,
    last_seq: f64,
    seq: f64,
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
            last_seq: 0.0,
            seq: 0.0,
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
        let mut names: Vec<String> = MMI_FIELDS.iter().map(|s| s.to_string()).collect();
        names.push("dropped".into());
        names.push("last_command".into());
        Interface::new()
            .control_in(EdgeSpec::new(COMMAND_IN))
            .control_out(EdgeSpec::new(names))
    }

    fn control(&mut self, _cx: &Cycle, io: &mut ControlIo<'_>) -> Result<(), ModuleError> {
        let cin = &io.control_in;
        let seq = cin.get(1);
        if !cin.is_stale(1) && seq != self.last_seq {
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
                    self.seq += 1.0;
                    self.last_command = id;
                    let f = encode_mmi(&e);
                    io.control_out.values_mut()[..6].copy_from_slice(&f);
                    io.control_out.set(6, self.seq);
                    tracing::info!(
                        command = kind.name(),
                        kind = f[0],
                        task = f[1],
                        seq = self.seq,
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
        }
        io.control_out.set(DROPPED, self.dropped);
        io.control_out.set(LAST_COMMAND, self.last_command);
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
        let stale = [false; 15];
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
            let mut sin = [0.0; 15];
            sin[0] = sym;
            sin[1] = seq;
            sin[5] = 0.5; // duration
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
        assert_eq!(out[7], 0.0, "no contacts through this bridge");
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
    fn to_planner_module_passes_commands_and_counts_the_dropped() {
        let r = registry();
        let d = r.get("language.to_planner").unwrap();
        let mut p = ParamSet::defaults(&d.params);
        p.set("tasks", ParamValue::Str(String::new())).unwrap();
        let mut m = (d.build)(&p).unwrap();
        let db = TaskDb::builtin().unwrap();
        let stale = [false; 13];
        let mut out = [0.0; 9];
        let cmds = [
            CommandKind::Home.id(),
            CommandKind::DirectTcp.id(),
            CommandKind::Stop.id(),
        ];
        let mut channel = Vec::new();
        for (i, (id, seq)) in cmds
            .iter()
            .zip(1..)
            .flat_map(|(c, s)| [(*c, s); 2])
            .enumerate()
        {
            let mut cin = [0.0; 13];
            cin[0] = f64::from(id);
            cin[1] = f64::from(seq);
            let mut io = ControlIo {
                control_in: EdgeIn::new(&cin, &stale),
                sensor_in: EdgeIn::new(&[], &[]),
                sensor_out: &[],
                control_out: EdgeOut::new(&mut out),
            };
            m.control(&cycle(i as u64), &mut io).unwrap();
            if channel.last().is_none_or(|o: &[f64; 9]| o[6] != out[6]) {
                channel.push(out);
            }
        }
        let home = db.find("home").unwrap().to_f64();
        assert_eq!(channel.len(), 2, "{channel:?}");
        assert_eq!(&channel[0][..2], &[1.0, home]);
        assert_eq!(channel[0][6], 1.0);
        assert_eq!(&channel[1][..2], &[2.0, 0.0]);
        assert_eq!(channel[1][6], 2.0);
        assert_eq!(out[DROPPED], 1.0);
        assert_eq!(out[LAST_COMMAND], f64::from(CommandKind::Stop.id()));
    }
}

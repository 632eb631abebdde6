//! `planner.script`: a scripted MMI that sends a list of commands, for demos and system tests
//! (the launched robot demo performs the bottle mission with it).
//!
//! Parameter `commands`: entries separated by `;` or new lines, each `WHEN NAME [p1 [p2 [p3]]]`.
//! `WHEN` is `@T` (T seconds after the part started) or `+D` (D seconds after the previous
//! command's task ended; for the first command, after the start). `NAME` is a task of the task
//! database, `stop`, `yes` or `no`. Example: `@1 startrarm; +0.5 move_tcp 0.3 0 0; +0.5 stop`.
//!
//! control_out: one MMI channel ([`super::wire`]): `kind task p1 p2 p3 answer seq` for the
//! `dlg` and `mmi` channels; for `tac` the tactile channel's ring `tac0_seq tac0_kind ..
//! tac3_answer` ([`super::wire::tac_ring_spec`]), so wire `script.control_out` to
//! `planner.control_in` with `by_name = true`. Name the channel in parameter `channel`.
//! sensor_in: `planner.task_planner`'s sensor_out, from which the script learns when the task
//! of its last command ended.

use mca_core::{ControlIo, Cycle, EdgeSpec, Interface, Module, ModuleError, SenseIo};

use super::task_planner::{CHANNELS, STATUS};
use super::wire::{MMI_FIELDS, MMI_RING_FIELDS, MmiEvent, TAC_SLOTS, encode_mmi, tac_ring_spec};
use crate::planner::{Answer, MmiAction};
use crate::taskdb::TaskDb;
use mca_robot::ring::RingWriter;

#[derive(Debug, Clone, Copy, PartialEq)]
pub enum When {
    At(f64),
    After(f64),
}

#[derive(Debug, Clone, PartialEq)]
pub struct Entry {
    pub when: When,
    pub name: String,
    pub event: MmiEvent,
}

/// Parses the `commands` parameter; errors name the entry.
pub fn parse(text: &str, db: &TaskDb) -> Result<Vec<Entry>, String> {
    let mut out = Vec::new();
    for (n, raw) in text.split([';', '\n']).enumerate() {
        let entry = raw.split('#').next().unwrap_or("").trim();
        if entry.is_empty() {
            continue;
        }
        let err = |m: String| format!("commands entry {} '{entry}': {m}", n + 1);
        let mut words = entry.split_whitespace();
        let when = words.next().unwrap_or("");
        let secs = |s: &str| {
            s.parse::<f64>()
                .ok()
                .filter(|v| v.is_finite() && *v >= 0.0)
                .ok_or_else(|| err(format!("bad time '{when}' (@SECONDS or +SECONDS)")))
        };
        let when = if let Some(t) = when.strip_prefix('@') {
            When::At(secs(t)?)
        } else if let Some(d) = when.strip_prefix('+') {
            When::After(secs(d)?)
        } else {
            return Err(err(format!("bad time '{when}' (@SECONDS or +SECONDS)")));
        };
        let name = words.next().ok_or_else(|| err("no command name".into()))?;
        let mut params = [0.0; 3];
        for (i, w) in words.enumerate() {
            let slot = params
                .get_mut(i)
                .ok_or_else(|| err("more than 3 parameters".into()))?;
            *slot = w
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| err(format!("parameter '{w}' is not a number")))?;
        }
        let event = match name {
            "stop" => MmiEvent::Action(MmiAction::Stop),
            "yes" => MmiEvent::Answer(Answer::Yes),
            "no" => MmiEvent::Answer(Answer::No),
            _ => MmiEvent::Action(MmiAction::Task {
                task: db.find(name).map_err(|e| err(e.to_string()))?,
                params,
            }),
        };
        out.push(Entry {
            when,
            name: name.to_string(),
            event,
        });
    }
    Ok(out)
}

pub struct ScriptModule {
    entries: Vec<Entry>,
    channel: usize,
    next: usize,
    seq: u64,
    waiting: Option<u64>,
    last_ended_at: Option<f64>,
    finished_logged: bool,
    done: usize,
    /// The tactile channel's ring writer (channel `tac`).
    ring: Option<RingWriter>,
}

impl ScriptModule {
    pub fn new(entries: Vec<Entry>, channel: usize) -> ScriptModule {
        ScriptModule {
            entries,
            channel,
            next: 0,
            seq: 0,
            waiting: None,
            last_ended_at: None,
            finished_logged: false,
            done: 0,
            ring: (CHANNELS.get(channel) == Some(&"tac"))
                .then(|| RingWriter::new(TAC_SLOTS, MMI_RING_FIELDS.len())),
        }
    }
}

const OUTCOMES: [&str; 8] = [
    "?",
    "done",
    "failed",
    "timed out",
    "aborted",
    "discarded",
    "ignored",
    "handled",
];

impl Module for ScriptModule {
    fn interface(&self) -> Interface {
        let out = if self.ring.is_some() {
            tac_ring_spec()
        } else {
            EdgeSpec::new(MMI_FIELDS)
        };
        Interface::new()
            .control_out(out)
            .sensor_in(EdgeSpec::new(STATUS))
    }

    fn sense(&mut self, cx: &Cycle, io: &mut SenseIo<'_>) -> Result<(), ModuleError> {
        let Some(want) = self.waiting else {
            return Ok(());
        };
        let base = 18 + 3 * self.channel;
        if io.sensor_in.is_stale(base + 1) {
            return Ok(());
        }
        let ended = io.sensor_in.get(base + 1);
        if ended.is_finite() && ended >= want as f64 {
            let outcome = io.sensor_in.get(base + 2);
            let word = OUTCOMES
                .get(outcome.max(0.0) as usize)
                .copied()
                .unwrap_or("?");
            if word == "done" || word == "handled" {
                self.done += 1;
            }
            tracing::info!(
                "script: command {} ({}) ended: {word}",
                self.next,
                self.entries[self.next - 1].name
            );
            self.waiting = None;
            self.last_ended_at = Some(cx.t());
        }
        Ok(())
    }

    fn control(&mut self, cx: &Cycle, io: &mut ControlIo<'_>) -> Result<(), ModuleError> {
        let now = cx.t();
        let Some(e) = self.entries.get(self.next) else {
            if !self.finished_logged && self.waiting.is_none() {
                self.finished_logged = true;
                tracing::info!(
                    "script: all {} commands ended, {} of them done",
                    self.entries.len(),
                    self.done
                );
            }
            return Ok(());
        };
        let due = match e.when {
            When::At(t) => now >= t,
            When::After(d) if self.next == 0 => now >= d,
            When::After(d) => {
                self.waiting.is_none() && self.last_ended_at.is_some_and(|t| now >= t + d)
            }
        };
        if !due {
            return Ok(());
        }
        self.seq += 1;
        let fields = encode_mmi(&e.event);
        match self.ring.as_mut() {
            Some(ring) => {
                ring.push(io.control_out.values_mut(), &fields);
            }
            None => {
                io.control_out.copy_from(&fields);
                io.control_out.set(MMI_FIELDS.len() - 1, self.seq as f64);
            }
        }
        let p = match e.event {
            MmiEvent::Action(MmiAction::Task { params, .. }) => {
                format!(" [{} {} {}]", params[0], params[1], params[2])
            }
            _ => String::new(),
        };
        tracing::info!(
            "script: command {}/{} on the {} MMI: {}{p}",
            self.next + 1,
            self.entries.len(),
            CHANNELS[self.channel],
            e.name
        );
        self.next += 1;
        self.waiting = Some(self.seq);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn entries_parse_and_errors_name_the_entry() {
        let db = TaskDb::builtin().expect("builtin");
        let e = parse(
            "@1 startrarm; +0.5 move_tcp 0.3 0 -0.1\n+1 stop # no\n",
            &db,
        );
        let e = e.expect("parses");
        assert_eq!(e.len(), 3);
        assert_eq!(e[0].when, When::At(1.0));
        assert_eq!(e[2].event, MmiEvent::Action(MmiAction::Stop));
        let err = parse("@1 startrarm; +x home", &db).expect_err("bad time");
        assert!(
            err.starts_with("commands entry 2 '+x home': bad time"),
            "{err}"
        );
        let err = parse("@0 fly_away", &db).expect_err("unknown task");
        assert!(err.contains("entry 1") && err.contains("fly_away"), "{err}");
        assert!(parse("@0 home 1 2 3 4", &db).is_err());
    }
}

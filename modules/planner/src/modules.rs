//! Framework adapter: `planner.dialog`, the dialog manager as a module.
//!
//! Text travels as Unicode scalar values, one per f64 element, with a sequence counter that
//! increments for every new utterance or reply.
//! `control_in`: `utt_seq`, `utt_len`, `c0..c63` (the utterance).
//! `control_out`: `cmd_kind` (0 none, 1 task, 2 stop, 3 answer), `cmd_task` (task index + 1 in
//! the task database), `p1 p2 p3`, `answer` (1 yes, 2 no), `cmd_seq` (+1 per command).
//! `sensor_out`: `reply_seq`, `reply_len`, `r0..r127` (the reply text, cut at 128 characters).
//! The task planner module and the supervisor module are not written yet (see docs).

use mca_core::{
    BuildError, ControlIo, Cycle, EdgeSpec, Interface, Module, ModuleDescriptor, ModuleError,
    ParamSpec, Registry, RegistryError,
};

use crate::dialog::{DialogManager, DialogOutput};
use crate::planner::{Answer, MmiAction};
use crate::taskdb::TaskDb;

const UTT_CHARS: usize = 64;
const REPLY_CHARS: usize = 128;

struct DialogModule {
    dialog: DialogManager,
    last_seq: f64,
    cmd_seq: f64,
    reply_seq: f64,
    reply: Vec<f64>,
}

fn decode_text(v: &[f64]) -> String {
    let len = v.get(1).copied().unwrap_or(0.0).clamp(0.0, UTT_CHARS as f64) as usize;
    v.iter()
        .skip(2)
        .take(len)
        .filter_map(|c| char::from_u32(*c as u32))
        .collect()
}

impl Module for DialogModule {
    fn interface(&self) -> Interface {
        let mut cin = EdgeSpec::new(["utt_seq", "utt_len"]);
        cin.elements.extend(EdgeSpec::indexed("c", UTT_CHARS).elements);
        let mut sout = EdgeSpec::new(["reply_seq", "reply_len"]);
        sout.elements.extend(EdgeSpec::indexed("r", REPLY_CHARS).elements);
        Interface::new()
            .control_in(cin)
            .control_out(EdgeSpec::new(["cmd_kind", "cmd_task", "p1", "p2", "p3", "answer", "cmd_seq"]))
            .sensor_out(sout)
    }

    fn control(&mut self, _cx: &Cycle, io: &mut ControlIo<'_>) -> Result<(), ModuleError> {
        let seq = io.control_in.get(0);
        if io.control_in.is_stale(0) || seq == self.last_seq {
            return Ok(());
        }
        self.last_seq = seq;
        let reply = self.dialog.hear(&decode_text(io.control_in.values()));
        let out = &mut io.control_out;
        let mut emit = |kind: f64, task: f64, p: [f64; 3], answer: f64| {
            self.cmd_seq += 1.0;
            for (i, v) in [kind, task, p[0], p[1], p[2], answer, self.cmd_seq].into_iter().enumerate() {
                out.set(i, v);
            }
        };
        match reply.output {
            Some(DialogOutput::Command(MmiAction::Task { task, params })) => emit(1.0, task.to_f64(), params, 0.0),
            Some(DialogOutput::Command(MmiAction::Stop)) => emit(2.0, 0.0, [0.0; 3], 0.0),
            Some(DialogOutput::Answer(a)) => emit(3.0, 0.0, [0.0; 3], if a == Answer::Yes { 1.0 } else { 2.0 }),
            None => {}
        }
        self.reply_seq += 1.0;
        self.reply = reply.text.chars().take(REPLY_CHARS).map(|c| f64::from(u32::from(c))).collect();
        Ok(())
    }

    fn sense(&mut self, _cx: &Cycle, io: &mut mca_core::SenseIo<'_>) -> Result<(), ModuleError> {
        io.sensor_out.set(0, self.reply_seq);
        io.sensor_out.set(1, self.reply.len() as f64);
        for (i, c) in self.reply.iter().enumerate() {
            io.sensor_out.set(2 + i, *c);
        }
        Ok(())
    }
}

/// Registers `planner.dialog`.
pub fn register(r: &mut Registry) -> Result<(), RegistryError> {
    r.register(ModuleDescriptor {
        type_name: "planner.dialog",
        doc: "dialog manager MMI: utterance text in, task command or yes/no answer and reply text out",
        params: vec![ParamSpec::str("tasks", "", "task database file; empty = the built-in config/tasks.csv").startup_only()],
        build: |p| {
            let path = p.str("tasks").map_err(BuildError::from)?;
            let db = if path.is_empty() {
                TaskDb::builtin()
            } else {
                TaskDb::load(std::path::Path::new(path))
            }
            .map_err(|e| BuildError::Invalid(e.to_string()))?;
            Ok(Box::new(DialogModule {
                dialog: DialogManager::new(db),
                last_seq: 0.0,
                cmd_seq: 0.0,
                reply_seq: 0.0,
                reply: Vec::new(),
            }))
        },
    })
}

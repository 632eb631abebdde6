//! `planner.dialog`: the dialog manager MMI as a module.
//!
//! Text travels as Unicode scalar values, one per f64 element, with a sequence counter that
//! increments for every new utterance or reply.
//!
//! | edge | layout |
//! | ---- | ------ |
//! | control_in | `utt_seq`, `utt_len`, `c0..c63` (an utterance; a new `utt_seq` is a new one) |
//! | control_out | one MMI channel ([`super::wire`]): `cmd_kind` (0 none, 1 task, 2 stop, 3 answer), `cmd_task` (task index + 1), `p1 p2 p3`, `answer` (1 yes, 2 no), `cmd_seq` — wire it to the task planner's `dlg_*` channel |
//! | sensor_in | `planner.task_planner`'s sensor_out: its questions (`q_*`) and telepresence calls (`tele_*`) |
//! | sensor_out | `reply_seq`, `reply_len`, `r0..r127` (the last reply or question, cut at 128 characters) |
//!
//! [`Module::request`] takes an utterance as text (what `mca say "TEXT"` sends through the
//! admin channel) and returns the dialog manager's answer at once; the command it implies goes
//! out in the next control pass. Questions the planner asked since the previous request are
//! appended to the answer, one per line, so the user sees them; an empty request returns only
//! those (or "(nothing new)").

use mca_core::{ControlIo, Cycle, EdgeSpec, Interface, Module, ModuleError, SenseIo};

use super::task_planner::STATUS;
use super::wire::{MmiEvent, encode_mmi};
use crate::dialog::{DialogManager, DialogOutput};
use crate::planner::Question;
use crate::taskdb::TaskId;

const UTT_CHARS: usize = 64;
const REPLY_CHARS: usize = 128;

/// Index of `q_seq` in the task planner's status.
const Q_SEQ: usize = 10;
const TELE_SEQ: usize = 15;

pub struct DialogModule {
    dialog: DialogManager,
    last_utt: f64,
    cmd_seq: f64,
    reply_seq: f64,
    reply: Vec<f64>,
    pending: Option<MmiEvent>,
    last_q: f64,
    last_tele: f64,
    /// Questions and notices not yet returned by a request.
    unread: Vec<String>,
}

impl DialogModule {
    pub fn new(dialog: DialogManager) -> DialogModule {
        DialogModule {
            dialog,
            last_utt: 0.0,
            cmd_seq: 0.0,
            reply_seq: 0.0,
            reply: Vec::new(),
            pending: None,
            last_q: 0.0,
            last_tele: 0.0,
            unread: Vec::new(),
        }
    }

    fn say(&mut self, text: &str) {
        self.reply_seq += 1.0;
        self.reply = text
            .chars()
            .take(REPLY_CHARS)
            .map(|c| f64::from(u32::from(c)))
            .collect();
    }

    /// Interprets an utterance: the reply text, and the command queued for the planner.
    fn hear(&mut self, text: &str) -> String {
        let reply = self.dialog.hear(text);
        self.pending = match reply.output {
            Some(DialogOutput::Command(a)) => Some(MmiEvent::Action(a)),
            Some(DialogOutput::Answer(a)) => Some(MmiEvent::Answer(a)),
            None => self.pending,
        };
        tracing::info!("dialog: user said {text:?}, robot answers {:?}", reply.text);
        self.say(&reply.text);
        reply.text
    }
}

fn decode_text(v: &[f64]) -> String {
    let len = v
        .get(1)
        .copied()
        .filter(|l| l.is_finite())
        .unwrap_or(0.0)
        .clamp(0.0, UTT_CHARS as f64) as usize;
    v.iter()
        .skip(2)
        .take(len)
        .filter(|c| c.is_finite() && **c >= 0.0)
        .filter_map(|c| char::from_u32(*c as u32))
        .collect()
}

impl Module for DialogModule {
    fn interface(&self) -> Interface {
        let mut cin = EdgeSpec::new(["utt_seq", "utt_len"]);
        cin.elements
            .extend(EdgeSpec::indexed("c", UTT_CHARS).elements);
        let mut sout = EdgeSpec::new(["reply_seq", "reply_len"]);
        sout.elements
            .extend(EdgeSpec::indexed("r", REPLY_CHARS).elements);
        Interface::new()
            .control_in(cin)
            .control_out(EdgeSpec::new([
                "cmd_kind", "cmd_task", "p1", "p2", "p3", "answer", "cmd_seq",
            ]))
            .sensor_in(EdgeSpec::new(STATUS))
            .sensor_out(sout)
    }

    fn request(&mut self, text: &str) -> Result<String, ModuleError> {
        let mut lines = Vec::new();
        if !text.trim().is_empty() {
            lines.push(self.hear(text));
        }
        lines.append(&mut self.unread);
        if lines.is_empty() {
            lines.push("(nothing new)".to_string());
        }
        Ok(lines.join("\n"))
    }

    fn sense(&mut self, _cx: &Cycle, io: &mut SenseIo<'_>) -> Result<(), ModuleError> {
        let i = &io.sensor_in;
        let q = i.get(Q_SEQ);
        if !i.is_stale(Q_SEQ) && q != self.last_q && q >= 1.0 {
            self.last_q = q;
            let task = TaskId::from_f64(i.get(Q_SEQ + 2));
            let question = match (i.get(Q_SEQ + 1), task) {
                (1.0, Some(running)) => TaskId::from_f64(i.get(Q_SEQ + 3))
                    .map(|new| Question::ConfirmStop { running, new }),
                (2.0, Some(task)) => Some(Question::Exception {
                    task,
                    code: mca_robot::skill::ExceptionCode::from_f64(i.get(Q_SEQ + 4)),
                }),
                _ => None,
            };
            if let Some(question) = question {
                let text = self.dialog.ask(question);
                tracing::info!("dialog: robot asks {text:?}");
                self.say(&text);
                self.unread.push(text);
            }
        }
        let t = i.get(TELE_SEQ);
        if !i.is_stale(TELE_SEQ) && t != self.last_tele && t >= 1.0 {
            self.last_tele = t;
            let text = "Nobody answered: I have called a telepresence operator.".to_string();
            self.say(&text);
            self.unread.push(text);
        }
        if self.unread.len() > 16 {
            self.unread.remove(0);
        }
        let out = &mut io.sensor_out;
        out.set(0, self.reply_seq);
        out.set(1, self.reply.len() as f64);
        for k in 0..REPLY_CHARS {
            out.set(2 + k, self.reply.get(k).copied().unwrap_or(0.0));
        }
        Ok(())
    }

    fn control(&mut self, _cx: &Cycle, io: &mut ControlIo<'_>) -> Result<(), ModuleError> {
        let seq = io.control_in.get(0);
        if !io.control_in.is_stale(0) && seq != self.last_utt && seq.is_finite() {
            self.last_utt = seq;
            let text = decode_text(io.control_in.values());
            self.hear(&text);
        }
        if let Some(e) = self.pending.take() {
            self.cmd_seq += 1.0;
            io.control_out.copy_from(&encode_mmi(&e));
            io.control_out.set(6, self.cmd_seq);
        }
        Ok(())
    }
}

//! The task planner (thesis 3.3, Fig. 3.4): selects the task to run from the MMI commands, the
//! proactive execution suggestion and the idle task, and handles exceptions.
//!
//! ```text
//!  MMI command (highest-priority MMI only) -- nothing runs ------------> submit (MMI)
//!                                          -- a task runs -------------> Confirming (ask)
//!      Confirming --yes--> abort current + submit new;  --no--> keep current
//!  "stop" ------------------------------------------------------------> abort all
//!  no MMI, nothing runs, PE suggestion ------------------------------> submit (PE)
//!  no MMI, nothing runs, no suggestion, idle_after s passed ----------> idle_search (idle)
//!      idle_search timed out by the watchdog -------------------------> standby
//!  exception / timeout of a commanded task --> AskingUser (dialog) --no answer--> Telepresence
//! ```

use crate::supervisor::{Report, Source, TaskRequest};
use crate::taskdb::{TaskDb, TaskId, UnknownTask};
use mca_robot::skill::ExceptionCode;

/// The MMIs in priority order (3.3.1: dialog manager first, tactile language second).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum MmiSource {
    Dialog,
    Tactile,
    Other,
}

impl MmiSource {
    pub const ALL: [MmiSource; 3] = [MmiSource::Dialog, MmiSource::Tactile, MmiSource::Other];
}

/// What an MMI asks for.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum MmiAction {
    Task { task: TaskId, params: [f64; 3] },
    Stop,
}

/// A yes/no answer from the dialog manager.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Answer {
    Yes,
    No,
}

/// A proactive execution suggestion (level: present as long as the module suggests it).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PeSuggestion {
    pub task: TaskId,
    pub params: [f64; 3],
    /// PE_Flag: the suggestion is a guess among two or three intentions.
    pub flag: bool,
}

/// What the planner puts to the user through the dialog manager.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Question {
    /// A task runs; stop it for the new command? (yes/no)
    ConfirmStop { running: TaskId, new: TaskId },
    /// A task failed; retry it? (yes/no)
    Exception {
        task: TaskId,
        code: Option<ExceptionCode>,
    },
}

/// What the planner wants done.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Output {
    Submit(TaskRequest),
    Abort {
        instance: u32,
    },
    AbortAll,
    Ask(Question),
    /// No user answered an exception: a telepresence operator is to take over (3.3.4).
    Telepresence {
        task: TaskId,
        code: Option<ExceptionCode>,
    },
}

/// The planner's state (Fig. 3.4).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum State {
    /// Nothing runs or is requested, since the given time.
    Idle {
        since: f64,
    },
    /// A request is out; waiting for `Started` or `Discarded`.
    /// `fallback` is the task that keeps running if the request is discarded.
    Requested {
        req: u32,
        task: TaskId,
        source: Source,
        params: [f64; 3],
        fallback: Option<Current>,
    },
    Running(Current),
    /// A new command waits for the user's yes/no while a task runs.
    Confirming {
        current: Current,
        new: TaskId,
        params: [f64; 3],
        asked_at: f64,
    },
    /// An exception was put to the user; waiting for an answer.
    AskingUser {
        task: TaskId,
        params: [f64; 3],
        code: Option<ExceptionCode>,
        asked_at: f64,
    },
    /// A telepresence operator has the robot; the planner waits for an MMI command.
    Telepresence,
}

/// The task the planner believes runs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Current {
    pub instance: u32,
    pub task: TaskId,
    pub source: Source,
    pub params: [f64; 3],
}

/// Timing of the planner.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlannerConfig {
    /// Seconds without work before the idle task starts.
    pub idle_after: f64,
    /// Seconds a question waits for an answer: an unanswered confirmation keeps the current
    /// task, an unanswered exception goes to telepresence.
    pub answer_timeout: f64,
}

impl Default for PlannerConfig {
    fn default() -> PlannerConfig {
        PlannerConfig {
            idle_after: 2.0,
            answer_timeout: 20.0,
        }
    }
}

/// Counters of what happened, for the mission report.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct PlannerStats {
    pub started: u32,
    pub finished: u32,
    pub aborted: u32,
    pub timed_out: u32,
    pub exceptions: u32,
    pub discarded: u32,
}

/// The task planner.
#[derive(Debug, Clone)]
pub struct TaskPlanner {
    pub config: PlannerConfig,
    state: State,
    idle_search: TaskId,
    standby: TaskId,
    next_req: u32,
    mmi: Option<(MmiSource, MmiAction)>,
    answer: Option<Answer>,
    pe: Option<PeSuggestion>,
    /// The suggestion last submitted over a running PE task, so a discarded one is not
    /// resubmitted every cycle.
    last_pe: Option<(TaskId, bool)>,
    out: Vec<Output>,
    pub stats: PlannerStats,
}

impl TaskPlanner {
    /// Needs the `idle_search` and `standby` tasks in the database.
    pub fn new(db: &TaskDb, config: PlannerConfig) -> Result<TaskPlanner, UnknownTask> {
        Ok(TaskPlanner {
            config,
            state: State::Idle { since: 0.0 },
            idle_search: db.find("idle_search")?,
            standby: db.find("standby")?,
            next_req: 1,
            mmi: None,
            answer: None,
            pe: None,
            last_pe: None,
            out: Vec::new(),
            stats: PlannerStats::default(),
        })
    }

    pub fn state(&self) -> State {
        self.state
    }

    /// An MMI command for this cycle. Of several in one cycle only the highest-priority MMI's
    /// is used (3.3.1).
    pub fn mmi(&mut self, source: MmiSource, action: MmiAction) {
        if self.mmi.is_none_or(|(s, _)| source < s) {
            self.mmi = Some((source, action));
        }
    }

    /// The user's yes/no from the dialog manager.
    pub fn answer(&mut self, a: Answer) {
        self.answer = Some(a);
    }

    /// The current proactive suggestion, `None` when the proactive module suggests nothing.
    pub fn proactive(&mut self, s: Option<PeSuggestion>) {
        self.pe = s;
    }

    /// The telepresence operator has cleared the situation.
    pub fn operator_done(&mut self, now: f64) {
        if self.state == State::Telepresence {
            self.state = State::Idle { since: now };
        }
    }

    fn submit(&mut self, task: TaskId, source: Source, params: [f64; 3]) {
        self.submit_over(task, source, params, None);
    }

    fn submit_over(
        &mut self,
        task: TaskId,
        source: Source,
        params: [f64; 3],
        fallback: Option<Current>,
    ) {
        let req = self.next_req;
        self.next_req = self.next_req.wrapping_add(1).max(1);
        self.out.push(Output::Submit(TaskRequest {
            task,
            source,
            params,
            req,
        }));
        self.state = State::Requested {
            req,
            task,
            source,
            params,
            fallback,
        };
    }

    /// A report from the execution supervisor.
    pub fn report(&mut self, r: Report, now: f64) {
        match r {
            Report::Started {
                instance,
                req,
                task,
            } => {
                self.stats.started += 1;
                if let State::Requested {
                    req: want,
                    source,
                    params,
                    ..
                } = self.state
                    && want == req
                {
                    self.state = State::Running(Current {
                        instance,
                        task,
                        source,
                        params,
                    });
                }
            }
            Report::Discarded { req, .. } => {
                self.stats.discarded += 1;
                if let State::Requested {
                    req: want,
                    fallback,
                    ..
                } = self.state
                    && want == req
                {
                    self.state = fallback.map_or(State::Idle { since: now }, State::Running);
                }
            }
            Report::Done { instance, .. } => {
                self.stats.finished += 1;
                self.forget_fallback(instance);
                if self.current() == Some(instance) {
                    self.state = State::Idle { since: now };
                }
            }
            Report::Aborted { instance, .. } => {
                self.stats.aborted += 1;
                self.forget_fallback(instance);
                if self.current() == Some(instance) {
                    self.state = State::Idle { since: now };
                }
            }
            Report::TimedOut { instance, task } => {
                self.stats.timed_out += 1;
                self.failed(instance, task, None, now);
            }
            Report::Exception {
                instance,
                task,
                code,
            } => {
                self.stats.exceptions += 1;
                self.failed(instance, task, Some(code), now);
            }
        }
    }

    fn forget_fallback(&mut self, instance: u32) {
        if let State::Requested { fallback, .. } = &mut self.state
            && fallback.is_some_and(|c| c.instance == instance)
        {
            *fallback = None;
        }
    }

    fn failed(&mut self, instance: u32, task: TaskId, code: Option<ExceptionCode>, now: f64) {
        self.forget_fallback(instance);
        let Some(Current { source, params, .. }) = self.current_of(instance) else {
            return;
        };
        if source == Source::Idle {
            // The search for work timed out: standby at the safe place (3.3.3).
            if task == self.idle_search && code.is_none() {
                self.submit(self.standby, Source::Idle, [0.0; 3]);
            } else {
                self.state = State::Idle { since: now };
            }
            return;
        }
        self.out
            .push(Output::Ask(Question::Exception { task, code }));
        self.state = State::AskingUser {
            task,
            params,
            code,
            asked_at: now,
        };
    }

    fn current(&self) -> Option<u32> {
        match self.state {
            State::Running(c) | State::Confirming { current: c, .. } => Some(c.instance),
            _ => None,
        }
    }

    fn current_of(&self, instance: u32) -> Option<Current> {
        match self.state {
            State::Running(c) | State::Confirming { current: c, .. } if c.instance == instance => {
                Some(c)
            }
            _ => None,
        }
    }

    /// One planning cycle. Returns what to send to the supervisor and the dialog manager.
    pub fn tick(&mut self, now: f64) -> Vec<Output> {
        let mmi = self.mmi.take();
        let answer = self.answer.take();
        match (mmi, self.state) {
            (Some((_, MmiAction::Stop)), _) => {
                self.out.push(Output::AbortAll);
                self.state = State::Idle { since: now };
            }
            (Some((_, MmiAction::Task { task, params })), state) => match state {
                State::Running(current) if current.source != Source::Idle => {
                    self.out.push(Output::Ask(Question::ConfirmStop {
                        running: current.task,
                        new: task,
                    }));
                    self.state = State::Confirming {
                        current,
                        new: task,
                        params,
                        asked_at: now,
                    };
                }
                State::Confirming { .. } => {
                    // No queue (3.3): a command during a pending question is ignored.
                }
                _ => self.submit(task, Source::Mmi, params),
            },
            (
                None,
                State::Confirming {
                    current,
                    new,
                    params,
                    asked_at,
                },
            ) => match answer {
                Some(Answer::Yes) => {
                    self.out.push(Output::Abort {
                        instance: current.instance,
                    });
                    self.submit(new, Source::Mmi, params);
                }
                Some(Answer::No) => self.state = State::Running(current),
                None if now - asked_at > self.config.answer_timeout => {
                    self.state = State::Running(current);
                }
                None => {}
            },
            (
                None,
                State::AskingUser {
                    task,
                    params,
                    code,
                    asked_at,
                },
            ) => match answer {
                Some(Answer::Yes) => self.submit(task, Source::Mmi, params),
                Some(Answer::No) => self.state = State::Idle { since: now },
                None if now - asked_at > self.config.answer_timeout => {
                    self.out.push(Output::Telepresence { task, code });
                    self.state = State::Telepresence;
                }
                None => {}
            },
            (None, State::Idle { since }) => {
                if let Some(pe) = self.pe {
                    self.submit(pe.task, Source::Pe { flag: pe.flag }, pe.params);
                } else if now - since >= self.config.idle_after {
                    self.submit(self.idle_search, Source::Idle, [0.0; 3]);
                }
            }
            (None, State::Running(current)) => {
                // The robot counts as idle while the idle task runs; a PE task may be replaced
                // by a different suggestion (the supervisor applies PE_Flag).
                if let Some(pe) = self.pe {
                    let replace = match current.source {
                        Source::Idle => true,
                        Source::Pe { .. } => {
                            pe.task != current.task && self.last_pe != Some((pe.task, pe.flag))
                        }
                        Source::Mmi => false,
                    };
                    if replace {
                        self.last_pe = Some((pe.task, pe.flag));
                        let source = Source::Pe { flag: pe.flag };
                        self.submit_over(pe.task, source, pe.params, Some(current));
                    }
                }
            }
            (None, State::Requested { .. } | State::Telepresence) => {}
        }
        std::mem::take(&mut self.out)
    }
}

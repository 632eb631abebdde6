//! The execution supervisor (thesis 3.4): the task buffer (Table 3.2), the start-or-discard
//! decision (Fig. 3.6), the watchdog, and the execution state machine (Fig. 3.7).
//!
//! ```text
//!  request --Fig 3.6--> discard                       (Report::Discarded)
//!          \---------> Pending --resources free--> Running       (Report::Started)
//!  Running --done------------------------------------------> gone (Report::Done)
//!  Running --exception--> Failing  --safe reached----------> gone (Report::Exception)
//!  Running --watchdog---> Aborting(timeout) --safe reached-> gone (Report::TimedOut)
//!  Running --abort------> Aborting(abort)   --safe reached-> gone (Report::Aborted)
//! ```
//!
//! Every signal from a planner carries the task instance id; a signal for an instance that is
//! not in the buffer, or not in a state that expects it, is ignored and counted. That is the
//! fix for the bug of thesis 5.9.4, where the previous action's `finished` ended the next one.

use mca_robot::skill::{Domain, ExceptionCode, ExecRequest, SignalKind, SkillObject, SkillSignal};

use crate::taskdb::{Resources, TaskDb, TaskId};

/// Number of task buffer slots (Table 3.2 shows four).
pub const BUFFER_SLOTS: usize = 4;

/// Who asked for a task.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Source {
    /// An explicit command from a man-machine interface.
    Mmi,
    /// A proactive execution suggestion, with the PE_Flag of the proactive module.
    Pe { flag: bool },
    /// The idle task of the task planner (3.3.3). Fig. 3.6 knows only MMI and PE; the idle
    /// task is the lowest class here: it never blocks another task and yields its resources.
    Idle,
}

impl Source {
    /// Edge encoding: 1 MMI, 2 PE, 3 idle.
    pub fn id(self) -> u8 {
        match self {
            Source::Mmi => 1,
            Source::Pe { .. } => 2,
            Source::Idle => 3,
        }
    }
}

/// A task the task planner wants run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TaskRequest {
    pub task: TaskId,
    pub source: Source,
    pub params: [f64; 3],
    /// The planner's request number (Table 3.2 "Req #"), echoed in the reports.
    pub req: u32,
}

/// Why Fig. 3.6 discarded a task.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DiscardReason {
    /// A PE task while an MMI task of finite duration runs.
    MmiTaskRunning,
    /// A PE task while another PE task runs and PE_Flag is off.
    PeTaskRunning,
    /// An idle task while any other task runs.
    Busy,
    /// Every buffer slot is taken.
    BufferFull,
    /// The task id is not in the database.
    UnknownTask,
}

impl DiscardReason {
    pub fn id(self) -> u8 {
        match self {
            DiscardReason::MmiTaskRunning => 1,
            DiscardReason::PeTaskRunning => 2,
            DiscardReason::Busy => 3,
            DiscardReason::BufferFull => 4,
            DiscardReason::UnknownTask => 5,
        }
    }
}

/// What the supervisor tells the task planner.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Report {
    Started {
        instance: u32,
        task: TaskId,
        req: u32,
    },
    Discarded {
        task: TaskId,
        req: u32,
        reason: DiscardReason,
    },
    Done {
        instance: u32,
        task: TaskId,
    },
    /// The task raised an exception and has reached its safe state.
    Exception {
        instance: u32,
        task: TaskId,
        code: ExceptionCode,
    },
    /// The watchdog aborted the task and it has reached its safe state.
    TimedOut {
        instance: u32,
        task: TaskId,
    },
    /// The task was aborted and has reached its safe state.
    Aborted {
        instance: u32,
        task: TaskId,
    },
}

impl Report {
    /// The instance a report is about (0 for a discarded request).
    pub fn instance(&self) -> u32 {
        match *self {
            Report::Discarded { .. } => 0,
            Report::Started { instance, .. }
            | Report::Done { instance, .. }
            | Report::Exception { instance, .. }
            | Report::TimedOut { instance, .. }
            | Report::Aborted { instance, .. } => instance,
        }
    }
}

/// Why a task is being aborted.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AbortReason {
    Abort,
    Timeout,
}

/// State of a buffer entry (Fig. 3.7).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EntryState {
    /// Accepted, waiting for aborted tasks to free its resources.
    Pending,
    Running,
    /// Abort or timeout sent; waiting for the safe state.
    Aborting(AbortReason),
    /// Exception raised; waiting for the safe state.
    Failing(ExceptionCode),
}

/// One row of the task buffer (Table 3.2).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BufferEntry {
    pub instance: u32,
    pub task: TaskId,
    pub req: u32,
    pub params: [f64; 3],
    pub resources: Resources,
    pub timeout: Option<f64>,
    pub source: Source,
    pub domain: Domain,
    pub state: EntryState,
    /// Time the task started running, seconds.
    pub started_at: f64,
    /// Seconds it has been running.
    pub exec_time: f64,
}

/// The execution supervisor.
#[derive(Debug)]
pub struct Supervisor {
    db: TaskDb,
    buffer: [Option<BufferEntry>; BUFFER_SLOTS],
    next_instance: u32,
    now: f64,
    requests: Vec<(Domain, ExecRequest)>,
    reports: Vec<Report>,
    /// Signals that did not belong to a live instance (5.9.4) and were ignored.
    pub ignored_signals: u64,
}

impl Supervisor {
    pub fn new(db: TaskDb) -> Supervisor {
        Supervisor {
            db,
            buffer: [None; BUFFER_SLOTS],
            next_instance: 1,
            now: 0.0,
            requests: Vec::new(),
            reports: Vec::new(),
            ignored_signals: 0,
        }
    }

    pub fn db(&self) -> &TaskDb {
        &self.db
    }

    /// The task buffer, slot by slot.
    pub fn buffer(&self) -> &[Option<BufferEntry>; BUFFER_SLOTS] {
        &self.buffer
    }

    fn live(&self) -> impl Iterator<Item = &BufferEntry> {
        self.buffer.iter().flatten()
    }

    /// Entries that still count for decisions: not on their way out.
    fn active(&self) -> impl Iterator<Item = &BufferEntry> {
        self.live()
            .filter(|e| matches!(e.state, EntryState::Pending | EntryState::Running))
    }

    /// The decision of Fig. 3.6 for a new task: start it (aborting what it displaces) or
    /// discard it. The outcome is also queued as a [`Report`].
    pub fn submit(&mut self, req: TaskRequest) -> Result<u32, DiscardReason> {
        let decision = self.decide(&req);
        match decision {
            Err(reason) => {
                self.reports.push(Report::Discarded {
                    task: req.task,
                    req: req.req,
                    reason,
                });
                Err(reason)
            }
            Ok((spec_res, timeout, domain, displaced)) => {
                for instance in displaced {
                    self.abort(instance);
                }
                let Some(slot) = self.buffer.iter().position(Option::is_none) else {
                    self.reports.push(Report::Discarded {
                        task: req.task,
                        req: req.req,
                        reason: DiscardReason::BufferFull,
                    });
                    return Err(DiscardReason::BufferFull);
                };
                let instance = self.next_instance;
                self.next_instance = self.next_instance.wrapping_add(1).max(1);
                self.buffer[slot] = Some(BufferEntry {
                    instance,
                    task: req.task,
                    req: req.req,
                    params: req.params,
                    resources: spec_res,
                    timeout,
                    source: req.source,
                    domain,
                    state: EntryState::Pending,
                    started_at: self.now,
                    exec_time: 0.0,
                });
                self.start_pending();
                Ok(instance)
            }
        }
    }

    #[allow(clippy::type_complexity)]
    fn decide(
        &self,
        req: &TaskRequest,
    ) -> Result<(Resources, Option<f64>, Domain, Vec<u32>), DiscardReason> {
        let spec = self.db.get(req.task).ok_or(DiscardReason::UnknownTask)?;
        let res = spec.resources;
        let domain = spec.exec.domain();
        // A planner runs one skill at a time, so its domain counts as one more resource.
        let sharing = |e: &&BufferEntry| e.resources.shares(res) || e.domain == domain;
        let displaced: Vec<u32> = match req.source {
            // An MMI task always starts; the human knows what he is doing.
            Source::Mmi => self.active().filter(sharing).map(|e| e.instance).collect(),
            Source::Pe { flag } => {
                let finite_mmi = self
                    .active()
                    .any(|e| e.source == Source::Mmi && e.timeout.is_some());
                if finite_mmi {
                    return Err(DiscardReason::MmiTaskRunning);
                }
                let pe_running = self.active().any(|e| matches!(e.source, Source::Pe { .. }));
                if pe_running && !flag {
                    return Err(DiscardReason::PeTaskRunning);
                }
                // With PE_Flag on the new estimate replaces the old PE task (sharing or not:
                // it is a better guess at the same human intention).
                self.active()
                    .filter(|e| matches!(e.source, Source::Pe { .. }) || sharing(e))
                    .map(|e| e.instance)
                    .collect()
            }
            Source::Idle => {
                if self.active().any(|e| e.source != Source::Idle) {
                    return Err(DiscardReason::Busy);
                }
                self.active().filter(sharing).map(|e| e.instance).collect()
            }
        };
        let free = self.buffer.iter().filter(|s| s.is_none()).count();
        if free == 0 {
            return Err(DiscardReason::BufferFull);
        }
        Ok((res, spec.timeout, spec.exec.domain(), displaced))
    }

    /// Starts pending tasks whose resources no task on its way out still holds.
    fn start_pending(&mut self) {
        for i in 0..BUFFER_SLOTS {
            let Some(e) = self.buffer[i] else { continue };
            if e.state != EntryState::Pending {
                continue;
            }
            let blocked = self.live().any(|o| {
                o.instance != e.instance
                    && o.state != EntryState::Pending
                    && (o.resources.shares(e.resources) || o.domain == e.domain)
            });
            if blocked {
                continue;
            }
            let Some(spec) = self.db.get(e.task) else {
                continue;
            };
            let obj = SkillObject {
                instance: e.instance,
                exec: spec.exec,
                params: e.params,
            };
            self.requests.push((e.domain, ExecRequest::Start(obj)));
            self.reports.push(Report::Started {
                instance: e.instance,
                task: e.task,
                req: e.req,
            });
            if let Some(slot) = self.buffer[i].as_mut() {
                slot.state = EntryState::Running;
                slot.started_at = self.now;
            }
        }
    }

    fn slot_of(&self, instance: u32) -> Option<usize> {
        self.buffer
            .iter()
            .position(|s| s.is_some_and(|e| e.instance == instance))
    }

    /// The task planner's abort: the task goes to its safe state, then is reported aborted.
    /// A pending task that never started is dropped at once. Unknown instances are ignored.
    pub fn abort(&mut self, instance: u32) {
        let Some(i) = self.slot_of(instance) else {
            return;
        };
        let Some(e) = self.buffer[i] else { return };
        match e.state {
            EntryState::Pending => {
                self.buffer[i] = None;
                self.reports.push(Report::Aborted {
                    instance,
                    task: e.task,
                });
            }
            EntryState::Running => {
                self.requests
                    .push((e.domain, ExecRequest::Abort { instance }));
                if let Some(slot) = self.buffer[i].as_mut() {
                    slot.state = EntryState::Aborting(AbortReason::Abort);
                }
            }
            EntryState::Aborting(_) | EntryState::Failing(_) => {}
        }
    }

    /// Aborts every task in the buffer (the user's "stop").
    pub fn abort_all(&mut self) {
        let all: Vec<u32> = self.live().map(|e| e.instance).collect();
        for instance in all {
            self.abort(instance);
        }
    }

    /// A signal from the arm or hand planner.
    pub fn on_signal(&mut self, sig: SkillSignal) {
        let Some(i) = self.slot_of(sig.instance) else {
            self.ignored_signals += 1;
            return;
        };
        let Some(e) = self.buffer[i] else { return };
        let terminal = match (e.state, sig.kind) {
            (EntryState::Running, SignalKind::Done) => Some(Report::Done {
                instance: e.instance,
                task: e.task,
            }),
            (EntryState::Running, SignalKind::Exception(code)) => {
                if let Some(slot) = self.buffer[i].as_mut() {
                    slot.state = EntryState::Failing(code);
                }
                None
            }
            // A task that finished before it saw the abort also rests in a stable state.
            (EntryState::Aborting(r), SignalKind::Done | SignalKind::SafeReached) => {
                Some(match r {
                    AbortReason::Abort => Report::Aborted {
                        instance: e.instance,
                        task: e.task,
                    },
                    AbortReason::Timeout => Report::TimedOut {
                        instance: e.instance,
                        task: e.task,
                    },
                })
            }
            (EntryState::Failing(code), SignalKind::SafeReached) => Some(Report::Exception {
                instance: e.instance,
                task: e.task,
                code,
            }),
            (EntryState::Running, SignalKind::SafeReached) => Some(Report::Aborted {
                instance: e.instance,
                task: e.task,
            }),
            _ => {
                self.ignored_signals += 1;
                None
            }
        };
        if let Some(r) = terminal {
            self.buffer[i] = None;
            self.reports.push(r);
            self.start_pending();
        }
    }

    /// Advances the clock: updates execution times, runs the watchdog, starts pending tasks.
    pub fn tick(&mut self, now: f64) {
        self.now = now;
        for i in 0..BUFFER_SLOTS {
            let Some(e) = self.buffer[i].as_mut() else {
                continue;
            };
            if e.state == EntryState::Pending {
                continue;
            }
            e.exec_time = now - e.started_at;
            if e.state == EntryState::Running && e.timeout.is_some_and(|t| e.exec_time > t) {
                e.state = EntryState::Aborting(AbortReason::Timeout);
                let instance = e.instance;
                let domain = e.domain;
                self.requests
                    .push((domain, ExecRequest::Timeout { instance }));
            }
        }
        self.start_pending();
    }

    /// Requests for the arm and hand planners since the last call.
    pub fn drain_requests(&mut self) -> Vec<(Domain, ExecRequest)> {
        std::mem::take(&mut self.requests)
    }

    /// Reports for the task planner since the last call.
    pub fn drain_reports(&mut self) -> Vec<Report> {
        std::mem::take(&mut self.reports)
    }
}

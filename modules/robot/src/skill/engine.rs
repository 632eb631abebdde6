//! The skill state machine: a skill runs a list of [`Step`]s; an abort, a timeout or an
//! exception switches it to its rollback steps and then to its safe state (hold position, keep
//! the grip), which it signals once.
//!
//! ```text
//!   Running --all steps done--> Done (signal done)
//!   Running --exception------> RollingBack (signal exception) --steps done--> Safe (signal safe)
//!   Running --abort/timeout--> RollingBack --steps done--> Safe (signal safe)
//! ```

use nalgebra::{Rotation3, Vector3};

use crate::driver::{ArmCommand, RobotState, Setpoints};
use crate::hand::{GraspType, HandCommand};
use crate::kinematics::{Joints, Pose};
use crate::sim::START_ELBOW;
use crate::skill::object::{ExceptionCode, SignalKind, SkillObject};
use crate::world::{ObjectKind, Place};

/// One step of a skill.
#[derive(Debug, Clone, PartialEq)]
pub enum Step {
    /// Joint move to a posture.
    Joint(Joints),
    /// Cartesian move to a position; `Some` rotation also sets the orientation.
    MoveTo(Vector3<f64>, Option<Rotation3<f64>>),
    /// Cartesian move by an offset from where the step starts.
    MoveBy(Vector3<f64>),
    /// Move to an object's grasp point plus an offset, keeping the orientation.
    ToObject(ObjectKind, Vector3<f64>),
    /// Turn the hand in the tool frame: roll about the approach axis, then pitch.
    Rotate { roll: f64, pitch: f64 },
    /// Close into a grasp; done on contact, exception when the fingers close on nothing.
    Grasp(GraspType, f64),
    /// Close into a hand posture (pointing); finishes when closed, on contact or not.
    Shape(GraspType),
    /// Open the hand fully.
    Open,
    /// Move the head and wait until it is there.
    Head(f64, f64),
    /// Wait a number of seconds.
    Wait(f64),
    /// Wait until a human hand is near the tool, at most the given seconds; then go on, or
    /// raise an exception when the flag says the human is required.
    AwaitHuman(f64, bool),
    /// Zero-force control: follow the wrist force; never finishes.
    Guide,
    /// Pan the head to look for people; never finishes.
    Scan,
    /// Hold still; never finishes (standby).
    Stay,
    /// Exception unless the hand holds this object.
    RequireHeld(ObjectKind),
    /// Exception unless this object stands on the table.
    RequireOnTable(ObjectKind),
}

/// Where the skill is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    Running,
    RollingBack,
    Safe,
    Done,
}

/// The per-step bookkeeping: the resolved target and the progress watch.
#[derive(Debug, Clone, Default)]
struct StepState {
    entered: bool,
    target: Option<Pose>,
    elapsed: f64,
    /// The smallest distance to the target so far (none before the first look).
    best: Option<f64>,
    since_best: f64,
}

/// A running skill instance.
#[derive(Debug, Clone)]
pub struct Skill {
    pub object: SkillObject,
    steps: Vec<Step>,
    rollback: Option<RollbackPlan>,
    index: usize,
    phase: Phase,
    step: StepState,
    /// Where this skill took an object from, for putting it back.
    picked_at: Option<(ObjectKind, Vector3<f64>)>,
    start_rotation: Option<Rotation3<f64>>,
    /// An exception raised before the first step (bad start request).
    pending: Option<ExceptionCode>,
}

/// How a skill undoes its work before it stops: put a held object down at a place.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RollbackPlan {
    /// The object to put down and where its grasp point goes; `None` place = where this skill
    /// picked it up.
    pub object: ObjectKind,
    pub place: Option<Vector3<f64>>,
}

/// A Cartesian target not approached by 1 mm within this time is unreachable.
const NO_PROGRESS_S: f64 = 1.5;

impl Skill {
    pub fn new(object: SkillObject, steps: Vec<Step>, rollback: Option<RollbackPlan>) -> Skill {
        Skill {
            object,
            steps,
            rollback,
            index: 0,
            phase: Phase::Running,
            step: StepState::default(),
            picked_at: None,
            start_rotation: None,
            pending: None,
        }
    }

    /// A skill that fails at once (bad parameters, unknown object).
    pub fn failing(object: SkillObject, code: ExceptionCode) -> Skill {
        let mut s = Skill::new(object, Vec::new(), None);
        s.phase = Phase::RollingBack;
        s.pending = Some(code);
        s
    }

    pub fn phase(&self) -> Phase {
        self.phase
    }

    /// Abort or timeout: roll back, then hold. Ignored once done or safe.
    pub fn abort(&mut self, st: &RobotState) {
        if self.phase == Phase::Running {
            self.enter_rollback(st);
        }
    }

    fn enter_rollback(&mut self, st: &RobotState) {
        self.phase = Phase::RollingBack;
        self.steps = self.rollback_steps(st);
        self.index = 0;
        self.step = StepState::default();
    }

    fn rollback_steps(&self, st: &RobotState) -> Vec<Step> {
        let mut steps = Vec::new();
        let Some(held) = st.held else {
            return steps;
        };
        // A tilted pot is turned upright before it moves (thesis 3.4.1: put the pot back).
        if let Some(r) = self.start_rotation
            && crate::kinematics::rotation_angle(&(r * st.tool.rotation.inverse())) > 0.05
        {
            steps.push(Step::MoveTo(st.tool.position, Some(r)));
        }
        let place = match (self.rollback, self.picked_at) {
            (Some(plan), _) if plan.object == held && plan.place.is_some() => plan.place,
            (_, Some((kind, at))) if kind == held => Some(at),
            _ => None,
        };
        if let Some(p) = place {
            let above = p + Vector3::new(0.0, 0.0, 0.10);
            steps.push(Step::MoveTo(above, None));
            steps.push(Step::MoveTo(p, None));
            steps.push(Step::Open);
            steps.push(Step::MoveBy(Vector3::new(0.0, 0.0, 0.10)));
        }
        steps
    }

    /// Runs one cycle: reads the robot state, updates `out`, and returns a signal when one is
    /// due. `dt` is the time since the last call.
    pub fn step(&mut self, st: &RobotState, dt: f64, out: &mut Setpoints) -> Option<SignalKind> {
        if self.start_rotation.is_none() {
            self.start_rotation = Some(st.tool.rotation);
        }
        if let Some(code) = self.pending.take() {
            out.arm = ArmCommand::Hold;
            return Some(SignalKind::Exception(code));
        }
        match self.phase {
            Phase::Done | Phase::Safe => None,
            Phase::Running | Phase::RollingBack => {
                if self.index >= self.steps.len() {
                    out.arm = ArmCommand::Hold;
                    return Some(if self.phase == Phase::Running {
                        self.phase = Phase::Done;
                        SignalKind::Done
                    } else {
                        self.phase = Phase::Safe;
                        SignalKind::SafeReached
                    });
                }
                match self.run_step(st, dt, out) {
                    Progress::Busy => None,
                    Progress::Finished => {
                        self.index += 1;
                        self.step = StepState::default();
                        None
                    }
                    Progress::Failed(code) => {
                        if self.phase == Phase::Running {
                            self.enter_rollback(st);
                        } else {
                            // A rollback that fails stops where it is: holding is safe.
                            self.steps.clear();
                        }
                        out.arm = ArmCommand::Hold;
                        Some(SignalKind::Exception(code))
                    }
                }
            }
        }
    }

    fn run_step(&mut self, st: &RobotState, dt: f64, out: &mut Setpoints) -> Progress {
        let entering = !self.step.entered;
        self.step.entered = true;
        self.step.elapsed += dt;
        let Some(step) = self.steps.get(self.index).cloned() else {
            return Progress::Finished;
        };
        match step {
            Step::Joint(q) => {
                out.arm = ArmCommand::Joint(q);
                if (q - st.q).amax() < 0.002 {
                    Progress::Finished
                } else {
                    self.watch_progress((q - st.q).amax(), dt, 0.001)
                }
            }
            Step::MoveTo(p, r) => {
                if entering {
                    self.step.target = Some(Pose {
                        position: p,
                        rotation: r.unwrap_or(st.tool.rotation),
                    });
                }
                self.cartesian(st, dt, out)
            }
            Step::MoveBy(d) => {
                if entering {
                    self.step.target = Some(Pose {
                        position: st.tool.position + d,
                        rotation: st.tool.rotation,
                    });
                }
                self.cartesian(st, dt, out)
            }
            Step::ToObject(kind, offset) => {
                if entering {
                    let Some(o) = st.object(kind) else {
                        return Progress::Failed(ExceptionCode::NoObject);
                    };
                    self.step.target = Some(Pose {
                        position: o.grasp_point + offset,
                        rotation: st.tool.rotation,
                    });
                }
                self.cartesian(st, dt, out)
            }
            Step::Rotate { roll, pitch } => {
                if entering {
                    self.step.target = Some(Pose {
                        position: st.tool.position,
                        rotation: crate::kinematics::tool_rotation(&st.tool, roll, pitch),
                    });
                }
                self.cartesian(st, dt, out)
            }
            Step::Grasp(g, force) => {
                out.hand = HandCommand {
                    grasp: Some(g),
                    force,
                };
                if st.hand.grasp == Some(g) && st.hand.contact && st.held.is_some() {
                    if let (Some(kind), None) = (st.held, self.picked_at) {
                        let at = st.object(kind).map(|o| o.grasp_point);
                        self.picked_at = at.map(|a| (kind, a));
                    }
                    Progress::Finished
                } else if st.hand.grasp == Some(g) && st.hand.closure >= 1.0 && !st.hand.contact {
                    Progress::Failed(ExceptionCode::GraspMissed)
                } else {
                    Progress::Busy
                }
            }
            Step::Shape(g) => {
                out.hand = HandCommand {
                    grasp: Some(g),
                    force: 0.0,
                };
                if st.hand.grasp == Some(g) && (st.hand.closure >= 1.0 || st.hand.contact) {
                    Progress::Finished
                } else {
                    Progress::Busy
                }
            }
            Step::Open => {
                out.hand = HandCommand::default();
                if st.hand.closure <= 0.0 {
                    Progress::Finished
                } else {
                    Progress::Busy
                }
            }
            Step::Head(pan, tilt) => {
                out.head = [pan, tilt];
                let d = (st.head[0] - pan).abs().max((st.head[1] - tilt).abs());
                if d < 0.01 || self.step.elapsed > 3.0 {
                    Progress::Finished
                } else {
                    Progress::Busy
                }
            }
            Step::Wait(s) => {
                out.arm = ArmCommand::Hold;
                if self.step.elapsed >= s {
                    Progress::Finished
                } else {
                    Progress::Busy
                }
            }
            Step::AwaitHuman(s, required) => {
                out.arm = ArmCommand::Hold;
                let near = st
                    .human_hand
                    .is_some_and(|h| (h - st.tool.position).norm() < 0.15);
                if near {
                    Progress::Finished
                } else if self.step.elapsed >= s {
                    if required {
                        Progress::Failed(ExceptionCode::Precondition)
                    } else {
                        Progress::Finished
                    }
                } else {
                    Progress::Busy
                }
            }
            Step::Guide => {
                // Compliance 1 cm per newton: a push on the wrist moves the tool.
                let f = st.tool.rotation * Vector3::new(st.wrench[0], st.wrench[1], st.wrench[2]);
                let mut pose = st.tool;
                pose.position += f * 0.01;
                out.arm = ArmCommand::Cartesian {
                    pose,
                    elbow: START_ELBOW,
                };
                Progress::Busy
            }
            Step::Scan => {
                out.head = [0.8 * (0.5 * self.step.elapsed).sin(), -0.3];
                Progress::Busy
            }
            Step::Stay => {
                out.arm = ArmCommand::Hold;
                Progress::Busy
            }
            Step::RequireHeld(kind) => {
                if st.held == Some(kind) {
                    Progress::Finished
                } else {
                    Progress::Failed(ExceptionCode::Precondition)
                }
            }
            Step::RequireOnTable(kind) => match st.object(kind) {
                Some(o) if o.place == Place::OnTable => Progress::Finished,
                _ => Progress::Failed(ExceptionCode::NoObject),
            },
        }
    }

    fn cartesian(&mut self, st: &RobotState, dt: f64, out: &mut Setpoints) -> Progress {
        let Some(target) = self.step.target else {
            return Progress::Finished;
        };
        out.arm = ArmCommand::Cartesian {
            pose: target,
            elbow: START_ELBOW,
        };
        let (dp, dr) = st.tool.distance(&target);
        if dp < 0.002 && dr < 0.01 {
            return Progress::Finished;
        }
        // Rotation error counts as 10 cm per radian in the progress watch.
        self.watch_progress(dp + 0.1 * dr, dt, 0.001)
    }

    fn watch_progress(&mut self, distance: f64, dt: f64, min_gain: f64) -> Progress {
        let best = *self.step.best.get_or_insert(distance);
        if distance < best - min_gain {
            self.step.best = Some(distance);
            self.step.since_best = 0.0;
        } else {
            self.step.since_best += dt;
        }
        if self.step.since_best > NO_PROGRESS_S {
            Progress::Failed(ExceptionCode::Unreachable)
        } else {
            Progress::Busy
        }
    }
}

enum Progress {
    Busy,
    Finished,
    Failed(ExceptionCode),
}

//! The driver interface: what the layers above send to a robot and what they read back.
//! [`crate::SimRobot`] implements it; a real arm/hand/head driver implements the same trait and
//! the skills, the supervisor and the planner above do not change.

use nalgebra::Vector3;

use crate::hand::{HandCommand, HandState};
use crate::kinematics::{DOF, Joints, Pose};
use crate::world::{ObjectKind, Place};

/// What the arm is told to do.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ArmCommand {
    /// Stay where it is (the safe state).
    Hold,
    /// Move each joint towards these positions at the joint speed limit.
    Joint(Joints),
    /// Move the tool centre point to this pose; `elbow` is the wanted upper-arm roll (rad)
    /// that resolves the seventh degree of freedom.
    Cartesian { pose: Pose, elbow: f64 },
}

/// One set of setpoints for the whole robot.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Setpoints {
    pub arm: ArmCommand,
    pub hand: HandCommand,
    /// Pan and tilt of the head, rad.
    pub head: [f64; 2],
}

impl Default for Setpoints {
    fn default() -> Setpoints {
        Setpoints {
            arm: ArmCommand::Hold,
            hand: HandCommand::default(),
            head: [0.0, 0.0],
        }
    }
}

/// An object as perception reports it (the simulation knows it exactly; a real system gets it
/// from the object tracker).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ObjectView {
    pub kind: ObjectKind,
    pub grasp_point: Vector3<f64>,
    pub place: Place,
}

/// Everything the robot reports in one cycle.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotState {
    pub q: Joints,
    pub dq: Joints,
    /// Joints at a limit, bit i for joint i.
    pub at_limit: u32,
    pub tool: Pose,
    pub hand: HandState,
    /// Wrist force-torque reading: force (N) then torque (Nm), sensor frame = tool frame.
    pub wrench: [f64; 6],
    pub head: [f64; 2],
    pub held: Option<ObjectKind>,
    pub objects: Vec<ObjectView>,
    /// A human hand offered for a hand-over, from the person tracker.
    pub human_hand: Option<Vector3<f64>>,
    /// The last Cartesian or joint target is reached (position within 2 mm, rotation 0.01 rad,
    /// or every joint within 0.002 rad).
    pub target_reached: bool,
    /// The robot is holding position because its commands went stale.
    pub safe_hold: bool,
}

impl RobotState {
    /// The object of a kind, when perception sees it.
    pub fn object(&self, kind: ObjectKind) -> Option<&ObjectView> {
        self.objects.iter().find(|o| o.kind == kind)
    }
}

impl Default for RobotState {
    fn default() -> RobotState {
        RobotState {
            q: Joints::zeros(),
            dq: Joints::zeros(),
            at_limit: 0,
            tool: Pose::from_rpy(0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
            hand: HandState::default(),
            wrench: [0.0; 6],
            head: [0.0; 2],
            held: None,
            objects: Vec::new(),
            human_hand: None,
            target_reached: false,
            safe_hold: false,
        }
    }
}

/// A robot the skills can drive: simulated or real.
pub trait RobotDriver: Send {
    /// Takes new setpoints; they stay in force until replaced.
    fn command(&mut self, setpoints: &Setpoints);
    /// Tells the driver that no fresh setpoints arrived (stale command edges): it must go to
    /// its safe state and hold position until commanded again.
    fn command_lost(&mut self);
    /// Advances the hardware by `dt` seconds (a real driver waits for its bus cycle).
    fn step(&mut self, dt: f64);
    /// The latest measurements.
    fn state(&self) -> &RobotState;
}

/// Length of a joint vector, for edge layouts.
pub const ARM_DOF: usize = DOF;

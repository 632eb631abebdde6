//! The simulated robot behind a driver interface, and its skills.
//!
//! * [`RobotDriver`] is the interface the layers above use: [`Setpoints`] in (an
//!   [`ArmCommand`], a [`HandCommand`], head pan/tilt), [`RobotState`] out (joints, tool pose,
//!   hand, force-torque, held object, perceived objects).
//! * [`SimRobot`] implements it: a 7-DOF arm ([`Arm`], Cartesian control with the redundant
//!   elbow in the null space), a hand with the grasp types of the tactile symbols
//!   ([`GraspType`]), a pan-tilt head, and a [`World`] of cups, plates, pots and bottles.
//! * [`skill`] is the task execution layer: an [`skill::Executor`] (arm planner or hand
//!   planner) takes [`skill::ExecRequest`]s carrying plain-data [`skill::SkillObject`]s, runs the
//!   skill state machine and raises [`skill::SkillSignal`]s tagged with the task instance.
//! * [`edges`] and [`skill::wire`] are the edge layouts between the robot, the planners and
//!   the execution supervisor; [`ring`] carries event streams (requests, signals) losslessly
//!   over latest-value edges.
//! * [`direct`] is the robot side of the tactile direct mode: finger offsets move the TCP and
//!   head from their touch-down pose while no skill holds the arm (`robot.skills`, `direct`).
//! * `modules` wraps the simulation as `robot.sim` and the two planners as `robot.skills`.
//!
//! ```
//! use mca_robot::{RobotDriver, SimRobot, skill::*};
//!
//! let mut robot = SimRobot::kitchen();
//! let mut arm = Executor::new(Domain::Arm);
//! let start = SkillObject { instance: 1, exec: ExecObject::MoveRel, params: [0.0, 0.0, 0.05] };
//! arm.request(&ExecRequest::Start(start), robot.state()).unwrap();
//! let mut setpoints = mca_robot::Setpoints::default();
//! let mut signal = None;
//! for _ in 0..5000 {
//!     if let Some(s) = arm.step(robot.state(), 0.001, &mut setpoints) { signal = Some(s); break; }
//!     robot.command(&setpoints);
//!     robot.step(0.001);
//! }
//! assert_eq!(signal, Some(SkillSignal { instance: 1, kind: SignalKind::Done }));
//! ```

pub mod direct;
pub mod driver;
pub mod edges;
pub mod hand;
pub mod kinematics;
pub mod modules;
pub mod ring;
pub mod sim;
pub mod skill;
pub mod world;

pub use driver::{ArmCommand, ObjectView, RobotDriver, RobotState, Setpoints};
pub use hand::{GraspType, Hand, HandCommand, HandState};
pub use kinematics::{Arm, DOF, Joints, Pose};
pub use modules::register;
pub use sim::SimRobot;
pub use world::{ObjectKind, Place, World};

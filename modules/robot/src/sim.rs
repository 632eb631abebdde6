//! [`SimRobot`]: the simulated 7-DOF arm, hand, pan-tilt head and counter, stepped at 1 kHz.

use nalgebra::Vector3;

use crate::driver::{ArmCommand, ObjectView, RobotDriver, RobotState, Setpoints};
use crate::hand::Hand;
use crate::kinematics::{Arm, DOF, Joints, Pose, scale_to_limit};
use crate::world::{ObjectKind, World};

/// The tool pose the arm starts in and returns to ("initial robot arm position" of thesis
/// 4.5.2): hand in front of the body, approach axis forward, fingers closing horizontally.
pub fn start_pose() -> Pose {
    Pose::from_rpy(0.30, -0.25, -0.15, 0.0, 0.0, 0.0)
}

/// Upper-arm roll used for the start posture and as the default elbow setpoint.
pub const START_ELBOW: f64 = -0.3;

/// The joint posture of [`start_pose`], solved once by inverse kinematics from a bent seed.
pub fn start_posture(arm: &Arm) -> Joints {
    let seed = Joints::from_column_slice(&[-0.3, 0.9, START_ELBOW, -1.6, 0.0, 0.7, 0.0]);
    arm.solve(&seed, &start_pose(), START_ELBOW).0
}

/// Pan and tilt limits (rad) and speed (rad/s) of the head.
const PAN_LIMIT: f64 = 1.6;
const TILT_MIN: f64 = -0.9;
const TILT_MAX: f64 = 0.6;
const HEAD_SPEED: f64 = 2.0;

const GRAVITY: f64 = 9.81;

/// The simulated robot. Implements [`RobotDriver`].
#[derive(Debug, Clone)]
pub struct SimRobot {
    pub arm: Arm,
    pub hand: Hand,
    pub world: World,
    q: Joints,
    setpoints: Setpoints,
    state: RobotState,
    /// Seconds simulated so far.
    pub time: f64,
}

impl SimRobot {
    /// The arm in its start posture, the hand open, the head straight, and `world` in front.
    pub fn new(world: World) -> SimRobot {
        let arm = Arm::default();
        let q = start_posture(&arm);
        let mut sim = SimRobot {
            arm,
            hand: Hand::default(),
            world,
            q,
            setpoints: Setpoints::default(),
            state: RobotState::default(),
            time: 0.0,
        };
        sim.refresh(Joints::zeros(), 0, true);
        sim
    }

    /// The default scene of the missions: bottle about 50 cm from the start pose, a cup, a
    /// plate and a pot further aside.
    pub fn kitchen() -> SimRobot {
        let mut w = World::empty();
        w.place(ObjectKind::Bottle, 0.72, 0.02);
        w.place(ObjectKind::Cup, 0.60, -0.45);
        w.place(ObjectKind::Plate, 0.45, 0.35);
        w.place(ObjectKind::Pot, 0.58, 0.18);
        SimRobot::new(w)
    }

    fn arm_rate(&mut self, dt: f64) -> (Joints, bool) {
        let command = if self.state.safe_hold {
            ArmCommand::Hold
        } else {
            self.setpoints.arm
        };
        match command {
            ArmCommand::Hold => (Joints::zeros(), true),
            ArmCommand::Joint(target) => {
                let err = target - self.q;
                let reached = err.amax() < 0.002;
                let mut dq = err * 5.0;
                // Never overshoot in one step.
                for i in 0..DOF {
                    let step = err[i] / dt.max(1e-9);
                    if dq[i].abs() > step.abs() {
                        dq[i] = step;
                    }
                }
                (scale_to_limit(dq, &self.arm.dq_max), reached)
            }
            ArmCommand::Cartesian { pose, elbow } => {
                let (dp, dr) = self.state.tool.distance(&pose);
                let reached = dp < 0.002 && dr < 0.01;
                (self.arm.cartesian_rate(&self.q, &pose, elbow), reached)
            }
        }
    }

    fn refresh(&mut self, dq: Joints, at_limit: u32, reached: bool) {
        let tool = self.arm.forward(&self.q);
        let s = &mut self.state;
        s.q = self.q;
        s.dq = dq;
        s.at_limit = at_limit;
        s.tool = tool;
        s.hand = self.hand.state;
        s.target_reached = reached;
        s.held = self.world.held().map(|o| o.kind);
        s.objects.clear();
        s.objects
            .extend(self.world.objects.iter().map(|o| ObjectView {
                kind: o.kind,
                grasp_point: o.grasp_point,
                place: o.place,
            }));
        s.human_hand = self.world.human_hand;
        s.wrench = [0.0; 6];
        if let Some(o) = self.world.held() {
            // Gravity of the held object, seen in the tool (sensor) frame.
            let inv = tool.rotation.inverse();
            let f = inv * Vector3::new(0.0, 0.0, -o.kind.mass() * GRAVITY);
            let r = inv * (o.grasp_point - tool.position);
            let t = r.cross(&f);
            s.wrench = [f.x, f.y, f.z, t.x, t.y, t.z];
        }
    }

    fn step_head(&mut self, dt: f64) {
        let target = if self.state.safe_hold {
            self.state.head
        } else {
            [
                self.setpoints.head[0].clamp(-PAN_LIMIT, PAN_LIMIT),
                self.setpoints.head[1].clamp(TILT_MIN, TILT_MAX),
            ]
        };
        for (h, t) in self.state.head.iter_mut().zip(target) {
            let d = (t - *h).clamp(-HEAD_SPEED * dt, HEAD_SPEED * dt);
            *h += d;
        }
    }
}

impl RobotDriver for SimRobot {
    fn command(&mut self, setpoints: &Setpoints) {
        self.setpoints = *setpoints;
        self.state.safe_hold = false;
    }

    fn command_lost(&mut self) {
        // Hold position and keep the fingers as they are: opening would drop a held object.
        self.state.safe_hold = true;
    }

    fn step(&mut self, dt: f64) {
        let (dq, reached) = self.arm_rate(dt);
        self.q += dq * dt;
        let at_limit = self.arm.clamp(&mut self.q);
        let tool = self.arm.forward(&self.q);
        let hand_cmd = if self.state.safe_hold {
            crate::hand::HandCommand {
                grasp: self.hand.state.grasp,
                force: self.hand.state.force,
            }
        } else {
            self.setpoints.hand
        };
        let stop_at = self.world.contact_closure(&tool, hand_cmd.grasp);
        if !(self.state.safe_hold && hand_cmd.grasp.is_none()) {
            self.hand.step(dt, &hand_cmd, stop_at);
        }
        self.world.step(&tool, &self.hand.state);
        self.step_head(dt);
        self.time += dt;
        self.refresh(dq, at_limit, reached);
    }

    fn state(&self) -> &RobotState {
        &self.state
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::hand::{GraspType, HandCommand};
    use crate::world::Place;

    #[test]
    fn the_start_posture_reaches_the_start_pose() {
        let arm = Arm::default();
        let q = start_posture(&arm);
        let (dp, dr) = arm.forward(&q).distance(&start_pose());
        assert!(dp < 1e-3 && dr < 1e-2, "{dp} {dr}");
    }

    #[test]
    fn cartesian_setpoint_moves_the_tool_to_the_bottle() {
        let mut sim = SimRobot::kitchen();
        let Some(bottle) = sim
            .state()
            .object(ObjectKind::Bottle)
            .map(|o| o.grasp_point)
        else {
            panic!("the kitchen has a bottle");
        };
        let mut pose = start_pose();
        pose.position = bottle;
        sim.command(&Setpoints {
            arm: ArmCommand::Cartesian {
                pose,
                elbow: START_ELBOW,
            },
            ..Setpoints::default()
        });
        for _ in 0..6000 {
            sim.step(0.001);
        }
        let (dp, dr) = sim.state().tool.distance(&pose);
        assert!(dp < 0.002 && dr < 0.01, "{dp} {dr}");
        sim.command(&Setpoints {
            arm: ArmCommand::Hold,
            hand: HandCommand {
                grasp: Some(GraspType::Prismatic5),
                force: 10.0,
            },
            head: [0.0, 0.0],
        });
        for _ in 0..1500 {
            sim.step(0.001);
        }
        assert_eq!(sim.state().held, Some(ObjectKind::Bottle));
        assert!(sim.state().wrench[2].abs() > 1.0 || sim.state().wrench[0].abs() > 1.0);
    }

    #[test]
    fn stale_commands_hold_position_and_keep_the_object() {
        let mut sim = SimRobot::kitchen();
        let q0 = sim.state().q;
        sim.command(&Setpoints {
            arm: ArmCommand::Joint(q0 + Joints::repeat(0.3)),
            ..Setpoints::default()
        });
        for _ in 0..100 {
            sim.step(0.001);
        }
        sim.command_lost();
        let q1 = sim.state().q;
        for _ in 0..500 {
            sim.step(0.001);
        }
        assert_eq!(sim.state().q, q1);
        assert!(sim.state().safe_hold);
        assert!(sim.world.objects.iter().all(|o| o.place == Place::OnTable));
    }
}

//! The skill library: the step list and rollback of every [`ExecObject`], built from the
//! request parameters and the robot state at start.

use std::f64::consts::FRAC_PI_2;
use std::sync::OnceLock;

use nalgebra::{Rotation3, Vector3};

use crate::driver::RobotState;
use crate::hand::GraspType;
use crate::kinematics::{Arm, Joints};
use crate::sim::start_posture;
use crate::skill::engine::{RollbackPlan, Skill, Step};
use crate::skill::object::{ExceptionCode, ExecObject, SkillObject};
use crate::world::{ObjectKind, TABLE_Z};

/// Where objects are handed to and taken from the user.
pub const HANDOVER: [f64; 3] = [0.55, 0.0, -0.05];
/// Where the hand is presented as an offer of help.
const PRESENT: [f64; 3] = [0.55, -0.10, 0.0];
/// Where the hand is offered for a handshake.
const SHAKE: [f64; 3] = [0.55, -0.15, -0.10];
/// Where water is poured from the pot.
const POUR: [f64; 3] = [0.55, 0.10, -0.10];
/// Where the pot goes when pouring is rolled back (its place on the counter).
const POT_HOME: [f64; 3] = [0.58, 0.18, TABLE_Z + 0.15];
/// Default grip force when a request gives none, newtons.
const DEFAULT_FORCE: f64 = 10.0;
/// Longest direct-control move a request may ask for, metres.
const MAX_MOVE: f64 = 1.0;

fn v(p: [f64; 3]) -> Vector3<f64> {
    Vector3::new(p[0], p[1], p[2])
}

/// The start posture, solved once.
pub fn start_joints() -> Joints {
    static Q: OnceLock<Joints> = OnceLock::new();
    *Q.get_or_init(|| start_posture(&Arm::default()))
}

fn force(p: f64) -> f64 {
    if p.is_finite() && p > 0.0 {
        p
    } else {
        DEFAULT_FORCE
    }
}

/// The grasp a fetch uses for an object (sideways: the fetch approaches horizontally).
fn fetch_grasp(kind: ObjectKind) -> GraspType {
    match kind {
        ObjectKind::Cup | ObjectKind::Bottle => GraspType::Prismatic5,
        ObjectKind::Pot => GraspType::Hook,
        ObjectKind::Plate => GraspType::Tablet,
    }
}

/// Builds the skill for a start request. Bad parameters give a skill that raises
/// [`ExceptionCode::BadParameter`] at once and holds.
pub fn build(obj: SkillObject, st: &RobotState) -> Skill {
    let [p1, p2, p3] = obj.params;
    if obj.params.iter().any(|p| !p.is_finite()) {
        return Skill::failing(obj, ExceptionCode::BadParameter);
    }
    let grasp = |g| Skill::new(obj, vec![Step::Grasp(g, force(p1))], None);
    let horizontal = Rotation3::identity();
    match obj.exec {
        ExecObject::Idle => Skill::new(obj, vec![Step::Head(0.0, -0.3), Step::Scan], None),
        ExecObject::MoveStartPos => Skill::new(obj, vec![Step::Joint(start_joints())], None),
        ExecObject::GuideUpperArm => Skill::new(obj, vec![Step::Guide], None),
        ExecObject::MoveRel => {
            let d = Vector3::new(p1, p2, p3);
            if d.norm() > MAX_MOVE {
                return Skill::failing(obj, ExceptionCode::BadParameter);
            }
            Skill::new(obj, vec![Step::MoveBy(d)], None)
        }
        ExecObject::MoveTo => Skill::new(
            obj,
            vec![Step::MoveTo(Vector3::new(p1, p2, p3), None)],
            None,
        ),
        ExecObject::RotateHand => {
            if p1.abs() > 180.0 || !(p2 == 0.0 || p2 == 1.0) {
                return Skill::failing(obj, ExceptionCode::BadParameter);
            }
            let a = p1.to_radians();
            let (roll, pitch) = if p2 == 1.0 { (a, 0.0) } else { (0.0, a) };
            Skill::new(obj, vec![Step::Rotate { roll, pitch }], None)
        }
        ExecObject::Fetch => {
            let Some(kind) = ObjectKind::from_f64(p1) else {
                return Skill::failing(obj, ExceptionCode::BadParameter);
            };
            let Some(o) = st.object(kind) else {
                return Skill::failing(obj, ExceptionCode::NoObject);
            };
            let pre = Vector3::new(-0.12, 0.0, 0.0);
            let steps = vec![
                Step::RequireOnTable(kind),
                Step::Open,
                Step::MoveTo(
                    o.grasp_point + pre + Vector3::new(0.0, 0.0, 0.05),
                    Some(horizontal),
                ),
                Step::ToObject(kind, pre),
                Step::ToObject(kind, Vector3::zeros()),
                Step::Grasp(fetch_grasp(kind), force(p2)),
                Step::MoveBy(Vector3::new(0.0, 0.0, 0.10)),
                Step::MoveTo(v(HANDOVER), None),
            ];
            Skill::new(obj, steps, None)
        }
        ExecObject::HandOver => {
            let Some(kind) = st.held else {
                return Skill::failing(obj, ExceptionCode::Precondition);
            };
            let steps = vec![
                Step::RequireHeld(kind),
                Step::MoveTo(v(HANDOVER), None),
                Step::AwaitHuman(10.0, true),
                Step::Open,
                Step::MoveBy(Vector3::new(-0.10, 0.0, 0.0)),
            ];
            Skill::new(obj, steps, None)
        }
        ExecObject::Standby => Skill::new(
            obj,
            vec![
                Step::Head(0.0, -0.6),
                Step::Joint(start_joints()),
                Step::Stay,
            ],
            None,
        ),
        ExecObject::ServeWater => {
            let steps = vec![
                Step::RequireHeld(ObjectKind::Pot),
                Step::MoveTo(v(POUR), None),
                Step::Rotate {
                    roll: 1.2,
                    pitch: 0.0,
                },
                Step::Wait(2.0),
                Step::Rotate {
                    roll: -1.2,
                    pitch: 0.0,
                },
            ];
            let plan = RollbackPlan {
                object: ObjectKind::Pot,
                place: Some(v(POT_HOME)),
            };
            Skill::new(obj, steps, Some(plan))
        }
        ExecObject::PlacePot => {
            let on_plate = Vector3::new(0.0, 0.0, 0.16);
            let steps = vec![
                Step::RequireHeld(ObjectKind::Pot),
                Step::RequireOnTable(ObjectKind::Plate),
                Step::ToObject(ObjectKind::Plate, on_plate + Vector3::new(0.0, 0.0, 0.10)),
                Step::ToObject(ObjectKind::Plate, on_plate),
                Step::Open,
                Step::MoveBy(Vector3::new(0.0, 0.0, 0.10)),
            ];
            Skill::new(obj, steps, None)
        }
        // Both open the hand first: with something in it they would drop it (a proactive
        // suggestion can come while the robot holds a cup). Refused up front instead.
        ExecObject::TakeObject | ExecObject::ShakeHands if st.held.is_some() => {
            Skill::failing(obj, ExceptionCode::Precondition)
        }
        ExecObject::TakeObject => {
            let r = if p1 == 0.0 {
                Rotation3::from_euler_angles(FRAC_PI_2, 0.0, 0.0)
            } else {
                horizontal
            };
            let steps = vec![
                Step::Open,
                Step::MoveTo(v(HANDOVER), Some(r)),
                Step::AwaitHuman(5.0, false),
            ];
            Skill::new(obj, steps, None)
        }
        ExecObject::ShakeHands => {
            let steps = vec![
                Step::Open,
                Step::MoveTo(v(SHAKE), Some(horizontal)),
                Step::AwaitHuman(5.0, false),
                Step::Wait(1.0),
                Step::Joint(start_joints()),
            ];
            Skill::new(obj, steps, None)
        }
        ExecObject::Nod => Skill::new(
            obj,
            vec![
                Step::Head(0.0, 0.25),
                Step::Head(0.0, -0.25),
                Step::Head(0.0, 0.0),
            ],
            None,
        ),
        ExecObject::OfferHelp => Skill::new(
            obj,
            vec![
                Step::MoveTo(v(PRESENT), None),
                Step::Wait(2.0),
                Step::Joint(start_joints()),
            ],
            None,
        ),
        ExecObject::GraspPrism2 => grasp(GraspType::Prismatic2),
        ExecObject::GraspPrism5 => grasp(GraspType::Prismatic5),
        ExecObject::GraspRotUpPrism4 => grasp(GraspType::RotUpPrismatic4),
        ExecObject::GraspRotDownPrism => grasp(GraspType::RotDownPrismatic),
        ExecObject::GraspHook => grasp(GraspType::Hook),
        ExecObject::GraspTablet => grasp(GraspType::Tablet),
        ExecObject::GraspRim => grasp(GraspType::RimTwoInThumbOut),
        ExecObject::Point => Skill::new(obj, vec![Step::Shape(GraspType::Point)], None),
        ExecObject::Release => Skill::new(obj, vec![Step::Open], None),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::skill::object::SignalKind;

    fn first_signal(exec: ExecObject, st: &RobotState) -> Option<SignalKind> {
        let obj = SkillObject {
            instance: 1,
            exec,
            params: [0.0; 3],
        };
        let mut skill = build(obj, st);
        let mut out = crate::driver::Setpoints::default();
        (0..10).find_map(|_| skill.step(st, 0.001, &mut out))
    }

    #[test]
    fn hand_opening_skills_refuse_to_start_while_the_hand_holds_something() {
        let mut st = RobotState {
            held: Some(ObjectKind::Cup),
            ..RobotState::default()
        };
        for exec in [ExecObject::TakeObject, ExecObject::ShakeHands] {
            assert_eq!(
                first_signal(exec, &st),
                Some(SignalKind::Exception(ExceptionCode::Precondition)),
                "{exec:?} with a cup in the hand"
            );
        }
        // Empty-handed they start and run (no exception in the first cycles).
        st.held = None;
        for exec in [ExecObject::TakeObject, ExecObject::ShakeHands] {
            assert_eq!(first_signal(exec, &st), None, "{exec:?} empty-handed");
        }
    }

    /// A relative move keeps the hand's orientation as its target. From this posture (found by
    /// the kinematics proptest) the rotation error to the hand's own orientation came out NaN,
    /// so the move never counted as progressing and failed as unreachable after 1.5 s: the
    /// cup fetch of the default demonstration failed that way now and then.
    #[test]
    fn a_move_that_keeps_the_orientation_finishes_from_any_posture() {
        let arm = crate::kinematics::Arm::default();
        let q = crate::kinematics::Joints::from_column_slice(&[
            0.0,
            1.974563036125082,
            -1.8416023234885663,
            0.8453466634178741,
            1.4515927112036047,
            -0.1404203443741339,
            1.455961696483349,
        ]);
        let mut st = RobotState {
            tool: arm.forward(&q),
            ..RobotState::default()
        };
        let obj = SkillObject {
            instance: 1,
            exec: ExecObject::MoveRel,
            params: [0.0, 0.0, 0.05],
        };
        let mut skill = build(obj, &st);
        let mut out = crate::driver::Setpoints::default();
        let dt = 0.001;
        // A stand-in for the arm: the tool goes straight to the commanded position at 0.1 m/s
        // and keeps its rotation bit for bit.
        let signal = (0..3000).find_map(|_| {
            let signal = skill.step(&st, dt, &mut out);
            if let crate::driver::ArmCommand::Cartesian { pose, .. } = out.arm {
                let d = pose.position - st.tool.position;
                let step = d.norm().min(0.1 * dt);
                if step > 0.0 {
                    st.tool.position += d * (step / d.norm());
                }
            }
            signal
        });
        assert_eq!(signal, Some(SignalKind::Done));
    }
}

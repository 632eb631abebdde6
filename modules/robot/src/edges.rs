//! The robot's edge layouts, shared by `robot.sim` (which produces the state and consumes the
//! setpoints) and `robot.skills` (the other way round). A real driver module uses the same
//! layouts, so the skills above it do not change.
//!
//! Setpoints: `mode` (0 hold, 1 joint, 2 Cartesian), `q0..q6` (rad), `x y z` (m) and
//! `roll pitch yaw` (rad) of the tool, `elbow` (upper-arm roll, rad), `grasp` (0 open,
//! 1..8 = [`GraspType::id`]), `force` (N), `pan tilt` (rad).
//!
//! State: `q0..q6`, `dq0..dq6`, `at_limit` (bit mask), `x y z roll pitch yaw`, `grasp`,
//! `closure`, `contact`, `fx fy fz tx ty tz`, `pan tilt`, `held` (0 none, 1 cup, 2 plate, 3 pot,
//! 4 bottle), `reached`, `safe_hold`, then per object k = 1..4 (cup, plate, pot, bottle)
//! `objK_x objK_y objK_z objK_place` (place 0 table, 1 hand, 2 human, 3 floor, -1 not seen).

use mca_core::EdgeSpec;
use nalgebra::Vector3;

use crate::driver::{ArmCommand, ObjectView, RobotState, Setpoints};
use crate::hand::{GraspType, HandCommand};
use crate::kinematics::{DOF, Joints, Pose};
use crate::world::{ObjectKind, Place};

/// Width of the setpoint edge.
pub const SETPOINTS: usize = 1 + DOF + 7 + 4;
/// Width of the state edge.
pub const STATE: usize = 2 * DOF + 1 + 6 + 3 + 6 + 2 + 3 + 16;

pub fn setpoints_spec() -> EdgeSpec {
    let mut names = vec!["mode".to_string()];
    names.extend((0..DOF).map(|i| format!("q{i}")));
    for n in [
        "x", "y", "z", "roll", "pitch", "yaw", "elbow", "grasp", "force", "pan", "tilt",
    ] {
        names.push(n.to_string());
    }
    EdgeSpec::new(names)
}

pub fn state_spec() -> EdgeSpec {
    let mut names: Vec<String> = (0..DOF).map(|i| format!("q{i}")).collect();
    names.extend((0..DOF).map(|i| format!("dq{i}")));
    for n in [
        "at_limit",
        "x",
        "y",
        "z",
        "roll",
        "pitch",
        "yaw",
        "grasp",
        "closure",
        "contact",
        "fx",
        "fy",
        "fz",
        "tx",
        "ty",
        "tz",
        "pan",
        "tilt",
        "held",
        "reached",
        "safe_hold",
    ] {
        names.push(n.to_string());
    }
    for k in 1..=4 {
        for p in ["x", "y", "z", "place"] {
            names.push(format!("obj{k}_{p}"));
        }
    }
    EdgeSpec::new(names)
}

fn at(v: &[f64], i: usize) -> f64 {
    v.get(i).copied().filter(|x| x.is_finite()).unwrap_or(0.0)
}

/// Decodes the setpoint edge. An unknown mode or a non-finite arm value holds the arm (a
/// target at the origin would be a dangerous reading of garbage); the grip is kept.
pub fn decode_setpoints(v: &[f64]) -> Setpoints {
    let g = |i: usize| at(v, i);
    let o = 1 + DOF;
    let arm_ok = v.iter().take(o + 7).all(|x| x.is_finite());
    let mode = if arm_ok { g(0).round() as i64 } else { 0 };
    let arm = match mode {
        1 => ArmCommand::Joint(Joints::from_fn(|i, _| g(1 + i))),
        2 => ArmCommand::Cartesian {
            pose: Pose::from_rpy(g(o), g(o + 1), g(o + 2), g(o + 3), g(o + 4), g(o + 5)),
            elbow: g(o + 6),
        },
        _ => ArmCommand::Hold,
    };
    Setpoints {
        arm,
        hand: HandCommand {
            grasp: GraspType::from_f64(g(o + 7)),
            force: g(o + 8),
        },
        head: [g(o + 9), g(o + 10)],
    }
}

/// Encodes setpoints into the first [`SETPOINTS`] elements of `out`.
pub fn encode_setpoints(s: &Setpoints, out: &mut [f64]) {
    let mut w = [0.0; SETPOINTS];
    let o = 1 + DOF;
    match s.arm {
        ArmCommand::Hold => w[0] = 0.0,
        ArmCommand::Joint(q) => {
            w[0] = 1.0;
            w[1..=DOF].copy_from_slice(q.as_slice());
        }
        ArmCommand::Cartesian { pose, elbow } => {
            w[0] = 2.0;
            let (r, p, y) = pose.rpy();
            w[o..o + 7].copy_from_slice(&[
                pose.position.x,
                pose.position.y,
                pose.position.z,
                r,
                p,
                y,
                elbow,
            ]);
        }
    }
    w[o + 7] = s.hand.grasp.map_or(0.0, |g| f64::from(g.id()));
    w[o + 8] = s.hand.force;
    w[o + 9] = s.head[0];
    w[o + 10] = s.head[1];
    let n = out.len().min(SETPOINTS);
    out[..n].copy_from_slice(&w[..n]);
}

/// Encodes the robot state into the first [`STATE`] elements of `out`.
pub fn encode_state(s: &RobotState, out: &mut [f64]) {
    let mut w = [0.0; STATE];
    let mut i = 0;
    let mut put = |v: f64| {
        w[i] = v;
        i += 1;
    };
    s.q.iter().for_each(|v| put(*v));
    s.dq.iter().for_each(|v| put(*v));
    put(f64::from(s.at_limit));
    let (r, p, y) = s.tool.rpy();
    for v in [
        s.tool.position.x,
        s.tool.position.y,
        s.tool.position.z,
        r,
        p,
        y,
    ] {
        put(v);
    }
    put(s.hand.grasp.map_or(0.0, |g| f64::from(g.id())));
    put(s.hand.closure);
    put(f64::from(u8::from(s.hand.contact)));
    s.wrench.iter().for_each(|v| put(*v));
    s.head.iter().for_each(|v| put(*v));
    put(s.held.map_or(0.0, |k| f64::from(k.id())));
    put(f64::from(u8::from(s.target_reached)));
    put(f64::from(u8::from(s.safe_hold)));
    for k in ObjectKind::ALL {
        match s.object(k) {
            Some(o) => {
                for v in [
                    o.grasp_point.x,
                    o.grasp_point.y,
                    o.grasp_point.z,
                    f64::from(o.place.id()),
                ] {
                    put(v);
                }
            }
            None => {
                for v in [0.0, 0.0, 0.0, -1.0] {
                    put(v);
                }
            }
        }
    }
    let n = out.len().min(STATE);
    out[..n].copy_from_slice(&w[..n]);
}

fn place_from(v: f64) -> Option<Place> {
    match v.round() as i64 {
        0 => Some(Place::OnTable),
        1 => Some(Place::InHand),
        2 => Some(Place::WithHuman),
        3 => Some(Place::Dropped),
        _ => None,
    }
}

/// Decodes the state edge into `st` (reusing its object list). The hand's grip force and the
/// human hand are not on the edge and come back as 0 and `None`.
pub fn decode_state(v: &[f64], st: &mut RobotState) {
    let g = |i: usize| at(v, i);
    st.q = Joints::from_fn(|i, _| g(i));
    st.dq = Joints::from_fn(|i, _| g(DOF + i));
    let mut i = 2 * DOF;
    st.at_limit = g(i).clamp(0.0, f64::from(u32::MAX)) as u32;
    i += 1;
    st.tool = Pose::from_rpy(g(i), g(i + 1), g(i + 2), g(i + 3), g(i + 4), g(i + 5));
    i += 6;
    st.hand.grasp = GraspType::from_f64(g(i));
    st.hand.closure = g(i + 1);
    st.hand.contact = g(i + 2) >= 0.5;
    st.hand.force = 0.0;
    i += 3;
    for k in 0..6 {
        st.wrench[k] = g(i + k);
    }
    i += 6;
    st.head = [g(i), g(i + 1)];
    i += 2;
    st.held = ObjectKind::from_f64(g(i));
    st.target_reached = g(i + 1) >= 0.5;
    st.safe_hold = g(i + 2) >= 0.5;
    i += 3;
    st.objects.clear();
    for kind in ObjectKind::ALL {
        if let Some(place) = place_from(g(i + 3)) {
            st.objects.push(ObjectView {
                kind,
                grasp_point: Vector3::new(g(i), g(i + 1), g(i + 2)),
                place,
            });
        }
        i += 4;
    }
    st.human_hand = None;
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::RobotDriver;
    use crate::sim::SimRobot;

    #[test]
    fn widths_match_the_specs() {
        assert_eq!(setpoints_spec().width(), SETPOINTS);
        assert_eq!(state_spec().width(), STATE);
    }

    #[test]
    fn state_round_trips_even_with_the_hand_pointing_down() {
        let sim = SimRobot::kitchen();
        let mut st = sim.state().clone();
        // Pitch 90 degrees is the Euler singularity; the rotation must still come back.
        st.tool = Pose::from_rpy(0.4, -0.2, -0.1, 0.3, std::f64::consts::FRAC_PI_2, -0.2);
        let mut v = vec![0.0; STATE];
        encode_state(&st, &mut v);
        let mut back = RobotState::default();
        decode_state(&v, &mut back);
        assert!((back.q - st.q).amax() < 1e-12);
        let (dp, dr) = back.tool.distance(&st.tool);
        assert!(dp < 1e-12 && dr < 1e-9, "{dp} {dr}");
        assert_eq!(back.objects.len(), 4);
        for o in &st.objects {
            assert_eq!(back.object(o.kind), Some(o));
        }
        assert_eq!(back.hand.grasp, st.hand.grasp);
    }

    #[test]
    fn setpoints_round_trip() {
        let s = Setpoints {
            arm: ArmCommand::Cartesian {
                pose: Pose::from_rpy(0.5, 0.1, -0.2, 0.1, -0.4, 0.7),
                elbow: -0.3,
            },
            hand: HandCommand {
                grasp: Some(GraspType::Prismatic5),
                force: 10.0,
            },
            head: [0.2, -0.3],
        };
        let mut v = [0.0; SETPOINTS];
        encode_setpoints(&s, &mut v);
        let back = decode_setpoints(&v);
        assert_eq!(back.hand, s.hand);
        assert_eq!(back.head, s.head);
        match (back.arm, s.arm) {
            (
                ArmCommand::Cartesian { pose: a, elbow: ea },
                ArmCommand::Cartesian { pose: b, elbow: eb },
            ) => {
                let (dp, dr) = a.distance(&b);
                assert!(dp < 1e-12 && dr < 1e-9 && ea == eb);
            }
            other => panic!("arm command changed: {other:?}"),
        }
        let mut bad = v;
        bad[1 + DOF] = f64::NAN;
        let held = decode_setpoints(&bad);
        assert_eq!(held.arm, ArmCommand::Hold);
        assert_eq!(
            held.hand, s.hand,
            "garbage on the arm must not open the hand"
        );
    }
}

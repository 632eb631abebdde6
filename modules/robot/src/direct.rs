//! Direct control (thesis 4.3, direct mode): the tactile language's finger offsets move the TCP,
//! the elbow and the head relative to the pose they had when the finger touched down.
//!
//! [`DirectControl::step`] takes one [`DirectInput`] per cycle and tells the skill layer what
//! the arm and head should do; it is plain Rust, `robot.skills` wires it to its control_in
//! ([`DIRECT_IN`], the element names of `language.direct`'s control_out).
//!
//! Rules, in order:
//!
//! * A stale input (its edge timed out, or `beat` has not changed for `stale_s`) ends the
//!   motion: the arm holds (the safe state). When it is fresh again the same touch goes on,
//!   relative to the same touch-down pose.
//! * A skill that holds the arm always wins; so does a stop (any abort or timeout request for
//!   the arm). After either, direct motion resumes only at the next touch-down (`origin_seq`
//!   changes), never by itself when the skill ends.
//! * While `active`, the target is the pose latched at touch-down plus the offsets; when the
//!   finger lifts (`active` = 0) the arm holds where it is.
//!
//! Frames (Fig. 4.13 is missing, so the mapping is ours): the pad lies in front of the user
//! as the robot stands opposite, pad "up" (away from the user, language +y) moves the TCP
//! forward (+x of the base frame), pad right (+x) moves it to the robot's right (-y), `tcp_dz`
//! is +z. `tcp_pan` turns the hand about the base z axis, `tcp_tilt` about the tool's y axis;
//! `head_pan` / `head_tilt` add to the head angles at touch-down. Offsets are clamped to
//! `max_offset` metres so a runaway input cannot fling the arm.

use nalgebra::{Rotation3, Vector3};

use crate::driver::RobotState;
use crate::kinematics::Pose;
use crate::sim::START_ELBOW;

/// Element names of the direct input (equal to `language.direct`'s control_out).
pub const DIRECT_IN: [&str; 13] = [
    "active",
    "origin_seq",
    "tcp_dx",
    "tcp_dy",
    "tcp_dz",
    "tcp_vz",
    "elbow",
    "tcp_pan",
    "tcp_tilt",
    "head_pan",
    "head_tilt",
    "push",
    "beat",
];

/// One cycle of the direct input.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct DirectInput {
    /// The edge is fresh (wired, producer alive).
    pub fresh: bool,
    pub active: bool,
    pub origin_seq: f64,
    /// TCP offsets in the pad's frame (x right, y away, z up), m.
    pub tcp: [f64; 3],
    pub elbow: f64,
    pub tcp_pan: f64,
    pub tcp_tilt: f64,
    pub head_pan: f64,
    pub head_tilt: f64,
    pub beat: f64,
}

impl DirectInput {
    /// Reads the [`DIRECT_IN`] elements; non-finite values make the input unusable.
    pub fn from_elements(v: &[f64], fresh: bool) -> DirectInput {
        let ok = v.len() >= DIRECT_IN.len() && v.iter().all(|x| x.is_finite());
        if !ok {
            return DirectInput::default();
        }
        DirectInput {
            fresh,
            active: v[0] >= 0.5,
            origin_seq: v[1],
            tcp: [v[2], v[3], v[4]],
            elbow: v[6],
            tcp_pan: v[7],
            tcp_tilt: v[8],
            head_pan: v[9],
            head_tilt: v[10],
            beat: v[12],
        }
    }
}

/// What the arm and head should do this cycle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum DirectOutput {
    /// Direct control does not concern the arm (a skill has it, or nothing ever touched).
    Idle,
    /// Hold still: the finger lifted, the input went stale, or a stop came.
    Hold,
    /// Move the TCP and head here.
    Move {
        pose: Pose,
        elbow: f64,
        head: [f64; 2],
    },
}

/// Settings of the direct control.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DirectParams {
    /// Seconds without a new `beat` after which the input counts as stale.
    pub stale_s: f64,
    /// Largest TCP offset from the touch-down pose, m.
    pub max_offset: f64,
}

impl Default for DirectParams {
    fn default() -> DirectParams {
        DirectParams {
            stale_s: 0.1,
            max_offset: 0.5,
        }
    }
}

#[derive(Debug, Clone, Copy)]
struct Origin {
    seq: f64,
    pose: Pose,
    head: [f64; 2],
}

/// The direct-control state machine of the robot side.
#[derive(Debug, Clone)]
pub struct DirectControl {
    pub params: DirectParams,
    origin: Option<Origin>,
    /// Direct motion stays off until `origin_seq` differs from this (a skill or a stop took over).
    blocked: Option<f64>,
    last_beat: f64,
    since_beat: f64,
    /// True while the last output moved the arm (so a lift or stale input sends one Hold).
    moving: bool,
}

impl DirectControl {
    pub fn new(params: DirectParams) -> DirectControl {
        DirectControl {
            params,
            origin: None,
            blocked: None,
            last_beat: f64::NAN,
            since_beat: 0.0,
            moving: false,
        }
    }

    /// True while direct control drives the arm.
    pub fn moving(&self) -> bool {
        self.moving
    }

    /// A stop or abort for the arm: end the motion until the next touch-down.
    pub fn stop(&mut self, input: &DirectInput) {
        self.blocked = Some(input.origin_seq);
        self.origin = None;
    }

    /// One cycle. `arm_free` is false while a skill holds the arm; `dt` in seconds.
    pub fn step(
        &mut self,
        input: &DirectInput,
        st: &RobotState,
        arm_free: bool,
        dt: f64,
    ) -> DirectOutput {
        if input.beat == self.last_beat {
            self.since_beat += dt;
        } else {
            self.last_beat = input.beat;
            self.since_beat = 0.0;
        }
        let live = input.fresh && self.since_beat <= self.params.stale_s;
        if !arm_free {
            // The skill wins; direct motion waits for a new touch-down.
            self.blocked = Some(input.origin_seq);
            self.origin = None;
            self.moving = false;
            return DirectOutput::Idle;
        }
        if self.blocked.is_some_and(|b| b != input.origin_seq) {
            self.blocked = None;
        }
        if !live {
            // Hold, but keep the touch-down pose: when the input comes back (a loaded machine
            // stalls a part for a moment) the same touch goes on from the same origin.
            return if std::mem::take(&mut self.moving) {
                DirectOutput::Hold
            } else {
                DirectOutput::Idle
            };
        }
        if !input.active || self.blocked.is_some() {
            self.origin = None;
            // One hold ends the motion; the skill layer keeps holding until told otherwise.
            return if std::mem::take(&mut self.moving) {
                DirectOutput::Hold
            } else {
                DirectOutput::Idle
            };
        }
        let origin = match self.origin {
            Some(o) if o.seq == input.origin_seq => o,
            _ => {
                let o = Origin {
                    seq: input.origin_seq,
                    pose: st.tool,
                    head: st.head,
                };
                self.origin = Some(o);
                o
            }
        };
        // Pad frame to base frame: pad y (away) = base x, pad x (right) = base -y.
        let mut d = Vector3::new(input.tcp[1], -input.tcp[0], input.tcp[2]);
        let n = d.norm();
        if n > self.params.max_offset {
            d *= self.params.max_offset / n;
        }
        let rotation = Rotation3::from_axis_angle(&Vector3::z_axis(), input.tcp_pan)
            * origin.pose.rotation
            * Rotation3::from_axis_angle(&Vector3::y_axis(), input.tcp_tilt);
        self.moving = true;
        DirectOutput::Move {
            pose: Pose {
                position: origin.pose.position + d,
                rotation,
            },
            elbow: START_ELBOW + input.elbow,
            head: [
                origin.head[0] + input.head_pan,
                origin.head[1] + input.head_tilt,
            ],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::RobotDriver;
    use crate::sim::SimRobot;

    fn input(active: bool, origin: f64, dx: f64, beat: f64) -> DirectInput {
        DirectInput {
            fresh: true,
            active,
            origin_seq: origin,
            tcp: [dx, 0.02, 0.0],
            beat,
            ..DirectInput::default()
        }
    }

    #[test]
    fn offsets_move_from_the_touch_down_pose_and_a_lift_holds() {
        let sim = SimRobot::kitchen();
        let st = sim.state().clone();
        let mut d = DirectControl::new(DirectParams::default());
        let out = d.step(&input(true, 1.0, 0.05, 1.0), &st, true, 0.001);
        let DirectOutput::Move { pose, .. } = out else {
            panic!("{out:?}");
        };
        let moved = pose.position - st.tool.position;
        assert!(
            (moved - Vector3::new(0.02, -0.05, 0.0)).norm() < 1e-12,
            "{moved}"
        );
        assert_eq!(
            d.step(&input(false, 1.0, 0.05, 2.0), &st, true, 0.001),
            DirectOutput::Hold
        );
        assert_eq!(
            d.step(&input(false, 1.0, 0.05, 3.0), &st, true, 0.001),
            DirectOutput::Idle
        );
    }

    #[test]
    fn a_frozen_beat_is_stale_and_holds() {
        let st = SimRobot::kitchen().state().clone();
        let mut d = DirectControl::new(DirectParams::default());
        assert!(matches!(
            d.step(&input(true, 1.0, 0.0, 1.0), &st, true, 0.001),
            DirectOutput::Move { .. }
        ));
        let mut last = DirectOutput::Idle;
        for _ in 0..110 {
            last = d.step(&input(true, 1.0, 0.0, 1.0), &st, true, 0.001);
            if last == DirectOutput::Hold {
                break;
            }
        }
        assert_eq!(last, DirectOutput::Hold, "100 ms without a beat");
    }

    #[test]
    fn a_skill_or_a_stop_wins_until_the_next_touch_down() {
        let st = SimRobot::kitchen().state().clone();
        let mut d = DirectControl::new(DirectParams::default());
        d.step(&input(true, 1.0, 0.0, 1.0), &st, true, 0.001);
        assert_eq!(
            d.step(&input(true, 1.0, 0.0, 2.0), &st, false, 0.001),
            DirectOutput::Idle
        );
        // The skill ended, the same finger is still down: no motion by itself.
        assert_eq!(
            d.step(&input(true, 1.0, 0.0, 3.0), &st, true, 0.001),
            DirectOutput::Idle
        );
        assert!(matches!(
            d.step(&input(true, 2.0, 0.0, 4.0), &st, true, 0.001),
            DirectOutput::Move { .. }
        ));
        d.stop(&input(true, 2.0, 0.0, 5.0));
        assert_eq!(
            d.step(&input(true, 2.0, 0.0, 5.0), &st, true, 0.001),
            DirectOutput::Hold
        );
        assert!(matches!(
            d.step(&input(true, 3.0, 0.0, 6.0), &st, true, 0.001),
            DirectOutput::Move { .. }
        ));
    }

    #[test]
    fn offsets_are_clamped_and_garbage_is_unusable() {
        let st = SimRobot::kitchen().state().clone();
        let mut d = DirectControl::new(DirectParams::default());
        let out = d.step(&input(true, 1.0, 9.0, 1.0), &st, true, 0.001);
        let DirectOutput::Move { pose, .. } = out else {
            panic!("{out:?}");
        };
        assert!(((pose.position - st.tool.position).norm() - 0.5).abs() < 1e-9);
        let mut v = [0.0; 13];
        v[0] = 1.0;
        v[2] = f64::NAN;
        assert!(!DirectInput::from_elements(&v, true).active);
    }
}

//! Kinematics of the simulated 7-DOF arm: forward kinematics, the geometric Jacobian and one
//! resolved-rate step of Cartesian control with the redundant elbow in the null space.
//!
//! Base frame at the shoulder: x forward, y left, z up. The joint chain is shoulder yaw (z),
//! shoulder pitch (y), upper-arm roll (x), elbow (y), forearm roll (x), wrist pitch (y), wrist
//! yaw (z). At q = 0 the arm points straight forward. The tool frame's x axis is the approach
//! direction of the hand. Upper-arm roll (joint 2) swivels the elbow about the shoulder-wrist
//! line and is the redundancy the null-space term drives.

use nalgebra::{Rotation3, SMatrix, SVector, Translation3, UnitQuaternion, Vector3};

/// Number of arm joints.
pub const DOF: usize = 7;

/// A joint vector.
pub type Joints = SVector<f64, DOF>;

/// A rigid pose of the tool or an object in the base frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    pub position: Vector3<f64>,
    pub rotation: Rotation3<f64>,
}

impl Pose {
    /// A pose from position and roll-pitch-yaw (rotations about x, y, z; applied z-y-x).
    pub fn from_rpy(x: f64, y: f64, z: f64, roll: f64, pitch: f64, yaw: f64) -> Pose {
        Pose {
            position: Vector3::new(x, y, z),
            rotation: Rotation3::from_euler_angles(roll, pitch, yaw),
        }
    }

    /// Roll, pitch, yaw of the rotation.
    pub fn rpy(&self) -> (f64, f64, f64) {
        self.rotation.euler_angles()
    }

    /// The hand's approach direction (tool x axis) in the base frame.
    pub fn approach(&self) -> Vector3<f64> {
        self.rotation * Vector3::x()
    }

    /// Position and rotation error from `self` to `target`: (metres, radians).
    pub fn distance(&self, target: &Pose) -> (f64, f64) {
        let dp = (target.position - self.position).norm();
        let dr = rotation_angle(&(target.rotation * self.rotation.inverse()));
        (dp, dr)
    }
}

/// Axis of one revolute joint in its own frame.
#[derive(Debug, Clone, Copy)]
enum Axis {
    X,
    Y,
    Z,
}

const AXES: [Axis; DOF] = [
    Axis::Z,
    Axis::Y,
    Axis::X,
    Axis::Y,
    Axis::X,
    Axis::Y,
    Axis::Z,
];

/// Geometry, limits and control gains of the arm.
#[derive(Debug, Clone)]
pub struct Arm {
    /// Upper arm, forearm and hand (wrist to tool centre point) lengths in metres.
    pub links: [f64; 3],
    pub q_min: Joints,
    pub q_max: Joints,
    /// Joint speed limit, rad/s.
    pub dq_max: Joints,
    /// Cartesian speed limits: m/s and rad/s.
    pub v_max: f64,
    pub w_max: f64,
    /// Proportional gain of the Cartesian loop, 1/s.
    pub gain: f64,
    /// Damping of the least-squares inverse; keeps steps bounded near singularities.
    pub damping: f64,
}

impl Default for Arm {
    fn default() -> Arm {
        let lim = |a: f64| a.to_radians();
        Arm {
            links: [0.40, 0.40, 0.15],
            q_min: Joints::from_column_slice(&[
                lim(-170.0),
                lim(-110.0),
                lim(-170.0),
                lim(-150.0),
                lim(-170.0),
                lim(-110.0),
                lim(-170.0),
            ]),
            q_max: Joints::from_column_slice(&[
                lim(170.0),
                lim(110.0),
                lim(170.0),
                lim(5.0),
                lim(170.0),
                lim(110.0),
                lim(170.0),
            ]),
            dq_max: Joints::repeat(1.5),
            v_max: 0.25,
            w_max: 1.0,
            gain: 4.0,
            damping: 0.02,
        }
    }
}

/// Joint positions of every frame and the tool pose, from one forward pass.
#[derive(Debug, Clone)]
pub struct Frames {
    /// Origin and world axis of each joint.
    pub origins: [Vector3<f64>; DOF],
    pub axes: [Vector3<f64>; DOF],
    pub tool: Pose,
}

fn joint_rotation(axis: Axis, angle: f64) -> Rotation3<f64> {
    match axis {
        Axis::X => Rotation3::from_axis_angle(&Vector3::x_axis(), angle),
        Axis::Y => Rotation3::from_axis_angle(&Vector3::y_axis(), angle),
        Axis::Z => Rotation3::from_axis_angle(&Vector3::z_axis(), angle),
    }
}

fn axis_vector(axis: Axis) -> Vector3<f64> {
    match axis {
        Axis::X => Vector3::x(),
        Axis::Y => Vector3::y(),
        Axis::Z => Vector3::z(),
    }
}

impl Arm {
    /// Forward kinematics with every joint frame.
    pub fn frames(&self, q: &Joints) -> Frames {
        let mut rot = Rotation3::identity();
        let mut pos = Vector3::zeros();
        let mut origins = [Vector3::zeros(); DOF];
        let mut axes = [Vector3::zeros(); DOF];
        for i in 0..DOF {
            origins[i] = pos;
            axes[i] = rot * axis_vector(AXES[i]);
            rot *= joint_rotation(AXES[i], q[i]);
            // Links follow the upper-arm roll (2), the elbow (3) and the wrist yaw (6).
            let link = match i {
                2 => self.links[0],
                3 => self.links[1],
                6 => self.links[2],
                _ => 0.0,
            };
            pos += rot * Translation3::new(link, 0.0, 0.0).vector;
        }
        Frames {
            origins,
            axes,
            tool: Pose {
                position: pos,
                rotation: rot,
            },
        }
    }

    /// The tool pose.
    pub fn forward(&self, q: &Joints) -> Pose {
        self.frames(q).tool
    }

    /// Geometric Jacobian (linear velocity rows first, then angular).
    pub fn jacobian(&self, f: &Frames) -> SMatrix<f64, 6, DOF> {
        let mut j = SMatrix::<f64, 6, DOF>::zeros();
        for i in 0..DOF {
            let lin = f.axes[i].cross(&(f.tool.position - f.origins[i]));
            j.fixed_view_mut::<3, 1>(0, i).copy_from(&lin);
            j.fixed_view_mut::<3, 1>(3, i).copy_from(&f.axes[i]);
        }
        j
    }

    /// Clamps a joint vector into the limits; returns which joints were clamped as a bit mask.
    pub fn clamp(&self, q: &mut Joints) -> u32 {
        let mut mask = 0;
        for i in 0..DOF {
            if q[i] <= self.q_min[i] {
                q[i] = self.q_min[i];
                mask |= 1 << i;
            } else if q[i] >= self.q_max[i] {
                q[i] = self.q_max[i];
                mask |= 1 << i;
            }
        }
        mask
    }

    /// Joint velocities that move the tool towards `target` for one step, with the upper-arm
    /// roll pulled towards `elbow` in the null space of the task. Velocities respect `dq_max`.
    pub fn cartesian_rate(&self, q: &Joints, target: &Pose, elbow: f64) -> Joints {
        let f = self.frames(q);
        let dp = target.position - f.tool.position;
        let dr = rotation_vector(&(target.rotation * f.tool.rotation.inverse()));
        let mut v = dp * self.gain;
        if v.norm() > self.v_max {
            v *= self.v_max / v.norm();
        }
        let mut w = dr * self.gain;
        if w.norm() > self.w_max {
            w *= self.w_max / w.norm();
        }
        let twist = SVector::<f64, 6>::from_column_slice(&[v.x, v.y, v.z, w.x, w.y, w.z]);
        let j = self.jacobian(&f);
        let jt = j.transpose();
        let jjt = j * jt + SMatrix::<f64, 6, 6>::identity() * self.damping.powi(2);
        let Some(inv) = jjt.try_inverse() else {
            return Joints::zeros();
        };
        let pinv = jt * inv;
        let mut dq = pinv * twist;
        let null = SMatrix::<f64, DOF, DOF>::identity() - pinv * j;
        let mut preferred = Joints::zeros();
        preferred[2] = elbow - q[2];
        // Keeping the elbow away from full stretch avoids the singular straight arm.
        preferred[3] = (-0.5_f64).min(q[3]) - q[3];
        dq += null * preferred * 2.0;
        scale_to_limit(dq, &self.dq_max)
    }

    /// Solves the inverse kinematics by iterating [`Arm::cartesian_rate`] from `seed`.
    /// Returns the joints and the remaining (position, rotation) error.
    pub fn solve(&self, seed: &Joints, target: &Pose, elbow: f64) -> (Joints, (f64, f64)) {
        let mut q = *seed;
        for _ in 0..5000 {
            let dq = self.cartesian_rate(&q, target, elbow);
            q += dq * 0.01;
            self.clamp(&mut q);
            let err = self.forward(&q).distance(target);
            // Converged only when the elbow has settled too, not just the tool.
            if err.0 < 1e-5 && err.1 < 1e-4 && dq.norm() < 1e-4 {
                break;
            }
        }
        let err = self.forward(&q).distance(target);
        (q, err)
    }
}

/// The rotation vector (axis times angle) of a rotation. Unlike nalgebra's `scaled_axis` on a
/// matrix this stays finite for rotations within rounding of the identity.
pub fn rotation_vector(r: &Rotation3<f64>) -> Vector3<f64> {
    let q = UnitQuaternion::from_rotation_matrix(r);
    let (w, v) = if q.w < 0.0 {
        (-q.w, -q.imag())
    } else {
        (q.w, q.imag())
    };
    let n = v.norm();
    if n < 1e-12 {
        return v * 2.0;
    }
    v * (2.0 * n.atan2(w) / n)
}

/// The angle of a rotation, in [0, pi]. nalgebra's `Rotation3::angle` takes the arc cosine of
/// the trace without clamping it, so for two poses equal within rounding (a move that keeps the
/// current orientation) it can give NaN, and a NaN distance never shows progress: the skill
/// engine then failed a reachable move as unreachable after its no-progress time.
pub fn rotation_angle(r: &Rotation3<f64>) -> f64 {
    rotation_vector(r).norm()
}

/// Scales a velocity vector uniformly so that no element exceeds its limit (keeps direction).
pub fn scale_to_limit(dq: Joints, limit: &Joints) -> Joints {
    let mut s: f64 = 1.0;
    for i in 0..DOF {
        if dq[i].abs() > limit[i] {
            s = s.min(limit[i] / dq[i].abs());
        }
    }
    dq * s
}

/// Rotation that turns the hand about its own axis (`roll` about the approach axis, `pitch`
/// about the tool y axis), applied in the tool frame.
pub fn tool_rotation(pose: &Pose, roll: f64, pitch: f64) -> Rotation3<f64> {
    let local = Rotation3::from_axis_angle(&Vector3::x_axis(), roll)
        * Rotation3::from_axis_angle(&Vector3::y_axis(), pitch);
    pose.rotation * local
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn straight_arm_reaches_the_sum_of_the_links() {
        let arm = Arm::default();
        let p = arm.forward(&Joints::zeros());
        assert!((p.position - Vector3::new(0.95, 0.0, 0.0)).norm() < 1e-12);
    }

    #[test]
    fn jacobian_matches_finite_differences() {
        let arm = Arm::default();
        let q = Joints::from_column_slice(&[0.1, 0.8, -0.2, -1.1, 0.3, 0.4, -0.2]);
        let j = arm.jacobian(&arm.frames(&q));
        let p0 = arm.forward(&q).position;
        for i in 0..DOF {
            let mut q1 = q;
            q1[i] += 1e-7;
            let d = (arm.forward(&q1).position - p0) / 1e-7;
            for r in 0..3 {
                assert!((d[r] - j[(r, i)]).abs() < 1e-5, "joint {i} row {r}");
            }
        }
    }

    #[test]
    fn solve_reaches_a_pose_in_front_and_respects_limits() {
        let arm = Arm::default();
        let seed = Joints::from_column_slice(&[0.0, 0.8, 0.0, -1.4, 0.0, 0.6, 0.0]);
        let target = Pose::from_rpy(0.5, -0.1, -0.2, 0.0, 0.0, 0.0);
        let (q, err) = arm.solve(&seed, &target, 0.3);
        assert!(err.0 < 1e-3 && err.1 < 1e-2, "{err:?}");
        for i in 0..DOF {
            assert!(q[i] >= arm.q_min[i] && q[i] <= arm.q_max[i]);
        }
    }

    #[test]
    fn elbow_follows_the_null_space_without_moving_the_tool() {
        let arm = Arm::default();
        let seed = Joints::from_column_slice(&[0.0, 0.8, 0.0, -1.4, 0.0, 0.6, 0.0]);
        let target = Pose::from_rpy(0.5, -0.1, -0.2, 0.0, 0.0, 0.0);
        let (qa, _) = arm.solve(&seed, &target, -0.4);
        let (qb, eb) = arm.solve(&qa, &target, 0.4);
        assert!(eb.0 < 1e-3);
        assert!(
            qb[2] > qa[2] + 0.2,
            "elbow swivel moved: {} -> {}",
            qa[2],
            qb[2]
        );
    }

    proptest! {
        #[test]
        fn rates_never_exceed_the_joint_speed_limit(
            q in proptest::collection::vec(-1.5f64..1.5, DOF),
            x in 0.2f64..0.8, y in -0.5f64..0.5, z in -0.5f64..0.3,
        ) {
            let arm = Arm::default();
            let q = Joints::from_column_slice(&q);
            let dq = arm.cartesian_rate(&q, &Pose::from_rpy(x, y, z, 0.0, 0.0, 0.0), 0.0);
            for i in 0..DOF {
                prop_assert!(dq[i].abs() <= arm.dq_max[i] + 1e-9);
                prop_assert!(dq[i].is_finite());
            }
        }

        /// A move that keeps the hand's orientation targets the very rotation the arm has:
        /// its error must be a finite zero, or the no-progress watch cannot see the move
        /// advance (a NaN compares false with everything).
        #[test]
        fn the_rotation_error_to_the_own_orientation_is_a_finite_zero(
            q in proptest::collection::vec(-2.0f64..2.0, DOF),
            angle in -3.1f64..3.1,
        ) {
            let arm = Arm::default();
            let pose = arm.forward(&Joints::from_column_slice(&q));
            let same = Pose { position: pose.position, rotation: pose.rotation };
            let (dp, dr) = pose.distance(&same);
            prop_assert!(dp == 0.0);
            prop_assert!(dr.is_finite() && dr < 1e-6, "rotation error {dr}");
            let turned = Pose {
                position: pose.position,
                rotation: pose.rotation * Rotation3::from_axis_angle(&Vector3::z_axis(), angle),
            };
            let (_, dr) = pose.distance(&turned);
            prop_assert!((dr - angle.abs()).abs() < 1e-9, "{dr} for {angle}");
        }
    }
}

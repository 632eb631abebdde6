//! Framework adapter: `robot.sim`, the simulated robot as a 1 kHz module.
//!
//! `control_in` (setpoints): `mode` (0 hold, 1 joint, 2 Cartesian), `q0..q6` (rad), `x y z`
//! (m) and `roll pitch yaw` (rad) of the tool, `elbow` (upper-arm roll, rad), `grasp` (0 open,
//! 1..8 = [`GraspType::id`]), `force` (N), `pan tilt` (rad).
//! `sensor_out`: `q0..q6`, `dq0..dq6`, `at_limit` (bit mask), `x y z roll pitch yaw`, `grasp`,
//! `closure`, `contact`, `fx fy fz tx ty tz`, `pan tilt`, `held` (0 none, 1 cup, 2 plate, 3 pot,
//! 4 bottle), `reached`, `safe_hold`, then per object k = 1..4 `objK_x objK_y objK_z objK_place`
//! (place 0 table, 1 hand, 2 human, 3 floor).
//! When any setpoint element is stale the robot goes to its safe state: hold position, keep
//! the grip, until fresh setpoints arrive.

use mca_core::{
    BuildError, Cycle, EdgeSpec, Interface, Module, ModuleDescriptor, ModuleError, ParamSpec,
    Registry, RegistryError, SenseIo,
};

use crate::driver::{ArmCommand, RobotDriver, Setpoints};
use crate::hand::{GraspType, HandCommand};
use crate::kinematics::{DOF, Joints, Pose};
use crate::sim::SimRobot;
use crate::world::ObjectKind;

const CONTROL_IN: usize = 1 + DOF + 7 + 4;
const SENSOR_OUT: usize = 2 * DOF + 1 + 6 + 3 + 6 + 2 + 3 + 16;

struct SimModule {
    robot: SimRobot,
}

fn control_in_spec() -> EdgeSpec {
    let mut names = vec!["mode".to_string()];
    names.extend((0..DOF).map(|i| format!("q{i}")));
    for n in ["x", "y", "z", "roll", "pitch", "yaw", "elbow", "grasp", "force", "pan", "tilt"] {
        names.push(n.to_string());
    }
    EdgeSpec::new(names)
}

fn sensor_out_spec() -> EdgeSpec {
    let mut names: Vec<String> = (0..DOF).map(|i| format!("q{i}")).collect();
    names.extend((0..DOF).map(|i| format!("dq{i}")));
    for n in [
        "at_limit", "x", "y", "z", "roll", "pitch", "yaw", "grasp", "closure", "contact", "fx",
        "fy", "fz", "tx", "ty", "tz", "pan", "tilt", "held", "reached", "safe_hold",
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

/// Decodes the setpoint edge.
fn decode(v: &[f64]) -> Setpoints {
    let g = |i: usize| v.get(i).copied().unwrap_or(0.0);
    let o = 1 + DOF;
    let arm = match g(0).round() as i64 {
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

impl Module for SimModule {
    fn interface(&self) -> Interface {
        Interface::new()
            .control_in(control_in_spec())
            .sensor_out(sensor_out_spec())
    }

    fn sense(&mut self, cycle: &Cycle, io: &mut SenseIo<'_>) -> Result<(), ModuleError> {
        if io.control_in.any_stale() {
            self.robot.command_lost();
        } else {
            self.robot.command(&decode(io.control_in.values()));
        }
        let dt = if cycle.dt() > 0.0 { cycle.dt() } else { 0.001 };
        self.robot.step(dt);
        let s = self.robot.state();
        let out = io.sensor_out.values_mut();
        let mut w = Vec::with_capacity(SENSOR_OUT);
        w.extend(s.q.iter());
        w.extend(s.dq.iter());
        w.push(f64::from(s.at_limit));
        let (r, p, y) = s.tool.rpy();
        w.extend([s.tool.position.x, s.tool.position.y, s.tool.position.z, r, p, y]);
        w.push(s.hand.grasp.map_or(0.0, |g| f64::from(g.id())));
        w.push(s.hand.closure);
        w.push(f64::from(u8::from(s.hand.contact)));
        w.extend(s.wrench);
        w.extend(s.head);
        w.push(s.held.map_or(0.0, |k| f64::from(k.id())));
        w.push(f64::from(u8::from(s.target_reached)));
        w.push(f64::from(u8::from(s.safe_hold)));
        for k in ObjectKind::ALL {
            match s.object(k) {
                Some(o) => w.extend([
                    o.grasp_point.x,
                    o.grasp_point.y,
                    o.grasp_point.z,
                    f64::from(o.place.id()),
                ]),
                None => w.extend([0.0, 0.0, 0.0, -1.0]),
            }
        }
        let n = w.len().min(out.len());
        out[..n].copy_from_slice(&w[..n]);
        Ok(())
    }

    fn shutdown(&mut self) {
        self.robot.command_lost();
    }
}

/// Registers `robot.sim`.
pub fn register(r: &mut Registry) -> Result<(), RegistryError> {
    debug_assert_eq!(control_in_spec().width(), CONTROL_IN);
    r.register(ModuleDescriptor {
        type_name: "robot.sim",
        doc: "simulated 7-DOF arm, hand and pan-tilt head with a kitchen counter (run at 1 kHz)",
        params: vec![ParamSpec::bool("kitchen", true, "place cup, plate, pot and bottle on the counter").startup_only()],
        build: |p| {
            let robot = if p.bool("kitchen").map_err(BuildError::from)? {
                SimRobot::kitchen()
            } else {
                SimRobot::new(crate::world::World::empty())
            };
            Ok(Box::new(SimModule { robot }))
        },
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use mca_core::{EdgeIn, EdgeOut, ParamSet};
    use std::time::Duration;

    #[test]
    fn stale_setpoints_put_the_module_in_safe_hold() {
        let mut r = Registry::new();
        register(&mut r).expect("registers");
        let d = r.get("robot.sim").expect("type");
        let mut m = r.build("robot.sim", &ParamSet::defaults(&d.params)).expect("builds");
        let i = m.interface();
        assert_eq!(i.sensor_out.width(), SENSOR_OUT);
        let vals = vec![0.0; i.control_in.width()];
        let stale = vec![true; i.control_in.width()];
        let mut out = vec![0.0; SENSOR_OUT];
        let empty: [f64; 0] = [];
        let cycle = Cycle { count: 0, now: Duration::ZERO, period: Duration::from_millis(1) };
        let mut io = SenseIo {
            sensor_in: EdgeIn::new(&empty, &[]),
            control_in: EdgeIn::new(&vals, &stale),
            sensor_out: EdgeOut::new(&mut out),
        };
        m.sense(&cycle, &mut io).expect("senses");
        let safe = sensor_out_spec().index_of("safe_hold").expect("element");
        assert_eq!(out[safe], 1.0);
        let held = sensor_out_spec().index_of("obj4_place").expect("element");
        assert_eq!(out[held], 0.0, "bottle on the table");
    }
}

//! `robot.sim`: the simulated robot as a 1 kHz module.
//!
//! `control_in` is the setpoint layout and `sensor_out` the state layout of [`crate::edges`].
//! When any setpoint element is stale the robot goes to its safe state: hold position, keep
//! the grip, until fresh setpoints arrive.

use mca_core::{
    BuildError, Cycle, Interface, Module, ModuleDescriptor, ModuleError, ParamSpec, SenseIo,
};

use crate::driver::RobotDriver;
use crate::edges::{decode_setpoints, encode_state, setpoints_spec, state_spec};
use crate::sim::SimRobot;

struct SimModule {
    robot: SimRobot,
}

impl Module for SimModule {
    fn passes(&self) -> mca_core::Passes {
        mca_core::Passes::Sense
    }

    fn interface(&self) -> Interface {
        Interface::new()
            .control_in(setpoints_spec())
            .sensor_out(state_spec())
    }

    fn sense(&mut self, cycle: &Cycle, io: &mut SenseIo<'_>) -> Result<(), ModuleError> {
        if io.control_in.any_stale() {
            self.robot.command_lost();
        } else {
            self.robot
                .command(&decode_setpoints(io.control_in.values()));
        }
        let dt = if cycle.dt() > 0.0 { cycle.dt() } else { 0.001 };
        self.robot.step(dt);
        encode_state(self.robot.state(), io.sensor_out.values_mut());
        Ok(())
    }

    fn shutdown(&mut self) {
        self.robot.command_lost();
    }
}

pub fn descriptor() -> ModuleDescriptor {
    ModuleDescriptor {
        type_name: "robot.sim",
        doc: "simulated 7-DOF arm, hand and pan-tilt head with a kitchen counter (run at 1 kHz)",
        params: vec![
            ParamSpec::bool(
                "kitchen",
                true,
                "place cup, plate, pot and bottle on the counter",
            )
            .startup_only(),
        ],
        build: |p| {
            let robot = if p.bool("kitchen").map_err(BuildError::from)? {
                SimRobot::kitchen()
            } else {
                SimRobot::new(crate::world::World::empty())
            };
            Ok(Box::new(SimModule { robot }))
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::edges::STATE;
    use mca_core::{EdgeIn, EdgeOut, ParamSet};
    use std::time::Duration;

    #[test]
    fn stale_setpoints_put_the_module_in_safe_hold() {
        let d = descriptor();
        let mut m = (d.build)(&ParamSet::defaults(&d.params)).expect("builds");
        let i = m.interface();
        assert_eq!(i.sensor_out.width(), STATE);
        let vals = vec![0.0; i.control_in.width()];
        let stale = vec![true; i.control_in.width()];
        let mut out = vec![0.0; STATE];
        let cycle = Cycle {
            count: 0,
            now: Duration::ZERO,
            period: Duration::from_millis(1),
        };
        let mut io = SenseIo {
            sensor_in: EdgeIn::new(&[], &[]),
            control_in: EdgeIn::new(&vals, &stale),
            sensor_out: EdgeOut::new(&mut out),
        };
        m.sense(&cycle, &mut io).expect("senses");
        let safe = state_spec().index_of("safe_hold").expect("element");
        assert_eq!(out[safe], 1.0);
        let held = state_spec().index_of("obj4_place").expect("element");
        assert_eq!(out[held], 0.0, "bottle on the table");
    }
}

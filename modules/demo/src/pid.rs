//! A PID position controller.

use mca_core::*;

/// `u = kp e + ki \int e + kd d/dt(-x)`, derivative on the measurement so setpoint steps do not
/// kick; the integral stops growing while the output saturates (anti-windup). A stale
/// measurement or setpoint gives zero force: never push blind.
pub struct Pid {
    kp: f64,
    ki: f64,
    kd: f64,
    limit: f64,
    integral: f64,
    last_x: Option<f64>,
}

const SETPOINT: usize = 0;
const POSITION: usize = 0;
const FORCE: usize = 0;

fn gains(p: &ParamSet) -> Result<(f64, f64, f64, f64), ParamError> {
    Ok((p.f64("kp")?, p.f64("ki")?, p.f64("kd")?, p.f64("limit")?))
}

pub fn descriptor() -> ModuleDescriptor {
    ModuleDescriptor {
        type_name: "demo.pid",
        doc: "PID position controller: setpoint (control in) and position (sensor in) to force",
        params: vec![
            ParamSpec::f64("kp", 40.0, "proportional gain [N/m]").range(0.0, 1e4),
            ParamSpec::f64("ki", 10.0, "integral gain [N/(m s)]").range(0.0, 1e4),
            ParamSpec::f64("kd", 8.0, "derivative gain [N s/m]").range(0.0, 1e4),
            ParamSpec::f64("limit", 50.0, "force limit [N]").range(0.0, 1e5),
        ],
        build: |p| {
            let (kp, ki, kd, limit) = gains(p)?;
            Ok(Box::new(Pid {
                kp,
                ki,
                kd,
                limit,
                integral: 0.0,
                last_x: None,
            }))
        },
    }
}

impl Module for Pid {
    fn passes(&self) -> mca_core::Passes {
        mca_core::Passes::Control
    }

    fn interface(&self) -> Interface {
        Interface::new()
            .control_in(EdgeSpec::default().with("setpoint", "m"))
            .sensor_in(
                EdgeSpec::default()
                    .with("position", "m")
                    .with("velocity", "m/s"),
            )
            .control_out(EdgeSpec::default().with("force", "N"))
    }

    fn control(&mut self, c: &Cycle, io: &mut ControlIo<'_>) -> Result<(), ModuleError> {
        if io.sensor_in.is_stale(POSITION) || io.control_in.is_stale(SETPOINT) {
            self.integral = 0.0;
            self.last_x = None;
            io.control_out.set(FORCE, 0.0);
            return Ok(());
        }
        let x = io.sensor_in.get(POSITION);
        let e = io.control_in.get(SETPOINT) - x;
        let dt = c.dt().max(1e-6);
        let dx = self.last_x.map_or(0.0, |lx| (x - lx) / dt);
        self.last_x = Some(x);
        let unsat = self.kp * e + self.ki * self.integral - self.kd * dx;
        let u = unsat.clamp(-self.limit, self.limit);
        if u == unsat {
            self.integral += e * dt;
        }
        io.control_out.set(FORCE, u);
        Ok(())
    }

    fn param_changed(&mut self, _: &str, _: &ParamValue, p: &ParamSet) -> Result<(), ModuleError> {
        let (kp, ki, kd, limit) = gains(p).map_err(|e| ModuleError::failed(e.to_string()))?;
        (self.kp, self.ki, self.kd, self.limit) = (kp, ki, kd, limit);
        Ok(())
    }
}

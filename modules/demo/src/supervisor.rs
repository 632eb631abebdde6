//! The 10 Hz supervisor of the default demo: changes the setpoint, watches the tracking error.

use mca_core::*;

/// Alternates the setpoint between `low` and `high` every `hold` seconds and logs, once per
/// step, the setpoint, the measured position and the error, so the terminal shows the plant
/// following. Also publishes the tracking error on its sensor output.
pub struct Supervisor {
    low: f64,
    high: f64,
    hold: f64,
    log: bool,
    step: u64,
    trace: Option<Box<dyn BlackboardReader>>,
}

/// Peak speed over the plant's last second, from its `trace` blackboard (pairs of f64).
fn peak_speed(bytes: &[u8]) -> f64 {
    bytes
        .chunks_exact(16)
        .map(|pair| f64::from_ne_bytes(pair[8..16].try_into().unwrap_or([0; 8])).abs())
        .fold(0.0, f64::max)
}

pub fn descriptor() -> ModuleDescriptor {
    ModuleDescriptor {
        type_name: "demo.supervisor",
        doc: "square-wave setpoint between low and high; reports the tracking error",
        params: vec![
            ParamSpec::f64("low", -0.2, "first setpoint [m]").range(-100.0, 100.0),
            ParamSpec::f64("high", 0.3, "second setpoint [m]").range(-100.0, 100.0),
            ParamSpec::f64("hold", 2.0, "seconds per setpoint").range(0.1, 3600.0),
            ParamSpec::bool("log", true, "log setpoint and position every second"),
        ],
        build: |p| {
            Ok(Box::new(Supervisor {
                low: p.f64("low")?,
                high: p.f64("high")?,
                hold: p.f64("hold")?,
                log: p.bool("log")?,
                step: u64::MAX,
                trace: None,
            }))
        },
    }
}

impl Module for Supervisor {
    fn interface(&self) -> Interface {
        Interface::new()
            .sensor_in(EdgeSpec::default().with("position", "m"))
            .sensor_out(EdgeSpec::default().with("error", "m"))
            .control_out(EdgeSpec::default().with("setpoint", "m"))
            .reads("trace")
    }

    fn attach(&mut self, bb: &mut dyn BlackboardAccess) -> Result<(), ModuleError> {
        self.trace = Some(bb.reader("trace")?);
        Ok(())
    }

    fn sense(&mut self, _c: &Cycle, io: &mut SenseIo<'_>) -> Result<(), ModuleError> {
        let sp = if self.step.is_multiple_of(2) {
            self.low
        } else {
            self.high
        };
        io.sensor_out.set(0, sp - io.sensor_in.get(0));
        Ok(())
    }

    fn control(&mut self, c: &Cycle, io: &mut ControlIo<'_>) -> Result<(), ModuleError> {
        let step = (c.t() / self.hold) as u64;
        let sp = if step.is_multiple_of(2) {
            self.low
        } else {
            self.high
        };
        io.control_out.set(0, sp);
        let sec = c.t() as u64;
        let every_second = (c.t() - sec as f64) < c.dt();
        if self.log && every_second && c.count > 0 {
            if io.sensor_in.is_stale(0) {
                tracing::warn!(t = sec, setpoint = sp, "position input is stale");
            } else {
                let x = io.sensor_in.get(0);
                let trace = match self.trace.as_mut().and_then(|r| r.latest()) {
                    Some(v) => format!(
                        " peak_speed={:.3} m/s (trace v{} {:.0} ms old)",
                        peak_speed(v.bytes),
                        v.version,
                        v.age.as_secs_f64() * 1e3
                    ),
                    None => String::new(),
                };
                tracing::info!(
                    "t={sec:>3}s setpoint={sp:+.3} m position={x:+.3} m error={:+.3} m{trace}",
                    sp - x
                );
            }
        }
        self.step = step;
        Ok(())
    }

    fn param_changed(&mut self, _: &str, _: &ParamValue, p: &ParamSet) -> Result<(), ModuleError> {
        let get = |n| p.f64(n).map_err(|e| ModuleError::failed(e.to_string()));
        self.low = get("low")?;
        self.high = get("high")?;
        self.hold = get("hold")?;
        self.log = p
            .bool("log")
            .map_err(|e| ModuleError::failed(e.to_string()))?;
        Ok(())
    }
}

//! A simulated plant: a mass on a damped slide with end stops.

use mca_core::*;
use rand::SeedableRng;
use rand::rngs::SmallRng;
use rand_distr::{Distribution, Normal};

/// `m x'' = f - b x'`, integrated semi-implicitly at the thread's cycle time, position limited
/// to `[-limit, limit]`. Sensor output carries position and velocity with Gaussian noise.
pub struct Plant {
    /// Positions and velocities of the last [`TRACE_LEN`] cycles, written to the `trace`
    /// blackboard every [`TRACE_EVERY`] cycles when the config binds it.
    trace: Vec<[f64; 2]>,
    trace_at: usize,
    trace_out: Option<Box<dyn BlackboardWriter>>,
    mass: f64,
    damping: f64,
    limit: f64,
    noise: Normal<f64>,
    rng: SmallRng,
    x: f64,
    v: f64,
}

/// Samples in the trace blackboard (one second at 1 kHz).
pub const TRACE_LEN: usize = 1000;
/// Bytes of the trace blackboard: TRACE_LEN (position, velocity) pairs of f64, oldest first.
pub const TRACE_BYTES: usize = TRACE_LEN * 16;
const TRACE_EVERY: u64 = 100;

const F_IN: usize = 0;
const X_OUT: usize = 0;
const V_OUT: usize = 1;

pub fn descriptor() -> ModuleDescriptor {
    ModuleDescriptor {
        type_name: "demo.plant",
        doc: "simulated mass on a damped slide: force in, noisy position and velocity out",
        params: vec![
            ParamSpec::f64("mass", 1.0, "moving mass [kg]").range(0.01, 1000.0),
            ParamSpec::f64("damping", 2.0, "viscous damping [N s/m]").range(0.0, 1000.0),
            ParamSpec::f64("limit", 1.0, "end stops at +-limit [m]").range(0.01, 100.0),
            ParamSpec::f64("noise", 0.001, "std. deviation of the position noise [m]")
                .range(0.0, 1.0),
            ParamSpec::i64("seed", 1, "noise seed").startup_only(),
        ],
        build: |p| {
            let noise = Normal::new(0.0, p.f64("noise")?)
                .map_err(|e| BuildError::Invalid(e.to_string()))?;
            Ok(Box::new(Plant {
                trace: vec![[0.0; 2]; TRACE_LEN],
                trace_at: 0,
                trace_out: None,
                mass: p.f64("mass")?,
                damping: p.f64("damping")?,
                limit: p.f64("limit")?,
                noise,
                rng: SmallRng::seed_from_u64(p.i64("seed")? as u64),
                x: 0.0,
                v: 0.0,
            }))
        },
    }
}

impl Module for Plant {
    fn passes(&self) -> mca_core::Passes {
        mca_core::Passes::Sense
    }

    fn interface(&self) -> Interface {
        Interface::new()
            .control_in(EdgeSpec::default().with("force", "N"))
            .sensor_out(
                EdgeSpec::default()
                    .with("position", "m")
                    .with("velocity", "m/s"),
            )
            .writes("trace", TRACE_BYTES)
    }

    fn attach(&mut self, bb: &mut dyn BlackboardAccess) -> Result<(), ModuleError> {
        self.trace_out = Some(bb.writer("trace")?);
        Ok(())
    }

    fn sense(&mut self, c: &Cycle, io: &mut SenseIo<'_>) -> Result<(), ModuleError> {
        // A stale force command means the controller is gone: the plant coasts (force 0).
        let f = if io.control_in.is_stale(F_IN) {
            0.0
        } else {
            io.control_in.get(F_IN)
        };
        let dt = c.dt();
        self.v += dt * (f - self.damping * self.v) / self.mass;
        self.x += dt * self.v;
        if self.x.abs() > self.limit {
            self.x = self.x.clamp(-self.limit, self.limit);
            self.v = 0.0;
        }
        let n = self.noise.sample(&mut self.rng);
        io.sensor_out.set(X_OUT, self.x + n);
        io.sensor_out.set(V_OUT, self.v);
        self.trace[self.trace_at] = [self.x + n, self.v];
        self.trace_at = (self.trace_at + 1) % TRACE_LEN;
        if c.count % TRACE_EVERY == TRACE_EVERY - 1
            && let Some(w) = self.trace_out.as_mut()
        {
            let (older, newer) = self.trace.split_at(self.trace_at);
            w.write(&mut |area: &mut [u8]| {
                let ordered = newer.iter().chain(older).flat_map(|p| p.iter());
                for (chunk, v) in area.chunks_exact_mut(8).zip(ordered) {
                    chunk.copy_from_slice(&v.to_ne_bytes());
                }
            })?;
        }
        Ok(())
    }

    fn param_changed(&mut self, _: &str, _: &ParamValue, p: &ParamSet) -> Result<(), ModuleError> {
        self.mass = p
            .f64("mass")
            .map_err(|e| ModuleError::failed(e.to_string()))?;
        self.damping = p
            .f64("damping")
            .map_err(|e| ModuleError::failed(e.to_string()))?;
        self.limit = p
            .f64("limit")
            .map_err(|e| ModuleError::failed(e.to_string()))?;
        let sd = p
            .f64("noise")
            .map_err(|e| ModuleError::failed(e.to_string()))?;
        self.noise = Normal::new(0.0, sd).map_err(|e| ModuleError::failed(e.to_string()))?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    #[test]
    fn constant_force_reaches_terminal_velocity() {
        let mut p = ParamSet::defaults(&descriptor().params);
        p.set("noise", ParamValue::F64(0.0)).unwrap();
        p.set("limit", ParamValue::F64(100.0)).unwrap();
        let mut m = (descriptor().build)(&p).unwrap();
        let cin = [4.0];
        let stale = [false];
        let mut out = [0.0; 2];
        for i in 0..20_000 {
            let c = Cycle {
                count: i,
                now: Duration::from_millis(i),
                period: Duration::from_millis(1),
            };
            let mut io = SenseIo {
                sensor_in: EdgeIn::new(&[], &[]),
                control_in: EdgeIn::new(&cin, &stale),
                sensor_out: EdgeOut::new(&mut out),
            };
            m.sense(&c, &mut io).unwrap();
        }
        // f = b v at steady state: v = 4 / 2.
        assert!((out[V_OUT] - 2.0).abs() < 1e-3, "v = {}", out[V_OUT]);
    }
}

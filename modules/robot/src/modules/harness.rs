//! Drives a module by hand, with plain vectors as its edges: how the module logic of this crate
//! and of the planner crate is tested without a part runtime. Inputs start stale, as in a part
//! whose producers have not written yet.

use std::time::Duration;

use mca_core::{
    ControlIo, Cycle, EdgeIn, EdgeKind, EdgeOut, Interface, Module, ModuleError, SenseIo,
};

/// One module and its four edges.
pub struct Harness {
    pub module: Box<dyn Module>,
    pub iface: Interface,
    pub control_in: Vec<f64>,
    pub control_in_stale: Vec<bool>,
    pub sensor_in: Vec<f64>,
    pub sensor_in_stale: Vec<bool>,
    pub control_out: Vec<f64>,
    pub sensor_out: Vec<f64>,
}

/// The cycle `count` of a thread with the given period.
pub fn cycle(count: u64, period: Duration) -> Cycle {
    Cycle {
        count,
        now: period * count as u32,
        period,
    }
}

impl Harness {
    pub fn new(module: Box<dyn Module>) -> Harness {
        let iface = module.interface();
        Harness {
            control_in: vec![0.0; iface.control_in.width()],
            control_in_stale: vec![true; iface.control_in.width()],
            sensor_in: vec![0.0; iface.sensor_in.width()],
            sensor_in_stale: vec![true; iface.sensor_in.width()],
            control_out: vec![0.0; iface.control_out.width()],
            sensor_out: vec![0.0; iface.sensor_out.width()],
            module,
            iface,
        }
    }

    /// Index of a named element of an edge.
    pub fn index(&self, kind: EdgeKind, name: &str) -> Option<usize> {
        self.iface.edge(kind).index_of(name)
    }

    /// Copies `values` into the control input from element `at`, marking them fresh.
    pub fn feed_control(&mut self, at: usize, values: &[f64]) {
        let end = (at + values.len()).min(self.control_in.len());
        self.control_in[at..end].copy_from_slice(&values[..end - at]);
        self.control_in_stale[at..end]
            .iter_mut()
            .for_each(|s| *s = false);
    }

    /// Copies `values` into the sensor input from element `at`, marking them fresh.
    pub fn feed_sensor(&mut self, at: usize, values: &[f64]) {
        let end = (at + values.len()).min(self.sensor_in.len());
        self.sensor_in[at..end].copy_from_slice(&values[..end - at]);
        self.sensor_in_stale[at..end]
            .iter_mut()
            .for_each(|s| *s = false);
    }

    /// Marks the whole control input stale (its producer is gone).
    pub fn control_gone(&mut self) {
        self.control_in_stale.iter_mut().for_each(|s| *s = true);
    }

    pub fn sense(&mut self, c: &Cycle) -> Result<(), ModuleError> {
        let mut io = SenseIo {
            sensor_in: EdgeIn::new(&self.sensor_in, &self.sensor_in_stale),
            control_in: EdgeIn::new(&self.control_in, &self.control_in_stale),
            sensor_out: EdgeOut::new(&mut self.sensor_out),
        };
        self.module.sense(c, &mut io)
    }

    pub fn control(&mut self, c: &Cycle) -> Result<(), ModuleError> {
        let mut io = ControlIo {
            control_in: EdgeIn::new(&self.control_in, &self.control_in_stale),
            sensor_in: EdgeIn::new(&self.sensor_in, &self.sensor_in_stale),
            sensor_out: &self.sensor_out,
            control_out: EdgeOut::new(&mut self.control_out),
        };
        self.module.control(c, &mut io)
    }
}

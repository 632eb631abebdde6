//! Module types for trying blackboards in a system without writing code:
//!
//! * `blackboard.pattern_writer` writes port `area` (`size` bytes) every control pass with the
//!   [`pattern`](crate::pattern) of the next version. Sensor output: `version` (the version
//!   it published last, as f64).
//! * `blackboard.pattern_reader` reads port `area` every sense pass and checks every version.
//!   Sensor output: `version` (latest seen, 0 before the first), `age` (s), `size` (bytes),
//!   `torn` (versions whose words disagreed or did not match their version number: must stay 0).

use mca_core::{
    BlackboardAccess, BlackboardReader, BlackboardWriter, BuildError, ControlIo, Cycle, EdgeSpec,
    Interface, Module, ModuleDescriptor, ModuleError, ParamSpec, Registry, RegistryError, SenseIo,
};

use crate::pattern;

const MAX_SIZE: f64 = 256.0 * 1024.0 * 1024.0;

struct PatternWriter {
    size: usize,
    writer: Option<Box<dyn BlackboardWriter>>,
    version: u64,
}

impl Module for PatternWriter {
    fn interface(&self) -> Interface {
        Interface::new()
            .sensor_out(EdgeSpec::new(["version"]))
            .writes("area", self.size)
    }

    fn attach(&mut self, blackboards: &mut dyn BlackboardAccess) -> Result<(), ModuleError> {
        self.writer = Some(blackboards.writer("area")?);
        Ok(())
    }

    fn sense(&mut self, _cycle: &Cycle, io: &mut SenseIo<'_>) -> Result<(), ModuleError> {
        io.sensor_out.set(0, self.version as f64);
        Ok(())
    }

    fn control(&mut self, _cycle: &Cycle, _io: &mut ControlIo<'_>) -> Result<(), ModuleError> {
        let Some(w) = self.writer.as_mut() else {
            return Err(ModuleError::fatal("port 'area' was never attached"));
        };
        // Versions count successful writes, so the next one is always the last plus one.
        let next = self.version + 1;
        self.version = w.write(&mut |area| pattern::fill(area, next))?;
        Ok(())
    }
}

struct PatternReader {
    reader: Option<Box<dyn BlackboardReader>>,
    last: u64,
    torn: u64,
}

impl Module for PatternReader {
    fn interface(&self) -> Interface {
        let mut out = EdgeSpec::new(["version", "age", "size", "torn"]);
        out.elements[1].unit = Some("s".into());
        out.elements[2].unit = Some("B".into());
        Interface::new().sensor_out(out).reads("area")
    }

    fn attach(&mut self, blackboards: &mut dyn BlackboardAccess) -> Result<(), ModuleError> {
        self.reader = Some(blackboards.reader("area")?);
        Ok(())
    }

    fn sense(&mut self, _cycle: &Cycle, io: &mut SenseIo<'_>) -> Result<(), ModuleError> {
        let Some(r) = self.reader.as_mut() else {
            return Err(ModuleError::fatal("port 'area' was never attached"));
        };
        if let Some(v) = r.latest() {
            if v.version != self.last {
                let ok =
                    pattern::check(v.bytes).is_some_and(|p| v.bytes.len() < 8 || p == v.version);
                self.torn += u64::from(!ok);
                self.last = v.version;
            }
            io.sensor_out.set(1, v.age.as_secs_f64());
            io.sensor_out.set(2, v.bytes.len() as f64);
        }
        io.sensor_out.set(0, self.last as f64);
        io.sensor_out.set(3, self.torn as f64);
        Ok(())
    }
}

/// Registers `blackboard.pattern_writer` and `blackboard.pattern_reader`.
pub fn register(r: &mut Registry) -> Result<(), RegistryError> {
    r.register(ModuleDescriptor {
        type_name: "blackboard.pattern_writer",
        doc: "writes a checkable pattern (the version in every word) to blackboard port 'area' every cycle",
        params: vec![ParamSpec::i64("size", 4096, "area size in bytes").range(1.0, MAX_SIZE).startup_only()],
        build: |p| {
            let size = p.i64("size")?;
            let size = usize::try_from(size).map_err(|_| BuildError::Invalid(format!("size {size} is not a byte count")))?;
            Ok(Box::new(PatternWriter { size, writer: None, version: 0 }))
        },
    })?;
    r.register(ModuleDescriptor {
        type_name: "blackboard.pattern_reader",
        doc: "reads blackboard port 'area', reports version, age and size, counts torn versions",
        params: vec![],
        build: |_| {
            Ok(Box::new(PatternReader {
                reader: None,
                last: 0,
                torn: 0,
            }))
        },
    })?;
    Ok(())
}

//! The tactile chain as `mca_core` modules, three types wired sensor edge to sensor edge:
//!
//! * `tactile.sensor` (simulated DSAMOD-6 on demand, or replay) — sensor_out: `seq` (frame
//!   counter, +1 per new frame), `t` (frame time, s), `busy` (1 while a requested item plays or
//!   a live finger touches), `queued` (items waiting), `done_seq` (+1 per finished item: its
//!   script and the `gap` after it), `cell0` .. `cell{rows*cols-1}` (row-major raw values).
//!   Text requests (`mca admin request sensor '...'`) write on the pad, see [`crate::Pad`]:
//!   `play NAME [NAME ...]`, `draw FINGER X,Y [X,Y ...] [over SECONDS]`, `touch FINGER X Y`,
//!   `move FINGER X Y`, `lift FINGER`, `clear`, `status`. The `gesture` parameter plays in a
//!   loop while nothing is requested (`none`: idle until asked). With `blackboard = true` every
//!   frame also goes to the blackboard port `frames` ([`encode_frame_board`] layout).
//! * `tactile.contacts` (image processing + tracking) — sensor_in: the sensor's edge;
//!   sensor_out: `seq` (input frame counter), `count` (confirmed contacts, may exceed the
//!   slots; a new contact counts once seen in `confirm_frames` consecutive frames, so cell
//!   noise over the threshold does not make an untouched pad report touches),
//!   then per slot i < `max_contacts`: `x{i}`, `y{i}` (centroid, cells), `pressure{i}` (peak
//!   over full scale, 0-1), `area{i}` (m00), `size{i}` (axis a, cells), `id{i}` (track id) and
//!   `valid{i}` (1 = slot holds a contact, 0 = empty). The strongest contacts get the slots.
//! * `tactile.recognizer` (paths, symbol end, classification) — sensor_in: the contacts edge;
//!   sensor_out: `symbol` (a [`SymbolKind`] id: 0 unknown, 1 prismatic2 ... 12 stop, 13 single
//!   stroke), `seq` (+1 for every finished symbol, so equal ids in a row stay distinguishable),
//!   `active` (1 while a symbol is being entered), then the [`SymbolFeatures`]: `fingers`,
//!   `pressure`, `duration` (s), `speed` (mm/s), `length` (mm), `direction` (rad), `arc_angle`
//!   (rad), `spread_start`, `spread_end`, `size` (mm), `x`, `y` (mm); then the live primary
//!   contact [`LIVE_OUT`]: `touching`, `cx`, `cy` (cells), `cpressure`.
//!
//! Port names are resolved to indices when a module is built; cycles only index slices.

use std::path::PathBuf;

use mca_core::{
    BlackboardAccess, BlackboardWriter, BuildError, Cycle, EdgeSpec, Interface, Module,
    ModuleDescriptor, ModuleError, ParamSet, ParamSpec, ParamValue, Registry, RegistryError,
    SenseIo,
};

use crate::classify::{ClassifierParams, SymbolFeatures, SymbolKind, classify};
use crate::frame::{Frame, Geometry};
use crate::image::{Contact, ContactExtractor, DEFAULT_THRESHOLD, ImageParams};
use crate::pad::{Pad, PadCommand};
use crate::path::{AssemblerParams, Symbol, SymbolAssembler};
use crate::record::Recording;
use crate::sim::SimConfig;
use crate::source::{Reading, ReplaySource, Sample, TactileSource};
use crate::stroke::StrokeParams;
use crate::synth::Variation;
use crate::track::{DEFAULT_CONFIRM_FRAMES, TrackedContact, Tracker, TrackerParams};

/// Registers `tactile.sensor`, `tactile.contacts` and `tactile.recognizer`.
pub fn register(r: &mut Registry) -> Result<(), RegistryError> {
    r.register(ModuleDescriptor {
        type_name: "tactile.sensor",
        doc: "tactile sensor: simulated DSAMOD-6 playing a gesture, or replay of a recording",
        params: sensor_params(),
        build: |p| Ok(Box::new(SensorModule::new(p)?)),
    })?;
    r.register(ModuleDescriptor {
        type_name: "tactile.contacts",
        doc: "tactile image processing (watershed, moments) and contact tracking",
        params: contacts_params(),
        build: |p| Ok(Box::new(ContactsModule::new(p)?)),
    })?;
    r.register(ModuleDescriptor {
        type_name: "tactile.recognizer",
        doc: "contact paths to multi-finger symbols (Table 4.1 rules) with their features",
        params: recognizer_params(),
        build: |p| Ok(Box::new(RecognizerModule::new(p)?)),
    })?;
    Ok(())
}

fn geometry_params() -> Vec<ParamSpec> {
    vec![
        ParamSpec::i64("rows", 12, "cell rows of the sensor")
            .range(1.0, 256.0)
            .startup_only(),
        ParamSpec::i64("cols", 16, "cell columns of the sensor")
            .range(1.0, 256.0)
            .startup_only(),
        ParamSpec::f64("pitch_mm", 6.0, "distance between cell centres, mm").range(0.01, 100.0),
        ParamSpec::f64("max_value", 4095.0, "full-scale cell value").range(1.0, 65535.0),
    ]
}

fn geometry(p: &ParamSet) -> Result<Geometry, BuildError> {
    Ok(Geometry {
        rows: p.i64("rows")? as usize,
        cols: p.i64("cols")? as usize,
        pitch_mm: p.f64("pitch_mm")?,
        max_value: p.f64("max_value")?,
    })
}

// ---- tactile.sensor ----------------------------------------------------------------------

fn sensor_params() -> Vec<ParamSpec> {
    let mut v = geometry_params();
    v.extend([
        ParamSpec::str(
            "replay",
            "",
            "recording to replay (CSV or .bin); empty = simulated DSAMOD-6",
        )
        .startup_only(),
        ParamSpec::str(
            "gesture",
            "prismatic2",
            "symbol the simulator plays in a loop while no request is pending, or 'none'",
        ),
        ParamSpec::f64(
            "pressure_kpa",
            70.0,
            "finger pressure of the simulated gesture, kPa",
        )
        .range(1.0, 250.0),
        ParamSpec::f64("duration", 0.8, "duration of the simulated gesture, s").range(0.05, 10.0),
        ParamSpec::f64(
            "gap",
            0.8,
            "pause after each requested item, s (lets recognisers finish before the next)",
        )
        .range(0.0, 10.0),
        ParamSpec::f64("noise", 8.0, "simulated cell noise, standard deviation")
            .range(0.0, 1000.0)
            .startup_only(),
        ParamSpec::f64("frame_rate", 50.0, "simulated frames per second")
            .range(1.0, 1000.0)
            .startup_only(),
        ParamSpec::i64("seed", 1, "random seed of the simulation").startup_only(),
        ParamSpec::bool(
            "blackboard",
            false,
            "also write every frame to the blackboard port 'frames'",
        )
        .startup_only(),
    ]);
    v
}

/// The blackboard port `tactile.sensor` writes frames to (parameter `blackboard = true`).
pub const FRAMES_PORT: &str = "frames";

/// Bytes of the frame header on the `frames` blackboard: `seq` (u64), `t` (f64, s), `rows`,
/// `cols` (u32), all little-endian; the cells follow row-major as u16.
pub const FRAME_HEADER: usize = 24;

/// Size of the `frames` blackboard for a geometry.
pub fn frame_board_size(g: &Geometry) -> usize {
    FRAME_HEADER + 2 * g.cells()
}

/// Writes one frame in the `frames` blackboard layout into `area` (cells clamped to u16).
pub fn encode_frame_board(seq: u64, t: f64, f: &Frame, area: &mut [u8]) {
    let g = f.geometry;
    let mut head = [0u8; FRAME_HEADER];
    head[..8].copy_from_slice(&seq.to_le_bytes());
    head[8..16].copy_from_slice(&t.to_le_bytes());
    head[16..20].copy_from_slice(&(g.rows as u32).to_le_bytes());
    head[20..24].copy_from_slice(&(g.cols as u32).to_le_bytes());
    let n = head.len().min(area.len());
    area[..n].copy_from_slice(&head[..n]);
    let cells = area.get_mut(FRAME_HEADER..).unwrap_or_default();
    for (dst, v) in cells.chunks_exact_mut(2).zip(&f.values) {
        dst.copy_from_slice(&(v.round().clamp(0.0, 65535.0) as u16).to_le_bytes());
    }
}

/// Reads the `frames` blackboard: `(seq, t, rows, cols, cells)`; `None` when the bytes are
/// shorter than their header says.
pub fn decode_frame_board(bytes: &[u8]) -> Option<(u64, f64, usize, usize, Vec<f64>)> {
    let u64_at = |i: usize| Some(u64::from_le_bytes(bytes.get(i..i + 8)?.try_into().ok()?));
    let u32_at = |i: usize| Some(u32::from_le_bytes(bytes.get(i..i + 4)?.try_into().ok()?));
    let seq = u64_at(0)?;
    let t = f64::from_bits(u64_at(8)?);
    let (rows, cols) = (u32_at(16)? as usize, u32_at(20)? as usize);
    let cells = bytes.get(FRAME_HEADER..FRAME_HEADER + 2 * rows.checked_mul(cols)?)?;
    let values = cells
        .chunks_exact(2)
        .map(|c| f64::from(u16::from_le_bytes([c[0], c[1]])))
        .collect();
    Some((seq, t, rows, cols, values))
}

struct SensorModule {
    geometry: Geometry,
    replay: Option<PathBuf>,
    source: Option<ReplaySource>,
    pad: Pad,
    gesture: Option<SymbolKind>,
    variation: Variation,
    use_board: bool,
    board: Option<Box<dyn BlackboardWriter>>,
    seq: u64,
    i_seq: usize,
    i_t: usize,
    i_busy: usize,
    i_queued: usize,
    i_done: usize,
    i_cell0: usize,
}

fn parse_gesture(name: &str) -> Result<Option<SymbolKind>, String> {
    if name == "none" {
        return Ok(None);
    }
    SymbolKind::from_name(name)
        .filter(|k| SymbolKind::GESTURES.contains(k))
        .map(Some)
        .ok_or_else(|| {
            let known: Vec<&str> = SymbolKind::GESTURES.iter().map(|k| k.name()).collect();
            format!(
                "unknown gesture '{name}' (known: none, {})",
                known.join(", ")
            )
        })
}

impl SensorModule {
    fn new(p: &ParamSet) -> Result<SensorModule, BuildError> {
        let geometry = geometry(p)?;
        let replay = Some(p.str("replay")?)
            .filter(|s| !s.is_empty())
            .map(PathBuf::from);
        let spec = sensor_spec(&geometry);
        let index = |n: &str| {
            spec.index_of(n)
                .ok_or_else(|| BuildError::Invalid(format!("no element {n}")))
        };
        let sim = SimConfig {
            geometry,
            noise: p.f64("noise")?,
            frame_rate: p.f64("frame_rate")?,
            seed: p.i64("seed")? as u64,
            ..SimConfig::default()
        };
        let variation = Variation {
            pressure_kpa: p.f64("pressure_kpa")?,
            duration_s: p.f64("duration")?,
            scale: 1.0,
            seed: p.i64("seed")? as u64,
        };
        let mut m = SensorModule {
            geometry,
            replay,
            source: None,
            pad: Pad::new(sim, variation),
            gesture: parse_gesture(p.str("gesture")?).map_err(BuildError::Invalid)?,
            variation,
            use_board: p.bool("blackboard")?,
            board: None,
            seq: 0,
            i_seq: index("seq")?,
            i_t: index("t")?,
            i_busy: index("busy")?,
            i_queued: index("queued")?,
            i_done: index("done_seq")?,
            i_cell0: index("cell0")?,
        };
        m.pad.gap = p.f64("gap")?;
        m.reloop();
        Ok(m)
    }

    fn reloop(&mut self) {
        self.pad.set_variation(self.variation);
        let item = self.gesture.and_then(|k| self.pad.item(k.name()).ok());
        self.pad.set_loop(item);
    }

    fn publish(&mut self, t: f64, io: &mut SenseIo<'_>) -> Result<(), ModuleError> {
        self.seq += 1;
        io.sensor_out.set(self.i_seq, self.seq as f64);
        io.sensor_out.set(self.i_t, t);
        Ok(())
    }
}

fn sensor_spec(g: &Geometry) -> EdgeSpec {
    let mut names: Vec<String> = ["seq", "t", "busy", "queued", "done_seq"]
        .iter()
        .map(|s| s.to_string())
        .collect();
    names.extend((0..g.cells()).map(|i| format!("cell{i}")));
    EdgeSpec::new(names)
}

impl Module for SensorModule {
    fn passes(&self) -> mca_core::Passes {
        mca_core::Passes::Sense
    }

    fn interface(&self) -> Interface {
        let i = Interface::new().sensor_out(sensor_spec(&self.geometry));
        if self.use_board {
            i.writes(FRAMES_PORT, frame_board_size(&self.geometry))
        } else {
            i
        }
    }

    fn init(&mut self) -> Result<(), ModuleError> {
        if let Some(path) = &self.replay {
            let rec = Recording::load(path).map_err(|e| ModuleError::fatal(e.to_string()))?;
            let (g, want) = (rec.geometry, self.geometry);
            if (g.rows, g.cols) != (want.rows, want.cols) {
                return Err(ModuleError::fatal(format!(
                    "{}: {} x {} cells, the module is configured for {} x {}",
                    path.display(),
                    g.rows,
                    g.cols,
                    want.rows,
                    want.cols
                )));
            }
            self.source = Some(ReplaySource::new(rec));
        }
        Ok(())
    }

    fn attach(&mut self, blackboards: &mut dyn BlackboardAccess) -> Result<(), ModuleError> {
        if self.use_board {
            match blackboards.writer(FRAMES_PORT) {
                Ok(w) => self.board = Some(w),
                Err(e) => tracing::warn!("no frames blackboard ({e}): frames go on the edge only"),
            }
        }
        Ok(())
    }

    fn request(&mut self, text: &str) -> Result<String, ModuleError> {
        if let Some(path) = &self.replay {
            return Err(ModuleError::failed(format!(
                "replaying {}: the pad takes requests only when it simulates (replay = \"\")",
                path.display()
            )));
        }
        let cmd = PadCommand::parse(text).map_err(ModuleError::failed)?;
        self.pad.request(cmd).map_err(ModuleError::failed)
    }

    fn sense(&mut self, cycle: &Cycle, io: &mut SenseIo<'_>) -> Result<(), ModuleError> {
        if self.replay.is_some() && self.source.is_none() {
            self.init()?;
        }
        let frame: Option<(f64, &Frame)> = match self.source.as_mut() {
            Some(src) => match src
                .poll(cycle.t())
                .map_err(|e| ModuleError::failed(e.to_string()))?
            {
                Some(Reading {
                    t,
                    sample: Sample::Frame(f),
                }) => Some((t, f)),
                _ => None,
            },
            None => self.pad.poll(cycle.t()),
        };
        let Some((t, f)) = frame else {
            return Ok(());
        };
        let out = io.sensor_out.values_mut();
        let n = f.values.len().min(out.len().saturating_sub(self.i_cell0));
        out[self.i_cell0..self.i_cell0 + n].copy_from_slice(&f.values[..n]);
        if let Some(w) = self.board.as_mut() {
            let seq = self.seq + 1;
            w.write(&mut |area: &mut [u8]| encode_frame_board(seq, t, f, area))?;
        }
        self.publish(t, io)?;
        let st = self.pad.status();
        io.sensor_out.set(self.i_busy, f64::from(u8::from(st.busy)));
        io.sensor_out.set(self.i_queued, st.queued as f64);
        io.sensor_out.set(self.i_done, st.done_seq as f64);
        Ok(())
    }

    fn param_changed(
        &mut self,
        name: &str,
        _v: &ParamValue,
        p: &ParamSet,
    ) -> Result<(), ModuleError> {
        let err = |e: mca_core::ParamError| ModuleError::failed(e.to_string());
        if matches!(name, "gesture" | "pressure_kpa" | "duration") && self.replay.is_none() {
            self.gesture =
                parse_gesture(p.str("gesture").map_err(err)?).map_err(ModuleError::failed)?;
            self.variation.pressure_kpa = p.f64("pressure_kpa").map_err(err)?;
            self.variation.duration_s = p.f64("duration").map_err(err)?;
            self.reloop();
        }
        if name == "gap" {
            self.pad.gap = p.f64("gap").map_err(err)?;
        }
        Ok(())
    }
}

// ---- tactile.contacts --------------------------------------------------------------------

fn contacts_params() -> Vec<ParamSpec> {
    let mut v = geometry_params();
    v.extend([
        ParamSpec::f64(
            "threshold",
            DEFAULT_THRESHOLD,
            "noise threshold: cells at or below are background",
        )
        .range(0.0, 65535.0),
        ParamSpec::f64(
            "gate_cells",
            TrackerParams::default().gate_cells,
            "tracking gate, cells",
        )
        .range(0.1, 100.0),
        ParamSpec::i64("max_missed", 2, "frames a track survives without a contact")
            .range(0.0, 100.0),
        ParamSpec::i64(
            "confirm_frames",
            i64::from(DEFAULT_CONFIRM_FRAMES),
            "consecutive frames a new contact must be seen before it is reported (noise blips are not)",
        )
        .range(1.0, 100.0),
        ParamSpec::i64("max_contacts", 5, "contact slots on the output edge")
            .range(1.0, 64.0)
            .startup_only(),
    ]);
    v
}

const FIELDS: [&str; 7] = ["x", "y", "pressure", "area", "size", "id", "valid"];

/// One contact slot of a `tactile.contacts` edge, `field(k)` giving the k-th of its elements
/// (`x y pressure area size id valid`); `None` for an empty slot. Every reader of the edge (the
/// recogniser here, the language's live modes) decodes a slot with this one function.
pub fn contact_from_slot(field: impl Fn(usize) -> f64) -> Option<TrackedContact> {
    if field(6) < 0.5 {
        return None;
    }
    Some(TrackedContact {
        id: field(5) as u32,
        contact: Contact {
            x: field(0),
            y: field(1),
            peak: field(2),
            area: field(3),
            eccentricity: 0.0,
            eccentricity_moments: 0.0,
            axis_a: field(4),
            angle: 0.0,
            pixels: 0,
        },
    })
}

fn contact_spec(n: usize) -> EdgeSpec {
    let mut names = vec!["seq".to_string(), "count".to_string()];
    for i in 0..n {
        names.extend(FIELDS.iter().map(|f| format!("{f}{i}")));
    }
    EdgeSpec::new(names)
}

/// Element indices of a contacts edge, resolved once.
#[derive(Clone)]
struct ContactLayout {
    seq: usize,
    count: usize,
    /// Per slot, the index of each of [`FIELDS`].
    slots: Vec<[usize; 7]>,
}

impl ContactLayout {
    fn new(spec: &EdgeSpec, n: usize) -> Result<ContactLayout, BuildError> {
        let index = |name: &str| {
            spec.index_of(name)
                .ok_or_else(|| BuildError::Invalid(format!("contacts edge has no element {name}")))
        };
        let mut slots = Vec::with_capacity(n);
        for i in 0..n {
            let mut s = [0; 7];
            for (k, f) in FIELDS.iter().enumerate() {
                s[k] = index(&format!("{f}{i}"))?;
            }
            slots.push(s);
        }
        Ok(ContactLayout {
            seq: index("seq")?,
            count: index("count")?,
            slots,
        })
    }
}

struct ContactsModule {
    geometry: Geometry,
    image: ImageParams,
    extractor: ContactExtractor,
    tracker: Tracker,
    frame: Frame,
    last_seq: f64,
    layout: ContactLayout,
    in_seq: usize,
    in_cell0: usize,
    ranked: Vec<TrackedContact>,
}

impl ContactsModule {
    fn new(p: &ParamSet) -> Result<ContactsModule, BuildError> {
        let geometry = geometry(p)?;
        let n = p.i64("max_contacts")? as usize;
        let input = sensor_spec(&geometry);
        let missing = |e: &str| BuildError::Invalid(format!("sensor edge has no element {e}"));
        Ok(ContactsModule {
            geometry,
            image: ImageParams {
                threshold: p.f64("threshold")?,
            },
            extractor: ContactExtractor::new(),
            tracker: Tracker::new(tracker_params(p)?),
            frame: Frame::zeros(geometry),
            last_seq: 0.0,
            layout: ContactLayout::new(&contact_spec(n), n)?,
            in_seq: input.index_of("seq").ok_or_else(|| missing("seq"))?,
            in_cell0: input.index_of("cell0").ok_or_else(|| missing("cell0"))?,
            ranked: Vec::new(),
        })
    }
}

fn tracker_params(p: &ParamSet) -> Result<TrackerParams, mca_core::ParamError> {
    Ok(TrackerParams {
        gate_cells: p.f64("gate_cells")?,
        max_missed: p.i64("max_missed")? as u32,
        confirm_frames: p.i64("confirm_frames")? as u32,
    })
}

impl Module for ContactsModule {
    fn passes(&self) -> mca_core::Passes {
        mca_core::Passes::Sense
    }

    fn interface(&self) -> Interface {
        Interface::new()
            .sensor_in(sensor_spec(&self.geometry))
            .sensor_out(contact_spec(self.layout.slots.len()))
    }

    fn sense(&mut self, _cycle: &Cycle, io: &mut SenseIo<'_>) -> Result<(), ModuleError> {
        let seq = io.sensor_in.get(self.in_seq);
        if seq == self.last_seq || io.sensor_in.is_stale(self.in_seq) {
            return Ok(());
        }
        self.last_seq = seq;
        let cells = io.sensor_in.values();
        let n = self
            .frame
            .values
            .len()
            .min(cells.len().saturating_sub(self.in_cell0));
        self.frame.values[..n].copy_from_slice(&cells[self.in_cell0..self.in_cell0 + n]);
        let contacts = self.extractor.process(&self.frame, &self.image);
        let tracked = self.tracker.update(contacts);
        self.ranked.clear();
        self.ranked.extend_from_slice(tracked);
        // More contacts than slots: the strongest win; ties keep image order (stable sort).
        self.ranked
            .sort_by(|a, b| b.contact.peak.total_cmp(&a.contact.peak));
        let out = &mut io.sensor_out;
        out.set(self.layout.seq, seq);
        out.set(self.layout.count, tracked.len() as f64);
        let full = self.geometry.max_value;
        for (k, slot) in self.layout.slots.iter().enumerate() {
            let values = match self.ranked.get(k) {
                Some(tc) => {
                    let c = &tc.contact;
                    [
                        c.x,
                        c.y,
                        c.peak / full,
                        c.area,
                        c.axis_a,
                        f64::from(tc.id),
                        1.0,
                    ]
                }
                None => [0.0; 7],
            };
            for (i, v) in slot.iter().zip(values) {
                out.set(*i, v);
            }
        }
        Ok(())
    }

    fn param_changed(
        &mut self,
        _name: &str,
        _v: &ParamValue,
        p: &ParamSet,
    ) -> Result<(), ModuleError> {
        let err = |e: mca_core::ParamError| ModuleError::failed(e.to_string());
        self.image.threshold = p.f64("threshold").map_err(err)?;
        self.tracker.set_params(tracker_params(p).map_err(err)?);
        self.geometry.max_value = p.f64("max_value").map_err(err)?;
        Ok(())
    }
}

// ---- tactile.recognizer ------------------------------------------------------------------

fn recognizer_params() -> Vec<ParamSpec> {
    let (a, c, s) = (
        AssemblerParams::default(),
        ClassifierParams::default(),
        StrokeParams::default(),
    );
    vec![
        ParamSpec::i64("max_contacts", 5, "contact slots on the input edge")
            .range(1.0, 64.0)
            .startup_only(),
        ParamSpec::f64(
            "pitch_mm",
            6.0,
            "sensor pitch, mm (contacts arrive in cells)",
        )
        .range(0.01, 100.0),
        ParamSpec::f64(
            "symbol_gap",
            a.symbol_gap,
            "seconds without contact that end a symbol",
        )
        .range(0.0, 10.0),
        ParamSpec::i64("min_points", a.min_points as i64, "shorter paths are noise")
            .range(1.0, 1000.0),
        ParamSpec::f64(
            "line_k",
            s.line_k,
            "k of eq. 4.15 (line tolerance = chord / k)",
        )
        .range(1.0, 1000.0),
        ParamSpec::f64(
            "dp_epsilon_mm",
            s.dp_epsilon_mm,
            "polygon split threshold, mm",
        )
        .range(0.01, 100.0),
        ParamSpec::f64(
            "min_turn_deg",
            s.min_turn_deg,
            "smaller bends count as straight, deg",
        )
        .range(0.0, 90.0),
        ParamSpec::f64(
            "stationary_mm",
            s.stationary_mm,
            "radius of a held finger, mm",
        )
        .range(0.0, 100.0),
        ParamSpec::f64(
            "closed_ratio",
            s.closed_ratio,
            "chord / length below which a curve is closed",
        )
        .range(0.0, 1.0),
        ParamSpec::f64(
            "same_time_s",
            c.same_time_s,
            "paths starting within this time are simultaneous",
        )
        .range(0.0, 10.0),
        ParamSpec::f64(
            "direction_tol_deg",
            c.direction_tol_deg,
            "tolerance of 'one direction', deg",
        )
        .range(0.0, 90.0),
        ParamSpec::f64(
            "spread_change",
            c.spread_change,
            "relative spread change of isSmaller / isBigger",
        )
        .range(0.0, 1.0),
        ParamSpec::f64(
            "stop_min_axis_mm",
            c.stop_min_axis_mm,
            "axis a of a fist, mm",
        )
        .range(0.0, 1000.0),
    ]
}

fn recognizer_config(
    p: &ParamSet,
) -> Result<(f64, AssemblerParams, ClassifierParams), mca_core::ParamError> {
    let stroke = StrokeParams {
        line_k: p.f64("line_k")?,
        dp_epsilon_mm: p.f64("dp_epsilon_mm")?,
        min_turn_deg: p.f64("min_turn_deg")?,
        stationary_mm: p.f64("stationary_mm")?,
        closed_ratio: p.f64("closed_ratio")?,
    };
    Ok((
        p.f64("pitch_mm")?,
        AssemblerParams {
            symbol_gap: p.f64("symbol_gap")?,
            min_points: p.i64("min_points")? as usize,
        },
        ClassifierParams {
            stroke,
            same_time_s: p.f64("same_time_s")?,
            direction_tol_deg: p.f64("direction_tol_deg")?,
            spread_change: p.f64("spread_change")?,
            stop_min_axis_mm: p.f64("stop_min_axis_mm")?,
        },
    ))
}

/// The `tactile.recognizer` sensor_out element names, in order (translators wire against it):
/// the finished symbol's 15, then the live primary contact's 4 ([`LIVE_OUT`]).
pub const SYMBOL_OUT: [&str; 19] = [
    "symbol",
    "seq",
    "active",
    "fingers",
    "pressure",
    "duration",
    "speed",
    "length",
    "direction",
    "arc_angle",
    "spread_start",
    "spread_end",
    "size",
    "x",
    "y",
    "touching",
    "cx",
    "cy",
    "cpressure",
];

/// The live elements at the end of [`SYMBOL_OUT`], refreshed every frame: `touching` (contacts
/// on the sensor now), `cx`, `cy` (the primary contact, the one with the oldest track, in
/// cells), `cpressure` (its pressure, 0-1). They let the language see strokes while they are
/// drawn (button, indirect and direct modes) and feed a handwriting recogniser.
pub const LIVE_OUT: [&str; 4] = ["touching", "cx", "cy", "cpressure"];

struct RecognizerModule {
    n: usize,
    geometry: Geometry,
    assembler: SymbolAssembler,
    classifier: ClassifierParams,
    layout: ContactLayout,
    last_seq: f64,
    seq: u64,
    contacts: Vec<TrackedContact>,
    out: [usize; 19],
}

impl RecognizerModule {
    fn new(p: &ParamSet) -> Result<RecognizerModule, BuildError> {
        let n = p.i64("max_contacts")? as usize;
        let (pitch_mm, assembler, classifier) = recognizer_config(p)?;
        let spec = EdgeSpec::new(SYMBOL_OUT);
        let mut out = [0; 19];
        for (k, name) in SYMBOL_OUT.iter().enumerate() {
            out[k] = spec
                .index_of(name)
                .ok_or_else(|| BuildError::Invalid(format!("no element {name}")))?;
        }
        Ok(RecognizerModule {
            n,
            // Pressures arrive normalised to 0-1, so the full scale is 1.
            geometry: Geometry {
                rows: 0,
                cols: 0,
                pitch_mm,
                max_value: 1.0,
            },
            assembler: SymbolAssembler::new(assembler),
            classifier,
            layout: ContactLayout::new(&contact_spec(n), n)?,
            last_seq: 0.0,
            seq: 0,
            contacts: Vec::with_capacity(n),
            out,
        })
    }

    fn publish(&mut self, symbol: &Symbol, io: &mut SenseIo<'_>) {
        let r = classify(symbol, &self.classifier);
        self.seq += 1;
        let f: SymbolFeatures = r.features;
        let values = [
            f64::from(r.kind.id()),
            self.seq as f64,
            0.0,
            f.fingers as f64,
            f.pressure,
            f.duration,
            f.speed,
            f.length,
            f.direction,
            f.arc_angle,
            f.spread_start,
            f.spread_end,
            f.size,
            f.x,
            f.y,
        ];
        for (i, v) in self.out.iter().zip(values) {
            io.sensor_out.set(*i, v);
        }
    }
}

impl Module for RecognizerModule {
    fn passes(&self) -> mca_core::Passes {
        mca_core::Passes::Sense
    }

    fn interface(&self) -> Interface {
        Interface::new()
            .sensor_in(contact_spec(self.n))
            .sensor_out(EdgeSpec::new(SYMBOL_OUT))
    }

    fn sense(&mut self, cycle: &Cycle, io: &mut SenseIo<'_>) -> Result<(), ModuleError> {
        let seq = io.sensor_in.get(self.layout.seq);
        let fresh = seq != self.last_seq && !io.sensor_in.is_stale(self.layout.seq);
        let symbol = if fresh {
            self.last_seq = seq;
            self.contacts.clear();
            for slot in &self.layout.slots {
                self.contacts
                    .extend(contact_from_slot(|k| io.sensor_in.get(slot[k])));
            }
            io.sensor_out
                .set(self.out[2], f64::from(u8::from(!self.contacts.is_empty())));
            // The primary contact is the oldest track: slots are ranked by strength, and the
            // finger that started the stroke must keep driving it.
            let primary = self.contacts.iter().min_by_key(|c| c.id);
            let live = match primary {
                Some(c) => [
                    self.contacts.len() as f64,
                    c.contact.x,
                    c.contact.y,
                    c.contact.peak,
                ],
                None => [0.0; 4],
            };
            for (i, v) in self.out[15..].iter().zip(live) {
                io.sensor_out.set(*i, v);
            }
            self.assembler
                .push(cycle.t(), &self.contacts, &self.geometry)
        } else {
            self.assembler.idle(cycle.t())
        };
        if let Some(symbol) = symbol {
            self.publish(&symbol, io);
        }
        Ok(())
    }

    fn param_changed(
        &mut self,
        _name: &str,
        _v: &ParamValue,
        p: &ParamSet,
    ) -> Result<(), ModuleError> {
        let (pitch_mm, assembler, classifier) =
            recognizer_config(p).map_err(|e| ModuleError::failed(e.to_string()))?;
        self.geometry.pitch_mm = pitch_mm;
        self.assembler.set_params(assembler);
        self.classifier = classifier;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mca_core::{EdgeIn, EdgeOut};
    use std::time::Duration;

    fn build(r: &Registry, name: &str, set: &[(&str, ParamValue)]) -> Box<dyn Module> {
        let d = r.get(name).unwrap();
        let mut p = ParamSet::defaults(&d.params);
        for (k, v) in set {
            p.set(k, v.clone()).unwrap();
        }
        r.build(name, &p).unwrap()
    }

    /// Runs a sensor -> contacts -> recognizer chain at 1 kHz and collects symbol ids.
    fn chain(gesture: &str, seconds: f64) -> Vec<(f64, f64)> {
        let mut r = Registry::new();
        register(&mut r).unwrap();
        let mut modules = [
            build(
                &r,
                "tactile.sensor",
                &[("gesture", ParamValue::Str(gesture.into()))],
            ),
            build(&r, "tactile.contacts", &[]),
            build(&r, "tactile.recognizer", &[]),
        ];
        let widths: Vec<usize> = modules
            .iter()
            .map(|m| m.interface().sensor_out.width())
            .collect();
        let mut outs: Vec<Vec<f64>> = widths.iter().map(|w| vec![0.0; *w]).collect();
        for m in &mut modules {
            m.init().unwrap();
        }
        let mut seen = Vec::new();
        let mut last = 0.0;
        for i in 0..(seconds * 1000.0) as u64 {
            let cycle = Cycle {
                count: i,
                now: Duration::from_millis(i),
                period: Duration::from_millis(1),
            };
            for k in 0..3 {
                let input = if k == 0 {
                    Vec::new()
                } else {
                    outs[k - 1].clone()
                };
                let stale = vec![false; input.len()];
                let (ci, cs) = (Vec::<f64>::new(), Vec::<bool>::new());
                let mut io = SenseIo {
                    sensor_in: EdgeIn::new(&input, &stale),
                    control_in: EdgeIn::new(&ci, &cs),
                    sensor_out: EdgeOut::new(&mut outs[k]),
                };
                modules[k].sense(&cycle, &mut io).unwrap();
            }
            let (id, seq) = (outs[2][0], outs[2][1]);
            if seq != last {
                last = seq;
                seen.push((id, seq));
            }
        }
        seen
    }

    /// The system's tactile chain (config/system/tactile.toml: an idle pad, every other
    /// parameter at its default) on an untouched pad, cycled every `period_ms`. Returns the
    /// frames the sensor sent, the largest cell value seen, the contacts edge's largest
    /// `count`, the cycles the recogniser's live `touching` was set and its symbols.
    fn untouched(seconds: u64, period_ms: u64) -> (u64, f64, f64, u64, f64) {
        let mut r = Registry::new();
        register(&mut r).unwrap();
        let mut modules = [
            build(
                &r,
                "tactile.sensor",
                &[("gesture", ParamValue::Str("none".into()))],
            ),
            build(&r, "tactile.contacts", &[]),
            build(&r, "tactile.recognizer", &[]),
        ];
        let specs: Vec<EdgeSpec> = modules.iter().map(|m| m.interface().sensor_out).collect();
        let mut outs: Vec<Vec<f64>> = specs.iter().map(|s| vec![0.0; s.width()]).collect();
        let (frame_seq, cell0) = (
            specs[0].index_of("seq").unwrap(),
            specs[0].index_of("cell0").unwrap(),
        );
        let count = specs[1].index_of("count").unwrap();
        let (touching, symbols) = (
            specs[2].index_of("touching").unwrap(),
            specs[2].index_of("seq").unwrap(),
        );
        let (mut max_cell, mut max_count, mut touched) = (0.0f64, 0.0f64, 0);
        for i in 0..seconds * 1000 / period_ms {
            let cycle = Cycle {
                count: i,
                now: Duration::from_millis(i * period_ms),
                period: Duration::from_millis(period_ms),
            };
            for k in 0..3 {
                let input = if k == 0 {
                    Vec::new()
                } else {
                    outs[k - 1].clone()
                };
                let stale = vec![false; input.len()];
                let mut io = SenseIo {
                    sensor_in: EdgeIn::new(&input, &stale),
                    control_in: EdgeIn::new(&[], &[]),
                    sensor_out: EdgeOut::new(&mut outs[k]),
                };
                modules[k].sense(&cycle, &mut io).unwrap();
            }
            max_cell = outs[0][cell0..].iter().fold(max_cell, |a, b| a.max(*b));
            max_count = max_count.max(outs[1][count]);
            touched += u64::from(outs[2][touching] > 0.0);
        }
        (
            outs[0][frame_seq] as u64,
            max_cell,
            max_count,
            touched,
            outs[2][symbols],
        )
    }

    #[test]
    fn an_untouched_pad_reports_no_touch_in_half_an_hour() {
        // 30 simulated minutes of the system's pad (seed 1) hold three cells of noise over
        // the threshold (at 230.9 s, 1064.3 s and 1663.0 s of pad time: the phantom commands
        // of the 30-minute launch). Cycled at the frame rate to keep the test quick.
        let (frames, max_cell, max_count, touched, symbols) = untouched(1800, 20);
        println!(
            "{frames} frames, largest noise value {max_cell} (threshold {DEFAULT_THRESHOLD}), \
             contacts {max_count}, touching cycles {touched}, symbols {symbols}"
        );
        assert_eq!(frames, 1800 * 50);
        assert!(
            max_cell > DEFAULT_THRESHOLD,
            "the noise crosses the threshold in this run, so the test exercises the blips"
        );
        assert_eq!((max_count, touched, symbols), (0.0, 0, 0.0));
    }

    #[test]
    fn the_module_chain_recognises_a_looped_gesture() {
        // The gesture lasts 0.8 s and repeats after a 0.5 s pause: three in 4 s.
        let seen = chain("hook", 4.0);
        assert!(seen.len() >= 2, "{seen:?}");
        assert!(
            seen.iter()
                .all(|(id, _)| *id == f64::from(SymbolKind::Hook.id())),
            "{seen:?}"
        );
        let seqs: Vec<f64> = seen.iter().map(|s| s.1).collect();
        assert_eq!(seqs, (1..=seen.len()).map(|i| i as f64).collect::<Vec<_>>());
    }

    /// A writer that keeps the last area it was given.
    struct Board(std::sync::Arc<std::sync::Mutex<Vec<u8>>>, usize);

    impl BlackboardWriter for Board {
        fn size(&self) -> usize {
            self.1
        }
        fn write(&mut self, fill: &mut dyn FnMut(&mut [u8])) -> Result<u64, ModuleError> {
            let mut area = vec![0u8; self.1];
            fill(&mut area);
            *self.0.lock().unwrap() = area;
            Ok(1)
        }
    }

    struct Access(Board);

    impl BlackboardAccess for Access {
        fn writer(&mut self, _port: &str) -> Result<Box<dyn BlackboardWriter>, ModuleError> {
            Ok(Box::new(Board(self.0.0.clone(), self.0.1)))
        }
        fn reader(
            &mut self,
            _port: &str,
        ) -> Result<Box<dyn mca_core::BlackboardReader>, ModuleError> {
            Err(ModuleError::failed("no readers here"))
        }
    }

    #[test]
    fn requested_items_play_once_count_and_reach_the_blackboard() {
        let mut r = Registry::new();
        register(&mut r).unwrap();
        let mut sensor = build(
            &r,
            "tactile.sensor",
            &[
                ("gesture", ParamValue::Str("none".into())),
                ("blackboard", ParamValue::Bool(true)),
            ],
        );
        let i = sensor.interface();
        assert_eq!(i.writes[0].port, FRAMES_PORT);
        assert_eq!(i.writes[0].size, FRAME_HEADER + 2 * 192);
        let shared = std::sync::Arc::new(std::sync::Mutex::new(Vec::new()));
        sensor
            .attach(&mut Access(Board(shared.clone(), i.writes[0].size)))
            .unwrap();
        let answer = sensor.request("play hook").unwrap();
        assert!(answer.contains("done_seq reaches 1"), "{answer}");
        assert!(sensor.request("play wave").is_err());
        let spec = i.sensor_out.clone();
        let at = |n: &str| spec.index_of(n).unwrap();
        let mut out = vec![0.0; spec.width()];
        let mut busy_seen = false;
        let mut max_cell: f64 = 0.0;
        for k in 0..3000u64 {
            let cycle = Cycle {
                count: k,
                now: Duration::from_millis(k),
                period: Duration::from_millis(1),
            };
            let mut io = SenseIo {
                sensor_in: EdgeIn::new(&[], &[]),
                control_in: EdgeIn::new(&[], &[]),
                sensor_out: EdgeOut::new(&mut out),
            };
            sensor.sense(&cycle, &mut io).unwrap();
            busy_seen |= out[at("busy")] == 1.0;
            max_cell = max_cell.max(out[at("cell0")..].iter().fold(0.0, |a, b| a.max(*b)));
        }
        assert!(busy_seen);
        assert_eq!(
            out[at("done_seq")],
            1.0,
            "played once: the hook and its gap"
        );
        assert_eq!(out[at("busy")], 0.0);
        assert!(max_cell > 1000.0, "the fingers pressed ({max_cell})");
        let bytes = shared.lock().unwrap().clone();
        let (seq, t, rows, cols, cells) = decode_frame_board(&bytes).unwrap();
        assert_eq!((rows, cols, cells.len()), (12, 16, 192));
        assert_eq!(
            seq as f64,
            out[at("seq")],
            "the board holds the newest frame"
        );
        assert_eq!(t, out[at("t")]);
        let edge: Vec<f64> = out[at("cell0")..].to_vec();
        assert_eq!(cells, edge);
        assert!(decode_frame_board(&bytes[..30]).is_none());
    }

    #[test]
    fn a_replaying_sensor_refuses_requests() {
        let mut r = Registry::new();
        register(&mut r).unwrap();
        let mut m = build(
            &r,
            "tactile.sensor",
            &[("replay", ParamValue::Str("/nonexistent/x.bin".into()))],
        );
        let e = m.request("play hook").unwrap_err().to_string();
        assert!(e.contains("replaying /nonexistent/x.bin"), "{e}");
    }

    #[test]
    fn bad_parameters_are_refused_at_build() {
        let mut r = Registry::new();
        register(&mut r).unwrap();
        let d = r.get("tactile.sensor").unwrap();
        let mut p = ParamSet::defaults(&d.params);
        p.set("gesture", ParamValue::Str("wave".into())).unwrap();
        let e = r.build("tactile.sensor", &p).err().unwrap().to_string();
        assert!(e.contains("unknown gesture 'wave'"), "{e}");
    }

    #[test]
    fn a_missing_replay_file_fails_init_with_its_name() {
        let mut r = Registry::new();
        register(&mut r).unwrap();
        let mut m = build(
            &r,
            "tactile.sensor",
            &[("replay", ParamValue::Str("/nonexistent/x.bin".into()))],
        );
        let e = m.init().unwrap_err().to_string();
        assert!(e.contains("/nonexistent/x.bin"), "{e}");
    }
}

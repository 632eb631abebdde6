//! Synthetic gestures: a [`Script`] for every multi-finger symbol, with variations of pressure,
//! speed, size, position, orientation and hand tremor, to play through the simulated sensor.
//!
//! Shapes are in cells around the centre of the sensor, for a 12 x 16 grid at scale 1.
//! Fingertips stay at least 2.8 cells (17 mm) apart at scale 0.9: closer ones cannot be told
//! apart on a 6 mm grid (two blobs half a cell off the grid give one maximum between them).

use rand::Rng;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

use crate::classify::SymbolKind;
use crate::frame::Geometry;
use crate::sim::{FingerKey, FingerScript, Script};

/// How a gesture is performed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Variation {
    /// Peak finger pressure, kPa (thesis test: slight, normal, strong ~ 30, 70, 150).
    pub pressure_kpa: f64,
    /// Time from touch to lift, s (slow, normal, fast ~ 1.4, 0.8, 0.45).
    pub duration_s: f64,
    /// Size factor of the whole gesture.
    pub scale: f64,
    /// Seed for position, orientation, tremor and finger timing.
    pub seed: u64,
}

impl Default for Variation {
    fn default() -> Variation {
        Variation {
            pressure_kpa: 70.0,
            duration_s: 0.8,
            scale: 1.0,
            seed: 1,
        }
    }
}

/// One finger's trajectory as a function of progress s in [0, 1], in cells around the centre.
type Trajectory = Box<dyn Fn(f64) -> (f64, f64)>;

fn line(a: (f64, f64), b: (f64, f64)) -> Trajectory {
    Box::new(move |s| (a.0 + (b.0 - a.0) * s, a.1 + (b.1 - a.1) * s))
}

fn held(p: (f64, f64)) -> Trajectory {
    Box::new(move |_| p)
}

/// A point on a circle; `left` turns counter-clockwise as seen (image y points down, so the
/// image angle decreases).
fn orbit(r0: f64, r1: f64, start_deg: f64, sweep_deg: f64, left: bool) -> Trajectory {
    let sign = if left { -1.0 } else { 1.0 };
    Box::new(move |s| {
        let a = (start_deg + sign * sweep_deg * s).to_radians();
        let r = r0 + (r1 - r0) * s;
        (r * a.cos(), r * a.sin())
    })
}

/// Four fingertips side by side, about 19 mm apart (3.2 cells of 6 mm).
const ROW4: [f64; 4] = [-4.8, -1.6, 1.6, 4.8];

/// The finger trajectories and blob size of a symbol.
fn shape(kind: SymbolKind) -> (Vec<Trajectory>, (f64, f64)) {
    let finger = (0.65, 0.5);
    match kind {
        SymbolKind::Prismatic2 => (
            vec![
                line((-3.5, 1.5), (-1.6, 0.6)),
                line((3.5, -1.5), (1.6, -0.6)),
            ],
            finger,
        ),
        SymbolKind::Prismatic5 => {
            let mut v: Vec<Trajectory> = ROW4.iter().map(|&x| line((x, -3.5), (x, -1.2))).collect();
            v.push(line((0.0, 4.0), (0.0, 1.9)));
            (v, finger)
        }
        SymbolKind::Release => {
            let mut v: Vec<Trajectory> = ROW4.iter().map(|&x| line((x, -1.2), (x, -3.5))).collect();
            v.push(line((0.0, 1.9), (0.0, 4.0)));
            (v, finger)
        }
        SymbolKind::RotateUpPrismatic | SymbolKind::RotateDownPrismatic => {
            let left = kind == SymbolKind::RotateUpPrismatic;
            let v = (0..4)
                .map(|i| orbit(3.6, 2.3, 45.0 + 90.0 * f64::from(i), 85.0, left))
                .collect();
            (v, finger)
        }
        SymbolKind::TurnBackDown => {
            let v = (0..4)
                .map(|i| orbit(3.4, 3.4, 45.0 + 90.0 * f64::from(i), 90.0, false))
                .collect();
            (v, finger)
        }
        SymbolKind::Hook => (
            ROW4.iter().map(|&x| line((x, -2.5), (x, 1.5))).collect(),
            finger,
        ),
        SymbolKind::Pointing => (
            vec![held((-3.5, 2.5)), line((-1.0, 0.0), (4.0, -3.0))],
            finger,
        ),
        SymbolKind::Home => {
            let mut v: Vec<Trajectory> = [(-4.5, -1.5), (-1.5, -2.8), (1.5, -3.0), (4.5, -2.2)]
                .into_iter()
                .map(held)
                .collect();
            v.push(held((-4.0, 3.0)));
            (v, finger)
        }
        SymbolKind::Tablet => {
            let mut v: Vec<Trajectory> = ROW4.iter().map(|&x| line((x, -3.8), (x, -1.3))).collect();
            v.push(held((0.0, 3.8)));
            (v, finger)
        }
        SymbolKind::Object => (
            vec![held((0.0, 0.0)), orbit(3.5, 3.5, 90.0, 320.0, true)],
            finger,
        ),
        SymbolKind::Stop => (vec![line((-0.2, -0.2), (0.2, 0.2))], (2.6, 1.8)),
        SymbolKind::Unknown | SymbolKind::SingleStroke => {
            (vec![line((-4.0, 0.0), (4.0, 0.0))], finger)
        }
    }
}

/// The script of `kind` performed as `v`, centred on `geometry`.
pub fn gesture(kind: SymbolKind, v: &Variation, geometry: &Geometry) -> Script {
    let mut rng = ChaCha8Rng::seed_from_u64(v.seed);
    let (trajectories, (sa, sb)) = shape(kind);
    let centre = (
        (geometry.cols as f64 - 1.0) / 2.0 + rng.random_range(-0.7..0.7),
        (geometry.rows as f64 - 1.0) / 2.0 + rng.random_range(-0.5..0.5),
    );
    let rotation = rng.random_range(-15f64..15.0).to_radians();
    let blob_angle: f64 = rng.random_range(0.0..std::f64::consts::PI);
    let tremor = Normal::new(0.0, 0.04).ok();
    let (rs, rc) = rotation.sin_cos();
    let steps = 24;
    let fingers = trajectories
        .iter()
        .map(|traj| {
            // Fingers do not touch or lift at exactly the same moment.
            let t0 = rng.random_range(0.0..0.06);
            let t1 = v.duration_s - rng.random_range(0.0..0.06);
            let size = rng.random_range(0.85..1.15);
            let pressure = v.pressure_kpa * rng.random_range(0.85..1.15);
            let keys = (0..=steps)
                .map(|i| {
                    let s = f64::from(i) / f64::from(steps);
                    let (x, y) = traj(s);
                    let (mut jx, mut jy) = (0.0, 0.0);
                    if let Some(n) = &tremor {
                        jx = n.sample(&mut rng);
                        jy = n.sample(&mut rng);
                    }
                    let (x, y) = (x * v.scale, y * v.scale);
                    FingerKey {
                        t: t0 + (t1 - t0) * s,
                        x: centre.0 + x * rc - y * rs + jx,
                        y: centre.1 + x * rs + y * rc + jy,
                        pressure_kpa: pressure,
                        sigma_major: sa * size,
                        sigma_minor: sb * size,
                        angle: blob_angle,
                    }
                })
                .collect();
            FingerScript { keys }
        })
        .collect();
    Script { fingers }
}

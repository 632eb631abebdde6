//! The simulated DSAMOD-6: scripted finger contacts rendered into noisy 12-bit frames through a
//! non-linear pressure characteristic, and the same script as a pad-style contact list.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

use crate::frame::{Frame, Geometry};
use crate::image::Contact;
use crate::source::{Reading, Sample, SourceError, TactileSource};

/// The state of one finger at one instant of a script.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct FingerKey {
    /// Seconds from the script's start.
    pub t: f64,
    /// Centre, in cells (column, row).
    pub x: f64,
    pub y: f64,
    /// Peak pressure in kPa (the DSAMOD-6 measures about 2 to 250 kPa).
    pub pressure_kpa: f64,
    /// Standard deviations of the Gaussian pressure blob along and across its axis, in cells.
    pub sigma_major: f64,
    pub sigma_minor: f64,
    /// Direction of the major axis against the x axis, radians.
    pub angle: f64,
}

/// One finger: touches at its first key, follows the keys linearly, lifts after the last.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct FingerScript {
    pub keys: Vec<FingerKey>,
}

impl FingerScript {
    /// The interpolated state at `t`, or `None` when the finger is not touching.
    pub fn at(&self, t: f64) -> Option<FingerKey> {
        let first = self.keys.first()?;
        let last = self.keys.last()?;
        if t < first.t || t > last.t {
            return None;
        }
        let i = self.keys.partition_point(|k| k.t <= t);
        if i >= self.keys.len() {
            return Some(*last);
        }
        let (a, b) = (self.keys[i.saturating_sub(1)], self.keys[i]);
        let span = b.t - a.t;
        let s = if span > 0.0 { (t - a.t) / span } else { 1.0 };
        let lerp = |p: f64, q: f64| p + (q - p) * s;
        Some(FingerKey {
            t,
            x: lerp(a.x, b.x),
            y: lerp(a.y, b.y),
            pressure_kpa: lerp(a.pressure_kpa, b.pressure_kpa),
            sigma_major: lerp(a.sigma_major, b.sigma_major),
            sigma_minor: lerp(a.sigma_minor, b.sigma_minor),
            angle: lerp(a.angle, b.angle),
        })
    }
}

/// A scripted touch: any stroke or multi-finger gesture.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Script {
    pub fingers: Vec<FingerScript>,
}

impl Script {
    /// Time of the last key of any finger.
    pub fn duration(&self) -> f64 {
        self.fingers
            .iter()
            .filter_map(|f| f.keys.last())
            .map(|k| k.t)
            .fold(0.0, f64::max)
    }

    /// Fingers touching at `t`, in script order.
    pub fn touching(&self, t: f64) -> impl Iterator<Item = FingerKey> + '_ {
        self.fingers.iter().filter_map(move |f| f.at(t))
    }

    /// The contacts a pad whose firmware segments contacts would report at `t`: centroid, size
    /// (as the axis a of the blob's 2-sigma ellipse) and pressure mapped onto `max_value`.
    pub fn contacts_at(&self, t: f64, geometry: &Geometry, curve: &PressureCurve) -> Vec<Contact> {
        self.touching(t)
            .map(|k| {
                let (a, b) = (2.0 * k.sigma_major, 2.0 * k.sigma_minor);
                let eccentricity = (1.0 - (b * b) / (a * a)).max(0.0).sqrt();
                let peak = curve.value(k.pressure_kpa, geometry.max_value);
                Contact {
                    x: k.x,
                    y: k.y,
                    peak,
                    area: peak * std::f64::consts::PI * a * b,
                    eccentricity,
                    eccentricity_moments: ((a * a - b * b) / (a * a + b * b)).powi(2),
                    axis_a: a,
                    angle: k.angle,
                    pixels: (std::f64::consts::PI * a * b).round() as usize,
                }
            })
            .collect()
    }
}

/// The sensor's characteristic: cell value = max * (1 - exp(-p / p_c)). The DSAMOD-6 output is
/// not proportional to pressure (thesis 4.2.2); a saturating curve is the simplest such shape.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PressureCurve {
    /// Pressure at which the value reaches 63 % of full scale, kPa.
    pub p_c: f64,
}

impl Default for PressureCurve {
    fn default() -> PressureCurve {
        PressureCurve { p_c: 80.0 }
    }
}

impl PressureCurve {
    pub fn value(&self, pressure_kpa: f64, max_value: f64) -> f64 {
        max_value * (1.0 - (-pressure_kpa.max(0.0) / self.p_c).exp())
    }
}

/// Settings of the simulated sensor.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimConfig {
    pub geometry: Geometry,
    pub curve: PressureCurve,
    /// Standard deviation of the additive cell noise, raw units.
    pub noise: f64,
    /// Frames per second (the DSACON32 serial link allows a few tens).
    pub frame_rate: f64,
    pub seed: u64,
}

impl Default for SimConfig {
    fn default() -> SimConfig {
        SimConfig {
            geometry: Geometry::DSAMOD6,
            curve: PressureCurve::default(),
            noise: 8.0,
            frame_rate: 50.0,
            seed: 1,
        }
    }
}

/// A simulated DSAMOD-6 playing a [`Script`]; renders one frame per frame period.
pub struct SimulatedDsamod6 {
    config: SimConfig,
    script: Script,
    looped: bool,
    rng: ChaCha8Rng,
    noise: Option<Normal<f64>>,
    frame: Frame,
    start: Option<f64>,
    next_frame: u64,
}

impl SimulatedDsamod6 {
    /// Plays `script` once (then reports empty frames), or over and over when `looped`.
    pub fn new(config: SimConfig, script: Script, looped: bool) -> SimulatedDsamod6 {
        SimulatedDsamod6 {
            config,
            script,
            looped,
            rng: ChaCha8Rng::seed_from_u64(config.seed),
            noise: Normal::new(0.0, config.noise)
                .ok()
                .filter(|_| config.noise > 0.0),
            frame: Frame::zeros(config.geometry),
            start: None,
            next_frame: 0,
        }
    }

    /// Replaces the script; it starts at the next poll.
    pub fn play(&mut self, script: Script) {
        self.script = script;
        self.start = None;
        self.next_frame = 0;
    }

    /// Renders the script at script time `t` into `frame` (deterministic apart from the noise).
    pub fn render(&mut self, t: f64) -> &Frame {
        render_into(
            &self.script,
            t,
            &self.config,
            &mut self.frame,
            self.noise.as_ref(),
            &mut self.rng,
        );
        &self.frame
    }

    pub fn config(&self) -> &SimConfig {
        &self.config
    }
}

fn render_into(
    script: &Script,
    t: f64,
    config: &SimConfig,
    frame: &mut Frame,
    noise: Option<&Normal<f64>>,
    rng: &mut ChaCha8Rng,
) {
    render_keys(script.touching(t), config, frame, noise, rng);
}

/// Renders the fingers touching now (positions in cells) into `frame`, with the sensor's
/// characteristic and noise: the one renderer behind [`SimulatedDsamod6`] and [`crate::Pad`].
pub(crate) fn render_keys(
    keys: impl Iterator<Item = FingerKey>,
    config: &SimConfig,
    frame: &mut Frame,
    noise: Option<&Normal<f64>>,
    rng: &mut ChaCha8Rng,
) {
    let g = config.geometry;
    frame.geometry = g;
    frame.values.clear();
    frame.values.resize(g.cells(), 0.0);
    if g.cells() == 0 {
        return;
    }
    for k in keys {
        let (s, c) = k.angle.sin_cos();
        let (ia, ib) = (
            1.0 / (2.0 * k.sigma_major.max(0.05).powi(2)),
            1.0 / (2.0 * k.sigma_minor.max(0.05).powi(2)),
        );
        // Only cells within 4 sigma matter; the rest would add below 1e-3 of the peak.
        let reach = 4.0 * k.sigma_major.max(k.sigma_minor);
        let r0 = (k.y - reach).floor().max(0.0) as usize;
        let r1 = ((k.y + reach).ceil().max(0.0) as usize).min(g.rows.saturating_sub(1));
        let c0 = (k.x - reach).floor().max(0.0) as usize;
        let c1 = ((k.x + reach).ceil().max(0.0) as usize).min(g.cols.saturating_sub(1));
        for r in r0..=r1 {
            for col in c0..=c1 {
                let (dx, dy) = (col as f64 - k.x, r as f64 - k.y);
                let (u, v) = (dx * c + dy * s, -dx * s + dy * c);
                frame.values[r * g.cols + col] +=
                    k.pressure_kpa * (-(u * u * ia + v * v * ib)).exp();
            }
        }
    }
    for v in frame.values.iter_mut() {
        let n = noise.map_or(0.0, |d| d.sample(rng));
        // `+ 0.0` turns a clamped -0.0 into 0.0, which recordings would print as "-0".
        *v = (config.curve.value(*v, g.max_value) + n)
            .round()
            .clamp(0.0, g.max_value)
            + 0.0;
    }
}

impl TactileSource for SimulatedDsamod6 {
    fn geometry(&self) -> Geometry {
        self.config.geometry
    }

    fn poll(&mut self, t: f64) -> Result<Option<Reading<'_>>, SourceError> {
        let start = *self.start.get_or_insert(t);
        let period = 1.0 / self.config.frame_rate.max(1e-3);
        let due = start + self.next_frame as f64 * period;
        if t + 1e-9 < due {
            return Ok(None);
        }
        // Catch up to the newest due frame, as a sensor polled late only shows its latest image.
        let n = ((t - start) / period + 1e-9).floor() as u64;
        self.next_frame = n + 1;
        let mut script_t = n as f64 * period;
        let length = self.script.duration();
        if self.looped && length > 0.0 {
            // A pause of half a second between repetitions lets the symbol end.
            script_t %= length + 0.5;
        }
        let stamp = start + n as f64 * period;
        render_into(
            &self.script,
            script_t,
            &self.config,
            &mut self.frame,
            self.noise.as_ref(),
            &mut self.rng,
        );
        Ok(Some(Reading {
            t: stamp,
            sample: Sample::Frame(&self.frame),
        }))
    }

    fn finished(&self) -> bool {
        !self.looped
            && self.start.is_some()
            && self.next_frame as f64 / self.config.frame_rate > self.script.duration()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::image::{ImageParams, contacts};

    fn finger(x: f64, y: f64, t0: f64, t1: f64) -> FingerScript {
        let k = FingerKey {
            t: t0,
            x,
            y,
            pressure_kpa: 60.0,
            sigma_major: 0.8,
            sigma_minor: 0.7,
            angle: 0.0,
        };
        FingerScript {
            keys: vec![
                k,
                FingerKey {
                    t: t1,
                    x: x + 4.0,
                    ..k
                },
            ],
        }
    }

    #[test]
    fn interpolates_and_lifts() {
        let f = finger(2.0, 3.0, 0.0, 1.0);
        assert_eq!(f.at(0.5).map(|k| k.x), Some(4.0));
        assert!(f.at(1.01).is_none());
    }

    #[test]
    fn rendered_fingers_are_found_where_they_were_put() {
        let script = Script {
            fingers: vec![finger(3.0, 3.0, 0.0, 1.0), finger(4.0, 8.0, 0.0, 1.0)],
        };
        let mut sim = SimulatedDsamod6::new(SimConfig::default(), script, false);
        let frame = sim.render(0.5).clone();
        let c = contacts(&frame, &ImageParams::default());
        assert_eq!(c.len(), 2, "{c:?}");
        assert!(
            (c[0].x - 5.0).abs() < 0.2 && (c[0].y - 3.0).abs() < 0.2,
            "{:?}",
            c[0]
        );
        assert!(
            (c[1].x - 6.0).abs() < 0.2 && (c[1].y - 8.0).abs() < 0.2,
            "{:?}",
            c[1]
        );
        let expected = PressureCurve::default().value(60.0, 4095.0);
        assert!((c[0].peak - expected).abs() < 60.0);
    }

    #[test]
    fn frames_come_at_the_frame_rate() {
        let mut sim = SimulatedDsamod6::new(SimConfig::default(), Script::default(), false);
        let mut n = 0;
        for i in 0..1000 {
            if sim.poll(f64::from(i) * 0.001).unwrap().is_some() {
                n += 1;
            }
        }
        assert_eq!(n, 50);
    }
}

//! A scripted human for the intention estimator: keyframes of what the person does, interpolated
//! per cycle, with tracker noise.
//!
//! Script files are CSV: `t,person_distance,cup,plate,context`, where `cup` and `plate` are the
//! distances of the nearest hand to that object (1.0 m or more: not held) and `context` is what
//! the robot holds (0 nothing, 1 cup or plate, 2 pot). Distances are interpolated linearly
//! between keyframes; the context is that of the last keyframe at or before `t`.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::intention::{IntentionEstimator, Percept, RobotContext};
use crate::pdfi::{PdfiRow, PdfiSeries};

/// The serving scenario of 5.9 (three sections as in Figs 5.12-5.17).
pub const SERVING_SCRIPT: &str = include_str!("../data/serving-script.csv");

/// A script could not be parsed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{file}:{line}: {message}")]
pub struct ScriptError {
    pub file: String,
    pub line: usize,
    pub message: String,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Keyframe {
    pub t: f64,
    pub person_distance: f64,
    pub cup: f64,
    pub plate: f64,
    pub context: RobotContext,
}

/// A parsed script, keyframes in time order.
#[derive(Debug, Clone, PartialEq)]
pub struct Script {
    pub keyframes: Vec<Keyframe>,
}

impl Script {
    pub fn parse(text: &str, file: &str) -> Result<Script, ScriptError> {
        let err = |line: usize, message: String| ScriptError {
            file: file.to_string(),
            line,
            message,
        };
        let mut keyframes: Vec<Keyframe> = Vec::new();
        let mut header = false;
        for (i, l) in text.lines().enumerate() {
            let ln = i + 1;
            let l = l.trim();
            if l.is_empty() || l.starts_with('#') {
                continue;
            }
            if !header {
                if l.replace(' ', "") != "t,person_distance,cup,plate,context" {
                    return Err(err(
                        ln,
                        format!("expected header `t,person_distance,cup,plate,context`, got `{l}`"),
                    ));
                }
                header = true;
                continue;
            }
            let f: Vec<&str> = l.split(',').map(str::trim).collect();
            if f.len() != 5 {
                return Err(err(ln, format!("expected 5 fields, got {}", f.len())));
            }
            let mut v = [0.0; 5];
            for (k, (s, name)) in f
                .iter()
                .zip(["t", "person_distance", "cup", "plate", "context"])
                .enumerate()
            {
                v[k] = s
                    .parse::<f64>()
                    .ok()
                    .filter(|x| x.is_finite() && *x >= 0.0)
                    .ok_or_else(|| {
                        err(ln, format!("{name}: `{s}` is not a non-negative number"))
                    })?;
            }
            let context = RobotContext::from_code(v[4])
                .filter(|_| v[4].fract() == 0.0)
                .ok_or_else(|| err(ln, format!("context: `{}` is not 0, 1 or 2", f[4])))?;
            if keyframes.last().is_some_and(|k| v[0] <= k.t) {
                return Err(err(ln, format!("t = {} does not increase", v[0])));
            }
            keyframes.push(Keyframe {
                t: v[0],
                person_distance: v[1],
                cup: v[2],
                plate: v[3],
                context,
            });
        }
        if keyframes.is_empty() {
            return Err(err(1, "no keyframes".into()));
        }
        Ok(Script { keyframes })
    }

    /// The serving scenario.
    pub fn serving() -> Result<Script, ScriptError> {
        Script::parse(SERVING_SCRIPT, "<embedded serving-script.csv>")
    }

    pub fn duration(&self) -> f64 {
        self.keyframes.last().map_or(0.0, |k| k.t)
    }

    /// The noise-free percept at `t`: the cup in the left hand, the plate in the right.
    pub fn percept(&self, t: f64) -> Percept {
        let k = &self.keyframes;
        let i = k.partition_point(|f| f.t <= t).saturating_sub(1);
        let a = k[i];
        let b = k.get(i + 1).copied().unwrap_or(a);
        let w = if b.t > a.t {
            ((t - a.t) / (b.t - a.t)).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let lerp = |x: f64, y: f64| x + w * (y - x);
        let far = f64::INFINITY;
        Percept {
            person_distance: Some(lerp(a.person_distance, b.person_distance)),
            hand_object: [[lerp(a.cup, b.cup), far], [far, lerp(a.plate, b.plate)]],
            context: a.context,
        }
    }
}

/// Noise of the simulated trackers.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Noise {
    /// Standard deviation of the person distance (m).
    pub person_sigma_m: f64,
    /// Standard deviation of the hand-object distances (m).
    pub hand_sigma_m: f64,
    /// Probability per cycle of a one-frame glitch that puts the PDFI's mass on a random
    /// intention (the isolated spikes of Fig. 5.12 the median filter removes).
    pub glitch_probability: f64,
}

impl Default for Noise {
    fn default() -> Noise {
        Noise {
            person_sigma_m: 0.03,
            hand_sigma_m: 0.02,
            glitch_probability: 0.01,
        }
    }
}

fn gauss(rng: &mut ChaCha8Rng) -> f64 {
    // Box-Muller; 1 - u keeps the logarithm finite.
    let u: f64 = 1.0 - rng.random::<f64>();
    let v: f64 = rng.random::<f64>();
    (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
}

/// Runs the estimator over the script every `cycle_s` and returns the PDFI series.
pub fn simulate(
    script: &Script,
    estimator: &mut IntentionEstimator,
    intentions: &[String],
    cycle_s: f64,
    noise: Noise,
    seed: u64,
) -> PdfiSeries {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let steps = (script.duration() / cycle_s).round() as usize;
    let mut rows = Vec::with_capacity(steps + 1);
    for n in 0..=steps {
        let t = n as f64 * cycle_s;
        let mut p = script.percept(t);
        if let Some(d) = &mut p.person_distance {
            *d = (*d + noise.person_sigma_m * gauss(&mut rng)).max(0.0);
        }
        for h in &mut p.hand_object {
            for d in h.iter_mut().filter(|d| d.is_finite()) {
                *d = (*d + noise.hand_sigma_m * gauss(&mut rng)).max(0.0);
            }
        }
        let mut pdfi = estimator.step(&p).to_vec();
        if rng.random::<f64>() < noise.glitch_probability && !pdfi.is_empty() {
            let j = rng.random_range(0..pdfi.len());
            pdfi.iter_mut().for_each(|v| *v *= 0.4);
            pdfi[j] += 0.6;
        }
        rows.push(PdfiRow { t, p: pdfi });
    }
    PdfiSeries {
        intentions: intentions.to_vec(),
        rows,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::intention::EstimatorParams;

    #[test]
    fn serving_script_parses_and_interpolates() -> Result<(), ScriptError> {
        let s = Script::serving()?;
        assert!(s.duration() >= 140.0);
        let p = s.percept(7.0); // halfway from 2.6 m (t = 6) to 1.0 m (t = 8)
        assert_eq!(p.person_distance.map(|d| (d * 10.0).round()), Some(18.0));
        assert_eq!(s.percept(80.0).context, RobotContext::Pot);
        Ok(())
    }

    #[test]
    fn script_errors_name_the_line() {
        let e = Script::parse(
            "t,person_distance,cup,plate,context\n0,1,1,1,0\n1,1,1,1,5\n",
            "s.csv",
        )
        .err();
        assert_eq!(e.map(|e| e.line), Some(3));
        let e = Script::parse("t,x\n", "s.csv").err();
        assert_eq!(e.map(|e| e.line), Some(1));
    }

    #[test]
    fn simulation_is_reproducible_and_valid() -> Result<(), ScriptError> {
        let names: Vec<String> = [
            "pour_drink",
            "put_down_pot",
            "give_object_to_robot",
            "take_object_from_robot",
            "shake_hands",
            "happy",
        ]
        .iter()
        .map(|s| s.to_string())
        .collect();
        let s = Script::serving()?;
        let run = |seed| {
            let mut e = IntentionEstimator::new(&names, EstimatorParams::default());
            simulate(&s, &mut e, &names, 0.1, Noise::default(), seed)
        };
        let (a, b) = (run(7), run(7));
        assert_eq!(a, b);
        for r in &a.rows {
            assert!((r.p.iter().sum::<f64>() - 1.0).abs() < 1e-9);
        }
        // shake hands dominates while the person stands close and empty-handed (t = 12 s)
        let row = &a.rows[120];
        assert_eq!(
            (0..6).fold(0, |b, i| if row.p[i] > row.p[b] { i } else { b }),
            4
        );
        Ok(())
    }
}

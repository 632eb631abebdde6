//! What the simulated user does with their fingers in direct mode: look at where the hand is,
//! stroke the pad towards where it should be, look again. The pad and the language decide what
//! the strokes mean (docs/mca-language.md, direct mode): the first finger down is the middle
//! finger, which moves the TCP in x-y relative to where it touched down (pad away = robot +x,
//! pad right = robot -y); a second finger left of it (index) raises the TCP, right of it (ring)
//! lowers it, at a speed from its distance to the middle finger.

use std::time::{Duration, Instant};

use super::Director;
use super::script::Steer;

/// Sensor cell pitch of the DSAMOD-6, mm, and its size in cells.
const PITCH_MM: f64 = 6.0;
const COLS: f64 = 16.0;
const ROWS: f64 = 12.0;
/// The longest stroke the user makes, mm: a comfortable swipe across the 96 x 72 mm pad.
const MAX_STROKE_MM: f64 = 54.0;
/// Stroke speed, mm/s: slow enough for the arm to follow.
const STROKE_MM_S: f64 = 18.0;
/// Distance of the z finger from the middle finger, cells.
const Z_FINGER_CELLS: f64 = 4.0;

impl Director<'_> {
    fn vec3(&self, paths: &[String; 3]) -> Result<[f64; 3], String> {
        let mut v = [0.0; 3];
        for (k, p) in paths.iter().enumerate() {
            v[k] = self.value(p).map_err(|e| format!("{e:#}"))?;
        }
        Ok(v)
    }

    fn param_f64(&self, module: &str, name: &str) -> Result<f64, String> {
        let v = self
            .admin
            .params(module)
            .map_err(|e| format!("params of {module}: {e}"))?;
        v["params"]
            .as_array()
            .and_then(|ps| ps.iter().find(|p| p["name"] == name))
            .and_then(|p| p["value"].as_f64())
            .ok_or_else(|| format!("{module} has no number parameter {name}"))
    }

    fn pad(&self, pad: &str, text: &str) -> Result<String, String> {
        self.admin
            .request(pad, text)
            .map_err(|e| format!("pad `{text}`: {e}"))
    }

    /// Waits until the pad has played everything asked of it (its `done_seq` reached `target`).
    fn pad_done(&mut self, pad: &str, target: f64, timeout: Duration) -> Result<(), String> {
        let until = Instant::now() + timeout;
        let path = format!("{pad}.sensor_out.done_seq");
        while Instant::now() < until {
            if self.value(&path).is_ok_and(|v| v >= target) {
                return Ok(());
            }
            if !self.pause(Duration::from_millis(50)) {
                return Err("stopped by the user".into());
            }
        }
        Err(format!(
            "the pad did not finish within {} s",
            timeout.as_secs()
        ))
    }

    /// Waits until the arm has come to rest after a stroke (it lags the finger).
    fn settle(&mut self, tcp: &[String; 3]) -> Result<(), String> {
        let mut last = self.vec3(tcp)?;
        for _ in 0..40 {
            if !self.pause(Duration::from_millis(100)) {
                return Err("stopped by the user".into());
            }
            let now = self.vec3(tcp)?;
            let moved = (0..3).map(|k| (now[k] - last[k]).abs()).fold(0.0, f64::max);
            last = now;
            if moved < 0.0005 {
                break;
            }
        }
        Ok(())
    }

    pub(super) fn steer(&mut self, s: &Steer) -> Result<String, String> {
        let xy_scale = self.param_f64(&s.direct, "xy_scale")?;
        let z_scale = self.param_f64(&s.direct, "z_speed_scale")?;
        if xy_scale <= 0.0 || z_scale <= 0.0 {
            return Err("direct mode scales are zero: the pad cannot move the hand".into());
        }
        let max = s.max_strokes.unwrap_or(20);
        // Where the hand was before each stroke, for the message when it never gets there.
        let mut tried = Vec::new();
        for stroke in 0..=max {
            let tcp = self.vec3(&s.tcp)?;
            let target = self.vec3(&s.target)?;
            let e: Vec<f64> = (0..3).map(|k| target[k] + s.offset[k] - tcp[k]).collect();
            let dist = e.iter().map(|v| v * v).sum::<f64>().sqrt();
            if dist <= s.tol {
                return Ok(format!(
                    "within {:.1} cm of the target after {stroke} stroke(s)",
                    dist * 100.0
                ));
            }
            if stroke == max {
                break;
            }
            tried.push(format!(
                "tool {:.3},{:.3},{:.3} error {:+.3},{:+.3},{:+.3}",
                tcp[0], tcp[1], tcp[2], e[0], e[1], e[2]
            ));
            let exy = (e[0] * e[0] + e[1] * e[1]).sqrt();
            if exy > 0.7 * s.tol {
                // Pad away (up, towards row 0) is robot +x, pad right is robot -y.
                let mut away_mm = e[0] / xy_scale;
                let mut right_mm = -e[1] / xy_scale;
                let len = (away_mm * away_mm + right_mm * right_mm).sqrt();
                if len > MAX_STROKE_MM {
                    away_mm *= MAX_STROKE_MM / len;
                    right_mm *= MAX_STROKE_MM / len;
                }
                let (dc, dr) = (right_mm / PITCH_MM, -away_mm / PITCH_MM);
                let clamp = |v: f64, hi: f64| v.clamp(0.8, hi - 0.8);
                let (sc, sr) = (
                    clamp(COLS / 2.0 - dc / 2.0, COLS),
                    clamp(ROWS / 2.0 - dr / 2.0, ROWS),
                );
                let over = (len.min(MAX_STROKE_MM) / STROKE_MM_S).max(1.0);
                let reply = self.pad(
                    &s.pad,
                    &format!(
                        "draw middle {sc:.2},{sr:.2} {:.2},{:.2} over {over:.2}",
                        sc + dc,
                        sr + dr
                    ),
                )?;
                // Wait for the count the pad names for this stroke, not for one more than the
                // count read before it: an item still playing (the corner press that entered
                // direct mode) would end that wait, and every later stroke would then be
                // planned from where the hand was before the stroke still under way.
                let finished = done_seq_target(&reply)
                    .ok_or_else(|| format!("the pad's answer names no done_seq: {reply}"))?;
                self.pad_done(&s.pad, finished, Duration::from_secs_f64(over + 10.0))?;
            } else {
                // z: the middle finger rests, the index (left, up) or ring (right, down) finger
                // beside it sets the speed.
                let vz = z_scale * Z_FINGER_CELLS * PITCH_MM;
                let hold = (e[2].abs() / vz).clamp(0.2, 4.0);
                let (finger, col) = if e[2] > 0.0 {
                    ("index", 8.0 - Z_FINGER_CELLS)
                } else {
                    ("ring", 8.0 + Z_FINGER_CELLS)
                };
                self.pad(&s.pad, "touch middle 8 6")?;
                self.pause(Duration::from_millis(150));
                self.pad(&s.pad, &format!("touch {finger} {col} 6"))?;
                self.pause(Duration::from_secs_f64(hold));
                self.pad(&s.pad, &format!("lift {finger}"))?;
                self.pause(Duration::from_millis(100));
                self.pad(&s.pad, "lift middle")?;
            }
            self.settle(&s.tcp)?;
        }
        let tcp = self.vec3(&s.tcp)?;
        let target = self.vec3(&s.target)?;
        Err(format!(
            "the hand did not get within {:.1} cm of the target in {max} strokes (tool {:?}, target {:?}); before each stroke: {}",
            s.tol * 100.0,
            tcp,
            (0..3).map(|k| target[k] + s.offset[k]).collect::<Vec<_>>(),
            tried.join("; ")
        ))
    }
}

/// The `done_seq` a pad's answer to a queued item says it reaches when that item is finished
/// ("... done_seq reaches 7 when it is finished").
fn done_seq_target(reply: &str) -> Option<f64> {
    let rest = reply.split("done_seq reaches ").nth(1)?;
    rest.split_whitespace()
        .next()?
        .parse::<u64>()
        .ok()
        .map(|n| n as f64)
}

#[cfg(test)]
mod tests {
    use super::done_seq_target;

    #[test]
    fn the_pads_answer_names_the_count_to_wait_for() {
        let r = "queued a path of 2 point(s); done_seq reaches 7 when it is finished";
        assert_eq!(done_seq_target(r), Some(7.0));
        let r = "queued 2: h stop; done_seq reaches 12 when they are finished";
        assert_eq!(done_seq_target(r), Some(12.0));
        assert_eq!(done_seq_target("middle at 8.00,6.00"), None);
        assert_eq!(done_seq_target("done_seq reaches soon"), None);
    }
}

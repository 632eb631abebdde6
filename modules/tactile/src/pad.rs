//! The simulated DSAMOD-6 on demand: a pad a driver (the scripted user of the robot system, a
//! terminal drawing pad, a test) writes on through text requests.
//!
//! Two kinds of input render into one frame:
//!
//! * **Items**, played once each in order with a pause of `gap` seconds after each: a Table 4.1
//!   gesture (`prismatic5`, `stop`, ...), a handwritten letter or character of mca-symbols'
//!   built-in alphabet (`a`..`z` as far as it has them, `@ & /`, `at`, `ampersand`, ...), or a
//!   one-finger path (`draw`). Every finished item (its script and the pause after it) adds one
//!   to `done_seq`, so a driver waits for an item by waiting for `done_seq`.
//! * **Live fingers** (`touch`, `move`, `lift`): up to [`LIVE_FINGERS`] fingers held where the
//!   last request put them, for an interactive drawing pad.
//!
//! An optional looped item (the module's `gesture` parameter) plays whenever nothing else is
//! queued or touching; it never counts in `done_seq`.
//!
//! Request grammar ([`PadCommand::parse`]), coordinates in cells (x = column, y = row, from the
//! top-left cell's centre, as mca-tactile's contacts):
//!
//! ```text
//! play NAME [NAME ...]                    queue gestures / letters
//! draw FINGER X,Y [X,Y ...] [over SECONDS] queue a one-finger path (one point = a press)
//! touch FINGER X Y | move FINGER X Y | lift FINGER | clear | status | help
//! ```
//!
//! `FINGER` is 0..4 or thumb, index, middle, ring, little: a slot of the live fingers. For
//! `draw` it is only a label; which role a finger plays (direct mode) is decided downstream by
//! the order fingers touch down, as with a real hand.

use std::collections::VecDeque;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::Normal;

use crate::classify::SymbolKind;
use crate::frame::{Frame, Geometry};
use crate::sim::{FingerKey, FingerScript, Script, SimConfig, render_keys};
use crate::synth::{Variation, gesture};

/// Live finger slots.
pub const LIVE_FINGERS: usize = 5;

const FINGER_NAMES: [&str; LIVE_FINGERS] = ["thumb", "index", "middle", "ring", "little"];

/// Size of a fingertip blob, cells (as the synthetic gestures).
const SIGMA: (f64, f64) = (0.65, 0.5);

/// Drawing speed of `draw` without `over`: 40 mm/s, an unhurried finger.
const DRAW_SPEED_MM_S: f64 = 40.0;

/// One request to the pad.
#[derive(Debug, Clone, PartialEq)]
pub enum PadCommand {
    Play(Vec<String>),
    Draw {
        finger: usize,
        points: Vec<(f64, f64)>,
        seconds: Option<f64>,
    },
    Touch {
        finger: usize,
        x: f64,
        y: f64,
    },
    Move {
        finger: usize,
        x: f64,
        y: f64,
    },
    Lift {
        finger: usize,
    },
    Clear,
    Status,
    Help,
}

/// The answer to `help`.
pub const PAD_HELP: &str = "play NAME [NAME ...] (gestures: prismatic2 prismatic5 rotate_up_prismatic rotate_down_prismatic hook pointing release turn_back_down home tablet object stop; letters a-z of the built-in alphabet, @ & / ?); draw FINGER X,Y [X,Y ...] [over SECONDS]; touch FINGER X Y; move FINGER X Y; lift FINGER; clear; status; help. Cells: x = column, y = row from the top-left; FINGER = 0-4 or thumb index middle ring little";

fn finger(word: Option<&str>) -> Result<usize, String> {
    let w = word.ok_or("missing FINGER (0-4 or thumb, index, middle, ring, little)")?;
    if let Some(i) = FINGER_NAMES.iter().position(|n| *n == w) {
        return Ok(i);
    }
    w.parse::<usize>()
        .ok()
        .filter(|i| *i < LIVE_FINGERS)
        .ok_or_else(|| format!("'{w}' is not a finger (0-4 or thumb, index, middle, ring, little)"))
}

fn number(word: Option<&str>, what: &str) -> Result<f64, String> {
    let w = word.ok_or_else(|| format!("missing {what}"))?;
    w.parse::<f64>()
        .ok()
        .filter(|v| v.is_finite())
        .ok_or_else(|| format!("{what} '{w}' is not a number"))
}

impl PadCommand {
    /// Parses one request; the error says what was expected.
    pub fn parse(text: &str) -> Result<PadCommand, String> {
        let mut words = text.split_whitespace();
        let verb = words.next().unwrap_or("");
        let cmd = match verb {
            "play" => {
                let names: Vec<String> = words.by_ref().map(str::to_string).collect();
                if names.is_empty() {
                    return Err("play needs at least one NAME".into());
                }
                PadCommand::Play(names)
            }
            "draw" => {
                let finger = finger(words.next())?;
                let mut points = Vec::new();
                let mut seconds = None;
                while let Some(w) = words.next() {
                    if w == "over" {
                        let s = number(words.next(), "SECONDS after 'over'")?;
                        if !(s > 0.0 && s <= 60.0) {
                            return Err(format!("over {s}: SECONDS must be in (0, 60]"));
                        }
                        seconds = Some(s);
                        continue;
                    }
                    let (x, y) = w
                        .split_once(',')
                        .ok_or_else(|| format!("'{w}' is not a point X,Y"))?;
                    points.push((number(Some(x), "X")?, number(Some(y), "Y")?));
                }
                if points.is_empty() {
                    return Err("draw needs at least one point X,Y".into());
                }
                PadCommand::Draw {
                    finger,
                    points,
                    seconds,
                }
            }
            "touch" | "move" => {
                let f = finger(words.next())?;
                let x = number(words.next(), "X")?;
                let y = number(words.next(), "Y")?;
                if verb == "touch" {
                    PadCommand::Touch { finger: f, x, y }
                } else {
                    PadCommand::Move { finger: f, x, y }
                }
            }
            "lift" => PadCommand::Lift {
                finger: finger(words.next())?,
            },
            "clear" => PadCommand::Clear,
            "status" => PadCommand::Status,
            "help" => PadCommand::Help,
            "" => return Err("empty request".into()),
            other => {
                return Err(format!(
                    "unknown request '{other}' (play, draw, touch, move, lift, clear, status, help)"
                ));
            }
        };
        if let Some(extra) = words.next() {
            return Err(format!("unexpected '{extra}' after the {verb} request"));
        }
        Ok(cmd)
    }
}

/// Something to play once.
#[derive(Debug, Clone, PartialEq)]
pub struct Item {
    pub name: String,
    pub script: Script,
}

/// What the pad is doing, for the sensor edge.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct PadStatus {
    /// An item plays (or its pause runs) or a live finger touches.
    pub busy: bool,
    /// Items waiting behind the current one.
    pub queued: usize,
    /// Items finished so far.
    pub done_seq: u64,
}

/// The on-demand simulated sensor.
pub struct Pad {
    config: SimConfig,
    variation: Variation,
    /// Pause after each item, s.
    pub gap: f64,
    rng: ChaCha8Rng,
    noise: Option<Normal<f64>>,
    frame: Frame,
    queue: VecDeque<Item>,
    /// The item playing, its start time, and whether it is the loop.
    current: Option<(Item, f64, bool)>,
    looped: Option<Item>,
    live: [Option<FingerKey>; LIVE_FINGERS],
    done_seq: u64,
    start: Option<f64>,
    next_frame: u64,
}

impl Pad {
    pub fn new(config: SimConfig, variation: Variation) -> Pad {
        Pad {
            config,
            variation,
            gap: 0.8,
            rng: ChaCha8Rng::seed_from_u64(config.seed),
            noise: Normal::new(0.0, config.noise)
                .ok()
                .filter(|_| config.noise > 0.0),
            frame: Frame::zeros(config.geometry),
            queue: VecDeque::new(),
            current: None,
            looped: None,
            live: [None; LIVE_FINGERS],
            done_seq: 0,
            start: None,
            next_frame: 0,
        }
    }

    pub fn geometry(&self) -> Geometry {
        self.config.geometry
    }

    /// How gestures and letters are performed from now on.
    pub fn set_variation(&mut self, v: Variation) {
        self.variation = v;
    }

    /// The item played whenever the pad is otherwise idle (`None`: stay idle).
    pub fn set_loop(&mut self, item: Option<Item>) {
        if self.current.as_ref().is_some_and(|c| c.2) {
            self.current = None;
        }
        self.looped = item;
    }

    /// The script of a gesture or letter name, performed as the pad's variation.
    pub fn item(&self, name: &str) -> Result<Item, String> {
        let g = self.config.geometry;
        if let Some(kind) = SymbolKind::from_name(name).filter(|k| SymbolKind::GESTURES.contains(k))
        {
            return Ok(Item {
                name: name.to_string(),
                script: gesture(kind, &self.variation, &g),
            });
        }
        let class = match name {
            "@" => "at",
            "&" => "ampersand",
            "/" => "slash",
            "?" => "question_mark",
            other => other,
        };
        if let Some(script) = letter(class, &self.variation, &g) {
            return Ok(Item {
                name: name.to_string(),
                script,
            });
        }
        let gestures: Vec<&str> = SymbolKind::GESTURES.iter().map(|k| k.name()).collect();
        Err(format!(
            "unknown item '{name}' (gestures: {}; letters and shapes: {})",
            gestures.join(" "),
            mca_symbols::builtin::CLASSES.join(" ")
        ))
    }

    /// Runs one request; the answer is one line for the requester.
    pub fn request(&mut self, cmd: PadCommand) -> Result<String, String> {
        match cmd {
            PadCommand::Play(names) => {
                let items = names
                    .iter()
                    .map(|n| self.item(n))
                    .collect::<Result<Vec<_>, _>>()?;
                let n = items.len();
                self.queue.extend(items);
                Ok(format!(
                    "queued {n}: {}; done_seq reaches {} when they are finished",
                    names.join(" "),
                    self.target_done()
                ))
            }
            PadCommand::Draw {
                finger: _,
                points,
                seconds,
            } => {
                let item = path_item(&points, seconds, &self.variation, &self.config.geometry);
                self.queue.push_back(item);
                Ok(format!(
                    "queued a path of {} point(s); done_seq reaches {} when it is finished",
                    points.len(),
                    self.target_done()
                ))
            }
            PadCommand::Touch { finger, x, y } | PadCommand::Move { finger, x, y } => {
                self.live[finger] = Some(self.key(x, y));
                Ok(format!("{} at {x:.2},{y:.2}", FINGER_NAMES[finger]))
            }
            PadCommand::Lift { finger } => {
                self.live[finger] = None;
                Ok(format!("{} lifted", FINGER_NAMES[finger]))
            }
            PadCommand::Clear => {
                let n = self.queue.len() + usize::from(self.current.is_some());
                self.queue.clear();
                self.current = None;
                self.live = [None; LIVE_FINGERS];
                Ok(format!("cleared {n} item(s) and every finger"))
            }
            PadCommand::Status => Ok(self.describe()),
            PadCommand::Help => Ok(PAD_HELP.to_string()),
        }
    }

    /// The `done_seq` at which everything queued so far has finished.
    fn target_done(&self) -> u64 {
        let playing = self.current.as_ref().is_some_and(|c| !c.2);
        self.done_seq + self.queue.len() as u64 + u64::from(playing)
    }

    fn describe(&self) -> String {
        let s = self.status();
        let playing = match &self.current {
            Some((item, _, looped)) => {
                format!("{}{}", item.name, if *looped { " (loop)" } else { "" })
            }
            None => "nothing".into(),
        };
        let fingers: Vec<String> = self
            .live
            .iter()
            .enumerate()
            .filter_map(|(i, k)| k.map(|k| format!("{}@{:.2},{:.2}", FINGER_NAMES[i], k.x, k.y)))
            .collect();
        format!(
            "busy={} queued={} done_seq={} playing={playing} fingers={}",
            u8::from(s.busy),
            s.queued,
            s.done_seq,
            if fingers.is_empty() {
                "none".into()
            } else {
                fingers.join(",")
            }
        )
    }

    fn key(&self, x: f64, y: f64) -> FingerKey {
        FingerKey {
            t: 0.0,
            x,
            y,
            pressure_kpa: self.variation.pressure_kpa,
            sigma_major: SIGMA.0,
            sigma_minor: SIGMA.1,
            angle: 0.0,
        }
    }

    pub fn status(&self) -> PadStatus {
        PadStatus {
            busy: self.current.as_ref().is_some_and(|c| !c.2)
                || self.live.iter().any(Option::is_some),
            queued: self.queue.len(),
            done_seq: self.done_seq,
        }
    }

    /// Advances the item queue to time `t` (s).
    fn advance(&mut self, t: f64) {
        if let Some((item, start, looped)) = &self.current {
            let pause = if *looped { 0.5 } else { self.gap };
            if t >= start + item.script.duration() + pause {
                if !*looped {
                    self.done_seq += 1;
                }
                self.current = None;
            }
        }
        if self.current.is_none() {
            if let Some(item) = self.queue.pop_front() {
                self.current = Some((item, t, false));
            } else if self.live.iter().all(Option::is_none)
                && let Some(l) = &self.looped
            {
                self.current = Some((l.clone(), t, true));
            }
        }
    }

    /// The frame due at `t`, if a new one is (frames come at the configured frame rate; a
    /// late poll gets only the newest, as a real sensor shows only its latest image).
    pub fn poll(&mut self, t: f64) -> Option<(f64, &Frame)> {
        let start = *self.start.get_or_insert(t);
        let period = 1.0 / self.config.frame_rate.max(1e-3);
        let due = start + self.next_frame as f64 * period;
        self.advance(t);
        if t + 1e-9 < due {
            return None;
        }
        let n = ((t - start) / period + 1e-9).floor() as u64;
        self.next_frame = n + 1;
        let stamp = start + n as f64 * period;
        let scripted = self
            .current
            .as_ref()
            .map(|(item, s0, _)| (item, stamp - s0));
        let keys = scripted
            .into_iter()
            .flat_map(|(item, st)| item.script.touching(st))
            .chain(self.live.iter().flatten().copied());
        render_keys(
            keys,
            &self.config,
            &mut self.frame,
            self.noise.as_ref(),
            &mut self.rng,
        );
        Some((stamp, &self.frame))
    }
}

/// A one-finger path through `points` (cells) at constant speed; one point is a press held for
/// `seconds` (default 0.3 s).
pub fn path_item(points: &[(f64, f64)], seconds: Option<f64>, v: &Variation, g: &Geometry) -> Item {
    let length: f64 = points
        .windows(2)
        .map(|w| (w[1].0 - w[0].0).hypot(w[1].1 - w[0].1))
        .sum();
    let total = seconds.unwrap_or((length * g.pitch_mm / DRAW_SPEED_MM_S).max(0.3));
    let mut keys = Vec::with_capacity(points.len() + 1);
    let mut along = 0.0;
    for (i, p) in points.iter().enumerate() {
        if i > 0 {
            let q = points[i - 1];
            along += (p.0 - q.0).hypot(p.1 - q.1);
        }
        let t = if length > 0.0 {
            total * along / length
        } else {
            0.0
        };
        keys.push(finger_key(t, p.0, p.1, v.pressure_kpa));
    }
    if length == 0.0
        && let Some(&last) = points.last()
    {
        keys.push(finger_key(total, last.0, last.1, v.pressure_kpa));
    }
    Item {
        name: format!("path({})", points.len()),
        script: Script {
            fingers: vec![FingerScript { keys }],
        },
    }
}

fn finger_key(t: f64, x: f64, y: f64, pressure_kpa: f64) -> FingerKey {
    FingerKey {
        t,
        x,
        y,
        pressure_kpa,
        sigma_major: SIGMA.0,
        sigma_minor: SIGMA.1,
        angle: 0.0,
    }
}

/// A handwritten character of mca-symbols' built-in alphabet as a one-finger script, about 8
/// cells tall for the full ascender-to-descender band, centred on the pad, written in the
/// variation's duration (at least 0.6 s: the shapes are long).
pub fn letter(class: &str, v: &Variation, g: &Geometry) -> Option<Script> {
    let gesture = mca_symbols::builtin::gesture(class)?;
    let stroke = gesture.first()?;
    if stroke.is_empty() {
        return None;
    }
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for p in stroke {
        x0 = x0.min(p.x);
        x1 = x1.max(p.x);
        y0 = y0.min(p.y);
        y1 = y1.max(p.y);
    }
    // Shapes are 100 units per x-height; fit them into the pad with a cell of margin.
    let (w, h) = ((x1 - x0).max(1.0), (y1 - y0).max(1.0));
    let room_x = (g.cols as f64 - 3.0).max(1.0);
    let room_y = (g.rows as f64 - 3.0).max(1.0);
    let scale = (room_x / w).min(room_y / h).min(3.0 / 100.0);
    let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
    let (mx, my) = ((g.cols as f64 - 1.0) / 2.0, (g.rows as f64 - 1.0) / 2.0);
    let pts: Vec<(f64, f64)> = stroke
        .iter()
        .map(|p| (mx + (p.x - cx) * scale, my + (p.y - cy) * scale))
        .collect();
    let seconds = v.duration_s.max(0.6) * 1.5;
    let item = path_item(&pts, Some(seconds), v, g);
    Some(item.script)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::image::{ImageParams, contacts};
    use proptest::prelude::*;

    fn pad() -> Pad {
        Pad::new(
            SimConfig {
                noise: 0.0,
                ..SimConfig::default()
            },
            Variation::default(),
        )
    }

    /// Polls every millisecond until `until`; returns (t, number of contacts) of every frame.
    fn run(p: &mut Pad, from: f64, until: f64) -> Vec<(f64, usize)> {
        let mut out = Vec::new();
        let mut t = from;
        while t < until {
            if let Some((stamp, f)) = p.poll(t) {
                out.push((stamp, contacts(f, &ImageParams::default()).len()));
            }
            t += 0.001;
        }
        out
    }

    #[test]
    fn requests_parse_and_errors_say_what_was_expected() {
        assert_eq!(
            PadCommand::parse("play prismatic5 h"),
            Ok(PadCommand::Play(vec!["prismatic5".into(), "h".into()]))
        );
        assert_eq!(
            PadCommand::parse("draw middle 1,2 3.5,4 over 0.5"),
            Ok(PadCommand::Draw {
                finger: 2,
                points: vec![(1.0, 2.0), (3.5, 4.0)],
                seconds: Some(0.5)
            })
        );
        assert_eq!(
            PadCommand::parse("touch 0 3 4"),
            Ok(PadCommand::Touch {
                finger: 0,
                x: 3.0,
                y: 4.0
            })
        );
        assert!(
            PadCommand::parse("draw 7 1,1")
                .unwrap_err()
                .contains("not a finger")
        );
        assert!(
            PadCommand::parse("draw 0 1;1")
                .unwrap_err()
                .contains("not a point")
        );
        assert!(
            PadCommand::parse("fly 0")
                .unwrap_err()
                .contains("unknown request 'fly'")
        );
        assert!(
            PadCommand::parse("lift 0 now")
                .unwrap_err()
                .contains("unexpected 'now'")
        );
        assert!(PadCommand::parse("play").is_err());
    }

    #[test]
    fn items_play_once_in_order_and_count_when_finished() {
        let mut p = pad();
        assert!(p.request(PadCommand::Play(vec!["wave".into()])).is_err());
        let reply = p
            .request(PadCommand::Play(vec!["hook".into(), "z".into()]))
            .unwrap();
        assert!(reply.contains("done_seq reaches 2"), "{reply}");
        let frames = run(&mut p, 0.0, 0.5);
        assert!(p.status().busy);
        assert_eq!(p.status().queued, 1);
        // Four fingers of the hook, then one for the letter.
        assert_eq!(frames.iter().map(|f| f.1).max(), Some(4));
        let frames = run(&mut p, 0.5, 6.0);
        assert_eq!(p.status().done_seq, 2);
        assert!(!p.status().busy);
        assert!(frames.iter().any(|f| f.1 == 1));
        assert_eq!(frames.last().map(|f| f.1), Some(0));
    }

    #[test]
    fn live_fingers_render_where_they_were_put_until_lifted() {
        let mut p = pad();
        p.request(PadCommand::Touch {
            finger: 2,
            x: 4.0,
            y: 5.0,
        })
        .unwrap();
        let f = p.poll(0.0).map(|(_, f)| f.clone()).unwrap();
        let c = contacts(&f, &ImageParams::default());
        assert_eq!(c.len(), 1);
        assert!(
            (c[0].x - 4.0).abs() < 0.1 && (c[0].y - 5.0).abs() < 0.1,
            "{c:?}"
        );
        assert!(p.status().busy);
        p.request(PadCommand::Lift { finger: 2 }).unwrap();
        let f = p.poll(0.05).map(|(_, f)| f.clone()).unwrap();
        assert!(contacts(&f, &ImageParams::default()).is_empty());
        assert_eq!(p.status().done_seq, 0, "live fingers are not items");
    }

    #[test]
    fn a_loop_plays_only_while_nothing_else_is_asked() {
        let mut p = pad();
        let hook = p.item("hook").unwrap();
        p.set_loop(Some(hook));
        let frames = run(&mut p, 0.0, 3.0);
        let touching = frames.iter().filter(|f| f.1 > 0).count();
        assert!(touching > 40, "{touching}");
        assert_eq!(p.status().done_seq, 0);
        assert!(!p.status().busy, "the loop is not work a driver waits for");
    }

    #[test]
    fn a_press_is_held_at_its_point() {
        let g = Geometry::DSAMOD6;
        let item = path_item(&[(14.0, 1.0)], None, &Variation::default(), &g);
        assert!((item.script.duration() - 0.3).abs() < 1e-9);
        let k = item.script.touching(0.15).next().unwrap();
        assert_eq!((k.x, k.y), (14.0, 1.0));
    }

    #[test]
    fn letters_fit_on_the_pad() {
        let g = Geometry::DSAMOD6;
        for c in ["a", "h", "g", "@", "&"] {
            let class = match c {
                "@" => "at",
                "&" => "ampersand",
                other => other,
            };
            let s = letter(class, &Variation::default(), &g).unwrap();
            for k in &s.fingers[0].keys {
                assert!(
                    k.x >= 1.0 && k.x <= 14.0 && k.y >= 1.0 && k.y <= 10.0,
                    "{c}: {k:?}"
                );
            }
        }
        assert!(letter("nothing", &Variation::default(), &g).is_none());
    }

    proptest! {
        #[test]
        fn parsing_never_panics(s in "\\PC{0,40}") {
            let _ = PadCommand::parse(&s);
        }

        #[test]
        fn parsed_draws_have_finite_points(words in proptest::collection::vec("[0-9.,a-z-]{1,6}", 0..6)) {
            let text = format!("draw 0 {}", words.join(" "));
            if let Ok(PadCommand::Draw { points, .. }) = PadCommand::parse(&text) {
                prop_assert!(points.iter().all(|p| p.0.is_finite() && p.1.is_finite()));
            }
        }
    }
}

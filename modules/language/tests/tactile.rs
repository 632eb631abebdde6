//! End to end: gestures and strokes played on the simulated DSAMOD-6, through mca-tactile's
//! Pipeline and the adapter (`mca_language::tactile`) into the project's DFA, give the robot
//! commands of each of the four input modes. Expected values come from the *script* (where the
//! simulated finger really went), not from what the pipeline measured.

#![allow(clippy::unwrap_used)]

use mca_language::tactile::{FingerRoles, SensorFrame, input, symbol_for_class};
use mca_language::{
    Command, Dfa, DirectMapper, DirectScales, DirectSetpoint, Event, Input, Interpreter, Mode,
    Scales, Symbol, SymbolKey, Target,
};
use mca_tactile::synth::{Variation, gesture};
use mca_tactile::{
    FingerKey, FingerScript, Geometry, Pipeline, PipelineParams, Script, SimConfig,
    SimulatedDsamod6, SymbolKind, TactileSource,
};

const PROJECT: &str = include_str!(concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../config/language/tactile.dfa"
));
const G: Geometry = Geometry::DSAMOD6;
/// The sensor's centre in cells.
const CX: f64 = 7.5;
const CY: f64 = 5.5;

/// One finger moving along `path(s)`, s in [0, 1], in cells, over `duration` s.
fn finger(duration: f64, path: impl Fn(f64) -> (f64, f64)) -> Script {
    let keys = (0..=30)
        .map(|i| {
            let s = f64::from(i) / 30.0;
            let (x, y) = path(s);
            FingerKey {
                t: duration * s,
                x,
                y,
                pressure_kpa: 70.0,
                sigma_major: 0.65,
                sigma_minor: 0.5,
                angle: 0.0,
            }
        })
        .collect();
    Script {
        fingers: vec![FingerScript { keys }],
    }
}

fn line(from: (f64, f64), to: (f64, f64), duration: f64) -> Script {
    finger(duration, move |s| {
        (from.0 + (to.0 - from.0) * s, from.1 + (to.1 - from.1) * s)
    })
}

/// A direct-mode frame: the setpoint and where the script's first finger really was.
struct Frame {
    set: DirectSetpoint,
    truth: Option<(f64, f64)>,
}

/// The whole chain around one interpreter, on a clock that runs on between gestures.
struct Session {
    run: Interpreter,
    mapper: DirectMapper,
    now: f64,
    events: Vec<Event>,
    frames: Vec<Frame>,
    frame: SensorFrame,
}

impl Session {
    fn new() -> Session {
        let dfa = Dfa::parse(PROJECT, "tactile.dfa").unwrap().dfa;
        Session {
            run: Interpreter::new(dfa, Scales::default()),
            mapper: DirectMapper::new(DirectScales::default()),
            now: 0.0,
            events: Vec::new(),
            frames: Vec::new(),
            frame: SensorFrame::new(&G),
        }
    }

    /// Plays `script` on a fresh simulated sensor at 1 kHz until the symbol has ended, feeding
    /// every finished entry to the interpreter and every frame to the direct mapper.
    fn play(&mut self, script: Script) {
        let truth_script = script.clone();
        let until = script.duration() + 0.5;
        let mut sensor = SimulatedDsamod6::new(SimConfig::default(), script, false);
        let mut symbols = Pipeline::new(G, PipelineParams::default());
        let mut live = Pipeline::new(G, PipelineParams::default());
        let mut roles = FingerRoles::default();
        let start = self.now;
        let mut last_frame = 0.0;
        for i in 0..=(until * 1000.0) as u64 {
            let t = i as f64 * 0.001;
            self.now = start + t;
            let event = match sensor.poll(t).unwrap() {
                Some(reading) => {
                    let event = symbols.step(&reading);
                    let samples = roles.update(live.track(&reading), &G);
                    self.mapper.set_target(match self.run.mode() {
                        Mode::DirectTcp => Some(Target::Tcp),
                        Mode::DirectHead => Some(Target::Head),
                        Mode::DirectOrientation => Some(Target::Orientation),
                        _ => None,
                    });
                    let set = *self.mapper.update(samples, t - last_frame);
                    last_frame = t;
                    let truth = truth_script.fingers[0]
                        .at(t)
                        .map(|k| self.frame.cell_to_language(k.x, k.y));
                    self.frames.push(Frame { set, truth });
                    event
                }
                None => symbols.idle(t),
            };
            if let Some(e) = event {
                self.run
                    .feed(&input(&e, &self.frame), self.now, &mut self.events);
            }
            self.run.tick(self.now, &mut self.events);
        }
    }

    fn gesture(&mut self, kind: SymbolKind) {
        self.play(gesture(kind, &Variation::default(), &G));
    }

    /// Handwritten characters, by mca-symbols class name, half a second apart.
    fn write(&mut self, classes: &[&str]) {
        for c in classes {
            let id = symbol_for_class(c).unwrap();
            let s = Symbol {
                key: SymbolKey::Id(id),
                params: Default::default(),
            };
            self.run.feed(&Input::symbol(s), self.now, &mut self.events);
            self.wait(0.5);
        }
    }

    fn wait(&mut self, seconds: f64) {
        self.now += seconds;
        self.run.tick(self.now, &mut self.events);
    }

    fn commands(&self) -> Vec<Command> {
        self.events
            .iter()
            .filter_map(|e| match e {
                Event::Command(c) => Some(*c),
                _ => None,
            })
            .collect()
    }

    fn names(&self) -> Vec<&'static str> {
        self.commands().iter().map(|c| c.kind.name()).collect()
    }

    fn rejected(&self) -> usize {
        self.events
            .iter()
            .filter(|e| matches!(e, Event::Rejected { .. }))
            .count()
    }
}

// ---- abstract mode ----

#[test]
fn a_prismatic5_gesture_grasps_with_its_pressure_and_speed_after_the_timeout() {
    let mut s = Session::new();
    s.gesture(SymbolKind::Prismatic5);
    assert!(
        s.commands().is_empty(),
        "acts only after 1.5 s: {:?}",
        s.events
    );
    s.wait(2.0);
    let c = s.commands();
    assert_eq!(s.names(), ["grasp"], "{:?}", s.events);
    assert_eq!(c[0].args[0], 4.0, "grasp type prismatic5");
    // 70 kPa on the saturating characteristic is 58 % of full scale at the peak; the symbol's
    // mean pressure over all contacts, touch-down and lift included, is below that.
    assert!(
        c[0].args[1] > 0.2 && c[0].args[1] < 0.6,
        "force {}",
        c[0].args[1]
    );
    // The gesture lasts 0.8 s minus the fingers' staggered touch and lift (up to 0.12 s).
    let speed = c[0].args[2];
    assert!(speed > 1.0 / 0.85 && speed < 1.0 / 0.6, "speed {speed}");
    assert_eq!(c[0].args[3], 0.0, "no object named");
    assert_eq!(s.run.state(), 0);
}

#[test]
fn a_grasp_gesture_then_the_object_gesture_and_a_letter_grasps_that_object() {
    let mut s = Session::new();
    s.gesture(SymbolKind::Hook);
    s.gesture(SymbolKind::Object);
    s.write(&["c"]);
    let c = s.commands();
    assert_eq!(s.names(), ["grasp"], "{:?}", s.events);
    assert_eq!(
        (c[0].args[0], c[0].args[3]),
        (7.0, f64::from(u32::from('c')))
    );
    assert_eq!(s.rejected(), 0);
}

#[test]
fn the_fist_stops_from_any_state() {
    type Setup = fn(&mut Session);
    let setups: [(&str, Setup); 6] = [
        ("start", |_| {}),
        ("direct tcp", |s| s.write(&["at", "h"])),
        ("indirect translate", |s| s.write(&["ampersand", "t"])),
        ("grasp pending", |s| s.gesture(SymbolKind::Prismatic2)),
        ("object chosen", |s| s.gesture(SymbolKind::Object)),
        ("g typed", |s| s.write(&["g"])),
    ];
    for (name, setup) in setups {
        let mut s = Session::new();
        setup(&mut s);
        let before = s.commands().len();
        s.gesture(SymbolKind::Stop);
        s.wait(3.0);
        let after = &s.names()[before..];
        assert_eq!(after, ["stop"], "{name}: {:?}", s.events);
        assert_eq!((s.run.state(), s.run.mode()), (0, Mode::Abstract), "{name}");
    }
}

// ---- direct mode ----

#[test]
fn a_middle_finger_stroke_in_direct_mode_drives_the_tcp_and_stops_on_lift() {
    let mut s = Session::new();
    s.write(&["at", "h"]);
    assert_eq!(s.run.mode(), Mode::DirectTcp);
    let (from, to) = ((4.0, 7.0), (11.0, 4.0));
    s.play(line(from, to, 1.0));
    let xy = DirectScales::default().xy;
    let driven: Vec<&Frame> = s.frames.iter().filter(|f| f.set.active).collect();
    assert!(driven.len() > 30, "{} active frames", driven.len());
    let origin = driven[0].truth.unwrap();
    for f in &driven {
        let (x, y) = f.truth.unwrap();
        // 2.5 mm: centroid noise plus the tracker's frame of latency at 46 mm/s.
        let tol = 2.5 * xy;
        assert!(
            (f.set.tcp[0] - (x - origin.0) * xy).abs() < tol,
            "x {:?} vs {x}",
            f.set.tcp
        );
        assert!(
            (f.set.tcp[1] - (y - origin.1) * xy).abs() < tol,
            "y {:?} vs {y}",
            f.set.tcp
        );
    }
    // One touch-down, one origin; the stroke went 42 mm right and 18 mm up.
    assert!(driven.iter().all(|f| f.set.origin_seq == 1));
    let end = driven.last().unwrap().set.tcp;
    assert!(
        (end[0] - 42.0 * xy).abs() < 4.0 * xy && (end[1] - 18.0 * xy).abs() < 4.0 * xy,
        "{end:?}"
    );
    let last = s.frames.last().unwrap();
    assert!(
        !last.set.active && last.truth.is_none(),
        "lifted: hold still"
    );
    // The finished stroke drove the robot; for the DFA it is not an error.
    assert_eq!(s.rejected(), 0);
    assert!(s.events.iter().any(|e| matches!(e, Event::Ignored { .. })));
    assert_eq!(s.run.mode(), Mode::DirectTcp);
}

// ---- indirect mode ----

#[test]
fn a_straight_stroke_in_indirect_mode_translates_by_its_vector() {
    let mut s = Session::new();
    s.write(&["ampersand", "t"]);
    let (from, to) = ((3.5, 8.0), (12.0, 3.0));
    s.play(line(from, to, 0.8));
    let c = s.commands();
    assert_eq!(
        s.names(),
        ["indirect_translate", "translate"],
        "{:?}",
        s.events
    );
    let f = s.frame;
    let (a, b) = (
        f.cell_to_language(from.0, from.1),
        f.cell_to_language(to.0, to.1),
    );
    let k = Scales::default().translate;
    let (dx, dy) = ((b.0 - a.0) * k, (b.1 - a.1) * k);
    let t = &c[1].args;
    assert!(
        (t[0] - dx).abs() < 3.0 * k && (t[1] - dy).abs() < 3.0 * k,
        "{t:?} vs {dx} {dy}"
    );
    assert!((t[2] - dx.hypot(dy)).abs() < 3.0 * k, "length {t:?}");
    // Direction from the sensor's y axis towards x: right and up is between 0 and 90 degrees.
    assert!((t[3] - dx.atan2(dy)).abs() < 0.08, "direction {t:?}");
}

#[test]
fn an_arc_in_indirect_rotation_mode_rotates_by_its_central_angle() {
    for (sweep_deg, sign) in [(90.0, 1.0), (135.0, -1.0)] {
        let mut s = Session::new();
        s.write(&["ampersand", "r"]);
        let r = 3.5;
        // The image's y points down, so counter-clockwise as seen decreases the image angle.
        s.play(finger(0.9, move |p| {
            let a = -sign * f64::to_radians(sweep_deg) * p;
            (CX + r * a.cos(), CY + r * a.sin())
        }));
        let c = s.commands();
        assert_eq!(s.names(), ["indirect_rotate", "rotate"], "{:?}", s.events);
        let want = sign * f64::to_radians(sweep_deg);
        assert!(
            (c[1].args[0] - want).abs() < 0.2,
            "angle {} vs {want}",
            c[1].args[0]
        );
    }
}

// ---- button mode ----

#[test]
fn a_single_path_ending_in_a_corner_presses_that_button() {
    let corners = [
        ((14.5, 0.8), "direct_tcp", Mode::DirectTcp), // DIRECT HAND, top right
        ((14.5, 10.2), "direct_orientation", Mode::DirectOrientation), // bottom right
        ((0.5, 0.8), "direct_head", Mode::DirectHead), // top left
        ((0.5, 10.2), "exit", Mode::Abstract),        // EXIT, bottom left
    ];
    for (end, command, mode) in corners {
        let mut s = Session::new();
        s.play(line((CX, CY), end, 0.6));
        assert_eq!(s.names(), [command], "to {end:?}: {:?}", s.events);
        assert_eq!(s.run.mode(), mode);
        assert!(
            s.events.iter().any(|e| matches!(e, Event::Button { .. })),
            "{:?}",
            s.events
        );
    }
}

#[test]
fn two_fingers_ending_in_a_corner_are_no_button() {
    let mut s = Session::new();
    let mut script = line((CX, CY), (14.5, 0.8), 0.6);
    script
        .fingers
        .extend(line((CX - 4.0, CY + 3.0), (CX - 4.0, CY + 3.0), 0.6).fingers);
    s.play(script);
    assert!(
        !s.events.iter().any(|e| matches!(e, Event::Button { .. })),
        "{:?}",
        s.events
    );
}

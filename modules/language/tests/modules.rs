//! The module adapters on their edges: `language.dfa` fed with symbol ids and contact samples
//! cycle by cycle, `language.direct` following its mode, and run-time reloading.

use std::time::Duration;

use mca_core::{ControlIo, Cycle, EdgeIn, EdgeOut, Module, ParamSet, ParamValue, Registry};
use mca_language::{CommandKind, SymbolId};

const PERIOD: f64 = 0.01;

fn project_dfa() -> String {
    format!(
        "{}/../../config/language/tactile.dfa",
        env!("CARGO_MANIFEST_DIR")
    )
}

struct Harness {
    m: Box<dyn Module>,
    params: ParamSet,
    sin: Vec<f64>,
    sin_stale: Vec<bool>,
    cin: Vec<f64>,
    cin_stale: Vec<bool>,
    out: Vec<f64>,
    count: u64,
}

impl Harness {
    fn new(type_name: &str, set: &[(&str, ParamValue)]) -> Harness {
        let mut r = Registry::new();
        assert!(mca_language::register(&mut r).is_ok());
        let specs = match r.get(type_name) {
            Ok(d) => d.params.clone(),
            Err(e) => panic!("{e}"),
        };
        let mut params = ParamSet::defaults(&specs);
        for (k, v) in set {
            assert!(params.set(k, v.clone()).is_ok());
        }
        let m = match r.build(type_name, &params) {
            Ok(m) => m,
            Err(e) => panic!("{e}"),
        };
        let i = m.interface();
        Harness {
            sin: vec![0.0; i.sensor_in.width()],
            sin_stale: vec![false; i.sensor_in.width()],
            cin: vec![0.0; i.control_in.width()],
            cin_stale: vec![false; i.control_in.width()],
            out: vec![0.0; i.control_out.width()],
            params,
            m,
            count: 0,
        }
    }

    fn idx(&self, edge: &str, name: &str) -> usize {
        let i = self.m.interface();
        let e = if edge == "sensor_in" {
            i.sensor_in
        } else if edge == "control_in" {
            i.control_in
        } else {
            i.control_out
        };
        match e.index_of(name) {
            Some(k) => k,
            None => panic!("no element {name} on {edge}"),
        }
    }

    fn set_in(&mut self, name: &str, v: f64) {
        let k = self.idx("sensor_in", name);
        self.sin[k] = v;
    }

    fn get(&self, name: &str) -> f64 {
        self.out[self.idx("control_out", name)]
    }

    fn step(&mut self) {
        let cycle = Cycle {
            count: self.count,
            now: Duration::from_secs_f64(self.count as f64 * PERIOD),
            period: Duration::from_secs_f64(PERIOD),
        };
        self.count += 1;
        let sout: Vec<f64> = Vec::new();
        let mut io = ControlIo {
            control_in: EdgeIn::new(&self.cin, &self.cin_stale),
            sensor_in: EdgeIn::new(&self.sin, &self.sin_stale),
            sensor_out: &sout,
            control_out: EdgeOut::new(&mut self.out),
        };
        assert!(self.m.control(&cycle, &mut io).is_ok());
    }

    fn steps(&mut self, n: usize) {
        for _ in 0..n {
            self.step();
        }
    }

    /// Publishes a recognised symbol the way a recogniser does: id, then a new sequence number.
    fn symbol(&mut self, name: &str) {
        let id = match SymbolId::from_name(name) {
            Some(id) => id,
            None => panic!("no id for {name}"),
        };
        self.set_in("symbol", f64::from(id.0));
        let seq = self.sin[self.idx("sensor_in", "symbol_seq")] + 1.0;
        self.set_in("symbol_seq", seq);
    }

    /// Every command id sent while stepping n cycles.
    fn collect(&mut self, n: usize) -> Vec<f64> {
        let mut seen = Vec::new();
        for _ in 0..n {
            let before = self.get("command_seq");
            self.step();
            if self.get("command_seq") != before {
                seen.push(self.get("command"));
            }
        }
        seen
    }
}

fn dfa_module() -> Harness {
    Harness::new("language.dfa", &[("file", ParamValue::Str(project_dfa()))])
}

fn id(k: CommandKind) -> f64 {
    f64::from(k.id())
}

#[test]
fn symbols_on_the_edge_become_commands_and_a_mode() {
    let mut h = dfa_module();
    h.steps(2);
    assert_eq!(h.get("command_seq"), 0.0);
    assert_eq!(h.get("priority"), 2.0);
    h.symbol("@");
    h.step();
    h.symbol("h");
    let sent = h.collect(3);
    assert_eq!(sent, [id(CommandKind::DirectTcp)]);
    assert_eq!(h.get("mode"), 1.0);
    assert_eq!(h.get("state"), 2.0);
    h.symbol("e");
    assert_eq!(h.collect(3), [id(CommandKind::Exit)]);
    assert_eq!((h.get("mode"), h.get("state")), (0.0, 0.0));
}

#[test]
fn a_single_touch_ending_in_a_corner_presses_its_button() {
    let mut h = dfa_module();
    h.set_in("contacts", 1.0);
    for k in 0..5 {
        h.set_in("x", 60.0 + 6.0 * k as f64);
        h.set_in("y", 40.0 + 5.0 * k as f64);
        h.step();
    }
    h.set_in("contacts", 0.0);
    // No symbol or letter comes for it: after pair_window (0.6 s) the stroke alone decides.
    let sent = h.collect(70);
    assert_eq!(
        sent,
        [id(CommandKind::DirectTcp)],
        "ended at (84, 60): DIRECT HAND"
    );
}

#[test]
fn a_symbol_recognised_during_the_touch_waits_for_the_lift_and_pairs_with_it() {
    let mut h = dfa_module();
    h.symbol("&");
    h.step();
    h.symbol("t");
    assert_eq!(h.collect(2), [id(CommandKind::IndirectTranslate)]);
    // A vector stroke of (30, 40) mm; the recogniser calls it 'l', which state 7 does not take.
    h.set_in("contacts", 1.0);
    for k in 0..=10 {
        h.set_in("x", 20.0 + 3.0 * k as f64);
        h.set_in("y", 20.0 + 4.0 * k as f64);
        h.step();
        if k == 8 {
            h.symbol("l");
        }
    }
    h.set_in("contacts", 0.0);
    assert_eq!(h.collect(2), [id(CommandKind::Translate)]);
    assert!((h.get("a0") - 0.06).abs() < 1e-9 && (h.get("a1") - 0.08).abs() < 1e-9);
    assert_eq!(h.get("error_seq"), 0.0);
}

#[test]
fn stop_gets_through_at_once_even_during_a_touch() {
    let mut h = dfa_module();
    h.symbol("@");
    h.step();
    h.symbol("h");
    h.steps(2);
    h.set_in("contacts", 3.0);
    h.step();
    h.symbol("stop");
    assert_eq!(h.collect(1), [id(CommandKind::Stop)]);
    h.step();
    h.set_in("contacts", 0.0);
    assert!(
        h.collect(50).is_empty(),
        "the fist's stroke must not act again"
    );
    assert_eq!((h.get("mode"), h.get("state")), (0.0, 0.0));
}

#[test]
fn bad_symbol_ids_are_counted_not_fatal() {
    let mut h = dfa_module();
    h.set_in("symbol", 500.0);
    h.set_in("symbol_seq", 1.0);
    h.step();
    h.symbol("q");
    h.step();
    assert_eq!(h.get("error_seq"), 2.0);
    assert_eq!(h.get("error_symbol"), f64::from(u32::from('q')));
}

#[test]
fn reloading_keeps_the_old_dfa_when_the_new_one_is_invalid() {
    let dir = std::env::temp_dir().join(format!("mca-language-reload-{}", std::process::id()));
    assert!(std::fs::create_dir_all(&dir).is_ok());
    let bad = dir.join("bad.dfa");
    assert!(std::fs::write(&bad, "DFA-File 1.0\nS:\n2\nDELTA:\n0,x=5\n").is_ok());
    let mut h = dfa_module();
    let value = ParamValue::Str(bad.display().to_string());
    assert!(h.params.set_runtime("file", value.clone()).is_ok());
    let r = h.m.param_changed("file", &value, &h.params);
    let msg = r.err().map(|e| e.to_string()).unwrap_or_default();
    assert!(
        msg.contains("bad.dfa:5: symbol 'x' is not in SIGMA"),
        "{msg}"
    );
    assert!(msg.starts_with("keeping the DFA from"), "{msg}");
    h.symbol("h");
    assert_eq!(
        h.collect(2),
        [id(CommandKind::Home)],
        "the old DFA still runs"
    );

    let good = dir.join("good.dfa");
    let text =
        "DFA-File 1.0\nS:\n2\nSIGMA:\nh\nSTART:\n0\nEND:\n1\nDELTA:\n0,h=1\nCOMMAND:\n1=release\n";
    assert!(std::fs::write(&good, text).is_ok());
    let value = ParamValue::Str(good.display().to_string());
    assert!(h.m.param_changed("file", &value, &h.params).is_ok());
    h.symbol("h");
    assert_eq!(h.collect(2), [id(CommandKind::Release)], "the new DFA runs");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_direct_module_follows_the_mode_and_streams_offsets() {
    let mut h = Harness::new("language.direct", &[]);
    let (mid_t, mid_x, mid_y) = (
        h.idx("sensor_in", "middle_touch"),
        h.idx("sensor_in", "middle_x"),
        h.idx("sensor_in", "middle_y"),
    );
    h.sin[mid_t] = 1.0;
    h.sin[mid_x] = 10.0;
    h.sin[mid_y] = 10.0;
    h.step();
    assert_eq!(h.get("active"), 0.0, "abstract mode: nothing streams");
    h.cin[0] = 1.0; // direct_tcp, as language.dfa's mode element says
    h.step();
    assert_eq!((h.get("active"), h.get("origin_seq")), (1.0, 1.0));
    h.sin[mid_x] = 35.0;
    h.step();
    assert!((h.get("tcp_dx") - 0.05).abs() < 1e-12);
    h.cin[0] = 2.0; // direct_head: one finger pans and tilts the head
    h.step();
    h.sin[mid_y] = 20.0;
    h.step();
    assert!(
        (h.get("head_tilt") - 0.2).abs() < 1e-12,
        "{}",
        h.get("head_tilt")
    );
    h.sin[mid_t] = 0.0;
    h.step();
    assert_eq!(h.get("active"), 0.0);
}

#[test]
fn without_a_file_the_built_in_project_dfa_runs() {
    let mut h = Harness::new("language.dfa", &[]);
    h.symbol("release");
    assert_eq!(h.collect(2), [id(CommandKind::Release)]);
}

impl Harness {
    /// Publishes a handwritten letter the way `language.from_handwriting` does.
    fn letter(&mut self, c: char) {
        self.set_in("letter", f64::from(u32::from(c)));
        let seq = self.sin[self.idx("sensor_in", "letter_seq")] + 1.0;
        self.set_in("letter_seq", seq);
    }

    /// A stroke of `paths` fingers, the primary one along x from 40 to 60 mm at y = 30 mm.
    fn stroke(&mut self, paths: f64) {
        self.set_in("contacts", paths);
        for k in 0..5 {
            self.set_in("x", 40.0 + 5.0 * k as f64);
            self.set_in("y", 30.0);
            self.step();
        }
        self.set_in("contacts", 0.0);
    }
}

#[test]
fn a_letter_pairs_with_its_one_finger_stroke() {
    let mut h = dfa_module();
    h.stroke(1.0);
    // The handwriting recogniser answers 0.4 s after the lift, inside pair_window.
    h.steps(40);
    h.letter('h');
    assert_eq!(h.collect(5), [id(CommandKind::Home)]);
    assert_eq!(h.get("error_seq"), 0.0, "the stroke did not act alone");
    // No contact block at all (only handwriting wired): the letter alone acts.
    let mut h = dfa_module();
    h.letter('h');
    assert_eq!(h.collect(5), [id(CommandKind::Home)]);
}

#[test]
fn a_letter_read_from_a_multi_finger_symbol_or_the_fist_is_dropped() {
    let mut h = dfa_module();
    h.stroke(2.0);
    h.steps(25);
    h.symbol("release");
    assert_eq!(h.collect(3), [id(CommandKind::Release)]);
    // The handwriting module also saw the primary finger's path and calls it a letter.
    h.steps(15);
    h.letter('h');
    assert!(
        h.collect(100).is_empty(),
        "the letter of a two-finger stroke does not act"
    );
    assert_eq!(h.get("error_seq"), 0.0);
    // The fist: recognised after the lift, its path read as a letter later still.
    h.stroke(1.0);
    h.steps(25);
    h.symbol("stop");
    assert_eq!(h.collect(3), [id(CommandKind::Stop)]);
    h.steps(15);
    h.letter('h');
    assert!(h.collect(100).is_empty(), "the fist's letter does not act");
}

#[test]
fn the_robot_takes_the_direct_setpoint_by_its_names() {
    // robot.skills (direct = true) is wired from language.direct with `by_name = true`.
    assert_eq!(
        mca_language::modules::DIRECT_OUT,
        mca_robot::direct::DIRECT_IN
    );
}

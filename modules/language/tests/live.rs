//! The live tactile chain as modules, in one 1 kHz thread, wired as `config/language-demo.toml`
//! wires them: requests to `tactile.sensor` write on the simulated pad, and every input mode of
//! the language comes out of `language.dfa`, `language.direct` and `language.to_planner`.
//! Expected values come from where the request put the finger, not from what the chain measured.

#![allow(clippy::unwrap_used)]

use std::time::Duration;

use mca_core::{
    ControlIo, Cycle, EdgeIn, EdgeKind, EdgeOut, Module, ParamSet, ParamValue, Registry, SenseIo,
};
use mca_language::CommandKind;

struct Node {
    name: &'static str,
    m: Box<dyn Module>,
    cin: Vec<f64>,
    cin_stale: Vec<bool>,
    sin: Vec<f64>,
    sin_stale: Vec<bool>,
    cout: Vec<f64>,
    sout: Vec<f64>,
}

/// (from node, from edge, from element) -> (to node, to edge, to element)
type Link = (usize, EdgeKind, usize, usize, usize);

struct Net {
    nodes: Vec<Node>,
    links: Vec<Link>,
    count: u64,
}

impl Net {
    fn node(&self, name: &str) -> usize {
        self.nodes.iter().position(|n| n.name == name).unwrap()
    }

    fn add(&mut self, r: &Registry, name: &'static str, ty: &str, params: &[(&str, ParamValue)]) {
        let d = r.get(ty).unwrap();
        let mut p = ParamSet::defaults(&d.params);
        for (k, v) in params {
            p.set(k, v.clone()).unwrap();
        }
        let mut m = r.build(ty, &p).unwrap();
        m.init().unwrap();
        let i = m.interface();
        self.nodes.push(Node {
            name,
            cin: vec![0.0; i.control_in.width()],
            cin_stale: vec![true; i.control_in.width()],
            sin: vec![0.0; i.sensor_in.width()],
            sin_stale: vec![true; i.sensor_in.width()],
            cout: vec![0.0; i.control_out.width()],
            sout: vec![0.0; i.sensor_out.width()],
            m,
        });
    }

    fn names(&self, n: usize, k: EdgeKind) -> Vec<String> {
        self.nodes[n]
            .m
            .interface()
            .edge(k)
            .names()
            .map(str::to_string)
            .collect()
    }

    /// Whole edge to whole edge (`by_name` = false: by position, equal widths).
    fn wire(&mut self, from: &str, to: &str, by_name: bool) {
        let (fm, fk) = from.split_once('.').unwrap();
        let (tm, tk) = to.split_once('.').unwrap();
        let (f, t) = (self.node(fm), self.node(tm));
        let (fk, tk) = (EdgeKind::parse(fk).unwrap(), EdgeKind::parse(tk).unwrap());
        let (fnames, tnames) = (self.names(f, fk), self.names(t, tk));
        if !by_name {
            assert_eq!(fnames.len(), tnames.len(), "{from} -> {to}");
        }
        for (i, n) in fnames.iter().enumerate() {
            let j = if by_name {
                tnames
                    .iter()
                    .position(|x| x == n)
                    .unwrap_or_else(|| panic!("{to}.{n}"))
            } else {
                i
            };
            self.links.push((f, fk, i, t, j));
        }
    }

    fn wire_one(&mut self, from: &str, to: &str) {
        let p: Vec<&str> = from.split('.').collect();
        let q: Vec<&str> = to.split('.').collect();
        let (f, t) = (self.node(p[0]), self.node(q[0]));
        let (fk, tk) = (
            EdgeKind::parse(p[1]).unwrap(),
            EdgeKind::parse(q[1]).unwrap(),
        );
        let i = self.names(f, fk).iter().position(|x| x == p[2]).unwrap();
        let j = self.names(t, tk).iter().position(|x| x == q[2]).unwrap();
        self.links.push((f, fk, i, t, j));
    }

    fn propagate(&mut self, from: usize) {
        for k in 0..self.links.len() {
            let (f, fk, i, t, j) = self.links[k];
            if f != from {
                continue;
            }
            let v = match fk {
                EdgeKind::SensorOut => self.nodes[f].sout[i],
                _ => self.nodes[f].cout[i],
            };
            let n = &mut self.nodes[t];
            if fk == EdgeKind::SensorOut {
                n.sin[j] = v;
                n.sin_stale[j] = false;
            } else {
                n.cin[j] = v;
                n.cin_stale[j] = false;
            }
        }
    }

    /// One cycle: sense in node order (lower first), then control in node order.
    fn step(&mut self) {
        let c = Cycle {
            count: self.count,
            now: Duration::from_millis(self.count),
            period: Duration::from_millis(1),
        };
        self.count += 1;
        for k in 0..self.nodes.len() {
            let n = &mut self.nodes[k];
            let mut io = SenseIo {
                sensor_in: EdgeIn::new(&n.sin, &n.sin_stale),
                control_in: EdgeIn::new(&n.cin, &n.cin_stale),
                sensor_out: EdgeOut::new(&mut n.sout),
            };
            n.m.sense(&c, &mut io).unwrap();
            self.propagate(k);
        }
        for k in 0..self.nodes.len() {
            let n = &mut self.nodes[k];
            let mut io = ControlIo {
                control_in: EdgeIn::new(&n.cin, &n.cin_stale),
                sensor_in: EdgeIn::new(&n.sin, &n.sin_stale),
                sensor_out: &n.sout,
                control_out: EdgeOut::new(&mut n.cout),
            };
            n.m.control(&c, &mut io).unwrap();
            self.propagate(k);
        }
    }

    fn get(&self, node: &str, kind: EdgeKind, element: &str) -> f64 {
        let n = self.node(node);
        let i = self
            .names(n, kind)
            .iter()
            .position(|x| x == element)
            .unwrap();
        match kind {
            EdgeKind::SensorOut => self.nodes[n].sout[i],
            _ => self.nodes[n].cout[i],
        }
    }

    fn request(&mut self, text: &str) -> String {
        let n = self.node("sensor");
        self.nodes[n].m.request(text).unwrap()
    }

    /// Runs until the pad's `done_seq` reaches `done`, collecting DFA commands and direct frames.
    fn run_until_done(&mut self, done: f64, out: &mut Trace) {
        for _ in 0..20_000 {
            self.step();
            out.record(self);
            if self.get("sensor", EdgeKind::SensorOut, "done_seq") >= done {
                return;
            }
        }
        panic!("pad never reached done_seq {done}");
    }
}

#[derive(Default)]
struct Trace {
    last_seq: f64,
    commands: Vec<(CommandKind, [f64; 6])>,
    /// (active, tcp_dx, tcp_dy) of language.direct every cycle.
    direct: Vec<(f64, f64, f64)>,
}

impl Trace {
    fn record(&mut self, net: &Net) {
        let seq = net.get("dfa", EdgeKind::ControlOut, "command_seq");
        if seq != self.last_seq {
            self.last_seq = seq;
            let id = net.get("dfa", EdgeKind::ControlOut, "command");
            let kind = CommandKind::all()
                .find(|k| f64::from(k.id()) == id)
                .unwrap();
            let args =
                std::array::from_fn(|i| net.get("dfa", EdgeKind::ControlOut, &format!("a{i}")));
            self.commands.push((kind, args));
        }
        self.direct.push((
            net.get("direct", EdgeKind::ControlOut, "active"),
            net.get("direct", EdgeKind::ControlOut, "tcp_dx"),
            net.get("direct", EdgeKind::ControlOut, "tcp_dy"),
        ));
    }

    fn kinds(&self) -> Vec<&'static str> {
        self.commands.iter().map(|c| c.0.name()).collect()
    }
}

fn net() -> Net {
    let mut r = Registry::new();
    mca_tactile::register(&mut r).unwrap();
    mca_symbols::register(&mut r).unwrap();
    mca_language::register(&mut r).unwrap();
    let mut n = Net {
        nodes: Vec::new(),
        links: Vec::new(),
        count: 0,
    };
    let s = |v: &str| ParamValue::Str(v.into());
    n.add(&r, "sensor", "tactile.sensor", &[("gesture", s("none"))]);
    n.add(&r, "contacts", "tactile.contacts", &[]);
    n.add(&r, "recognizer", "tactile.recognizer", &[]);
    n.add(&r, "handwriting", "symbols.handwriting", &[]);
    n.add(&r, "from_tactile", "language.from_tactile", &[]);
    n.add(&r, "from_handwriting", "language.from_handwriting", &[]);
    n.add(&r, "dfa", "language.dfa", &[]);
    n.add(&r, "to_planner", "language.to_planner", &[]);
    n.add(&r, "direct", "language.direct", &[("input", s("contacts"))]);
    n.wire("sensor.sensor_out", "contacts.sensor_in", false);
    n.wire("contacts.sensor_out", "recognizer.sensor_in", false);
    n.wire("contacts.sensor_out", "direct.sensor_in", false);
    n.wire("recognizer.sensor_out", "from_tactile.sensor_in", false);
    for (a, b) in [
        ("touching", "touching"),
        ("cx", "x"),
        ("cy", "y"),
        ("cpressure", "pressure"),
    ] {
        n.wire_one(
            &format!("recognizer.sensor_out.{a}"),
            &format!("handwriting.sensor_in.{b}"),
        );
    }
    n.wire(
        "handwriting.sensor_out",
        "from_handwriting.sensor_in",
        false,
    );
    n.wire("from_tactile.sensor_out", "dfa.sensor_in", true);
    n.wire("from_handwriting.sensor_out", "dfa.sensor_in", true);
    n.wire("dfa.control_out", "to_planner.control_in", false);
    n.wire_one("dfa.control_out.mode", "direct.control_in.mode");
    n
}

#[test]
fn letters_gestures_buttons_strokes_and_direct_motion_through_the_live_chain() {
    let mut n = net();
    let mut tr = Trace::default();
    let cell_mm = 6.0;

    // Abstract mode: a handwritten h is "home"; a prismatic5 grasps after the DFA's 1.5 s.
    let reply = n.request("play h");
    assert!(reply.contains("done_seq reaches 1"), "{reply}");
    n.run_until_done(1.0, &mut tr);
    assert_eq!(tr.kinds(), ["home"], "letter h");
    n.request("play prismatic5");
    n.run_until_done(2.0, &mut tr);
    for _ in 0..1500 {
        n.step();
        tr.record(&n);
    }
    assert_eq!(tr.kinds(), ["home", "grasp"], "{:?}", tr.commands);
    assert_eq!(tr.commands[1].1[0], 4.0, "grasp type prismatic5");

    // Button: a press in the top-right corner cell is DIRECT HAND.
    n.request("draw 0 14.5,0.5");
    n.run_until_done(3.0, &mut tr);
    assert_eq!(tr.kinds().last(), Some(&"direct_tcp"), "{:?}", tr.kinds());
    assert_eq!(n.get("dfa", EdgeKind::ControlOut, "mode"), 1.0);

    // Direct: the finger moves 4 cells right and 2 up (towards row 0); the TCP offset follows
    // while it touches (0.002 m per mm) and stops at the lift.
    let from = tr.direct.len();
    n.request("draw middle 5,7 9,5 over 1.0");
    n.run_until_done(4.0, &mut tr);
    let active: Vec<&(f64, f64, f64)> = tr.direct[from..].iter().filter(|d| d.0 > 0.5).collect();
    assert!(active.len() > 800, "active for {} cycles", active.len());
    let last = active.last().unwrap();
    let (want_x, want_y) = (4.0 * cell_mm * 0.002, 2.0 * cell_mm * 0.002);
    assert!(
        (last.1 - want_x).abs() < 0.006 && (last.2 - want_y).abs() < 0.006,
        "{last:?}"
    );
    assert_eq!(
        tr.direct.last().map(|d| d.0),
        Some(0.0),
        "inactive after the lift"
    );

    // EXIT button (bottom-left cell) leaves the direct mode.
    n.request("draw 0 0.5,10.5");
    n.run_until_done(5.0, &mut tr);
    assert_eq!(tr.kinds().last(), Some(&"exit"), "{:?}", tr.kinds());
    assert_eq!(n.get("dfa", EdgeKind::ControlOut, "mode"), 0.0);

    // Indirect: & t, then a straight stroke 6 cells right is a translation of 36 mm x 0.002.
    n.request("play & t");
    n.run_until_done(7.0, &mut tr);
    assert_eq!(
        n.get("dfa", EdgeKind::ControlOut, "mode"),
        4.0,
        "{:?}",
        tr.kinds()
    );
    n.request("draw 0 4,6 10,6");
    n.run_until_done(8.0, &mut tr);
    let (k, a) = *tr.commands.last().unwrap();
    assert_eq!(k, CommandKind::Translate, "{:?}", tr.kinds());
    assert!((a[0] - 0.072).abs() < 0.012 && a[1].abs() < 0.012, "{a:?}");

    // Stop from the indirect mode: the fist.
    n.request("play stop");
    n.run_until_done(9.0, &mut tr);
    assert_eq!(tr.kinds().last(), Some(&"stop"), "{:?}", tr.kinds());
    assert_eq!(n.get("dfa", EdgeKind::ControlOut, "mode"), 0.0);
    assert_eq!(
        n.get("dfa", EdgeKind::ControlOut, "error_seq"),
        0.0,
        "no input was rejected on the way"
    );
    // The planner ring got home, grasp, translate and stop.
    assert_eq!(n.get("to_planner", EdgeKind::SensorOut, "passed"), 4.0);
}

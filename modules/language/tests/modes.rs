//! The four input modes on the project's DFA, driven through the language's own input types
//! (symbols by name, strokes, per-finger contact samples), plus the property tests.

use std::f64::consts::FRAC_PI_2;

use mca_language::word::{parse_word, run_word};
use mca_language::{
    Command, CommandKind, ContactSample, Dfa, DirectMapper, DirectScales, Event, Finger, Input,
    Interpreter, Mode, Scales, Symbol, Target,
};
use proptest::prelude::*;

const PROJECT: &str = include_str!(concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../config/language/tactile.dfa"
));
const EXCERPT: &str = include_str!("data/thesis-excerpt.dfa");

fn dfa(text: &str) -> Dfa {
    match Dfa::parse(text, "t.dfa") {
        Ok(l) => l.dfa,
        Err(e) => panic!("{e}"),
    }
}

fn interpreter() -> Interpreter {
    Interpreter::new(dfa(PROJECT), Scales::default())
}

/// Runs a CLI-style word and returns every event and the interpreter.
fn run(word: &str) -> (Vec<Event>, Interpreter) {
    let mut i = interpreter();
    let tokens = match parse_word(word) {
        Ok(t) => t,
        Err(e) => panic!("{e}"),
    };
    let events = run_word(&mut i, &tokens, 0.5)
        .into_iter()
        .flat_map(|s| s.events)
        .collect();
    (events, i)
}

fn commands(events: &[Event]) -> Vec<Command> {
    events
        .iter()
        .filter_map(|e| match e {
            Event::Command(c) => Some(*c),
            _ => None,
        })
        .collect()
}

fn kinds(events: &[Event]) -> Vec<CommandKind> {
    commands(events).iter().map(|c| c.kind).collect()
}

#[test]
fn abstract_grasp_symbol_acts_after_its_time_with_pressure_and_speed() {
    let mut i = interpreter();
    let mut ev = Vec::new();
    let mut s = Symbol::named("prismatic5");
    s.params.pressure = 3.0;
    s.params.speed = 2.0;
    i.feed(&Input::symbol(s), 10.0, &mut ev);
    assert!(
        kinds(&ev).is_empty(),
        "a time-dependent state waits: {ev:?}"
    );
    i.tick(11.0, &mut ev);
    assert!(kinds(&ev).is_empty());
    i.tick(11.5, &mut ev);
    let c = commands(&ev);
    assert_eq!(c.len(), 1);
    assert_eq!(c[0].kind, CommandKind::Grasp);
    assert_eq!(&c[0].args[..4], &[4.0, 3.0, 2.0, 0.0]);
    assert_eq!(i.state(), 0, "grasp is final: back to START");
}

#[test]
fn valid_input_within_the_time_makes_the_grasp_state_intermediate() {
    let (ev, i) = run("prismatic2(p=1.5) object c");
    let c = commands(&ev);
    assert_eq!(c.len(), 1, "{ev:?}");
    assert_eq!(c[0].kind, CommandKind::Grasp);
    assert_eq!(&c[0].args[..4], &[1.0, 1.5, 0.0, f64::from(u32::from('c'))]);
    assert_eq!(i.state(), 0);
}

#[test]
fn letter_commands_and_object_first_grasps() {
    let (ev, _) = run("g b");
    let c = commands(&ev);
    assert_eq!(
        (c[0].kind, c[0].args[0], c[0].args[3]),
        (CommandKind::Grasp, 0.0, 98.0)
    );
    let (ev, _) = run("object k hook");
    let c = commands(&ev);
    assert_eq!(
        (c[0].kind, c[0].args[0], c[0].args[3]),
        (CommandKind::Grasp, 7.0, 107.0)
    );
    assert_eq!(kinds(&run("h").0), [CommandKind::Home]);
    assert_eq!(kinds(&run("home").0), [CommandKind::Home]);
    assert_eq!(kinds(&run("r").0), [CommandKind::Release]);
    assert_eq!(kinds(&run("turn_back_down").0), [CommandKind::TurnHandDown]);
}

#[test]
fn an_input_without_transition_is_an_error_and_keeps_the_state() {
    let (ev, i) = run("@ q");
    assert!(
        ev.contains(&Event::Rejected {
            state: 1,
            input: "q".into()
        }),
        "{ev:?}"
    );
    assert_eq!(i.state(), 1);
    let (ev, i) = run("@ q k");
    assert_eq!(kinds(&ev), [CommandKind::DirectHead]);
    assert_eq!(i.mode(), Mode::DirectHead);
}

#[test]
fn direct_mode_streams_the_tcp_until_exit() {
    let (ev, i) = run("@ h");
    assert_eq!(kinds(&ev), [CommandKind::DirectTcp]);
    assert_eq!(i.mode(), Mode::DirectTcp);

    // The mode selects the mapper's target; contacts then stream at the sensor rate.
    let mut m = DirectMapper::new(DirectScales::default());
    m.set_target(match i.mode() {
        Mode::DirectTcp => Some(Target::Tcp),
        _ => None,
    });
    let touch = |f, x, y| ContactSample {
        finger: f,
        x,
        y,
        pressure: 1.0,
        touching: true,
    };
    let dt = 0.01;
    let mut last = *m.update(&[touch(Finger::Middle, 40.0, 30.0)], dt);
    for k in 1..=50 {
        let x = 40.0 + 0.4 * k as f64;
        last = *m.update(
            &[
                touch(Finger::Middle, x, 30.0),
                touch(Finger::Index, x, 45.0),
            ],
            dt,
        );
    }
    // 20 mm to the right at 2 mm/mm, and 0.5 s of +z at 15 mm * 0.002 m/s per mm.
    assert!(
        (last.tcp[0] - 0.04).abs() < 1e-9 && last.tcp[1].abs() < 1e-12,
        "{last:?}"
    );
    assert!((last.tcp[2] - 0.5 * 15.0 * 0.002).abs() < 1e-9, "{last:?}");
    assert!(
        !m.update(&[], dt).active,
        "motion stops when the finger lifts"
    );

    // Strokes during direct control are not errors; 'e' leaves the mode.
    let (ev, i) = run("@ h line(10,10,40,30) e");
    assert!(
        ev.iter().any(|e| matches!(e, Event::Ignored { .. })),
        "{ev:?}"
    );
    assert!(!ev.iter().any(|e| matches!(e, Event::Rejected { .. })));
    assert_eq!(kinds(&ev), [CommandKind::DirectTcp, CommandKind::Exit]);
    assert_eq!((i.state(), i.mode()), (0, Mode::Abstract));
}

#[test]
fn indirect_vectors_translate_and_arcs_rotate() {
    let (ev, _) = run("& t line(10,10,40,50) e");
    let c = commands(&ev);
    assert_eq!(
        c.iter().map(|c| c.kind).collect::<Vec<_>>(),
        [
            CommandKind::IndirectTranslate,
            CommandKind::Translate,
            CommandKind::Exit
        ]
    );
    // (30, 40) mm at 0.002 m/mm: 6 cm right, 8 cm forward, 10 cm long.
    let t = c[1].args;
    assert!(
        (t[0] - 0.06).abs() < 1e-12 && (t[1] - 0.08).abs() < 1e-12 && (t[2] - 0.1).abs() < 1e-12
    );
    assert!((t[3] - (30f64).atan2(40.0)).abs() < 1e-12);

    // A quarter circle, counter-clockwise, about (50, 30) with radius 20.
    let (ev, _) = run("& r arc(70,30,64.142136,44.142136,50,50)");
    let c = commands(&ev);
    assert_eq!(c[1].kind, CommandKind::Rotate);
    assert!((c[1].args[0] - FRAC_PI_2).abs() < 1e-6, "{:?}", c[1]);

    // A recognised letter still wins where it has a transition: 'e' exits.
    let mut i = interpreter();
    let mut ev = Vec::new();
    for s in ["&", "t"] {
        i.feed(&Input::symbol(Symbol::named(s)), 0.0, &mut ev);
    }
    let stroke = match parse_word("line(0,0,0,30)") {
        Ok(t) => match &t[0] {
            mca_language::word::Token::Input { input, .. } => input.stroke,
            _ => None,
        },
        Err(_) => None,
    };
    i.feed(
        &Input {
            symbol: Some(Symbol::named("e")),
            stroke,
        },
        1.0,
        &mut ev,
    );
    assert_eq!(
        kinds(&ev),
        [CommandKind::IndirectTranslate, CommandKind::Exit]
    );
}

#[test]
fn buttons_fire_when_a_single_path_ends_inside_them() {
    assert_eq!(kinds(&run("tap(90,66)").0), [CommandKind::DirectTcp]);
    assert_eq!(kinds(&run("tap(5,66)").0), [CommandKind::DirectHead]);
    assert_eq!(kinds(&run("tap(90,5)").0), [CommandKind::DirectOrientation]);
    assert_eq!(
        kinds(&run("@ h tap(3,3)").0),
        [CommandKind::DirectTcp, CommandKind::Exit]
    );
    // A stroke ending in the middle is no button; nothing recognised it either.
    let (ev, i) = run("line(3,3,48,36)");
    assert!(
        matches!(ev.as_slice(), [Event::Rejected { state: 0, .. }]),
        "{ev:?}"
    );
    assert_eq!(i.state(), 0);
    // Only EXIT is valid during direct control: the hand corner does nothing there.
    let (ev, i) = run("@ k tap(90,66)");
    assert_eq!(kinds(&ev), [CommandKind::DirectHead]);
    assert_eq!(i.mode(), Mode::DirectHead);
}

#[test]
fn the_thesis_excerpt_runs_its_own_transitions() {
    let mut i = Interpreter::new(dfa(EXCERPT), Scales::default());
    let mut ev = Vec::new();
    // 0,h=5: state 5 is an action state without a COMMAND section: it reports itself.
    i.feed(&Input::symbol(Symbol::named("h")), 0.0, &mut ev);
    assert_eq!(commands(&ev)[0].kind, CommandKind::StateInfo);
    assert_eq!(commands(&ev)[0].args[0], 5.0);
    // Stop from state 5 takes START's Stop transition to final state 41, then stops anyway.
    ev.clear();
    i.feed(&Input::symbol(Symbol::named("stop")), 1.0, &mut ev);
    assert_eq!(kinds(&ev), [CommandKind::StateInfo, CommandKind::Stop]);
    assert_eq!(i.state(), 0);
}

/// Random walks along the DFA's transitions: (symbol names, reached a final state).
fn walk(d: &Dfa, choices: &[usize]) -> (Vec<String>, bool) {
    let mut s = d.start();
    let mut word = Vec::new();
    for c in choices {
        let out: Vec<(usize, usize)> = d
            .transitions()
            .filter(|(f, sym, _)| *f == s && !d.sigma()[*sym].eq_ignore_ascii_case("stop"))
            .map(|(_, sym, t)| (sym, t))
            .collect();
        if out.is_empty() {
            break;
        }
        let (sym, t) = out[c % out.len()];
        word.push(d.sigma()[sym].clone());
        if d.is_final(t) {
            return (word, true);
        }
        s = t;
    }
    (word, false)
}

fn feed_all(i: &mut Interpreter, word: &[String]) -> Vec<Event> {
    let mut ev = Vec::new();
    for (k, w) in word.iter().enumerate() {
        i.feed(&Input::symbol(Symbol::named(w)), k as f64 * 0.1, &mut ev);
    }
    // Let a time-dependent final state act: no further input.
    i.tick(1e9, &mut ev);
    ev
}

proptest! {
    #[test]
    fn every_accepted_word_ends_in_start(choices in proptest::collection::vec(0usize..1000, 1..12)) {
        for text in [PROJECT, EXCERPT] {
            let d = dfa(text);
            let (word, accepted) = walk(&d, &choices);
            let mut i = Interpreter::new(d.clone(), Scales::default());
            let ev = feed_all(&mut i, &word);
            if accepted {
                prop_assert_eq!(i.state(), d.start(), "{:?}", word);
                let returned = matches!(ev.last(), Some(Event::Returned { .. }) | Some(Event::Mode(Mode::Abstract)));
                prop_assert!(returned, "{:?}", ev);
            }
            let rejected = ev.iter().any(|e| matches!(e, Event::Rejected { .. }));
            prop_assert!(!rejected);
        }
    }

    #[test]
    fn runs_are_deterministic(word in proptest::collection::vec(0usize..60, 0..15)) {
        let d = dfa(PROJECT);
        let names: Vec<String> = word.iter().map(|k| d.sigma()[k % d.sigma().len()].clone()).collect();
        let a = feed_all(&mut Interpreter::new(d.clone(), Scales::default()), &names);
        let b = feed_all(&mut Interpreter::new(d, Scales::default()), &names);
        prop_assert_eq!(a, b);
    }

    #[test]
    fn stop_gets_through_from_any_state(word in proptest::collection::vec(0usize..60, 0..15)) {
        let d = dfa(PROJECT);
        let mut i = Interpreter::new(d.clone(), Scales::default());
        let mut ev = Vec::new();
        for (k, w) in word.iter().enumerate() {
            let name = d.sigma()[w % d.sigma().len()].clone();
            if name != "stop" {
                i.feed(&Input::symbol(Symbol::named(&name)), k as f64 * 0.1, &mut ev);
            }
        }
        ev.clear();
        i.feed(&Input::symbol(Symbol::named("stop")), 100.0, &mut ev);
        prop_assert_eq!(kinds(&ev).first().copied(), Some(CommandKind::Stop), "{:?}", ev);
        prop_assert_eq!((i.state(), i.mode()), (d.start(), Mode::Abstract));
        prop_assert_eq!(i.deadline(), None);
    }

    #[test]
    fn a_rejected_input_leaves_the_state_unchanged(word in proptest::collection::vec("[a-z@&]|prismatic5|object|home|bogus", 0..20)) {
        let mut i = interpreter();
        for (k, w) in word.iter().enumerate() {
            let before = i.state();
            let mut ev = Vec::new();
            i.feed(&Input::symbol(Symbol::named(w)), k as f64, &mut ev);
            let refused = ev.iter().any(|e| matches!(e, Event::Rejected { .. } | Event::Ignored { .. }));
            if refused {
                prop_assert_eq!(i.state(), before);
                prop_assert_eq!(ev.len(), 1);
            }
            prop_assert!(i.state() < i.dfa().state_count());
        }
    }
}

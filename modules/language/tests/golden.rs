//! Golden tests: the thesis' own "DFA-File 1.0" excerpt (section 4.4, copied verbatim with the
//! stray Markdown fence of the PDF extraction) and the project's DFA in config/language.

use mca_language::{CommandKind, Dfa, Loaded};

const EXCERPT: &str = include_str!("data/thesis-excerpt.dfa");
const PROJECT: &str = include_str!(concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../config/language/tactile.dfa"
));

fn load(text: &str, origin: &str) -> Loaded {
    match Dfa::parse(text, origin) {
        Ok(l) => l,
        Err(e) => panic!("{origin} must load:\n{e}"),
    }
}

#[test]
fn the_thesis_excerpt_reads_as_printed() {
    let l = load(EXCERPT, "excerpt.dfa");
    let d = &l.dfa;
    assert_eq!(d.state_count(), 66);
    assert_eq!(d.start(), 0);
    let sigma: Vec<&str> = d.sigma().iter().map(String::as_str).collect();
    assert_eq!(
        sigma,
        [
            "@",
            "&",
            "h",
            "e",
            "m",
            "k",
            "i",
            "o",
            "/",
            "s",
            "g",
            "a",
            "d",
            "q",
            "p",
            "r",
            "f",
            "c",
            "u",
            "l",
            "z",
            ".",
            "Prismatic2",
            "Stop",
            "dir"
        ]
    );
    let action: Vec<usize> = (0..66).filter(|s| d.is_action(*s)).collect();
    assert_eq!(
        action,
        [3, 4, 5, 8, 9, 10, 11, 13, 18, 27, 42, 43, 45, 46, 62, 63]
    );
    let end: Vec<usize> = (0..66).filter(|s| d.is_final(*s)).collect();
    assert_eq!(
        end,
        [
            2, 14, 15, 17, 19, 21, 23, 25, 26, 30, 32, 33, 34, 35, 36, 37, 38, 39, 40, 41, 44, 47
        ]
    );
    let fields: Vec<(&str, usize, f64, f64, f64, &str)> = d
        .fields()
        .iter()
        .map(|f| (f.word.as_str(), f.state, f.x, f.y, f.size, f.label.as_str()))
        .collect();
    assert_eq!(
        fields,
        [
            ("e", 0, 8.0, 10.0, 5.0, "EXIT"),
            ("@h", 9, 0.0, 3.0, 3.0, "DIRECT HAND"),
            ("@k", 8, 2.0, 3.0, 3.0, "DIRECT HEAD"),
            ("@o", 42, 6.0, 3.0, 3.0, "DIRECT ORIENTATION"),
        ]
    );
    for s in [0, 1, 2, 7] {
        assert_eq!(d.fields_in(s).count(), 4, "FIELDACTION {s},ALL");
    }
    assert_eq!(d.fields_in(3).count(), 0);
    assert_eq!(d.description(0), Some("The start state of the DFA"));
    assert_eq!(
        d.description(2),
        Some("Indicates the direct input until release. Next entries: e for exit, [...]")
    );
    assert_eq!(d.descriptions().len(), 5);
    let delta: Vec<(usize, &str, usize)> = d
        .transitions()
        .map(|(f, s, t)| (f, d.sigma()[s].as_str(), t))
        .collect();
    assert_eq!(
        delta,
        [
            (0, "@", 7),
            (0, "&", 1),
            (0, "h", 5),
            (0, "Stop", 41),
            (1, "e", 2),
            (63, "e", 0),
            (63, "dir", 63)
        ]
    );
    let warnings: Vec<String> = l.warnings.iter().map(|w| w.render("excerpt.dfa")).collect();
    assert_eq!(
        warnings,
        [
            "excerpt.dfa:6: warning: unreachable from START 58 states: 3, 4, 6, 10-41, 43-65",
            "excerpt.dfa:6: warning: no way back to START (except stop) from 4 states: 5, 8, 9, 42",
            "excerpt.dfa:9: warning: elided content '[...]' in SIGMA skipped",
            "excerpt.dfa:17: warning: FIELD:8 announces 8 fields but 4 are listed",
            "excerpt.dfa:26: warning: in state 0 the fields '@h' and '@k' overlap; the first listed wins",
            "excerpt.dfa:27: warning: in state 1 the fields '@h' and '@k' overlap; the first listed wins",
            "excerpt.dfa:28: warning: in state 2 the fields '@h' and '@k' overlap; the first listed wins",
            "excerpt.dfa:29: warning: in state 7 the fields '@h' and '@k' overlap; the first listed wins",
            "excerpt.dfa:33: warning: elided content '[...]' in END skipped",
            "excerpt.dfa:47: warning: elided content '[...]' in DESCRIPTION skipped",
            "excerpt.dfa:59: warning: elided content '[...]' in DELTA skipped",
            "excerpt.dfa:63: warning: elided content '[...]' in DELTA skipped",
            "excerpt.dfa:65: warning: symbol 'dir' is not in SIGMA; taken as one of the symbols elided at line 9",
        ]
    );
}

#[test]
fn the_excerpt_without_its_elision_marks_is_an_error_at_the_dir_line() {
    // The same file made complete-looking: now 'dir' must be declared.
    let text = EXCERPT.replace(", [...]", "").replace("[...]\n", "\n");
    let e = Dfa::parse(&text, "x.dfa")
        .map(|_| ())
        .map_err(|e| e.to_string());
    assert_eq!(e, Err("x.dfa:65: symbol 'dir' is not in SIGMA".to_string()));
}

#[test]
fn the_project_dfa_loads_cleanly_and_describes_every_state() {
    let l = load(PROJECT, "tactile.dfa");
    let warnings: Vec<String> = l.warnings.iter().map(|w| w.render("tactile.dfa")).collect();
    assert!(warnings.is_empty(), "{warnings:#?}");
    let d = &l.dfa;
    for s in 0..d.state_count() {
        assert!(
            d.description(s).is_some_and(|t| !t.is_empty()),
            "state {s} has no DESCRIPTION"
        );
    }
}

#[test]
fn the_project_dfa_covers_the_command_set() {
    let d = load(PROJECT, "tactile.dfa").dfa;
    let bound: Vec<CommandKind> = (0..d.state_count()).filter_map(|s| d.command(s)).collect();
    for k in CommandKind::all().filter(|k| *k != CommandKind::StateInfo) {
        assert!(bound.contains(&k), "no state sends {}", k.name());
    }
    for s in (0..d.state_count()).filter(|s| d.is_action(*s) || d.is_final(*s)) {
        assert!(d.command(s).is_some(), "action state {s} has no COMMAND");
    }
    // Handwritten letters and every custom grasp symbol are part of the language.
    for sym in ('a'..='z').map(String::from).chain(
        mca_language::command::GRASP_TYPES[1..]
            .iter()
            .map(|s| s.to_string()),
    ) {
        assert!(d.symbol_by_name(&sym).is_some(), "symbol {sym} missing");
    }
}

#[test]
fn the_project_dfa_has_the_four_default_corner_buttons() {
    let d = load(PROJECT, "tactile.dfa").dfa;
    let (w, h) = (96.0, 72.0); // the DSAMOD-6 in mm
    let corners = [
        (1.0, 1.0),
        (w - 1.0, 1.0),
        (1.0, h - 1.0),
        (w - 1.0, h - 1.0),
    ];
    let start: Vec<&str> = d.fields_in(d.start()).map(|f| f.label.as_str()).collect();
    assert_eq!(start.len(), 4);
    for (x, y) in corners {
        assert_eq!(
            d.fields_in(d.start()).filter(|f| f.contains(x, y)).count(),
            1,
            "corner ({x}, {y})"
        );
    }
    let exit = d.fields().iter().find(|f| f.label == "EXIT");
    assert!(exit.is_some_and(|f| d.command(f.state) == Some(CommandKind::Exit)));
}

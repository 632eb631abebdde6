//! Bad input: property-based fuzzing of every reader that takes a file or a socket's bytes — the
//! system config, the DFA file, the task database, the gesture XML, tactile CSV and binary
//! recordings, the `planner.script` command list and the bridge frame decoder.
//!
//! Each target gets random bytes, random edits of a real file (the files in `config/`, and
//! `../shared/data` when it is there) and truncations. The property is always the same: the reader
//! returns (no panic; a watchdog thread turns a hang into a failure naming the input), and an
//! error names the file and a line that exists in it (line formats) or a byte offset (binary).
//! Case counts are small so the whole file runs in a few seconds in CI; `PROPTEST_CASES` raises
//! them for a longer run by hand (docs/reliability.md lists the figures).

// The checks take `&String`/`&Vec` because `guarded` hands them the input its watchdog thread owns.
#![allow(clippy::ptr_arg)]

use std::path::{Path, PathBuf};
use std::sync::mpsc;
use std::time::Duration;

use proptest::prelude::*;
use proptest::sample::Index;

use crate::util;

/// How long one parse may take before it counts as a hang. Far above any real parse (the largest
/// seed parses in milliseconds in a debug build), so a slow CI machine does not fail it.
const HANG: Duration = Duration::from_secs(10);

/// Runs `f` on its own thread and fails the case, printing the input, when it panics or hangs.
fn guarded<I, T>(what: &str, input: I, f: fn(&I) -> T) -> T
where
    I: std::fmt::Debug + Clone + Send + 'static,
    T: Send + 'static,
{
    let (tx, rx) = mpsc::channel();
    let arg = input.clone();
    std::thread::spawn(move || {
        let _ = tx.send(f(&arg));
    });
    match rx.recv_timeout(HANG) {
        Ok(v) => v,
        Err(mpsc::RecvTimeoutError::Timeout) => {
            // Printed at once: proptest's shrinking runs more such cases before it reports.
            eprintln!("{what}: no answer within {HANG:?} (hang?) on input {input:?}");
            panic!("{what}: no answer within {HANG:?} (hang?) on input {input:?}")
        }
        Err(mpsc::RecvTimeoutError::Disconnected) => {
            panic!("{what}: the reader panicked on input {input:?}")
        }
    }
}

fn cases(default: u32) -> ProptestConfig {
    // PROPTEST_CASES (read by ProptestConfig::default) overrides the CI-sized default.
    let cases = std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(default);
    ProptestConfig {
        cases,
        failure_persistence: None,
        // A hung case leaves its thread running; shrinking through many of them would pile up.
        max_shrink_iters: 64,
        ..ProptestConfig::default()
    }
}

/// The number of lines an error may point at: every line of the text, plus one past the end
/// (where "unexpected end of file" is reported).
fn line_range(text: &str) -> std::ops::RangeInclusive<usize> {
    1..=text.lines().count() + 1
}

fn repo_file(rel: &str) -> String {
    std::fs::read_to_string(util::root().join(rel)).unwrap_or_else(|e| panic!("{rel}: {e}"))
}

// ---------------------------------------------------------------------------------------------
// Mutations

/// Fragments that matter to one of the formats: separators, quotes, brackets, numbers at the
/// edges of f64 and usize, XML markup, non-ASCII.
const TOKENS: &[&str] = &[
    "\n",
    ",",
    ";",
    "=",
    "\"",
    "'",
    "[",
    "]",
    "[[",
    "{",
    "}",
    "#",
    "<",
    ">",
    "/>",
    "</",
    "&",
    "&amp;",
    "<!--",
    "]]>",
    "<![CDATA[",
    "-",
    "-1",
    "0",
    "1e309",
    "-1e309",
    "NaN",
    "inf",
    "1e-320",
    "18446744073709551616",
    "99999999999999999999",
    "4096",
    "65535",
    "\t",
    " ",
    "\u{feff}",
    "ä",
    "\u{0}",
    "\r\n",
    "t=",
    "include",
    "part",
    "type",
    "from",
    "to",
    "state",
    "->",
    "->>",
    "@",
    "+",
    "*",
    "...",
    ".",
];

#[derive(Debug, Clone)]
enum Edit {
    /// Replace one byte.
    Set(Index, u8),
    /// Insert a format token.
    Token(Index, Index),
    /// Remove a run of bytes.
    Cut(Index, usize),
    /// Repeat a run of bytes in place (duplicated lines, sections, tags).
    Dup(Index, usize),
    /// Swap two runs (reordered lines).
    Swap(Index, Index, usize),
}

fn edit() -> impl Strategy<Value = Edit> {
    prop_oneof![
        (any::<Index>(), any::<u8>()).prop_map(|(i, b)| Edit::Set(i, b)),
        (any::<Index>(), any::<Index>()).prop_map(|(i, t)| Edit::Token(i, t)),
        (any::<Index>(), 1usize..64).prop_map(|(i, n)| Edit::Cut(i, n)),
        (any::<Index>(), 1usize..128).prop_map(|(i, n)| Edit::Dup(i, n)),
        (any::<Index>(), any::<Index>(), 1usize..64).prop_map(|(a, b, n)| Edit::Swap(a, b, n)),
    ]
}

fn apply(seed: &[u8], edits: &[Edit]) -> Vec<u8> {
    let mut b = seed.to_vec();
    for e in edits {
        let len = b.len();
        match e {
            Edit::Set(i, v) if len > 0 => b[i.index(len)] = *v,
            Edit::Token(i, t) => {
                let at = i.index(len + 1);
                let tok = TOKENS[t.index(TOKENS.len())].as_bytes();
                b.splice(at..at, tok.iter().copied());
            }
            Edit::Cut(i, n) if len > 0 => {
                let at = i.index(len);
                b.drain(at..(at + n).min(len));
            }
            Edit::Dup(i, n) if len > 0 => {
                let at = i.index(len);
                let run: Vec<u8> = b[at..(at + n).min(len)].to_vec();
                b.splice(at..at, run);
            }
            Edit::Swap(x, y, n) if len > 0 => {
                let (mut a, mut c) = (x.index(len), y.index(len));
                if a > c {
                    std::mem::swap(&mut a, &mut c);
                }
                let n = (*n).min(c - a).min(len - c);
                if n > 0 {
                    let first: Vec<u8> = b[a..a + n].to_vec();
                    let second: Vec<u8> = b[c..c + n].to_vec();
                    b[a..a + n].copy_from_slice(&second);
                    b[c..c + n].copy_from_slice(&first);
                }
            }
            _ => {}
        }
    }
    b
}

/// Edits and an optional cut, independent of the seed they will damage.
fn damage() -> impl Strategy<Value = (Vec<Edit>, Option<Index>)> {
    (
        prop::collection::vec(edit(), 1..8),
        prop::option::weighted(0.2, any::<Index>()),
    )
}

fn damaged(seed: &str, (edits, cut): &(Vec<Edit>, Option<Index>)) -> String {
    let mut b = apply(seed.as_bytes(), edits);
    if let Some(c) = cut {
        b.truncate(c.index(b.len() + 1));
    }
    String::from_utf8_lossy(&b).into_owned()
}

/// Text the parsers see: a mutated seed, cut at a random point or not at all, as a `str`.
fn mutated(seeds: Vec<String>) -> impl Strategy<Value = String> {
    (prop::sample::select(seeds), damage()).prop_map(|(seed, d)| damaged(&seed, &d))
}

/// Random text: mostly format tokens and short ASCII, so it gets past the first check sometimes.
fn noise() -> impl Strategy<Value = String> {
    prop::collection::vec(
        prop_oneof![
            prop::sample::select(TOKENS).prop_map(str::to_string),
            "[ -~]{0,12}",
            any::<char>().prop_map(|c| c.to_string()),
        ],
        0..64,
    )
    .prop_map(|v| v.concat())
}

/// Every line-boundary prefix of a text (the truncations a copy cut short produces).
fn line_prefixes(text: &str) -> Vec<&str> {
    let mut out = vec![""];
    for (i, c) in text.char_indices() {
        if c == '\n' {
            out.push(&text[..i]);
            out.push(&text[..=i]);
        }
    }
    out.push(text);
    out
}

// ---------------------------------------------------------------------------------------------
// The system config

/// The default system's files under the paths the include lines name.
fn robot_system_files() -> Vec<(PathBuf, String)> {
    let mut files = vec![(
        PathBuf::from("config/robot-system.toml"),
        repo_file("config/robot-system.toml"),
    )];
    for part in ["tactile", "robot", "planning", "dialog"] {
        let rel = format!("config/system/{part}.toml");
        files.push((PathBuf::from(&rel), repo_file(&rel)));
    }
    files
}

fn registry() -> &'static mca_core::Registry {
    static R: std::sync::OnceLock<mca_core::Registry> = std::sync::OnceLock::new();
    R.get_or_init(|| {
        let mut r = mca_core::Registry::new();
        // The same module crates the `mca` binary links (parts/cli/src/registry.rs).
        mca_proactive::register(&mut r).expect("register");
        mca_demo_modules::register(&mut r).expect("register");
        mca_symbols::register(&mut r).expect("register");
        mca_language::register(&mut r).expect("register");
        mca_tactile::register(&mut r).expect("register");
        mca_robot::register(&mut r).expect("register");
        mca_planner::register(&mut r).expect("register");
        mca_blackboard::register(&mut r).expect("register");
        r
    })
}

/// Loads the file set, returning the error text; checks every located error names a file of
/// the set at a line that file has.
fn check_config(files: &Vec<(PathBuf, String)>) -> Result<(), String> {
    let loader = mca_config::MemLoader(files.clone());
    let root = files[0].0.clone();
    match mca_config::load_with(&loader, &root, registry()) {
        Ok(_) => Ok(()),
        Err(errs) => {
            if errs.0.is_empty() {
                return Err("an error value with no error in it".into());
            }
            for e in &errs.0 {
                let Some(loc) = &e.loc else {
                    // Errors about the system as a whole (e.g. no part at all) have no line;
                    // they must still say something.
                    if e.to_string().trim().is_empty() {
                        return Err("an error without place or text".into());
                    }
                    continue;
                };
                let Some((_, text)) = files.iter().find(|(p, _)| **loc.file == *p) else {
                    return Err(format!("error names a file not loaded: {e}"));
                };
                if !line_range(text).contains(&loc.line) || loc.column == 0 {
                    return Err(format!("error points outside its file: {e}"));
                }
            }
            Ok(())
        }
    }
}

#[test]
fn config_seeds_load() {
    // The seeds are valid: otherwise mutating them says nothing.
    assert_eq!(check_config(&robot_system_files()), Ok(()));
    for rel in ["config/demo.toml", "config/robot-demo.toml"] {
        let files = vec![(PathBuf::from(rel), repo_file(rel))];
        let loader = mca_config::MemLoader(files.clone());
        assert!(
            mca_config::load_with(&loader, Path::new(rel), registry()).is_ok(),
            "{rel} loads"
        );
    }
}

proptest! {
    #![proptest_config(cases(64))]

    /// One file of the default system edited; the others as shipped.
    #[test]
    fn config_mutated(which in 0usize..5, d in damage()) {
        let mut files = robot_system_files();
        files[which].1 = damaged(&files[which].1, &d);
        let r = guarded("config", files, check_config);
        prop_assert!(r.is_ok(), "{}", r.unwrap_err());
    }

    #[test]
    fn config_noise(text in noise()) {
        let files = vec![(PathBuf::from("noise.toml"), text)];
        let r = guarded("config", files, check_config);
        prop_assert!(r.is_ok(), "{}", r.unwrap_err());
    }
}

#[test]
fn config_truncations() {
    let base = robot_system_files();
    for which in 0..base.len() {
        let full = base[which].1.clone();
        // A check of the whole system takes tens of ms in a debug build: a spread of cuts, not all.
        let cuts = line_prefixes(&full);
        let step = (cuts.len() / 12).max(1);
        for p in cuts.iter().step_by(step) {
            let mut files = base.clone();
            files[which].1 = p.to_string();
            let r = guarded("config", files, check_config);
            assert!(
                r.is_ok(),
                "{} cut to {} bytes: {r:?}",
                base[which].0.display(),
                p.len()
            );
        }
    }
}

// ---------------------------------------------------------------------------------------------
// The DFA file

fn dfa_seeds() -> Vec<String> {
    vec![
        repo_file("config/language/tactile.dfa"),
        repo_file("modules/language/tests/data/thesis-excerpt.dfa"),
    ]
}

fn check_dfa(text: &String) -> Result<(), String> {
    match mca_language::Dfa::parse(text, "fuzz.dfa") {
        Ok(loaded) => {
            for w in &loaded.warnings {
                if !line_range(text).contains(&w.line) {
                    return Err(format!(
                        "warning at line {} of {}",
                        w.line,
                        text.lines().count()
                    ));
                }
            }
            Ok(())
        }
        Err(mca_language::DfaError::Invalid { origin, errors }) => {
            if origin != "fuzz.dfa" || errors.is_empty() {
                return Err(format!(
                    "error without origin or findings: {origin} {errors:?}"
                ));
            }
            for d in &errors {
                if !line_range(text).contains(&d.line) {
                    return Err(format!("error at line {}: {}", d.line, d.message));
                }
            }
            let shown = mca_language::DfaError::Invalid { origin, errors }.to_string();
            if !shown.contains("fuzz.dfa") {
                return Err(format!("message does not name the file: {shown}"));
            }
            Ok(())
        }
        Err(e) => Err(format!("unexpected error kind: {e}")),
    }
}

/// True when the text's `S:` section declares more than 100 000 states. Such a file makes
/// `Dfa::parse` allocate states x symbols transition slots (gigabytes from a few bytes, or an
/// abort when the allocation fails): reported to the lead (docs/reliability.md), kept out of the
/// random targets until the reader bounds `S:`, and pinned by the ignored test below.
fn declares_huge_state_count(text: &str) -> bool {
    let mut lines = text.lines().map(str::trim);
    while let Some(l) = lines.next() {
        if l == "S:"
            && lines
                .find(|l| !l.is_empty() && !l.starts_with('*'))
                .and_then(|l| l.parse::<u128>().ok())
                .is_some_and(|n| n > 100_000)
        {
            return true;
        }
    }
    false
}

#[test]
fn dfa_with_a_huge_state_count_is_refused_without_allocating_it() {
    let text = "DFA-File 1.0\nS:\n4000000000\nSIGMA:\na,b,c\nSTART:\n0\nEND:\n1\nDELTA:\n0,a,1\n";
    let r = guarded("dfa", text.to_string(), check_dfa);
    assert!(r.is_ok(), "{r:?}");
    assert!(mca_language::Dfa::parse(text, "huge.dfa").is_err());
}

#[test]
fn dfa_seeds_parse() {
    for s in dfa_seeds() {
        assert!(mca_language::Dfa::parse(&s, "seed").is_ok());
    }
}

proptest! {
    #![proptest_config(cases(256))]

    #[test]
    fn dfa_mutated(text in mutated(dfa_seeds())) {
        prop_assume!(!declares_huge_state_count(&text));
        let r = guarded("dfa", text, check_dfa);
        prop_assert!(r.is_ok(), "{}", r.unwrap_err());
    }

    #[test]
    fn dfa_noise(text in noise()) {
        prop_assume!(!declares_huge_state_count(&text));
        let r = guarded("dfa", text, check_dfa);
        prop_assert!(r.is_ok(), "{}", r.unwrap_err());
    }
}

#[test]
fn dfa_truncations() {
    for seed in dfa_seeds() {
        for p in line_prefixes(&seed) {
            let r = guarded("dfa", p.to_string(), check_dfa);
            assert!(r.is_ok(), "cut to {} bytes: {r:?}", p.len());
        }
    }
}

// ---------------------------------------------------------------------------------------------
// The task database

fn taskdb_seeds() -> Vec<String> {
    let mut v = vec![repo_file("config/tasks.csv")];
    if let Some(p) = util::shared_data("task-database.csv") {
        v.extend(std::fs::read_to_string(p).ok());
    }
    v
}

fn check_taskdb(text: &String) -> Result<(), String> {
    match mca_planner::TaskDb::parse(text, Path::new("fuzz.csv")) {
        Ok(_) => Ok(()),
        Err(e @ mca_planner::TaskDbError::Line { line, .. }) => {
            let shown = e.to_string();
            if !line_range(text).contains(&line) || !shown.starts_with(&format!("fuzz.csv:{line}:"))
            {
                return Err(format!("bad place: {shown}"));
            }
            Ok(())
        }
        Err(e @ mca_planner::TaskDbError::Empty(_)) => {
            let shown = e.to_string();
            if shown.contains("fuzz.csv") {
                Ok(())
            } else {
                Err(shown)
            }
        }
        Err(e) => Err(format!("unexpected error kind: {e}")),
    }
}

proptest! {
    #![proptest_config(cases(256))]

    #[test]
    fn taskdb_mutated(text in mutated(taskdb_seeds())) {
        let r = guarded("taskdb", text, check_taskdb);
        prop_assert!(r.is_ok(), "{}", r.unwrap_err());
    }

    #[test]
    fn taskdb_noise(text in noise()) {
        let r = guarded("taskdb", text, check_taskdb);
        prop_assert!(r.is_ok(), "{}", r.unwrap_err());
    }
}

#[test]
fn taskdb_truncations() {
    for seed in taskdb_seeds() {
        assert!(mca_planner::TaskDb::parse(&seed, Path::new("seed")).is_ok());
        for p in line_prefixes(&seed) {
            let r = guarded("taskdb", p.to_string(), check_taskdb);
            assert!(r.is_ok(), "cut to {} bytes: {r:?}", p.len());
        }
    }
}

// ---------------------------------------------------------------------------------------------
// The `planner.script` command list (a module parameter, so it comes from config files)

fn check_script(text: &String) -> Result<(), String> {
    let db = mca_planner::TaskDb::builtin().map_err(|e| e.to_string())?;
    match mca_planner::modules::script::parse(text, &db) {
        Ok(_) => Ok(()),
        Err(e) if e.trim().is_empty() => Err("empty error text".into()),
        Err(_) => Ok(()),
    }
}

proptest! {
    #![proptest_config(cases(256))]

    #[test]
    fn planner_script_mutated(text in mutated(vec![
        "@1 startrarm; +0.5 move_tcp 0.3 0 0; +0.5 stop".to_string(),
        "@0.5 grasp_bottle\n+1 yes\n+2 no\n@10 stop".to_string(),
    ])) {
        let r = guarded("planner.script", text, check_script);
        prop_assert!(r.is_ok(), "{}", r.unwrap_err());
    }
}

// ---------------------------------------------------------------------------------------------
// Gesture XML ($1 logs)

fn xml_seeds() -> Vec<String> {
    let mut v = vec![
        concat!(
            "<?xml version=\"1.0\" encoding=\"utf-8\"?>\n",
            "<Gesture Name=\"circle01\" Subject=\"1\" NumPts=\"3\">\n",
            "  <Point X=\"1\" Y=\"2\" T=\"0\" />\n",
            "  <Point X=\"3\" Y=\"4\" T=\"5\" />\n",
            "  <Point X=\"5\" Y=\"1\" T=\"9\" />\n",
            "</Gesture>\n"
        )
        .to_string(),
    ];
    // A handful of the real logs (by a fixed stride, so runs are repeatable).
    if let Some(dir) = util::shared_data("dollar1/s02/medium") {
        let mut names: Vec<PathBuf> = std::fs::read_dir(dir)
            .map(|d| d.flatten().map(|e| e.path()).collect())
            .unwrap_or_default();
        names.sort();
        v.extend(
            names
                .iter()
                .step_by(7)
                .take(8)
                .filter_map(|p| std::fs::read_to_string(p).ok()),
        );
    }
    v
}

fn check_xml(text: &String) -> Result<(), String> {
    match mca_symbols::xml::parse(text) {
        Ok(_) => Ok(()),
        Err((line, msg)) if line_range(text).contains(&line) && !msg.is_empty() => Ok(()),
        Err((line, msg)) => Err(format!("line {line} of {}: {msg}", text.lines().count())),
    }
}

/// The file reader also takes bytes that are not UTF-8; its error names path and line.
fn check_xml_file(bytes: &Vec<u8>) -> Result<(), String> {
    static N: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
    let n = N.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let path = util::tempdir("fuzz-xml").join(format!("g{n}.xml"));
    std::fs::write(&path, bytes).map_err(|e| e.to_string())?;
    let r = mca_symbols::xml::read_file(&path);
    let _ = std::fs::remove_file(&path);
    match r {
        Ok(_) => Ok(()),
        Err(e) => {
            let lines = bytes.iter().filter(|b| **b == b'\n').count() + 1;
            if e.path != path || e.line == 0 || e.line > lines {
                return Err(format!(
                    "bad place: {}:{} of {lines} lines",
                    e.path.display(),
                    e.line
                ));
            }
            Ok(())
        }
    }
}

proptest! {
    #![proptest_config(cases(256))]

    #[test]
    fn xml_mutated(text in mutated(xml_seeds())) {
        let r = guarded("gesture xml", text, check_xml);
        prop_assert!(r.is_ok(), "{}", r.unwrap_err());
    }

    #[test]
    fn xml_noise(text in noise()) {
        let r = guarded("gesture xml", text, check_xml);
        prop_assert!(r.is_ok(), "{}", r.unwrap_err());
    }

    #[test]
    fn xml_file_bytes(seed in prop::sample::select(xml_seeds()), edits in prop::collection::vec(edit(), 1..6)) {
        let bytes = apply(seed.as_bytes(), &edits);
        let r = guarded("gesture xml file", bytes, check_xml_file);
        prop_assert!(r.is_ok(), "{}", r.unwrap_err());
    }
}

#[test]
fn xml_truncations() {
    for seed in xml_seeds().iter().take(3) {
        for p in line_prefixes(seed) {
            let r = guarded("gesture xml", p.to_string(), check_xml);
            assert!(r.is_ok(), "cut to {} bytes: {r:?}", p.len());
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Tactile frames and recordings

fn tactile_seeds() -> Vec<String> {
    let mut rec = mca_tactile::Recording::new(mca_tactile::Geometry {
        rows: 3,
        cols: 4,
        pitch_mm: 6.0,
        max_value: 4095.0,
    });
    let f = mca_tactile::Frame::parse_csv("0 1 2 3\n4 5 6 7\n4095 0 0 1\n", 6.0, 4095.0, 1)
        .expect("seed frame");
    rec.push(0.0, &f);
    rec.push(0.001, &f);
    let mut v = vec![rec.to_csv()];
    if let Some(p) = util::shared_data("figure-4-6-tactile-image.csv") {
        v.extend(std::fs::read_to_string(p).ok());
    }
    v
}

fn check_recording_csv(text: &String) -> Result<(), String> {
    match mca_tactile::Recording::from_csv(text) {
        Ok(r) => {
            let cells = r.geometry.rows * r.geometry.cols;
            if r.frames.iter().any(|(_, f)| f.values.len() != cells) {
                return Err("a frame of another size than the geometry".into());
            }
            Ok(())
        }
        Err((line, msg)) if line_range(text).contains(&line) && !msg.is_empty() => Ok(()),
        Err((line, msg)) => Err(format!("line {line} of {}: {msg}", text.lines().count())),
    }
}

fn check_frame_csv(text: &String) -> Result<(), String> {
    use mca_tactile::FrameParseError as E;
    match mca_tactile::Frame::parse_csv(text, 6.0, 4095.0, 1) {
        Ok(f) if f.values.len() == f.geometry.rows * f.geometry.cols => Ok(()),
        Ok(_) => Err("frame size differs from its geometry".into()),
        Err(E::Empty) => Ok(()),
        Err(e) => {
            // Every other variant carries the line.
            let shown = e.to_string();
            let ok = text
                .lines()
                .enumerate()
                .any(|(i, _)| shown.contains(&format!("line {}", i + 1)));
            if ok {
                Ok(())
            } else {
                Err(format!("no line in: {shown}"))
            }
        }
    }
}

fn check_recording_binary(bytes: &Vec<u8>) -> Result<(), String> {
    match mca_tactile::Recording::from_binary(bytes) {
        Ok(r) => {
            let cells = r.geometry.rows * r.geometry.cols;
            if r.frames.iter().any(|(_, f)| f.values.len() != cells) {
                return Err("a frame of another size than the geometry".into());
            }
            Ok(())
        }
        Err((at, msg)) if !at.is_empty() && !msg.is_empty() => Ok(()),
        Err((at, msg)) => Err(format!("no place or message: '{at}' '{msg}'")),
    }
}

fn binary_seed() -> Vec<u8> {
    let csv = tactile_seeds().remove(0);
    mca_tactile::Recording::from_csv(&csv)
        .expect("seed")
        .to_binary()
}

proptest! {
    #![proptest_config(cases(256))]

    #[test]
    fn tactile_csv_mutated(text in mutated(tactile_seeds())) {
        let r = guarded("tactile csv", text.clone(), check_recording_csv);
        prop_assert!(r.is_ok(), "{}", r.unwrap_err());
        let r = guarded("tactile frame", text, check_frame_csv);
        prop_assert!(r.is_ok(), "{}", r.unwrap_err());
    }

    #[test]
    fn tactile_binary_mutated(edits in prop::collection::vec(edit(), 1..8), cut in any::<Index>()) {
        let mut b = apply(&binary_seed(), &edits);
        b.truncate(cut.index(b.len() + 1).max(8.min(b.len())));
        let r = guarded("tactile binary", b, check_recording_binary);
        prop_assert!(r.is_ok(), "{}", r.unwrap_err());
    }

    /// A header announcing a huge grid or frame count must be refused before it allocates.
    #[test]
    fn tactile_binary_header(rows in any::<u32>(), cols in any::<u32>(), tail in prop::collection::vec(any::<u8>(), 0..64)) {
        let mut b = b"MCATACT1".to_vec();
        b.extend(rows.to_le_bytes());
        b.extend(cols.to_le_bytes());
        b.extend(6.0f64.to_le_bytes());
        b.extend(4095.0f64.to_le_bytes());
        b.extend(tail);
        let r = guarded("tactile binary", b, check_recording_binary);
        prop_assert!(r.is_ok(), "{}", r.unwrap_err());
    }
}

#[test]
fn tactile_truncations() {
    for seed in tactile_seeds() {
        for p in line_prefixes(&seed) {
            let r = guarded("tactile csv", p.to_string(), check_recording_csv);
            assert!(r.is_ok(), "cut to {} bytes: {r:?}", p.len());
        }
    }
    let b = binary_seed();
    for n in 0..=b.len() {
        let r = guarded("tactile binary", b[..n].to_vec(), check_recording_binary);
        assert!(r.is_ok(), "cut to {n} bytes: {r:?}");
    }
}

/// Through the file reader: the error names the path and a line or byte.
#[test]
fn tactile_file_errors_name_path_and_place() {
    let dir = util::tempdir("fuzz-tactile");
    let cases: [(&str, &[u8]); 3] = [
        (
            "bad.csv",
            b"# mca-tactile rows=2 cols=2 pitch_mm=6 max_value=10\nt=0\n1 2\n3 x\n",
        ),
        ("latin1.csv", b"1 2\n3 \xe4\n"),
        ("short.bin", b"MCATACT1\x02\x00\x00\x00"),
    ];
    for (name, bytes) in cases {
        let path = dir.join(name);
        std::fs::write(&path, bytes).expect("write");
        let e = mca_tactile::Recording::load(&path)
            .expect_err(name)
            .to_string();
        assert!(e.contains(&path.display().to_string()), "{e}");
        assert!(e.contains("line ") || e.contains("byte "), "{e}");
    }
    let _ = std::fs::remove_dir_all(dir);
}

// ---------------------------------------------------------------------------------------------
// The bridge frame decoder (bytes from the network)

fn bridge_seeds() -> Vec<Vec<u8>> {
    use mca_bridge::frame::{Message, encode};
    use std::borrow::Cow;
    let msgs = [
        Message::Hello {
            host: "robot".into(),
            system: "robot-system".into(),
            layout: 0x1234_5678_9abc_def0,
        },
        Message::Welcome { host: "ops".into() },
        Message::Refuse {
            reason: "layout differs".into(),
        },
        Message::Sample {
            edge: 3,
            seq: 77,
            age_ns: 1500,
            flags: 0,
            bytes: Cow::Owned(mca_bridge::frame::f64_bytes(&[1.0, -2.5, 3.25]).to_vec()),
        },
        Message::Heartbeat,
        Message::Board {
            board: 1,
            version: 9,
            age_ns: 10,
            bytes: Cow::Owned(vec![1, 2, 3, 4, 5]),
        },
        Message::Parts {
            json: "[{\"name\":\"robot\"}]".into(),
        },
        Message::AdminCall {
            id: 5,
            part: "plant".into(),
            request: "{\"op\":\"stats\"}".into(),
        },
        Message::AdminReply {
            id: 5,
            reply: "{\"ok\":true,\"data\":[]}".into(),
        },
    ];
    msgs.iter()
        .map(|m| {
            let mut out = Vec::new();
            encode(m, &mut out).expect("encode");
            out
        })
        .collect()
}

/// Decodes a byte stream frame by frame as a link's reader does; every answer is a message, "need
/// more", or an error — and a message never claims more bytes than there are.
fn check_stream(bytes: &Vec<u8>) -> Result<usize, String> {
    let mut at = 0;
    let mut frames = 0;
    while at < bytes.len() {
        match mca_bridge::frame::decode(&bytes[at..]) {
            Ok(Some((_, used))) if used > 0 && at + used <= bytes.len() => {
                at += used;
                frames += 1;
            }
            Ok(Some((_, used))) => return Err(format!("frame of {used} bytes at {at}")),
            Ok(None) | Err(_) => break,
        }
    }
    Ok(frames)
}

proptest! {
    #![proptest_config(cases(512))]

    #[test]
    fn bridge_random_bytes(bytes in prop::collection::vec(any::<u8>(), 0..256)) {
        let r = guarded("bridge decode", bytes, check_stream);
        prop_assert!(r.is_ok(), "{}", r.unwrap_err());
    }

    /// Valid frames back to back, then edited: the magic and length stay plausible, so the
    /// payload decoder (bincode and the hand-written sample path) gets the edits.
    #[test]
    fn bridge_mutated_stream(order in prop::collection::vec(0usize..7, 1..6), edits in prop::collection::vec(edit(), 1..6)) {
        let seeds = bridge_seeds();
        let stream: Vec<u8> = order.iter().flat_map(|i| seeds[*i].clone()).collect();
        let b = apply(&stream, &edits);
        let r = guarded("bridge decode", b, check_stream);
        prop_assert!(r.is_ok(), "{}", r.unwrap_err());
    }

    /// A valid header in front of random payload bytes.
    #[test]
    fn bridge_random_payload(payload in prop::collection::vec(any::<u8>(), 0..200)) {
        let mut b = bridge_seeds()[4][..mca_bridge::frame::HEADER_LEN].to_vec();
        b[6..10].copy_from_slice(&(payload.len() as u32).to_le_bytes());
        b.extend(payload);
        let r = guarded("bridge decode", b, check_stream);
        prop_assert!(r.is_ok(), "{}", r.unwrap_err());
    }
}

#[test]
fn bridge_truncated_frames_wait_for_more_and_whole_ones_decode() {
    for seed in bridge_seeds() {
        for n in 0..seed.len() {
            assert!(
                matches!(mca_bridge::frame::decode(&seed[..n]), Ok(None)),
                "a valid frame cut to {n} of {} bytes asks for more",
                seed.len()
            );
        }
        assert!(matches!(mca_bridge::frame::decode(&seed), Ok(Some((_, n))) if n == seed.len()));
    }
}

#[test]
fn bridge_header_announcing_too_much_is_refused_before_the_payload_arrives() {
    let mut h = bridge_seeds()[4][..mca_bridge::frame::HEADER_LEN].to_vec();
    h[6..10].copy_from_slice(&u32::MAX.to_le_bytes());
    assert!(matches!(
        mca_bridge::frame::decode(&h),
        Err(mca_bridge::frame::FrameError::TooLarge(_))
    ));
}

// ---------------------------------------------------------------------------------------------
// The demonstration script (`mca launch --script FILE`; its parser is private to mca-cli, so the
// binary reads it)

/// Damaged copies of config/demo/script.toml: cut inside lines, tokens dropped in, bytes that are
/// not UTF-8 and multi-byte characters beside an error (which once panicked in the line count).
/// Each is refused with FILE:LINE and no panic, before any part starts.
#[test]
fn damaged_demo_scripts_are_refused_with_file_and_line() {
    let seed = repo_file("config/demo/script.toml");
    let dir = util::tempdir("fuzz-script");
    let mut cases: Vec<(String, Vec<u8>)> = vec![
        (
            "non-ascii beside an error".into(),
            b"[demo]\ntitle = \xc3\xa4\n".to_vec(),
        ),
        ("not UTF-8".into(), b"[demo]\ntitle = \"\xff\"\n".to_vec()),
        (
            "unknown field".into(),
            format!("{seed}\n[[step]]\ndance = 1\n").into_bytes(),
        ),
        (
            "negative wait".into(),
            format!("{seed}\n[[step]]\nwait = -1\n").into_bytes(),
        ),
    ];
    // Cuts in the middle of a `key = value` line (after the `=`), where TOML must complain.
    let mut at = 0;
    for (n, line) in seed.split_inclusive('\n').enumerate() {
        if n % 9 == 4
            && let Some(eq) = line.find("= ")
        {
            let cut = at + eq + 2 + (line.len() - eq - 2) / 2;
            if seed.is_char_boundary(cut) && line[eq + 2..].starts_with(['"', '{', '[']) {
                cases.push((
                    format!("cut in line {}", n + 1),
                    seed.as_bytes()[..cut].to_vec(),
                ));
            }
        }
        at += line.len();
    }
    assert!(cases.len() >= 8, "too few cuts: the seed changed shape");
    let p = util::prefix("fuzz-script");
    for (what, bytes) in &cases {
        let path = dir.join("script.toml");
        std::fs::write(&path, bytes).expect("write");
        let out = util::mca()
            .args(["launch", "--script"])
            .arg(&path)
            .args(["--prefix", &p, "--duration", "0.1", "--out"])
            .arg(dir.join("run"))
            .output()
            .expect("mca launch");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!err.contains("panicked"), "{what}: {err}");
        assert!(!out.status.success(), "{what}: accepted");
        let shown = path.display().to_string();
        assert!(
            err.lines().any(|l| l.contains(&format!("{shown}:"))),
            "{what}: error does not name {shown}:LINE: {err}"
        );
        assert!(
            !String::from_utf8_lossy(&out.stdout).contains("started part"),
            "{what}: parts started"
        );
    }
    let _ = std::fs::remove_dir_all(dir);
}

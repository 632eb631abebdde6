//! Reading the "DFA-File 1.0" text (thesis section 4.4) into a [`RawFile`]: syntax only, every
//! item with its line. Meaning (state ranges, duplicates, reachability) is checked in `dfa.rs`.
//!
//! The format, as the thesis' excerpt shows it:
//!
//! * a header `DFA-File 1.0`, usually between comment banners; any line starting with `*` is a
//!   comment;
//! * sections introduced by `NAME:` lines, the value either after the colon (`FIELD:8`) or on the
//!   following lines: `S` (number of states), `SIGMA` (comma list of symbols), `START` (a state),
//!   `ACTION` and `END` (comma lists of states), `FIELD` (button fields
//!   `word,state,x,y,size,label`, one a line), `FIELDACTION` (`state,ALL` or
//!   `state,word,word..`), `DESCRIPTION` (`state=text`), `DELTA` (`state,symbol=state`);
//! * `[...]`, the thesis' elision mark, on its own line or as a list item: noted, then skipped.
//!
//! Two sections are this project's additions, since the excerpt does not show where the thesis
//! kept them: `COMMAND` (`state=command`, the command an action state sends) and `TIMEOUT`
//! (`state=seconds`, the time t of a time-dependent action state).
//!
//! Lines of only backticks are skipped too: the thesis text (a PDF extraction) has a stray
//! Markdown fence inside the excerpt, and files pasted from Markdown carry them; they can never
//! be meaningful DFA content.

use crate::dfa::Diagnostic;

/// The header line this reader understands.
pub const HEADER: &str = "DFA-File 1.0";

/// The elision mark of the thesis' excerpt.
pub const ELISION: &str = "[...]";

/// A section name.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Section {
    S,
    Sigma,
    Start,
    Action,
    Field,
    FieldAction,
    End,
    Description,
    Delta,
    Command,
    Timeout,
}

impl Section {
    const ALL: [(Section, &'static str); 11] = [
        (Section::S, "S"),
        (Section::Sigma, "SIGMA"),
        (Section::Start, "START"),
        (Section::Action, "ACTION"),
        (Section::Field, "FIELD"),
        (Section::FieldAction, "FIELDACTION"),
        (Section::End, "END"),
        (Section::Description, "DESCRIPTION"),
        (Section::Delta, "DELTA"),
        (Section::Command, "COMMAND"),
        (Section::Timeout, "TIMEOUT"),
    ];

    fn parse(name: &str) -> Option<Section> {
        Section::ALL
            .iter()
            .find(|(_, n)| *n == name)
            .map(|(s, _)| *s)
    }

    /// The name as written in files.
    pub fn name(self) -> &'static str {
        Section::ALL
            .iter()
            .find(|(s, _)| *s == self)
            .map(|(_, n)| *n)
            .unwrap_or("?")
    }
}

/// A value and the line it came from (1-based).
#[derive(Debug, Clone, PartialEq)]
pub struct At<T> {
    pub line: usize,
    pub value: T,
}

fn at<T>(line: usize, value: T) -> At<T> {
    At { line, value }
}

/// One `FIELD` entry: a button of the button mode.
#[derive(Debug, Clone, PartialEq)]
pub struct RawField {
    /// The function, written as the word it stands for (`@h` = direct hand).
    pub word: String,
    /// The state pressing the button leads to.
    pub state: usize,
    /// Lower-left corner and side of the square region, in sensor units.
    pub x: f64,
    pub y: f64,
    pub size: f64,
    /// The text shown on the button.
    pub label: String,
}

/// Which fields a `FIELDACTION` line enables.
#[derive(Debug, Clone, PartialEq)]
pub enum FieldSelect {
    All,
    Words(Vec<String>),
}

/// The file as written, before any meaning is checked.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RawFile {
    pub states: Option<At<usize>>,
    pub sigma: Vec<At<String>>,
    pub start: Option<At<usize>>,
    pub action: Vec<At<usize>>,
    pub end: Vec<At<usize>>,
    /// The number written after `FIELD:`, if any.
    pub field_count: Option<At<usize>>,
    pub fields: Vec<At<RawField>>,
    pub field_action: Vec<At<(usize, FieldSelect)>>,
    pub descriptions: Vec<At<(usize, String)>>,
    pub delta: Vec<At<(usize, String, usize)>>,
    pub commands: Vec<At<(usize, String)>>,
    pub timeouts: Vec<At<(usize, f64)>>,
    /// Lines with an elision mark, and the section each was in.
    pub elisions: Vec<At<Option<Section>>>,
    /// The sections present, with their header line.
    pub sections: Vec<At<Section>>,
}

impl RawFile {
    /// True when the given section contains an elision mark.
    pub fn elided(&self, section: Section) -> Option<usize> {
        self.elisions
            .iter()
            .find(|e| e.value == Some(section))
            .map(|e| e.line)
    }
}

/// Parses the text; errors and warnings are appended to `diags`. Returns `None` only when the
/// header is missing, since nothing after it can be trusted then.
pub fn parse(text: &str, diags: &mut Vec<Diagnostic>) -> Option<RawFile> {
    let mut raw = RawFile::default();
    let mut header_seen = false;
    let mut section: Option<Section> = None;

    for (i, line) in text.lines().enumerate() {
        let n = i + 1;
        let line = line.trim();
        if line.is_empty() || line.starts_with('*') || is_fence(line) {
            continue;
        }
        if !header_seen {
            if line == HEADER {
                header_seen = true;
                continue;
            }
            if let Some(version) = line.strip_prefix("DFA-File ") {
                diags.push(Diagnostic::error(
                    n,
                    format!("unsupported DFA file version '{version}' (this reader knows 1.0)"),
                ));
            } else {
                diags.push(Diagnostic::error(
                    n,
                    format!("expected the header '{HEADER}', found '{}'", clip(line)),
                ));
            }
            return None;
        }
        if line == ELISION {
            raw.elisions.push(at(n, section));
            continue;
        }
        if let Some((name, rest)) = section_header(line) {
            match Section::parse(name) {
                Some(s) => {
                    if let Some(prev) = raw.sections.iter().find(|p| p.value == s) {
                        diags.push(Diagnostic::error(
                            n,
                            format!("section {name} appears twice (first at line {})", prev.line),
                        ));
                    }
                    raw.sections.push(at(n, s));
                    section = Some(s);
                    if !rest.is_empty() {
                        if s == Section::Field {
                            match rest.parse::<usize>() {
                                Ok(c) => raw.field_count = Some(at(n, c)),
                                Err(_) => diags.push(Diagnostic::error(
                                    n,
                                    format!(
                                        "FIELD: expects a number after the colon, found '{}'",
                                        clip(rest)
                                    ),
                                )),
                            }
                        } else {
                            content(&mut raw, s, rest, n, diags);
                        }
                    }
                }
                None => {
                    diags.push(Diagnostic::error(
                        n,
                        format!("unknown section '{name}' (known: {})", known_sections()),
                    ));
                    section = None;
                }
            }
            continue;
        }
        match section {
            Some(s) => content(&mut raw, s, line, n, diags),
            None => diags.push(Diagnostic::error(
                n,
                format!("'{}' is outside any section", clip(line)),
            )),
        }
    }
    if !header_seen {
        diags.push(Diagnostic::error(
            text.lines().count().max(1),
            format!("the file has no '{HEADER}' header"),
        ));
        return None;
    }
    Some(raw)
}

fn known_sections() -> String {
    Section::ALL
        .iter()
        .map(|(_, n)| *n)
        .collect::<Vec<_>>()
        .join(", ")
}

fn is_fence(line: &str) -> bool {
    line.len() >= 3 && line.bytes().all(|b| b == b'`')
}

/// `NAME:rest` with NAME in capitals; DESCRIPTION and DELTA lines start with a digit, so they
/// never look like headers.
fn section_header(line: &str) -> Option<(&str, &str)> {
    let (name, rest) = line.split_once(':')?;
    let name = name.trim();
    (!name.is_empty() && name.bytes().all(|b| b.is_ascii_uppercase())).then(|| (name, rest.trim()))
}

/// Long lines are cut in messages so one bad line does not flood the terminal.
fn clip(s: &str) -> String {
    if s.chars().count() > 40 {
        format!("{}...", s.chars().take(40).collect::<String>())
    } else {
        s.to_string()
    }
}

/// The most states a DFA file may declare (the project's DFA has 25).
pub const MAX_STATES: usize = 65_536;

fn content(raw: &mut RawFile, s: Section, line: &str, n: usize, diags: &mut Vec<Diagnostic>) {
    match s {
        Section::S => {
            if raw.states.is_some() {
                diags.push(Diagnostic::error(
                    n,
                    "S: holds one number, the count of states",
                ));
            } else if let Some(v) = number(line, n, "S: the number of states", diags) {
                // The interpreter allocates per state: a typo of a few digits must not take the
                // language part down with it.
                if v > MAX_STATES {
                    diags.push(Diagnostic::error(
                        n,
                        format!(
                            "S: {v} states is more than the {MAX_STATES} a DFA file may declare"
                        ),
                    ));
                } else {
                    raw.states = Some(at(n, v));
                }
            }
        }
        Section::Start => {
            if raw.start.is_some() {
                diags.push(Diagnostic::error(n, "START: holds one state"));
            } else if let Some(v) = number(line, n, "START: the start state", diags) {
                raw.start = Some(at(n, v));
            }
        }
        Section::Sigma => {
            for tok in list(line, n, raw, s, diags) {
                raw.sigma.push(at(n, tok.to_string()));
            }
        }
        Section::Action | Section::End => {
            let what = if s == Section::Action {
                "ACTION"
            } else {
                "END"
            };
            let toks: Vec<String> = list(line, n, raw, s, diags)
                .into_iter()
                .map(str::to_string)
                .collect();
            for tok in toks {
                if let Some(v) = number(&tok, n, what, diags) {
                    if s == Section::Action {
                        raw.action.push(at(n, v));
                    } else {
                        raw.end.push(at(n, v));
                    }
                }
            }
        }
        Section::Field => field(raw, line, n, diags),
        Section::FieldAction => {
            let mut parts = line.split(',').map(str::trim);
            let state = parts.next().unwrap_or_default();
            let Some(state) = number(state, n, "FIELDACTION state", diags) else {
                return;
            };
            let rest: Vec<String> = parts.map(str::to_string).collect();
            let select = match rest.as_slice() {
                [] => {
                    diags.push(Diagnostic::error(
                        n,
                        "FIELDACTION entry needs 'state,ALL' or 'state,word,...'",
                    ));
                    return;
                }
                [all] if all == "ALL" => FieldSelect::All,
                words => {
                    if words.iter().any(String::is_empty) {
                        diags.push(Diagnostic::error(
                            n,
                            "FIELDACTION entry has an empty field word",
                        ));
                        return;
                    }
                    FieldSelect::Words(words.to_vec())
                }
            };
            raw.field_action.push(at(n, (state, select)));
        }
        Section::Description => match line.split_once('=') {
            Some((state, text)) => {
                if let Some(v) = number(state, n, "DESCRIPTION state", diags) {
                    raw.descriptions.push(at(n, (v, text.trim().to_string())));
                }
            }
            None => diags.push(Diagnostic::error(
                n,
                format!(
                    "DESCRIPTION entry must be 'state=text', found '{}'",
                    clip(line)
                ),
            )),
        },
        Section::Delta => delta(raw, line, n, diags),
        Section::Command | Section::Timeout => {
            let name = s.name();
            let Some((state, value)) = line.split_once('=') else {
                diags.push(Diagnostic::error(
                    n,
                    format!("{name} entry must be 'state=value', found '{}'", clip(line)),
                ));
                return;
            };
            let Some(state) = number(state, n, &format!("{name} state"), diags) else {
                return;
            };
            let value = value.trim();
            if s == Section::Command {
                raw.commands.push(at(n, (state, value.to_string())));
            } else {
                match value.parse::<f64>() {
                    Ok(t) if t.is_finite() && t > 0.0 => raw.timeouts.push(at(n, (state, t))),
                    _ => diags.push(Diagnostic::error(
                        n,
                        format!("TIMEOUT of state {state} must be a positive number of seconds, found '{}'", clip(value)),
                    )),
                }
            }
        }
    }
}

/// Splits a comma list; a trailing comma continues the list on the next line, the elision
/// mark is noted and dropped, an empty item in the middle is an error.
fn list<'a>(
    line: &'a str,
    n: usize,
    raw: &mut RawFile,
    s: Section,
    diags: &mut Vec<Diagnostic>,
) -> Vec<&'a str> {
    let items: Vec<&str> = line.split(',').map(str::trim).collect();
    let last = items.len() - 1;
    let mut out = Vec::new();
    for (i, item) in items.into_iter().enumerate() {
        if item == ELISION {
            raw.elisions.push(at(n, Some(s)));
        } else if item.is_empty() {
            if i != last {
                diags.push(Diagnostic::error(
                    n,
                    format!("{} list has an empty item", s.name()),
                ));
            }
        } else if item.contains(char::is_whitespace) || item.contains('=') {
            diags.push(Diagnostic::error(
                n,
                format!(
                    "'{}' in {} is not one item: items are separated by commas",
                    clip(item),
                    s.name()
                ),
            ));
        } else {
            out.push(item);
        }
    }
    out
}

fn number(tok: &str, n: usize, what: &str, diags: &mut Vec<Diagnostic>) -> Option<usize> {
    let tok = tok.trim();
    match tok.parse::<usize>() {
        Ok(v) => Some(v),
        Err(_) => {
            diags.push(Diagnostic::error(
                n,
                format!(
                    "{what} must be a non-negative whole number, found '{}'",
                    clip(tok)
                ),
            ));
            None
        }
    }
}

fn field(raw: &mut RawFile, line: &str, n: usize, diags: &mut Vec<Diagnostic>) {
    // The label is last and may hold commas, hence at most 6 parts.
    let parts: Vec<&str> = line.splitn(6, ',').map(str::trim).collect();
    if parts.len() != 6 {
        diags.push(Diagnostic::error(
            n,
            format!(
                "FIELD entry needs 6 comma-separated values word,state,x,y,size,label; found {}",
                parts.len()
            ),
        ));
        return;
    }
    let word = parts[0];
    if word.is_empty() {
        diags.push(Diagnostic::error(n, "FIELD entry has an empty word"));
        return;
    }
    let Some(state) = number(parts[1], n, "FIELD state", diags) else {
        return;
    };
    let mut coords = [0.0; 3];
    for (slot, (tok, what)) in coords
        .iter_mut()
        .zip(parts[2..5].iter().zip(["x", "y", "size"]))
    {
        match tok.parse::<f64>() {
            Ok(v) if v.is_finite() => *slot = v,
            _ => {
                diags.push(Diagnostic::error(
                    n,
                    format!("FIELD {what} must be a number, found '{}'", clip(tok)),
                ));
                return;
            }
        }
    }
    if coords[2] <= 0.0 {
        diags.push(Diagnostic::error(
            n,
            format!("FIELD size must be positive, found {}", coords[2]),
        ));
        return;
    }
    raw.fields.push(at(
        n,
        RawField {
            word: word.to_string(),
            state,
            x: coords[0],
            y: coords[1],
            size: coords[2],
            label: parts[5].to_string(),
        },
    ));
}

fn delta(raw: &mut RawFile, line: &str, n: usize, diags: &mut Vec<Diagnostic>) {
    let parsed = line.split_once('=').and_then(|(lhs, target)| {
        let (state, symbol) = lhs.split_once(',')?;
        Some((state.trim(), symbol.trim(), target.trim()))
    });
    let Some((state, symbol, target)) = parsed else {
        diags.push(Diagnostic::error(
            n,
            format!(
                "DELTA entry must be 'state,symbol=state', found '{}'",
                clip(line)
            ),
        ));
        return;
    };
    let from = number(state, n, "DELTA source state", diags);
    let to = number(target, n, "DELTA target state", diags);
    if symbol.is_empty() {
        diags.push(Diagnostic::error(n, "DELTA entry has an empty symbol"));
        return;
    }
    if let (Some(from), Some(to)) = (from, to) {
        raw.delta.push(at(n, (from, symbol.to_string(), to)));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn errors(text: &str) -> Vec<String> {
        let mut d = Vec::new();
        parse(text, &mut d);
        d.into_iter()
            .map(|d| format!("{}: {}", d.line, d.message))
            .collect()
    }

    #[test]
    fn a_missing_header_is_reported_at_its_line() {
        assert_eq!(
            errors("\n\nS:\n3\n"),
            vec!["3: expected the header 'DFA-File 1.0', found 'S:'"]
        );
        assert_eq!(
            errors("DFA-File 2.0\n"),
            vec!["1: unsupported DFA file version '2.0' (this reader knows 1.0)"]
        );
    }

    #[test]
    fn malformed_entries_name_their_line() {
        let text = "DFA-File 1.0\nS:\n3\nDELTA:\n0,a\nFIELD:\ne,0,1,2\nBOGUS:\n";
        assert_eq!(
            errors(text),
            vec![
                "5: DELTA entry must be 'state,symbol=state', found '0,a'",
                "7: FIELD entry needs 6 comma-separated values word,state,x,y,size,label; found 4",
                "8: unknown section 'BOGUS' (known: S, SIGMA, START, ACTION, FIELD, FIELDACTION, END, DESCRIPTION, DELTA, COMMAND, TIMEOUT)",
            ]
        );
    }

    #[test]
    fn lists_continue_over_lines_and_note_elisions() {
        let mut d = Vec::new();
        let raw = parse("DFA-File 1.0\nSIGMA:\na,b,\nc, [...]\n", &mut d);
        assert!(d.is_empty());
        let raw = raw.unwrap_or_default();
        let names: Vec<&str> = raw.sigma.iter().map(|s| s.value.as_str()).collect();
        assert_eq!(names, ["a", "b", "c"]);
        assert_eq!(raw.elided(Section::Sigma), Some(4));
    }
}

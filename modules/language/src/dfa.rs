//! The validated automaton: [`Dfa::parse`] turns a "DFA-File 1.0" text into a [`Dfa`] plus
//! warnings, or into a [`DfaError`] listing every error as `FILE:LINE: message`.

use std::collections::{BTreeMap, HashMap};
use std::fmt;
use std::path::Path;

use crate::command::CommandKind;
use crate::parse::{self, FieldSelect, RawFile, Section};
use crate::symbol::{SymbolId, is_stop_name};

/// How bad a finding is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Severity {
    Warning,
    Error,
}

/// One finding about a DFA file, at a line (1-based).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Diagnostic {
    pub line: usize,
    pub severity: Severity,
    pub message: String,
}

impl Diagnostic {
    pub fn error(line: usize, message: impl Into<String>) -> Diagnostic {
        Diagnostic {
            line,
            severity: Severity::Error,
            message: message.into(),
        }
    }
    pub fn warning(line: usize, message: impl Into<String>) -> Diagnostic {
        Diagnostic {
            line,
            severity: Severity::Warning,
            message: message.into(),
        }
    }

    /// `origin:line: message`, with `warning: ` in front of warnings.
    pub fn render(&self, origin: &str) -> String {
        match self.severity {
            Severity::Error => format!("{origin}:{}: {}", self.line, self.message),
            Severity::Warning => format!("{origin}:{}: warning: {}", self.line, self.message),
        }
    }
}

/// A DFA file could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum DfaError {
    /// The file could not be read.
    #[error("cannot read DFA file {path}: {source}")]
    Io {
        path: String,
        #[source]
        source: std::io::Error,
    },
    /// The file was read but is not a valid DFA; every error, one a line.
    #[error("{}", render_all(.origin, .errors))]
    Invalid {
        origin: String,
        errors: Vec<Diagnostic>,
    },
}

fn render_all(origin: &str, errors: &[Diagnostic]) -> String {
    errors
        .iter()
        .map(|d| d.render(origin))
        .collect::<Vec<_>>()
        .join("\n")
}

/// A button region of the button mode (section 4.3.4).
#[derive(Debug, Clone, PartialEq)]
pub struct Field {
    pub word: String,
    /// The state the button leads to.
    pub state: usize,
    pub x: f64,
    pub y: f64,
    pub size: f64,
    pub label: String,
}

impl Field {
    /// True when a point lies inside the square (edges included).
    pub fn contains(&self, x: f64, y: f64) -> bool {
        x >= self.x && x <= self.x + self.size && y >= self.y && y <= self.y + self.size
    }

    fn overlaps(&self, o: &Field) -> bool {
        self.x < o.x + o.size
            && o.x < self.x + self.size
            && self.y < o.y + o.size
            && o.y < self.y + self.size
    }
}

/// A loaded, checked automaton `A = (S, Sigma, delta, s0, F)` (definition 4.1) with the
/// thesis' action states, the button fields and this project's command bindings.
#[derive(Debug, Clone, PartialEq)]
pub struct Dfa {
    states: usize,
    sigma: Vec<String>,
    start: usize,
    action: Vec<bool>,
    end: Vec<bool>,
    timeout: Vec<Option<f64>>,
    command: Vec<Option<CommandKind>>,
    fields: Vec<Field>,
    /// Per state, the indices into `fields` valid there.
    field_valid: Vec<Vec<usize>>,
    descriptions: BTreeMap<usize, String>,
    /// `delta[state * sigma.len() + symbol]`.
    delta: Vec<Option<usize>>,
    by_name: HashMap<String, usize>,
    by_id: HashMap<SymbolId, usize>,
}

/// A DFA and what was noticed while loading it.
#[derive(Debug, Clone)]
pub struct Loaded {
    pub dfa: Dfa,
    pub warnings: Vec<Diagnostic>,
}

impl Dfa {
    /// Reads and checks a DFA file.
    pub fn load(path: &Path) -> Result<Loaded, DfaError> {
        let text = std::fs::read_to_string(path).map_err(|source| DfaError::Io {
            path: path.display().to_string(),
            source,
        })?;
        Dfa::parse(&text, &path.display().to_string())
    }

    /// Checks a DFA text; `origin` names it in messages.
    pub fn parse(text: &str, origin: &str) -> Result<Loaded, DfaError> {
        let mut diags = Vec::new();
        let dfa = parse::parse(text, &mut diags).and_then(|raw| build(&raw, &mut diags));
        // Checks run section by section; the reader wants them in file order.
        diags.sort_by_key(|d| d.line);
        let (errors, warnings): (Vec<_>, Vec<_>) = diags
            .into_iter()
            .partition(|d| d.severity == Severity::Error);
        match dfa {
            Some(dfa) if errors.is_empty() => Ok(Loaded { dfa, warnings }),
            _ => Err(DfaError::Invalid {
                origin: origin.to_string(),
                errors,
            }),
        }
    }

    /// |S|.
    pub fn state_count(&self) -> usize {
        self.states
    }
    /// The symbols, in file order.
    pub fn sigma(&self) -> &[String] {
        &self.sigma
    }
    pub fn start(&self) -> usize {
        self.start
    }
    pub fn is_action(&self, s: usize) -> bool {
        self.action.get(s).copied().unwrap_or(false)
    }
    /// Final states act, then return to START.
    pub fn is_final(&self, s: usize) -> bool {
        self.end.get(s).copied().unwrap_or(false)
    }
    /// The time t of a time-dependent action state.
    pub fn timeout(&self, s: usize) -> Option<f64> {
        self.timeout.get(s).copied().flatten()
    }
    /// The command bound to a state by the `COMMAND:` section.
    pub fn command(&self, s: usize) -> Option<CommandKind> {
        self.command.get(s).copied().flatten()
    }
    pub fn fields(&self) -> &[Field] {
        &self.fields
    }
    /// The fields valid in a state.
    pub fn fields_in(&self, s: usize) -> impl Iterator<Item = &Field> {
        self.field_valid
            .get(s)
            .into_iter()
            .flatten()
            .filter_map(|i| self.fields.get(*i))
    }
    pub fn description(&self, s: usize) -> Option<&str> {
        self.descriptions.get(&s).map(String::as_str)
    }
    pub fn descriptions(&self) -> &BTreeMap<usize, String> {
        &self.descriptions
    }
    /// delta(s, symbol index).
    pub fn next(&self, s: usize, symbol: usize) -> Option<usize> {
        self.delta
            .get(s * self.sigma.len() + symbol)
            .copied()
            .flatten()
    }
    /// Every transition (from, symbol index, to), by state then symbol.
    pub fn transitions(&self) -> impl Iterator<Item = (usize, usize, usize)> + '_ {
        let k = self.sigma.len().max(1);
        self.delta
            .iter()
            .enumerate()
            .filter_map(move |(i, t)| t.map(|t| (i / k, i % k, t)))
    }
    /// The symbol index of a name (custom names case-insensitively).
    pub fn symbol_by_name(&self, name: &str) -> Option<usize> {
        self.by_name.get(name).copied().or_else(|| {
            SymbolId::from_name(name)
                .filter(|id| id.is_custom())
                .and_then(|id| self.by_id.get(&id).copied())
        })
    }
    /// The symbol index of an edge id.
    pub fn symbol_by_id(&self, id: SymbolId) -> Option<usize> {
        self.by_id.get(&id).copied()
    }
}

#[derive(Default)]
struct SymbolTable {
    sigma: Vec<String>,
    by_name: HashMap<String, usize>,
    by_id: HashMap<SymbolId, usize>,
}

impl SymbolTable {
    fn add(&mut self, name: &str, line: usize, warn: bool, d: &mut Vec<Diagnostic>) {
        let id = SymbolId::from_name(name);
        if let Some(prev) = id.and_then(|id| self.by_id.get(&id)) {
            d.push(Diagnostic::error(
                line,
                format!(
                    "symbol '{name}' is listed twice in SIGMA (as '{}')",
                    self.sigma[*prev]
                ),
            ));
            return;
        }
        if self.by_name.contains_key(name) {
            d.push(Diagnostic::error(
                line,
                format!("symbol '{name}' is listed twice in SIGMA"),
            ));
            return;
        }
        let i = self.sigma.len();
        self.sigma.push(name.to_string());
        self.by_name.insert(name.to_string(), i);
        match id {
            Some(id) => {
                self.by_id.insert(id, i);
            }
            None if warn => d.push(Diagnostic::warning(
                line,
                format!("symbol '{name}' has no id in the symbol table, so only a typed word can enter it"),
            )),
            None => {}
        }
    }

    fn resolve(&self, name: &str) -> Option<usize> {
        self.by_name.get(name).copied().or_else(|| {
            SymbolId::from_name(name)
                .filter(|id| id.is_custom())
                .and_then(|id| self.by_id.get(&id).copied())
        })
    }
}

fn build(raw: &RawFile, d: &mut Vec<Diagnostic>) -> Option<Dfa> {
    let Some(states) = &raw.states else {
        d.push(Diagnostic::error(
            1,
            "the file has no S: section (the number of states)",
        ));
        return None;
    };
    let n = states.value;
    if n == 0 {
        d.push(Diagnostic::error(
            states.line,
            "S: must declare at least one state",
        ));
        return None;
    }
    let in_range = |s: usize, line: usize, what: &str, d: &mut Vec<Diagnostic>| {
        if s < n {
            true
        } else {
            d.push(Diagnostic::error(
                line,
                format!(
                    "{what} {s} does not exist (S: declares {n} states, 0-{})",
                    n - 1
                ),
            ));
            false
        }
    };

    let start = match &raw.start {
        Some(s) if in_range(s.value, s.line, "START state", d) => s.value,
        Some(_) => 0,
        None => {
            d.push(Diagnostic::error(1, "the file has no START: section"));
            0
        }
    };

    // Symbols: file names, plus symbols used in DELTA when SIGMA is an elided excerpt.
    let mut table = SymbolTable::default();
    for s in &raw.sigma {
        table.add(&s.value, s.line, true, d);
    }
    let sigma_elided = raw.elided(Section::Sigma);
    let mut inferred = Vec::new();
    for t in &raw.delta {
        let sym = &t.value.1;
        if table.resolve(sym).is_none() && !inferred.contains(sym) {
            match sigma_elided {
                Some(el) => {
                    d.push(Diagnostic::warning(
                        t.line,
                        format!("symbol '{sym}' is not in SIGMA; taken as one of the symbols elided at line {el}"),
                    ));
                    inferred.push(sym.clone());
                }
                None => d.push(Diagnostic::error(
                    t.line,
                    format!("symbol '{sym}' is not in SIGMA{}", near(sym, &table.sigma)),
                )),
            }
        }
    }
    for sym in &inferred {
        table.add(sym, 0, false, d);
    }
    let SymbolTable {
        sigma,
        by_name,
        by_id,
    } = table;
    let resolve = |name: &str| {
        by_name.get(name).copied().or_else(|| {
            SymbolId::from_name(name)
                .filter(|id| id.is_custom())
                .and_then(|id| by_id.get(&id).copied())
        })
    };

    let k = sigma.len();
    let mut delta: Vec<Option<usize>> = vec![None; n * k];
    let mut delta_line: HashMap<(usize, usize), usize> = HashMap::new();
    for t in &raw.delta {
        let (from, sym, to) = (&t.value.0, &t.value.1, &t.value.2);
        let ok_from = in_range(*from, t.line, "state", d);
        let ok_to = in_range(*to, t.line, "target state", d);
        let Some(si) = resolve(sym) else {
            continue;
        };
        if !(ok_from && ok_to) {
            continue;
        }
        if let Some(first) = delta_line.get(&(*from, si)) {
            d.push(Diagnostic::error(
                t.line,
                format!("state {from} has two transitions for '{sym}' (first at line {first})"),
            ));
            continue;
        }
        delta_line.insert((*from, si), t.line);
        delta[from * k + si] = Some(*to);
    }

    let flags = |list: &[parse::At<usize>], what: &str, d: &mut Vec<Diagnostic>| {
        let mut v = vec![false; n];
        for s in list {
            if in_range(s.value, s.line, what, d) {
                if v[s.value] {
                    d.push(Diagnostic::warning(
                        s.line,
                        format!("{what} {} is listed twice", s.value),
                    ));
                }
                v[s.value] = true;
            }
        }
        v
    };
    let action = flags(&raw.action, "ACTION state", d);
    let end = flags(&raw.end, "END state", d);

    let mut timeout = vec![None; n];
    for t in &raw.timeouts {
        let (s, secs) = t.value;
        if !in_range(s, t.line, "TIMEOUT state", d) {
            continue;
        }
        if !(action[s] || end[s]) {
            d.push(Diagnostic::error(
                t.line,
                format!("state {s} has a TIMEOUT but is no ACTION or END state: only action states are time-dependent"),
            ));
        }
        if timeout[s].replace(secs).is_some() {
            d.push(Diagnostic::error(
                t.line,
                format!("state {s} has two TIMEOUT entries"),
            ));
        }
    }

    let mut command = vec![None; n];
    for c in &raw.commands {
        let (s, name) = (&c.value.0, &c.value.1);
        if !in_range(*s, c.line, "COMMAND state", d) {
            continue;
        }
        let Some(kind) = CommandKind::from_name(name) else {
            let names: Vec<&str> = CommandKind::all().map(CommandKind::name).collect();
            d.push(Diagnostic::error(
                c.line,
                format!("unknown command '{name}' (known: {})", names.join(", ")),
            ));
            continue;
        };
        if !(action[*s] || end[*s]) {
            d.push(Diagnostic::error(
                c.line,
                format!("state {s} has a COMMAND but is no ACTION or END state"),
            ));
        }
        if command[*s].replace(kind).is_some() {
            d.push(Diagnostic::error(
                c.line,
                format!("state {s} has two COMMAND entries"),
            ));
        }
    }
    if let Some(sec) = raw.sections.iter().find(|s| s.value == Section::Command) {
        for s in (0..n).filter(|s| (action[*s] || end[*s]) && command[*s].is_none()) {
            d.push(Diagnostic::warning(
                sec.line,
                format!("action state {s} has no COMMAND; it will send state_info"),
            ));
        }
    }

    let mut fields: Vec<Field> = Vec::new();
    for f in &raw.fields {
        let r = &f.value;
        if fields.iter().any(|o| o.word == r.word) {
            d.push(Diagnostic::error(
                f.line,
                format!("FIELD '{}' is defined twice", r.word),
            ));
            continue;
        }
        if in_range(r.state, f.line, "FIELD target state", d) {
            fields.push(Field {
                word: r.word.clone(),
                state: r.state,
                x: r.x,
                y: r.y,
                size: r.size,
                label: r.label.clone(),
            });
        }
    }
    if let Some(c) = &raw.field_count
        && c.value != raw.fields.len()
    {
        // The thesis' own excerpt writes `FIELD:8` over four entries, so a mismatch is only
        // worth a warning: the number may count fields elided from the excerpt.
        d.push(Diagnostic::warning(
            c.line,
            format!(
                "FIELD:{} announces {} fields but {} are listed",
                c.value,
                c.value,
                raw.fields.len()
            ),
        ));
    }
    let mut field_valid: Vec<Vec<usize>> = vec![Vec::new(); n];
    for fa in &raw.field_action {
        let (s, sel) = (&fa.value.0, &fa.value.1);
        if !in_range(*s, fa.line, "FIELDACTION state", d) {
            continue;
        }
        if !field_valid[*s].is_empty() {
            d.push(Diagnostic::error(
                fa.line,
                format!("state {s} has two FIELDACTION entries"),
            ));
            continue;
        }
        field_valid[*s] = match sel {
            FieldSelect::All => (0..fields.len()).collect(),
            FieldSelect::Words(words) => words
                .iter()
                .filter_map(|w| {
                    let i = fields.iter().position(|f| &f.word == w);
                    if i.is_none() {
                        d.push(Diagnostic::error(
                            fa.line,
                            format!("FIELDACTION names field '{w}', which FIELD does not define"),
                        ));
                    }
                    i
                })
                .collect(),
        };
        let valid = &field_valid[*s];
        for (a, i) in valid.iter().enumerate() {
            for j in &valid[a + 1..] {
                if fields[*i].overlaps(&fields[*j]) {
                    d.push(Diagnostic::warning(
                        fa.line,
                        format!(
                            "in state {s} the fields '{}' and '{}' overlap; the first listed wins",
                            fields[*i].word, fields[*j].word
                        ),
                    ));
                }
            }
        }
    }

    let mut descriptions = BTreeMap::new();
    for de in &raw.descriptions {
        let (s, text) = (&de.value.0, &de.value.1);
        if *s >= n {
            d.push(Diagnostic::warning(
                de.line,
                format!("DESCRIPTION for state {s}, which does not exist"),
            ));
        } else if descriptions.insert(*s, text.clone()).is_some() {
            d.push(Diagnostic::warning(
                de.line,
                format!("state {s} is described twice; the last one is kept"),
            ));
        }
    }

    for e in &raw.elisions {
        let place = e
            .value
            .map(|s| format!(" in {}", s.name()))
            .unwrap_or_default();
        d.push(Diagnostic::warning(
            e.line,
            format!("elided content '[...]'{place} skipped"),
        ));
    }

    let dfa = Dfa {
        states: n,
        sigma,
        start,
        action,
        end,
        timeout,
        command,
        fields,
        field_valid,
        descriptions,
        delta,
        by_name,
        by_id,
    };
    graph_warnings(&dfa, states.line, d);
    Some(dfa)
}

/// Unreachable states and states with no way back to START, both as one warning each
/// (an excerpt can have dozens). The implicit stop route is left out: it would make every
/// state look fine and hide a missing `e` exit.
fn graph_warnings(dfa: &Dfa, line: usize, d: &mut Vec<Diagnostic>) {
    let n = dfa.states;
    let mut succ: Vec<Vec<usize>> = vec![Vec::new(); n];
    for (from, sym, to) in dfa.transitions() {
        if !is_stop_name(&dfa.sigma[sym]) {
            succ[from].push(to);
        }
    }
    for (s, valid) in dfa.field_valid.iter().enumerate() {
        succ[s].extend(valid.iter().map(|i| dfa.fields[*i].state));
    }
    for (s, list) in succ.iter_mut().enumerate() {
        if dfa.end[s] {
            list.push(dfa.start);
        }
    }
    let forward = closure(dfa.start, &succ);
    let mut pred: Vec<Vec<usize>> = vec![Vec::new(); n];
    for (s, list) in succ.iter().enumerate() {
        for t in list {
            pred[*t].push(s);
        }
    }
    let backward = closure(dfa.start, &pred);
    let unreachable: Vec<usize> = (0..n).filter(|s| !forward[*s]).collect();
    if !unreachable.is_empty() {
        d.push(Diagnostic::warning(
            line,
            format!(
                "unreachable from START {}: {}",
                plural(unreachable.len()),
                ranges(&unreachable)
            ),
        ));
    }
    let stuck: Vec<usize> = (0..n).filter(|s| forward[*s] && !backward[*s]).collect();
    if !stuck.is_empty() {
        d.push(Diagnostic::warning(
            line,
            format!(
                "no way back to START (except stop) from {}: {}",
                plural(stuck.len()),
                ranges(&stuck)
            ),
        ));
    }
}

fn plural(k: usize) -> String {
    if k == 1 {
        "state".into()
    } else {
        format!("{k} states")
    }
}

fn closure(from: usize, next: &[Vec<usize>]) -> Vec<bool> {
    let mut seen = vec![false; next.len()];
    let mut stack = vec![from];
    while let Some(s) = stack.pop() {
        if std::mem::replace(&mut seen[s], true) {
            continue;
        }
        stack.extend(next[s].iter().copied().filter(|t| !seen[*t]));
    }
    seen
}

/// `1, 3-7, 9` for sorted state numbers.
pub fn ranges(v: &[usize]) -> String {
    let mut out: Vec<String> = Vec::new();
    let mut i = 0;
    while i < v.len() {
        let mut j = i;
        while j + 1 < v.len() && v[j + 1] == v[j] + 1 {
            j += 1;
        }
        out.push(if j > i + 1 {
            format!("{}-{}", v[i], v[j])
        } else if j == i + 1 {
            format!("{}, {}", v[i], v[j])
        } else {
            v[i].to_string()
        });
        i = j + 1;
    }
    out.join(", ")
}

fn near(name: &str, sigma: &[String]) -> String {
    // Every one-letter symbol is within two edits of a short name; suggesting them is noise.
    let long = name.chars().count() > 1;
    let candidates = sigma
        .iter()
        .map(String::as_str)
        .filter(|c| !long || c.chars().count() > 1);
    let n = mca_core::near_names(name, candidates);
    if n.is_empty() {
        String::new()
    } else {
        format!(" (did you mean {}?)", n.join(" or "))
    }
}

impl fmt::Display for Dfa {
    /// A one-line summary for the CLI.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{} states, {} symbols, {} transitions, {} action states ({} time-dependent), {} final states, {} fields",
            self.states,
            self.sigma.len(),
            self.delta.iter().filter(|t| t.is_some()).count(),
            self.action.iter().filter(|a| **a).count(),
            self.timeout.iter().filter(|t| t.is_some()).count(),
            self.end.iter().filter(|e| **e).count(),
            self.fields.len(),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn errs(text: &str) -> Vec<String> {
        match Dfa::parse(text, "t.dfa") {
            Ok(_) => vec![],
            Err(e) => e.to_string().lines().map(str::to_string).collect(),
        }
    }

    const SMALL: &str =
        "DFA-File 1.0\nS:\n3\nSIGMA:\na,b\nSTART:\n0\nACTION:\n1\nEND:\n2\nDELTA:\n0,a=1\n1,b=2\n";

    #[test]
    fn a_small_file_loads_without_warnings() {
        let l = Dfa::parse(SMALL, "t.dfa");
        let l = l.map_err(|e| e.to_string());
        assert!(matches!(&l, Ok(l) if l.warnings.is_empty()), "{l:?}");
    }

    #[test]
    fn transitions_must_name_known_states_and_symbols() {
        let text = format!("{SMALL}1,c=2\n2,a=7\n");
        assert_eq!(
            errs(&text),
            vec![
                "t.dfa:15: symbol 'c' is not in SIGMA (did you mean a or b?)",
                "t.dfa:16: target state 7 does not exist (S: declares 3 states, 0-2)",
            ]
        );
    }

    #[test]
    fn a_second_transition_for_one_symbol_is_an_error() {
        let text = format!("{SMALL}0,a=2\n");
        assert_eq!(
            errs(&text),
            vec!["t.dfa:15: state 0 has two transitions for 'a' (first at line 13)"]
        );
    }

    #[test]
    fn unreachable_and_stuck_states_are_warnings() {
        let text = "DFA-File 1.0\nS:\n5\nSIGMA:\na,b\nSTART:\n0\nDELTA:\n0,a=1\n1,b=2\n3,a=0\n";
        let l = Dfa::parse(text, "t.dfa").map_err(|e| e.to_string());
        let w: Vec<String> = l
            .map(|l| l.warnings.iter().map(|w| w.render("t.dfa")).collect())
            .unwrap_or_default();
        assert_eq!(
            w,
            vec![
                "t.dfa:3: warning: unreachable from START 2 states: 3, 4",
                "t.dfa:3: warning: no way back to START (except stop) from 2 states: 1, 2",
            ]
        );
    }

    #[test]
    fn commands_and_timeouts_belong_to_action_states() {
        let text = format!("{SMALL}COMMAND:\n0=home\n2=fly\nTIMEOUT:\n0=1.5\n");
        assert_eq!(
            errs(&text),
            vec![
                "t.dfa:16: state 0 has a COMMAND but is no ACTION or END state",
                "t.dfa:17: unknown command 'fly' (known: stop, exit, home, release, grasp, direct_tcp, direct_head, direct_orientation, indirect_translate, indirect_rotate, translate, rotate, turn_hand_down, point, state_info)",
                "t.dfa:19: state 0 has a TIMEOUT but is no ACTION or END state: only action states are time-dependent",
            ]
        );
    }

    #[test]
    fn ranges_compress_runs() {
        assert_eq!(ranges(&[1, 3, 4, 5, 6, 9, 10]), "1, 3-6, 9, 10");
    }
}

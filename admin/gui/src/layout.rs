//! Layout files: which widgets the page shows and what each is bound to (TOML in `config/gui/`).
//!
//! A layout is read when `mca gui` starts, so a new layout needs no recompiling. Errors name the
//! file and line; a widget's signal patterns are checked against the running system later (see
//! `resolve`), because only the running system knows its element names.

use std::collections::BTreeMap;
use std::path::Path;

use serde::{Deserialize, Serialize};

/// Why a layout could not be read.
#[derive(Debug, thiserror::Error)]
pub enum LayoutError {
    #[error("{file}: {detail}")]
    Io { file: String, detail: String },
    #[error("{file}:{line}: {detail}")]
    Bad {
        file: String,
        line: usize,
        detail: String,
    },
}

/// The widget kinds the page can draw.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Kind {
    /// Time plot: one line per signal over the last `window_s` seconds.
    Plot,
    /// Bar chart: one bar per signal, current values.
    Bars,
    /// Numeric display, optionally with `labels` for enumerated values.
    Numeric,
    /// Indicator lamp: lit while the signal is above `on_above`.
    Lamp,
    /// The last `length` events of a signal, an event being a change of its `seq` signal.
    Log,
    /// Slider that sets a parameter (`param`).
    Slider,
    /// Button that sets a parameter to `value` or sends `text` as a request to `module`.
    Button,
    /// 2-D tactile frame as a heat map, with contacts and the DFA's button fields.
    Heatmap,
    /// The module graph of the running system.
    Graph,
}

/// One widget as written in the layout file.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Widget {
    pub kind: Kind,
    #[serde(default)]
    pub title: String,
    /// Grid columns the widget spans.
    #[serde(default = "one")]
    pub span: u32,
    /// Signal patterns: `MODULE.EDGE.ELEMENT` (`*` matches any run of characters in the
    /// element), `MODULE.PARAM`, or `bb:BOARD.version|age_ms|size`.
    #[serde(default)]
    pub signals: Vec<String>,
    /// Text shown beside values.
    #[serde(default)]
    pub unit: String,
    pub min: Option<f64>,
    pub max: Option<f64>,
    /// Plot: seconds of history.
    #[serde(default = "default_window")]
    pub window_s: f64,
    /// Numeric: digits after the point.
    #[serde(default = "default_digits")]
    pub digits: u32,
    /// Numeric, log: names of enumerated values (`"1" = "prismatic2"`).
    #[serde(default)]
    pub labels: BTreeMap<String, String>,
    /// Bars, plot: text removed from the front of element names for the legend.
    #[serde(default)]
    pub strip: String,
    /// Lamp: lit while the value is above this.
    #[serde(default = "half")]
    pub on_above: f64,
    /// Log: the signal whose change marks a new event.
    pub seq: Option<String>,
    /// Log: how many events are kept.
    #[serde(default = "default_log_length")]
    pub length: u32,
    /// Slider, button: the parameter `MODULE.PARAM` to set.
    pub param: Option<String>,
    /// Slider: step.
    pub step: Option<f64>,
    /// Button: the value to set `param` to.
    pub value: Option<String>,
    /// Button: the module that gets `text` as a request (e.g. the dialog manager).
    pub module: Option<String>,
    /// Button: the request text.
    pub text: Option<String>,
    /// Heat map: the frame's cells (`sensor.sensor_out.cell*`), row-major.
    pub frame: Option<String>,
    /// Heat map: the contacts edge (`contacts.sensor_out`), slots `x{i} y{i} pressure{i} valid{i}`.
    pub contacts: Option<String>,
    #[serde(default = "default_rows")]
    pub rows: u32,
    #[serde(default = "default_cols")]
    pub cols: u32,
    /// Heat map: cell pitch (mm), to place the DFA fields.
    #[serde(default = "default_pitch")]
    pub pitch_mm: f64,
    /// Heat map: the DFA file whose button fields are drawn; "builtin" = the project DFA.
    pub dfa: Option<String>,
    /// Numeric: the DFA whose state descriptions label the value ("builtin" or a file).
    pub describe_dfa: Option<String>,
}

fn one() -> u32 {
    1
}
fn half() -> f64 {
    0.5
}
fn default_window() -> f64 {
    30.0
}
fn default_digits() -> u32 {
    3
}
fn default_log_length() -> u32 {
    12
}
fn default_rows() -> u32 {
    12
}
fn default_cols() -> u32 {
    16
}
fn default_pitch() -> f64 {
    6.0
}
fn default_rate() -> f64 {
    20.0
}
fn default_columns() -> u32 {
    3
}

/// The `[gui]` table.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Page {
    #[serde(default)]
    pub title: String,
    #[serde(default)]
    pub description: String,
    /// Samples per second sent to the page.
    #[serde(default = "default_rate")]
    pub rate_hz: f64,
    /// Grid columns of the page.
    #[serde(default = "default_columns")]
    pub columns: u32,
}

impl Default for Page {
    fn default() -> Page {
        Page {
            title: String::new(),
            description: String::new(),
            rate_hz: default_rate(),
            columns: default_columns(),
        }
    }
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct File {
    #[serde(default)]
    gui: Page,
    #[serde(default)]
    widget: Vec<toml::Spanned<Widget>>,
}

/// A read and checked layout.
#[derive(Debug, Clone, Serialize)]
pub struct Layout {
    pub origin: String,
    pub page: Page,
    pub widgets: Vec<Widget>,
    /// The line of each widget's `[[widget]]` table, for messages.
    pub lines: Vec<usize>,
}

/// 1-based line of a byte offset.
fn line_of(text: &str, offset: usize) -> usize {
    text.as_bytes()[..offset.min(text.len())]
        .iter()
        .filter(|&&b| b == b'\n')
        .count()
        + 1
}

/// Fastest rate the page is fed at: drawing more often only costs the browser.
pub const MAX_RATE_HZ: f64 = 50.0;

impl Layout {
    pub fn load(path: &Path) -> Result<Layout, LayoutError> {
        let text = std::fs::read_to_string(path).map_err(|e| LayoutError::Io {
            file: path.display().to_string(),
            detail: e.to_string(),
        })?;
        Layout::parse(&text, &path.display().to_string())
    }

    pub fn parse(text: &str, origin: &str) -> Result<Layout, LayoutError> {
        let bad = |line: usize, detail: String| LayoutError::Bad {
            file: origin.to_string(),
            line,
            detail,
        };
        let file: File = toml::from_str(text).map_err(|e| {
            let line = e.span().map(|s| line_of(text, s.start)).unwrap_or(1);
            bad(line, e.message().trim().to_string())
        })?;
        let gui_line = text
            .lines()
            .position(|l| l.trim() == "[gui]")
            .map_or(1, |i| i + 1);
        if !(file.gui.rate_hz > 0.0 && file.gui.rate_hz <= MAX_RATE_HZ) {
            return Err(bad(
                gui_line,
                format!("rate_hz {} is outside (0, {MAX_RATE_HZ}]", file.gui.rate_hz),
            ));
        }
        if !(1..=6).contains(&file.gui.columns) {
            return Err(bad(
                gui_line,
                format!("columns {} is outside [1, 6]", file.gui.columns),
            ));
        }
        let mut widgets = Vec::new();
        let mut lines = Vec::new();
        for w in file.widget {
            let line = line_of(text, w.span().start);
            let w = w.into_inner();
            check(&w).map_err(|d| bad(line, d))?;
            widgets.push(w);
            lines.push(line);
        }
        if widgets.is_empty() {
            return Err(bad(1, "no [[widget]] tables".into()));
        }
        Ok(Layout {
            origin: origin.to_string(),
            page: file.gui,
            widgets,
            lines,
        })
    }
}

/// Checks one widget's own fields (not its bindings: those need the running system).
fn check(w: &Widget) -> Result<(), String> {
    let name = format!("{:?} widget", w.kind).to_lowercase();
    let need = |what: &str, v: bool| {
        if v {
            Ok(())
        } else {
            Err(format!("{name} needs {what}"))
        }
    };
    if !(1..=6).contains(&w.span) {
        return Err(format!("span {} is outside [1, 6]", w.span));
    }
    if let (Some(a), Some(b)) = (w.min, w.max)
        && (a >= b || a.is_nan() || b.is_nan())
    {
        return Err(format!("min {a} is not below max {b}"));
    }
    for s in &w.signals {
        check_pattern(s)?;
    }
    match w.kind {
        Kind::Plot | Kind::Bars | Kind::Numeric | Kind::Lamp => {
            need("signals", !w.signals.is_empty())?;
            if w.kind == Kind::Plot && !(w.window_s > 0.0 && w.window_s <= 3600.0) {
                return Err(format!("window_s {} is outside (0, 3600]", w.window_s));
            }
        }
        Kind::Log => {
            need("one signal", w.signals.len() == 1)?;
            need(
                "seq (the signal that changes for every event)",
                w.seq.is_some(),
            )?;
            if let Some(s) = &w.seq {
                check_pattern(s)?;
            }
            if !(1..=200).contains(&w.length) {
                return Err(format!("length {} is outside [1, 200]", w.length));
            }
        }
        Kind::Slider => {
            need("param (MODULE.PARAM)", w.param.is_some())?;
            need("min and max", w.min.is_some() && w.max.is_some())?;
            if w.step.is_some_and(|s| s <= 0.0 || s.is_nan()) {
                return Err("step must be above 0".into());
            }
        }
        Kind::Button => {
            let set = w.param.is_some() && w.value.is_some();
            let req = w.module.is_some() && w.text.is_some();
            if set == req {
                return Err(format!(
                    "{name} needs either param and value (set a parameter) or module and text (send a request)"
                ));
            }
        }
        Kind::Heatmap => {
            need("frame (MODULE.EDGE.cell*)", w.frame.is_some())?;
            if let Some(f) = &w.frame {
                check_pattern(f)?;
            }
            if !(1..=256).contains(&w.rows) || !(1..=256).contains(&w.cols) {
                return Err(format!(
                    "rows {} x cols {} is outside 1..256",
                    w.rows, w.cols
                ));
            }
        }
        Kind::Graph => {}
    }
    if let Some(p) = &w.param
        && p.split('.').count() != 2
    {
        return Err(format!("param '{p}' is not MODULE.PARAM"));
    }
    Ok(())
}

/// A pattern names a module and then an edge element, a parameter or a blackboard field.
fn check_pattern(s: &str) -> Result<(), String> {
    if let Some(b) = s.strip_prefix("bb:") {
        return match b.rsplit_once('.') {
            Some((n, f)) if !n.is_empty() && ["version", "age_ms", "size"].contains(&f) => Ok(()),
            _ => Err(format!(
                "'{s}' is not bb:BOARD.version, bb:BOARD.age_ms or bb:BOARD.size"
            )),
        };
    }
    let parts: Vec<&str> = s.split('.').collect();
    if parts.iter().any(|p| p.is_empty()) || !(2..=3).contains(&parts.len()) {
        return Err(format!(
            "'{s}' is not MODULE.EDGE.ELEMENT, MODULE.EDGE, MODULE.PARAM or bb:BOARD.FIELD"
        ));
    }
    if s.matches('*').count() > 1 {
        return Err(format!("'{s}': at most one '*' per pattern"));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn err(text: &str) -> String {
        match Layout::parse(text, "l.toml") {
            Ok(_) => "ok".into(),
            Err(e) => e.to_string(),
        }
    }

    #[test]
    fn the_shipped_layouts_parse() {
        for f in ["proactive.toml", "tactile.toml"] {
            let p = Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("../../config/gui")
                .join(f);
            let l = Layout::load(&p).map_err(|e| e.to_string());
            assert!(l.as_ref().is_ok_and(|l| l.widgets.len() >= 5), "{f}: {l:?}");
        }
    }

    #[test]
    fn errors_name_the_line() {
        let text = "[gui]\ntitle = \"x\"\n\n[[widget]]\nkind = \"plot\"\nsignals = [\"a.sensor_out.x\"]\n\n[[widget]]\nkind = \"slider\"\nparam = \"a.b\"\n";
        assert_eq!(err(text), "l.toml:8: slider widget needs min and max");
        let text = "[[widget]]\nkind = \"plott\"\n";
        let e = err(text);
        assert!(e.starts_with("l.toml:2: unknown variant `plott`"), "{e}");
        let text = "[[widget]]\nkind = \"plot\"\nsignal = [\"a.b\"]\n";
        let e = err(text);
        assert!(e.starts_with("l.toml:3: unknown field `signal`"), "{e}");
        let text = "[gui]\nrate_hz = 500\n[[widget]]\nkind = \"graph\"\n";
        assert_eq!(err(text), "l.toml:1: rate_hz 500 is outside (0, 50]");
        let text = "[[widget]]\nkind = \"numeric\"\nsignals = [\"a..b\"]\n";
        assert!(err(text).starts_with("l.toml:1: 'a..b' is not MODULE"));
        let text = "[[widget]]\nkind = \"button\"\nmodule = \"d\"\ntext = \"stop\"\nparam = \"a.b\"\nvalue = \"1\"\n";
        assert!(err(text).contains("either param and value"));
        assert_eq!(err(""), "l.toml:1: no [[widget]] tables");
    }

    proptest::proptest! {
        /// Any text gives a layout or an error naming a line inside the text, never a panic.
        #[test]
        fn any_text_parses_or_names_a_line(text in "(\\[\\[widget\\]\\]\n|kind = \"(plot|slider|heatmap|graph)\"\n|signals = \\[\"[a-z.*]{0,12}\"\\]\n|min = -?[0-9]\n|max = [0-9]\n|[a-z =\"\\[\\]]{0,10}\n){0,12}") {
            match Layout::parse(&text, "p.toml") {
                Ok(l) => proptest::prop_assert!(!l.widgets.is_empty()),
                Err(LayoutError::Bad { line, .. }) => {
                    proptest::prop_assert!(line >= 1 && line <= text.lines().count().max(1) + 1, "line {line}");
                }
                Err(e) => proptest::prop_assert!(false, "{e}"),
            }
        }
    }

    #[test]
    fn defaults_fill_in() {
        let l = Layout::parse("[[widget]]\nkind = \"graph\"\n", "x");
        assert!(l.is_ok_and(|l| l.page.rate_hz == 20.0
            && l.widgets[0].span == 1
            && l.widgets[0].rows == 12));
    }
}

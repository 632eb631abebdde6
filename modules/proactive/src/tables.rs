//! The expert tables and parameters of chapter 5 (Tables 5.1-5.4, 5.6), loaded from TOML.
//!
//! Loading is two-stage: a raw serde struct that refuses unknown keys, then [`Tables`] whose
//! dimensions and ranges are checked, so the engine indexes without further checks. Every error
//! names the file and, where it can be found, the line of the offending key.

use std::fmt;
use std::path::Path;

use serde::Deserialize;

/// The tables shipped with the project (`config/proactive-tables.toml`), embedded so the binary
/// works from any directory.
pub const DEFAULT_TABLES_TOML: &str = include_str!("../../../config/proactive-tables.toml");

/// A tables file could not be read or is inconsistent.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{file}{}: {message}", line.map(|l| format!(":{l}")).unwrap_or_default())]
pub struct TablesError {
    /// The file name as given (or `<embedded>`).
    pub file: String,
    /// 1-based line of the offending key, when known.
    pub line: Option<usize>,
    pub message: String,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawTables {
    intentions: Vec<String>,
    actions: Vec<String>,
    action_selection: Vec<Vec<f64>>,
    static_value: Vec<f64>,
    energization: Vec<Vec<f64>>,
    risk: Vec<f64>,
    durations_s: Option<Vec<f64>>,
    parameters: RawParameters,
    #[serde(default)]
    tuning: Tuning,
}

#[derive(Deserialize)]
#[serde(untagged)]
enum Threshold {
    Number(f64),
    Formula(String),
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawParameters {
    cycle_ms: f64,
    filter_depth_median: usize,
    pe_max: usize,
    thresh_max_diff: Threshold,
    inhibitory_gain_alpha: f64,
    inhibitory_gain_beta: f64,
    phi_initial: f64,
    phi_min: f64,
    phi_max: f64,
    finished_block_time_s: f64,
}

/// The parameters the thesis leaves open; see `config/proactive-tables.toml` for their meaning.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Tuning {
    pub base_alpha: f64,
    pub base_beta: f64,
    pub h2_alpha: f64,
    pub h2_beta: f64,
    pub h2_decay: f64,
    pub iir_cutoff_min_hz: f64,
    pub iir_cutoff_max_hz: f64,
    pub success_prior_weight: f64,
    pub outflow: f64,
    pub level_max: f64,
    pub fifo_length: usize,
    pub seq_decay: f64,
}

impl Default for Tuning {
    fn default() -> Tuning {
        Tuning {
            base_alpha: 1.0,
            base_beta: 199.0,
            h2_alpha: 1.0,
            h2_beta: 2.0,
            h2_decay: 0.9,
            iir_cutoff_min_hz: 0.8,
            iir_cutoff_max_hz: 2.5,
            success_prior_weight: 4.0,
            outflow: 0.1,
            level_max: 2.0,
            fifo_length: 32,
            seq_decay: 0.9,
        }
    }
}

/// The named parameters of chapter 5.
#[derive(Debug, Clone, PartialEq)]
pub struct Parameters {
    pub cycle_s: f64,
    pub filter_depth_median: usize,
    pub pe_max: usize,
    /// 5.7 step 4; `1/(2N)` in the thesis (SPEC-NOTES: not `1/2N`).
    pub thresh_max_diff: f64,
    pub inhibitory_gain_alpha: f64,
    pub inhibitory_gain_beta: f64,
    pub phi_initial: f64,
    pub phi_min: f64,
    pub phi_max: f64,
    pub finished_block_time_s: f64,
}

/// Validated tables: `N` intentions, `M` actions.
#[derive(Debug, Clone, PartialEq)]
pub struct Tables {
    pub intentions: Vec<String>,
    pub actions: Vec<String>,
    /// Table 5.1, `M x N`: `action_selection[k][j] = p(a_k | i_j)`.
    pub action_selection: Vec<Vec<f64>>,
    /// Table 5.2, `v(a_k)`.
    pub static_value: Vec<f64>,
    /// Table 5.3, `M x M`: `energization[k][i] = ae(a_k, a_i)`.
    pub energization: Vec<Vec<f64>>,
    /// Table 5.4, `risk(a_k)`.
    pub risk: Vec<f64>,
    /// Offline execution time of each action (replay only).
    pub durations_s: Vec<f64>,
    pub params: Parameters,
    pub tuning: Tuning,
}

impl fmt::Display for Tables {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{} intentions x {} actions",
            self.intentions.len(),
            self.actions.len()
        )
    }
}

/// 1-based line on which `key = ...` first appears, for error messages.
fn line_of(src: &str, key: &str) -> Option<usize> {
    src.lines()
        .position(|l| {
            let l = l.trim_start();
            l.strip_prefix(key)
                .is_some_and(|rest| rest.trim_start().starts_with('='))
        })
        .map(|i| i + 1)
}

impl Tables {
    /// The embedded default tables.
    pub fn default_tables() -> Result<Tables, TablesError> {
        Tables::parse(
            DEFAULT_TABLES_TOML,
            "<embedded config/proactive-tables.toml>",
        )
    }

    /// Reads and validates a tables file.
    pub fn load(path: &Path) -> Result<Tables, TablesError> {
        let name = path.display().to_string();
        let src = std::fs::read_to_string(path).map_err(|e| TablesError {
            file: name.clone(),
            line: None,
            message: format!("cannot read: {e}"),
        })?;
        Tables::parse(&src, &name)
    }

    /// Parses and validates TOML text; `file` is used in error messages.
    pub fn parse(src: &str, file: &str) -> Result<Tables, TablesError> {
        let raw: RawTables = toml::from_str(src).map_err(|e| TablesError {
            file: file.to_string(),
            line: e
                .span()
                // Newlines before the error, plus one: `lines().count()` is one short when the
                // error starts a line.
                .map(|s| {
                    src.as_bytes()[..s.start.min(src.len())]
                        .iter()
                        .filter(|&&b| b == b'\n')
                        .count()
                        + 1
                }),
            message: e.message().to_string(),
        })?;
        let err = |key: &str, message: String| TablesError {
            file: file.to_string(),
            line: line_of(src, key),
            message: format!("{key}: {message}"),
        };
        let n = raw.intentions.len();
        let m = raw.actions.len();
        if n < 2 {
            return Err(err("intentions", format!("need at least 2, got {n}")));
        }
        if m < 1 {
            return Err(err("actions", "need at least 1".into()));
        }
        for (key, names) in [("intentions", &raw.intentions), ("actions", &raw.actions)] {
            for (i, a) in names.iter().enumerate() {
                if a.is_empty() || a.contains([',', ' ', '"']) {
                    return Err(err(
                        key,
                        format!("name '{a}' must be non-empty without ',', ' ' or '\"'"),
                    ));
                }
                if names[..i].contains(a) {
                    return Err(err(key, format!("'{a}' appears twice")));
                }
            }
        }
        check_matrix(&raw.action_selection, m, n, 0.0, 1.0)
            .map_err(|e| err("action_selection", e))?;
        check_matrix(&raw.energization, m, m, -1.0, 1.0).map_err(|e| err("energization", e))?;
        check_vector(&raw.static_value, m, 0.0, 1.0).map_err(|e| err("static_value", e))?;
        check_vector(&raw.risk, m, 0.0, 1.0).map_err(|e| err("risk", e))?;
        let durations_s = raw.durations_s.unwrap_or_else(|| vec![5.0; m]);
        check_vector(&durations_s, m, 0.0, 3600.0).map_err(|e| err("durations_s", e))?;

        let p = raw.parameters;
        let thresh_max_diff = match p.thresh_max_diff {
            Threshold::Number(v) => v,
            // The thesis prints `1/2N`; SPEC-NOTES: it means 1/(2N).
            Threshold::Formula(s) if matches!(s.replace(' ', "").as_str(), "1/(2N)" | "1/2N") => {
                1.0 / (2.0 * n as f64)
            }
            Threshold::Formula(s) => {
                return Err(err(
                    "thresh_max_diff",
                    format!("'{s}' is neither a number nor \"1/(2N)\""),
                ));
            }
        };
        let params = Parameters {
            cycle_s: p.cycle_ms / 1000.0,
            filter_depth_median: p.filter_depth_median,
            pe_max: p.pe_max,
            thresh_max_diff,
            inhibitory_gain_alpha: p.inhibitory_gain_alpha,
            inhibitory_gain_beta: p.inhibitory_gain_beta,
            phi_initial: p.phi_initial,
            phi_min: p.phi_min,
            phi_max: p.phi_max,
            finished_block_time_s: p.finished_block_time_s,
        };
        let range = |key: &str, v: f64, lo: f64, hi: f64| {
            if v.is_finite() && v >= lo && v <= hi {
                Ok(())
            } else {
                Err(err(key, format!("{v} is outside [{lo}, {hi}]")))
            }
        };
        range("cycle_ms", p.cycle_ms, 1.0, 10_000.0)?;
        if params.filter_depth_median == 0 || params.filter_depth_median.is_multiple_of(2) {
            return Err(err("filter_depth_median", "must be odd (5.5.1)".into()));
        }
        range("pe_max", params.pe_max as f64, 2.0, n as f64)?;
        range("thresh_max_diff", thresh_max_diff, 0.0, 1.0)?;
        range(
            "inhibitory_gain_alpha",
            params.inhibitory_gain_alpha,
            0.0,
            1e6,
        )?;
        range(
            "inhibitory_gain_beta",
            params.inhibitory_gain_beta,
            0.0,
            1e6,
        )?;
        if params.inhibitory_gain_alpha + params.inhibitory_gain_beta <= 0.0 {
            return Err(err(
                "inhibitory_gain_alpha",
                "alpha + beta must be positive".into(),
            ));
        }
        range("phi_min", params.phi_min, 0.0, 1.0)?;
        range("phi_max", params.phi_max, params.phi_min, 1.0)?;
        range(
            "phi_initial",
            params.phi_initial,
            params.phi_min,
            params.phi_max,
        )?;
        range(
            "finished_block_time_s",
            params.finished_block_time_s,
            0.0,
            3600.0,
        )?;

        let t = raw.tuning;
        for (key, a, b) in [
            ("base_alpha", t.base_alpha, t.base_beta),
            ("h2_alpha", t.h2_alpha, t.h2_beta),
        ] {
            range(key, a, 0.0, 1e6)?;
            range(key, b, 0.0, 1e6)?;
            if a <= 0.0 {
                return Err(err(
                    key,
                    "alpha must be positive so the estimate learns".into(),
                ));
            }
        }
        range("h2_decay", t.h2_decay, 0.0, 1.0)?;
        let nyquist = 0.5 / params.cycle_s;
        range(
            "iir_cutoff_min_hz",
            t.iir_cutoff_min_hz,
            1e-3,
            nyquist * 0.99,
        )?;
        range(
            "iir_cutoff_max_hz",
            t.iir_cutoff_max_hz,
            t.iir_cutoff_min_hz,
            nyquist * 0.99,
        )?;
        range("success_prior_weight", t.success_prior_weight, 0.0, 1e6)?;
        range("outflow", t.outflow, 0.0, 1.0)?;
        range("level_max", t.level_max, 1e-6, 1e6)?;
        range("fifo_length", t.fifo_length as f64, 1.0, 100_000.0)?;
        range("seq_decay", t.seq_decay, 0.0, 1.0)?;

        Ok(Tables {
            intentions: raw.intentions,
            actions: raw.actions,
            action_selection: raw.action_selection,
            static_value: raw.static_value,
            energization: raw.energization,
            risk: raw.risk,
            durations_s,
            params,
            tuning: t,
        })
    }

    pub fn n_intentions(&self) -> usize {
        self.intentions.len()
    }

    pub fn n_actions(&self) -> usize {
        self.actions.len()
    }

    /// Index of an action by name.
    pub fn action_index(&self, name: &str) -> Option<usize> {
        self.actions.iter().position(|a| a == name)
    }

    /// Index of an intention by name.
    pub fn intention_index(&self, name: &str) -> Option<usize> {
        self.intentions.iter().position(|a| a == name)
    }
}

fn check_vector(v: &[f64], len: usize, lo: f64, hi: f64) -> Result<(), String> {
    if v.len() != len {
        return Err(format!("expected {len} values, got {}", v.len()));
    }
    match v
        .iter()
        .position(|x| !(x.is_finite() && *x >= lo && *x <= hi))
    {
        Some(i) => Err(format!(
            "value {} (entry {}) is outside [{lo}, {hi}]",
            v[i],
            i + 1
        )),
        None => Ok(()),
    }
}

fn check_matrix(
    rows: &[Vec<f64>],
    n_rows: usize,
    n_cols: usize,
    lo: f64,
    hi: f64,
) -> Result<(), String> {
    if rows.len() != n_rows {
        return Err(format!("expected {n_rows} rows, got {}", rows.len()));
    }
    for (r, row) in rows.iter().enumerate() {
        check_vector(row, n_cols, lo, hi).map_err(|e| format!("row {}: {e}", r + 1))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_tables_are_the_thesis_tables() -> Result<(), TablesError> {
        let t = Tables::default_tables()?;
        assert_eq!((t.n_intentions(), t.n_actions()), (6, 8));
        assert_eq!(t.action_selection[2][2], 0.5);
        assert_eq!(t.risk[4], 0.85);
        assert_eq!(t.params.pe_max, 3);
        assert!((t.params.thresh_max_diff - 1.0 / 12.0).abs() < 1e-12);
        assert_eq!(t.params.finished_block_time_s, 5.0);
        assert_eq!(t.durations_s.len(), 8);
        Ok(())
    }

    #[test]
    fn errors_name_file_and_line() {
        let src = DEFAULT_TABLES_TOML.replace("risk = [1.0, 1.0, 0.5", "risk = [1.0, 1.5, 0.5");
        let e = Tables::parse(&src, "x.toml").err();
        let e = e.map(|e| e.to_string()).unwrap_or_default();
        assert!(e.starts_with("x.toml:"), "{e}");
        assert!(e.contains("risk") && e.contains("1.5"), "{e}");
        let line: usize = e
            .split(':')
            .nth(1)
            .and_then(|l| l.parse().ok())
            .unwrap_or(0);
        assert_eq!(
            src.lines().nth(line - 1).map(|l| l.starts_with("risk")),
            Some(true)
        );
    }

    #[test]
    fn a_toml_error_at_the_start_of_a_line_names_that_line() {
        // The unknown key starts line 3; the count must not come out one short.
        let src = "intentions = [\"a\", \"b\"]\nactions = [\"x\"]\nbogus = 1\n";
        let e = Tables::parse(src, "t.toml")
            .err()
            .map(|e| (e.line, e.message));
        let (line, message) = e.unwrap_or_default();
        assert_eq!(line, Some(3), "{message}");
        assert!(message.contains("bogus"), "{message}");
    }

    #[test]
    fn unknown_keys_and_bad_shapes_are_refused() {
        let src = DEFAULT_TABLES_TOML.replace("pe_max = 3", "pe_max = 3\npe_maxx = 4");
        assert!(Tables::parse(&src, "x").is_err());
        let src = DEFAULT_TABLES_TOML.replace("static_value = [1.0, 1.0,", "static_value = [1.0,");
        let e = Tables::parse(&src, "x")
            .err()
            .map(|e| e.message)
            .unwrap_or_default();
        assert!(e.contains("expected 8 values"), "{e}");
    }
}

//! PDFI files: a header `t,<intention>,...` then one row per cycle, `t` in seconds and one
//! probability per intention. Blank lines and lines starting with `#` are skipped.

use std::fmt::Write as _;
use std::path::Path;

/// A PDFI file could not be read.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{file}:{line}: {message}")]
pub struct PdfiError {
    pub file: String,
    /// 1-based line number (0 when the file could not be opened).
    pub line: usize,
    pub message: String,
}

/// The rows of a PDFI file, with values reordered to a given intention order.
#[derive(Debug, Clone, PartialEq)]
pub struct PdfiSeries {
    pub intentions: Vec<String>,
    pub rows: Vec<PdfiRow>,
}

#[derive(Debug, Clone, PartialEq)]
pub struct PdfiRow {
    pub t: f64,
    pub p: Vec<f64>,
}

/// Reads a PDFI file whose columns must be exactly `intentions` (in any order).
pub fn read(path: &Path, intentions: &[String]) -> Result<PdfiSeries, PdfiError> {
    let file = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|e| PdfiError {
        file: file.clone(),
        line: 0,
        message: format!("cannot read: {e}"),
    })?;
    parse(&text, &file, intentions)
}

/// Parses PDFI text; `file` names it in errors.
pub fn parse(text: &str, file: &str, intentions: &[String]) -> Result<PdfiSeries, PdfiError> {
    let err = |line: usize, message: String| PdfiError {
        file: file.to_string(),
        line,
        message,
    };
    let mut lines = text
        .lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.trim()))
        .filter(|(_, l)| !l.is_empty() && !l.starts_with('#'));
    let Some((hline, header)) = lines.next() else {
        return Err(err(
            1,
            "empty file: expected a header `t,<intention>,...`".into(),
        ));
    };
    let cols: Vec<&str> = header.split(',').map(str::trim).collect();
    if cols.first() != Some(&"t") {
        return Err(err(
            hline,
            format!("first column must be `t`, got `{}`", cols[0]),
        ));
    }
    // map[c] = index in `intentions` of column c + 1
    let mut map = Vec::with_capacity(cols.len() - 1);
    for c in &cols[1..] {
        let Some(j) = intentions.iter().position(|i| i == c) else {
            return Err(err(
                hline,
                format!(
                    "unknown intention `{c}` (the tables have: {})",
                    intentions.join(", ")
                ),
            ));
        };
        if map.contains(&j) {
            return Err(err(hline, format!("intention `{c}` appears twice")));
        }
        map.push(j);
    }
    if map.len() != intentions.len() {
        let missing: Vec<&str> = intentions
            .iter()
            .enumerate()
            .filter(|(j, _)| !map.contains(j))
            .map(|(_, n)| n.as_str())
            .collect();
        return Err(err(
            hline,
            format!("missing intention columns: {}", missing.join(", ")),
        ));
    }
    let mut rows = Vec::new();
    let mut last_t = f64::NEG_INFINITY;
    for (ln, l) in lines {
        let fields: Vec<&str> = l.split(',').map(str::trim).collect();
        if fields.len() != cols.len() {
            return Err(err(
                ln,
                format!("expected {} fields, got {}", cols.len(), fields.len()),
            ));
        }
        let num = |s: &str, what: &str| -> Result<f64, PdfiError> {
            s.parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| err(ln, format!("{what}: `{s}` is not a finite number")))
        };
        let t = num(fields[0], "t")?;
        if t <= last_t {
            return Err(err(
                ln,
                format!("t = {t} does not increase (previous {last_t})"),
            ));
        }
        last_t = t;
        let mut p = vec![0.0; intentions.len()];
        for (c, f) in fields[1..].iter().enumerate() {
            let v = num(f, cols[c + 1])?;
            if !(-1e-9..=1.0 + 1e-9).contains(&v) {
                return Err(err(
                    ln,
                    format!("{}: probability {v} outside [0, 1]", cols[c + 1]),
                ));
            }
            p[map[c]] = v.clamp(0.0, 1.0);
        }
        rows.push(PdfiRow { t, p });
    }
    Ok(PdfiSeries {
        intentions: intentions.to_vec(),
        rows,
    })
}

/// Writes a PDFI series in the file format.
pub fn to_csv(series: &PdfiSeries) -> String {
    let mut s = String::from("t");
    for i in &series.intentions {
        s.push(',');
        s.push_str(i);
    }
    s.push('\n');
    for r in &series.rows {
        let _ = write!(s, "{:.1}", r.t);
        for v in &r.p {
            let _ = write!(s, ",{v:.4}");
        }
        s.push('\n');
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn names() -> Vec<String> {
        vec!["a".into(), "b".into()]
    }

    #[test]
    fn columns_are_mapped_by_name() -> Result<(), PdfiError> {
        let s = parse(
            "# comment\nt,b,a\n0.0,0.25,0.75\n\n0.1,1,0\n",
            "f.csv",
            &names(),
        )?;
        assert_eq!(s.rows.len(), 2);
        assert_eq!(s.rows[0].p, vec![0.75, 0.25]);
        assert_eq!(s.rows[1].t, 0.1);
        Ok(())
    }

    #[test]
    fn errors_name_file_and_line() {
        let e = parse("t,a,b\n0,0.5,0.5\n0.1,0.5,x\n", "f.csv", &names()).err();
        assert_eq!(
            e.map(|e| e.to_string()).as_deref(),
            Some("f.csv:3: b: `x` is not a finite number")
        );
        let e = parse("t,a,c\n", "f.csv", &names()).err().map(|e| e.line);
        assert_eq!(e, Some(1));
        let e = parse("t,a\n", "f.csv", &names()).err().map(|e| e.message);
        assert_eq!(e.as_deref(), Some("missing intention columns: b"));
        let e = parse("t,a,b\n0,0.5,0.5\n0,0.5,0.5\n", "f.csv", &names())
            .err()
            .map(|e| e.line);
        assert_eq!(e, Some(3));
        let e = parse("t,a,b\n0,1.5,0.5\n", "f.csv", &names())
            .err()
            .map(|e| e.line);
        assert_eq!(e, Some(2));
    }

    proptest! {
        #[test]
        fn round_trip(ps in proptest::collection::vec((0.0f64..1.0, 0.0f64..1.0), 0..50)) {
            let series = PdfiSeries {
                intentions: names(),
                rows: ps.iter().enumerate().map(|(i, (a, b))| PdfiRow { t: i as f64 * 0.1, p: vec![*a, *b] }).collect(),
            };
            let back = parse(&to_csv(&series), "x", &names());
            prop_assert!(back.is_ok());
            let back = back.unwrap_or_else(|_| series.clone());
            prop_assert_eq!(back.rows.len(), series.rows.len());
            for (r, s) in back.rows.iter().zip(&series.rows) {
                prop_assert!((r.p[0] - s.p[0]).abs() <= 5e-5 && (r.p[1] - s.p[1]).abs() <= 5e-5);
            }
        }

        #[test]
        fn garbage_never_panics(text in "\\PC{0,200}") {
            let _ = parse(&text, "x", &names());
        }
    }
}

//! Tactile frames: a grid of cell values with the sensor geometry, and the one-frame CSV format.

use std::fmt::Write as _;

/// The shape and value range of a cell-array sensor.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Geometry {
    /// Number of cell rows (y direction).
    pub rows: usize,
    /// Number of cell columns (x direction).
    pub cols: usize,
    /// Distance between neighbouring cell centres, in millimetres.
    pub pitch_mm: f64,
    /// The largest value a cell can report (4095 for a 12-bit converter).
    pub max_value: f64,
}

impl Geometry {
    /// The Weiss Robotics DSAMOD-6: 12 x 16 cells, 6 mm pitch, 12-bit values (thesis 4.2.2).
    pub const DSAMOD6: Geometry = Geometry {
        rows: 12,
        cols: 16,
        pitch_mm: 6.0,
        max_value: 4095.0,
    };

    /// Number of cells.
    pub fn cells(&self) -> usize {
        self.rows * self.cols
    }
}

/// One tactile image, row-major: cell (row r, column c) is `values[r * cols + c]`.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    pub geometry: Geometry,
    pub values: Vec<f64>,
}

/// A frame could not be read from text.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FrameParseError {
    /// A cell is not a finite number.
    #[error("line {line}, column {column}: '{text}' is not a number")]
    NotANumber {
        line: usize,
        column: usize,
        text: String,
    },
    /// A row has another number of cells than the first one.
    #[error("line {line}: {got} cells, expected {expected} like the first row")]
    RowLength {
        line: usize,
        got: usize,
        expected: usize,
    },
    /// A value is negative or above the value range.
    #[error("line {line}, column {column}: value {value} outside [0, {max}]")]
    OutOfRange {
        line: usize,
        column: usize,
        value: f64,
        max: f64,
    },
    /// No rows at all.
    #[error("no cell rows found")]
    Empty,
}

impl Frame {
    /// An all-zero frame.
    pub fn zeros(geometry: Geometry) -> Frame {
        Frame {
            geometry,
            values: vec![0.0; geometry.cells()],
        }
    }

    /// The value of cell (row, col); 0 outside the grid.
    #[inline]
    pub fn get(&self, row: usize, col: usize) -> f64 {
        if row < self.geometry.rows && col < self.geometry.cols {
            self.values[row * self.geometry.cols + col]
        } else {
            0.0
        }
    }

    /// Parses a one-frame CSV: one row of cells per line, separated by commas, tabs or blanks.
    /// Blank lines and lines starting with `#` are skipped. `pitch_mm` and `max_value` are not in
    /// the file, so they are given; `first_line` is the file line number of `text`'s first line,
    /// for error messages when the frame is part of a longer file.
    pub fn parse_csv(
        text: &str,
        pitch_mm: f64,
        max_value: f64,
        first_line: usize,
    ) -> Result<Frame, FrameParseError> {
        let mut values = Vec::new();
        let mut cols = 0;
        let mut rows = 0;
        for (i, raw) in text.lines().enumerate() {
            let line = first_line + i;
            let trimmed = raw.trim();
            if trimmed.is_empty() || trimmed.starts_with('#') {
                continue;
            }
            let before = values.len();
            parse_row(trimmed, line, max_value, &mut values)?;
            let n = values.len() - before;
            if rows == 0 {
                cols = n;
            } else if n != cols {
                return Err(FrameParseError::RowLength {
                    line,
                    got: n,
                    expected: cols,
                });
            }
            rows += 1;
        }
        if rows == 0 || cols == 0 {
            return Err(FrameParseError::Empty);
        }
        Ok(Frame {
            geometry: Geometry {
                rows,
                cols,
                pitch_mm,
                max_value,
            },
            values,
        })
    }

    /// The frame as CSV, one row of cells per line (the format [`Frame::parse_csv`] reads).
    pub fn to_csv(&self) -> String {
        let mut s = String::with_capacity(self.values.len() * 5);
        for row in self.values.chunks(self.geometry.cols.max(1)) {
            for (i, v) in row.iter().enumerate() {
                if i > 0 {
                    s.push(',');
                }
                let _ = write!(s, "{v}");
            }
            s.push('\n');
        }
        s
    }
}

/// Appends the cells of one CSV line to `out`.
pub(crate) fn parse_row(
    line_text: &str,
    line: usize,
    max_value: f64,
    out: &mut Vec<f64>,
) -> Result<(), FrameParseError> {
    let fields = line_text
        .split(|c: char| c == ',' || c == ';' || c.is_whitespace())
        .filter(|f| !f.is_empty());
    for (column, field) in fields.enumerate() {
        let value: f64 = field
            .parse()
            .ok()
            .filter(|v: &f64| v.is_finite())
            .ok_or_else(|| FrameParseError::NotANumber {
                line,
                column: column + 1,
                text: field.to_string(),
            })?;
        if !(0.0..=max_value).contains(&value) {
            return Err(FrameParseError::OutOfRange {
                line,
                column: column + 1,
                value,
                max: max_value,
            });
        }
        out.push(value);
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_round_trips() {
        let text = "0,1,2\n3,4,5\n";
        let f = Frame::parse_csv(text, 6.0, 4095.0, 1).unwrap();
        assert_eq!((f.geometry.rows, f.geometry.cols), (2, 3));
        assert_eq!(f.get(1, 2), 5.0);
        assert_eq!(f.get(2, 0), 0.0);
        assert_eq!(f.to_csv(), text);
    }

    #[test]
    fn errors_name_the_line() {
        let e = Frame::parse_csv("1,2\n\n3,x\n", 6.0, 4095.0, 1).unwrap_err();
        assert_eq!(e.to_string(), "line 3, column 2: 'x' is not a number");
        let e = Frame::parse_csv("1,2\n3\n", 6.0, 4095.0, 10).unwrap_err();
        assert_eq!(
            e.to_string(),
            "line 11: 1 cells, expected 2 like the first row"
        );
        let e = Frame::parse_csv("1,-2\n", 6.0, 4095.0, 1).unwrap_err();
        assert!(matches!(e, FrameParseError::OutOfRange { column: 2, .. }));
        assert_eq!(
            Frame::parse_csv("# only\n", 6.0, 1.0, 1),
            Err(FrameParseError::Empty)
        );
    }
}

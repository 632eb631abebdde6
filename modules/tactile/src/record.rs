//! Recorded frame sequences and their two file formats.
//!
//! CSV (text): an optional header `# mca-tactile rows=12 cols=16 pitch_mm=6 max_value=4095`,
//! then per frame a line `t=SECONDS` followed by one line of cells per row. A file without any
//! `t=` line is a single frame at t = 0 (the format of `figure-4-6-tactile-image.csv`).
//!
//! Binary (compact): the magic `MCATACT1`, rows and cols as u32, pitch and max value as f64,
//! then per frame the time as f64 and rows x cols cell values as u16, all little-endian.

use std::path::Path;

use crate::frame::{Frame, FrameParseError, Geometry, parse_row};
use crate::source::SourceError;

const MAGIC: &[u8; 8] = b"MCATACT1";
/// The largest grid side the readers accept (the largest known skins have a few hundred).
pub const MAX_SIDE: usize = 4096;

/// Frames with time stamps (seconds), all of one geometry.
#[derive(Debug, Clone, PartialEq)]
pub struct Recording {
    pub geometry: Geometry,
    pub frames: Vec<(f64, Frame)>,
}

impl Recording {
    pub fn new(geometry: Geometry) -> Recording {
        Recording {
            geometry,
            frames: Vec::new(),
        }
    }

    /// Appends a frame (the recorder side of replay).
    pub fn push(&mut self, t: f64, frame: &Frame) {
        self.frames.push((t, frame.clone()));
    }

    /// Reads a `.bin` file as binary and anything else as CSV.
    pub fn load(path: &Path) -> Result<Recording, SourceError> {
        let bytes = std::fs::read(path).map_err(|source| SourceError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        if bytes.starts_with(MAGIC) {
            return Recording::from_binary(&bytes).map_err(|(at, message)| SourceError::Format {
                path: path.to_path_buf(),
                at,
                message,
            });
        }
        let text = String::from_utf8(bytes).map_err(|e| SourceError::Format {
            path: path.to_path_buf(),
            at: format!("byte {}", e.utf8_error().valid_up_to()),
            message: "not UTF-8 text and not a binary recording".to_string(),
        })?;
        Recording::from_csv(&text).map_err(|(line, message)| SourceError::Format {
            path: path.to_path_buf(),
            at: format!("line {line}"),
            message,
        })
    }

    /// Writes binary when the path ends in `.bin`, CSV otherwise.
    pub fn save(&self, path: &Path) -> Result<(), SourceError> {
        let data = if path.extension().is_some_and(|e| e == "bin") {
            self.to_binary()
        } else {
            self.to_csv().into_bytes()
        };
        std::fs::write(path, data).map_err(|source| SourceError::Io {
            path: path.to_path_buf(),
            source,
        })
    }

    pub fn to_csv(&self) -> String {
        let g = self.geometry;
        let mut s = format!(
            "# mca-tactile rows={} cols={} pitch_mm={} max_value={}\n",
            g.rows, g.cols, g.pitch_mm, g.max_value
        );
        for (t, f) in &self.frames {
            s.push_str(&format!("t={t}\n"));
            s.push_str(&f.to_csv());
        }
        s
    }

    /// Parses the CSV format; errors are (line, message).
    pub fn from_csv(text: &str) -> Result<Recording, (usize, String)> {
        let mut pitch_mm = Geometry::DSAMOD6.pitch_mm;
        let mut max_value = Geometry::DSAMOD6.max_value;
        let mut declared: (Option<usize>, Option<usize>) = (None, None);
        let mut frames: Vec<(f64, usize, Vec<f64>, usize)> = Vec::new(); // t, rows, values, line
        let mut cols: Option<usize> = None;
        for (i, raw) in text.lines().enumerate() {
            let line = i + 1;
            let l = raw.trim();
            if l.is_empty() {
                continue;
            }
            if let Some(h) = l.strip_prefix('#') {
                for kv in h.split_whitespace() {
                    let Some((k, v)) = kv.split_once('=') else {
                        continue;
                    };
                    let bad = || (line, format!("header value '{kv}' is not a number"));
                    match k {
                        "rows" => declared.0 = Some(v.parse().map_err(|_| bad())?),
                        "cols" => declared.1 = Some(v.parse().map_err(|_| bad())?),
                        "pitch_mm" => pitch_mm = v.parse().map_err(|_| bad())?,
                        "max_value" => max_value = v.parse().map_err(|_| bad())?,
                        _ => {}
                    }
                }
                continue;
            }
            if let Some(t) = l.strip_prefix("t=") {
                let t: f64 = t
                    .trim()
                    .parse()
                    .ok()
                    .filter(|t: &f64| t.is_finite())
                    .ok_or_else(|| (line, format!("'{l}' is not a time stamp")))?;
                if frames.last().is_some_and(|f| f.0 > t) {
                    return Err((line, "time stamps must not decrease".to_string()));
                }
                frames.push((t, 0, Vec::new(), line));
                continue;
            }
            if frames.is_empty() {
                frames.push((0.0, 0, Vec::new(), line));
            }
            let Some(frame) = frames.last_mut() else {
                continue;
            };
            let before = frame.2.len();
            parse_row(l, line, max_value, &mut frame.2).map_err(|e| match e {
                FrameParseError::NotANumber { column, text, .. } => {
                    (line, format!("column {column}: '{text}' is not a number"))
                }
                FrameParseError::OutOfRange {
                    column, value, max, ..
                } => (
                    line,
                    format!("column {column}: value {value} outside [0, {max}]"),
                ),
                other => (line, other.to_string()),
            })?;
            let n = frame.2.len() - before;
            match cols {
                None => cols = Some(n),
                Some(c) if c != n => {
                    return Err((line, format!("{n} cells, expected {c} like the first row")));
                }
                _ => {}
            }
            frame.1 += 1;
        }
        let Some(cols) = cols else {
            return Err((text.lines().count().max(1), "no frames found".to_string()));
        };
        let rows = frames.first().map_or(0, |f| f.1);
        if rows > MAX_SIDE || cols > MAX_SIDE {
            return Err((
                1,
                format!("{rows} x {cols} cells, at most {MAX_SIDE} a side"),
            ));
        }
        if let Some((_, r, _, line)) = frames.iter().find(|f| f.1 != rows) {
            return Err((*line, format!("frame has {r} rows, the first one {rows}")));
        }
        if declared.0.is_some_and(|r| r != rows) || declared.1.is_some_and(|c| c != cols) {
            return Err((
                1,
                format!("header geometry differs from the data ({rows} x {cols})"),
            ));
        }
        let geometry = Geometry {
            rows,
            cols,
            pitch_mm,
            max_value,
        };
        Ok(Recording {
            geometry,
            frames: frames
                .into_iter()
                .map(|(t, _, values, _)| (t, Frame { geometry, values }))
                .collect(),
        })
    }

    pub fn to_binary(&self) -> Vec<u8> {
        let g = self.geometry;
        let mut b = Vec::with_capacity(32 + self.frames.len() * (8 + 2 * g.cells()));
        b.extend_from_slice(MAGIC);
        b.extend_from_slice(&(g.rows as u32).to_le_bytes());
        b.extend_from_slice(&(g.cols as u32).to_le_bytes());
        b.extend_from_slice(&g.pitch_mm.to_le_bytes());
        b.extend_from_slice(&g.max_value.to_le_bytes());
        for (t, f) in &self.frames {
            b.extend_from_slice(&t.to_le_bytes());
            for v in &f.values {
                b.extend_from_slice(&(v.round().clamp(0.0, 65535.0) as u16).to_le_bytes());
            }
        }
        b
    }

    /// Parses the binary format; errors are ("byte N", message).
    pub fn from_binary(b: &[u8]) -> Result<Recording, (String, String)> {
        let mut r = Reader { b, pos: 0 };
        if r.take(8)? != MAGIC {
            return Err(("byte 0".to_string(), "missing MCATACT1 magic".to_string()));
        }
        let rows = r.u32()? as usize;
        let cols = r.u32()? as usize;
        let pitch_mm = r.f64()?;
        let max_value = r.f64()?;
        if rows == 0 || cols == 0 || rows > MAX_SIDE || cols > MAX_SIDE {
            return Err((
                "byte 8".to_string(),
                format!("implausible geometry {rows} x {cols}"),
            ));
        }
        let geometry = Geometry {
            rows,
            cols,
            pitch_mm,
            max_value,
        };
        let mut frames = Vec::new();
        while r.pos < b.len() {
            let t = r.f64()?;
            let raw = r.take(2 * rows * cols)?;
            let values = raw
                .chunks_exact(2)
                .map(|c| f64::from(u16::from_le_bytes([c[0], c[1]])))
                .collect();
            frames.push((t, Frame { geometry, values }));
        }
        Ok(Recording { geometry, frames })
    }
}

struct Reader<'a> {
    b: &'a [u8],
    pos: usize,
}

impl<'a> Reader<'a> {
    fn take(&mut self, n: usize) -> Result<&'a [u8], (String, String)> {
        let s = self.b.get(self.pos..self.pos + n).ok_or_else(|| {
            (
                format!("byte {}", self.pos),
                format!(
                    "truncated: {n} more bytes expected, {} left",
                    self.b.len() - self.pos
                ),
            )
        })?;
        self.pos += n;
        Ok(s)
    }
    fn u32(&mut self) -> Result<u32, (String, String)> {
        let s = self.take(4)?;
        Ok(u32::from_le_bytes([s[0], s[1], s[2], s[3]]))
    }
    fn f64(&mut self) -> Result<f64, (String, String)> {
        let s = self.take(8)?;
        let mut a = [0u8; 8];
        a.copy_from_slice(s);
        Ok(f64::from_le_bytes(a))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn sample() -> Recording {
        let g = Geometry {
            rows: 2,
            cols: 3,
            pitch_mm: 6.0,
            max_value: 4095.0,
        };
        let mut r = Recording::new(g);
        r.push(
            0.0,
            &Frame {
                geometry: g,
                values: vec![0.0, 1.0, 2.0, 3.0, 4.0, 4095.0],
            },
        );
        r.push(
            0.02,
            &Frame {
                geometry: g,
                values: vec![5.0; 6],
            },
        );
        r
    }

    #[test]
    fn csv_and_binary_round_trip() {
        let r = sample();
        assert_eq!(Recording::from_csv(&r.to_csv()), Ok(r.clone()));
        assert_eq!(Recording::from_binary(&r.to_binary()), Ok(r));
    }

    #[test]
    fn a_plain_frame_csv_is_one_frame() {
        let r = Recording::from_csv("1,2\n3,4\n").unwrap();
        assert_eq!(r.frames.len(), 1);
        assert_eq!((r.geometry.rows, r.geometry.cols), (2, 2));
    }

    #[test]
    fn errors_point_at_lines_and_bytes() {
        let e = Recording::from_csv("# mca-tactile\nt=0\n1,2\nt=0.1\n1,2\n3,4\n").unwrap_err();
        assert_eq!(e.0, 4);
        let e = Recording::from_csv("t=0\n1,2\nt=x\n").unwrap_err();
        assert_eq!(e, (3, "'t=x' is not a time stamp".to_string()));
        let mut b = sample().to_binary();
        b.truncate(b.len() - 3);
        let e = Recording::from_binary(&b).unwrap_err();
        assert!(e.1.starts_with("truncated"), "{e:?}");
    }

    proptest! {
        #[test]
        fn csv_parser_never_panics(s in "[0-9,t=.#\n -]{0,80}") {
            let _ = Recording::from_csv(&s);
        }

        #[test]
        fn binary_parser_never_panics(b in proptest::collection::vec(any::<u8>(), 0..80)) {
            let mut with_magic = MAGIC.to_vec();
            with_magic.extend_from_slice(&b);
            let _ = Recording::from_binary(&with_magic);
            let _ = Recording::from_binary(&b);
        }
    }
}

//! The gesture-log XML format of the $1 data set, read and written.
//!
//! ```xml
//! <Gesture Name="circle01" Subject="2" Speed="medium">
//!   <Stroke>                      <!-- optional; points outside a Stroke form one stroke -->
//!     <Point X="110" Y="147" T="268257274" Pressure="0.5"/>
//!   </Stroke>
//! </Gesture>
//! ```
//!
//! `T` (ms) and `Pressure` are optional. Files may start with a UTF-8 byte-order mark. The
//! class of a gesture is its `Name` without the trailing number and an optional `~` before
//! the number or at the start (`circle01`, `circle~01` and `~circle01` are all `circle`).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use quick_xml::events::{BytesStart, Event};

use crate::geometry::{Gesture, Point, Stroke};

/// One gesture file.
#[derive(Debug, Clone, PartialEq)]
pub struct GestureLog {
    /// The `Name` attribute as written (`circle01`).
    pub name: String,
    /// The class derived from the name (`circle`).
    pub class: String,
    pub subject: Option<String>,
    pub speed: Option<String>,
    pub gesture: Gesture,
}

/// A gesture file could not be read; `line` is 1-based, 0 when the file could not be opened.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{}:{line}: {message}", path.display())]
pub struct XmlError {
    pub path: PathBuf,
    pub line: usize,
    pub message: String,
}

/// The class of a gesture name: trailing digits and an optional `~` removed.
pub fn class_of(name: &str) -> &str {
    let s = name.trim();
    let s = s.trim_end_matches(|c: char| c.is_ascii_digit());
    let s = s.strip_suffix('~').unwrap_or(s);
    s.strip_prefix('~').unwrap_or(s)
}

/// Reads one gesture file.
pub fn read_file(path: &Path) -> Result<GestureLog, XmlError> {
    let bytes = std::fs::read(path).map_err(|e| XmlError {
        path: path.to_path_buf(),
        line: 0,
        message: e.to_string(),
    })?;
    let text = std::str::from_utf8(&bytes).map_err(|e| XmlError {
        path: path.to_path_buf(),
        line: line_of(&bytes, e.valid_up_to()),
        message: format!("not UTF-8: {e}"),
    })?;
    parse(text).map_err(|(line, message)| XmlError {
        path: path.to_path_buf(),
        line,
        message,
    })
}

fn line_of(bytes: &[u8], pos: usize) -> usize {
    1 + bytes[..pos.min(bytes.len())]
        .iter()
        .filter(|b| **b == b'\n')
        .count()
}

/// Parses gesture XML; the error carries the 1-based line.
pub fn parse(text: &str) -> Result<GestureLog, (usize, String)> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let mut reader = quick_xml::Reader::from_str(text);
    reader.config_mut().trim_text(true);
    let mut st = State::default();
    loop {
        let event = reader.read_event().map_err(|e| {
            let at = reader.error_position() as usize;
            (line_of(text.as_bytes(), at), e.to_string())
        })?;
        // The reader stands just past the tag it returned: its last byte is on the tag's line.
        let line = line_of(
            text.as_bytes(),
            (reader.buffer_position() as usize).saturating_sub(1),
        );
        match event {
            Event::Start(e) => st.start(&e, true).map_err(|m| (line, m))?,
            Event::Empty(e) => st.start(&e, false).map_err(|m| (line, m))?,
            Event::End(e) => match e.name().as_ref() {
                b"Stroke" => st.close_stroke(),
                b"Gesture" => {
                    st.close_stroke();
                    st.in_gesture = false;
                    st.closed = true;
                }
                _ => {}
            },
            Event::Eof => break,
            _ => {}
        }
    }
    let end = line_of(text.as_bytes(), text.len());
    let log = st
        .log
        .ok_or_else(|| (end, "no <Gesture> element".to_string()))?;
    if !st.closed {
        return Err((end, "<Gesture> is not closed".to_string()));
    }
    if log.gesture.iter().all(Vec::is_empty) {
        return Err((end, "gesture has no points".to_string()));
    }
    Ok(log)
}

#[derive(Default)]
struct State {
    log: Option<GestureLog>,
    in_gesture: bool,
    closed: bool,
    stroke: Option<Stroke>,
}

impl State {
    /// A start or empty tag; `open` is false for `<X/>`.
    fn start(&mut self, e: &BytesStart<'_>, open: bool) -> Result<(), String> {
        match e.name().as_ref() {
            b"Gesture" => {
                if self.log.is_some() {
                    return Err("a second <Gesture> element".to_string());
                }
                let name = attr(e, "Name")?.ok_or("<Gesture> without Name")?;
                let class = class_of(&name).to_string();
                if class.is_empty() {
                    return Err(format!("Name '{name}' has no class before its number"));
                }
                self.log = Some(GestureLog {
                    class,
                    name,
                    subject: attr(e, "Subject")?,
                    speed: attr(e, "Speed")?,
                    gesture: Vec::new(),
                });
                self.in_gesture = open;
                self.closed = !open;
            }
            b"Stroke" => {
                if !self.in_gesture {
                    return Err("<Stroke> outside <Gesture>".to_string());
                }
                self.close_stroke();
                if open {
                    self.stroke = Some(Vec::new());
                }
            }
            b"Point" => {
                if !self.in_gesture {
                    return Err("<Point> outside <Gesture>".to_string());
                }
                let p = point(e)?;
                self.stroke.get_or_insert_with(Vec::new).push(p);
            }
            _ => {}
        }
        Ok(())
    }

    fn close_stroke(&mut self) {
        if let (Some(log), Some(s)) = (self.log.as_mut(), self.stroke.take())
            && !s.is_empty()
        {
            log.gesture.push(s);
        }
    }
}

fn attr(e: &BytesStart<'_>, key: &str) -> Result<Option<String>, String> {
    for a in e.attributes() {
        let a = a.map_err(|err| format!("bad attribute: {err}"))?;
        if a.key.as_ref() == key.as_bytes() {
            let v = a
                .unescape_value()
                .map_err(|err| format!("bad value of {key}: {err}"))?;
            return Ok(Some(v.into_owned()));
        }
    }
    Ok(None)
}

fn number(e: &BytesStart<'_>, key: &str) -> Result<Option<f64>, String> {
    match attr(e, key)? {
        None => Ok(None),
        Some(v) => v
            .trim()
            .parse::<f64>()
            .ok()
            .filter(|x| x.is_finite())
            .map(Some)
            .ok_or_else(|| format!("{key}=\"{v}\" is not a finite number")),
    }
}

fn point(e: &BytesStart<'_>) -> Result<Point, String> {
    let x = number(e, "X")?.ok_or("<Point> without X")?;
    let y = number(e, "Y")?.ok_or("<Point> without Y")?;
    Ok(Point {
        x,
        y,
        t_ms: number(e, "T")?.unwrap_or(0.0),
        pressure: number(e, "Pressure")?,
    })
}

/// Writes a gesture in the same format; multi-stroke gestures get `<Stroke>` elements.
pub fn to_xml(name: &str, subject: Option<&str>, speed: Option<&str>, g: &Gesture) -> String {
    use quick_xml::escape::escape;
    let mut s = String::from("<?xml version=\"1.0\" encoding=\"utf-8\" standalone=\"yes\"?>\n");
    let n: usize = g.iter().map(Vec::len).sum();
    let _ = write!(s, "<Gesture Name=\"{}\"", escape(name));
    if let Some(v) = subject {
        let _ = write!(s, " Subject=\"{}\"", escape(v));
    }
    if let Some(v) = speed {
        let _ = write!(s, " Speed=\"{}\"", escape(v));
    }
    let _ = writeln!(s, " NumPts=\"{n}\">");
    let multi = g.len() > 1;
    for stroke in g {
        if multi {
            s.push_str("  <Stroke>\n");
        }
        for p in stroke {
            let indent = if multi { "    " } else { "  " };
            let _ = write!(
                s,
                "{indent}<Point X=\"{}\" Y=\"{}\" T=\"{}\"",
                p.x, p.y, p.t_ms
            );
            if let Some(pr) = p.pressure {
                let _ = write!(s, " Pressure=\"{pr}\"");
            }
            s.push_str(" />\n");
        }
        if multi {
            s.push_str("  </Stroke>\n");
        }
    }
    s.push_str("</Gesture>\n");
    s
}

/// Every `*.xml` below `dir`, sorted, so runs see files in the same order.
pub fn xml_files(dir: &Path) -> std::io::Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for entry in std::fs::read_dir(&d)? {
            let p = entry?.path();
            if p.is_dir() {
                stack.push(p);
            } else if p.extension().is_some_and(|e| e.eq_ignore_ascii_case("xml")) {
                out.push(p);
            }
        }
    }
    out.sort();
    Ok(out)
}

/// The gesture files of a directory tree: those read and those skipped.
#[derive(Debug, Default)]
pub struct DirContents {
    /// (path, gesture) in path order.
    pub gestures: Vec<(PathBuf, GestureLog)>,
    /// One error per file that could not be read.
    pub skipped: Vec<XmlError>,
}

/// Reads every gesture file below `dir`; a bad file is skipped with its error, not fatal.
pub fn read_dir(dir: &Path) -> std::io::Result<DirContents> {
    let mut out = DirContents::default();
    for p in xml_files(dir)? {
        match read_file(&p) {
            Ok(log) => out.gestures.push((p, log)),
            Err(e) => out.skipped.push(e),
        }
    }
    Ok(out)
}

/// A template set from every gesture file below `dir`, with the files that failed to load.
pub fn read_template_set(dir: &Path) -> std::io::Result<(crate::TemplateSet, Vec<XmlError>)> {
    let d = read_dir(dir)?;
    let set = crate::TemplateSet::from_pairs(
        d.gestures
            .into_iter()
            .map(|(_, log)| (log.class, log.gesture)),
    );
    Ok((set, d.skipped))
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn class_names_drop_number_and_tilde() {
        assert_eq!(class_of("circle01"), "circle");
        assert_eq!(class_of("left_sq_bracket10"), "left_sq_bracket");
        assert_eq!(class_of("x~3"), "x");
        assert_eq!(class_of("~star07"), "star");
        assert_eq!(class_of("v"), "v");
    }

    #[test]
    fn reads_bom_and_points() {
        let text = "\u{feff}<?xml version=\"1.0\"?>\r\n<Gesture Name=\"check02\" Subject=\"11\" Speed=\"slow\">\r\n  <Point X=\"95\" Y=\"202\" T=\"268257274\" />\r\n  <Point X=\"98\" Y=\"204\" T=\"268257290\" />\r\n</Gesture>\r\n";
        let log = parse(text).unwrap_or_else(|e| panic!("{e:?}"));
        assert_eq!(log.class, "check");
        assert_eq!(log.subject.as_deref(), Some("11"));
        assert_eq!(log.speed.as_deref(), Some("slow"));
        assert_eq!(log.gesture.len(), 1);
        assert_eq!(
            log.gesture[0][1],
            Point {
                x: 98.0,
                y: 204.0,
                t_ms: 268257290.0,
                pressure: None
            }
        );
    }

    #[test]
    fn reads_strokes_and_pressure() {
        let text = r#"<Gesture Name="x~01"><Stroke><Point X="0" Y="0" T="1" Pressure="0.5"/><Point X="1" Y="1"/></Stroke>
<Stroke><Point X="1" Y="0"/><Point X="0" Y="1"/></Stroke></Gesture>"#;
        let log = parse(text).unwrap_or_else(|e| panic!("{e:?}"));
        assert_eq!(log.class, "x");
        assert_eq!(log.gesture.len(), 2);
        assert_eq!(log.gesture[0][0].pressure, Some(0.5));
    }

    #[test]
    fn errors_name_the_line() {
        let bad_number = "<Gesture Name=\"a1\">\n<Point X=\"1\" Y=\"2\"/>\n<Point X=\"zz\" Y=\"2\"/>\n</Gesture>";
        let (line, msg) = parse(bad_number).err().unwrap_or_default();
        assert_eq!(line, 3, "{msg}");
        assert!(msg.contains("X=\"zz\""), "{msg}");
        let unclosed = "<Gesture Name=\"a1\">\n<Point X=\"1\" Y=\"2\"/>\n";
        assert!(parse(unclosed).is_err());
        let mismatched = "<Gesture Name=\"a1\">\n<Point X=\"1\" Y=\"2\"/>\n</Gestur>";
        let (line, _) = parse(mismatched).err().unwrap_or_default();
        assert_eq!(line, 3);
        assert!(parse("<Gesture Name=\"12\"><Point X=\"1\" Y=\"2\"/></Gesture>").is_err());
        assert!(parse("<Gesture Name=\"a\"></Gesture>").is_err());
        assert!(parse("").is_err());
    }

    proptest! {
        #[test]
        fn written_gestures_read_back(
            strokes in prop::collection::vec(
                prop::collection::vec((-1e4f64..1e4, -1e4f64..1e4, 0f64..1e9, prop::option::of(0f64..1.0)), 1..20),
                1..4),
            name in "[a-z_]{1,10}[0-9]{0,2}",
        ) {
            let g: Gesture = strokes.into_iter().map(|s| s.into_iter()
                .map(|(x, y, t, p)| Point { x, y, t_ms: t, pressure: p }).collect()).collect();
            let text = to_xml(&name, Some("3"), None, &g);
            let log = parse(&text).map_err(|e| TestCaseError::fail(format!("{e:?}")))?;
            prop_assert_eq!(log.gesture, g);
            prop_assert_eq!(log.class, class_of(&name).to_string());
        }

        #[test]
        fn arbitrary_text_never_panics(text in "\\PC{0,200}") {
            let _ = parse(&text);
        }
    }
}

//! Reading config files and their includes, and turning byte spans into lines.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use crate::error::{ConfigError, ConfigErrorKind, Loc};
use crate::raw::RawFile;

/// The text of one config file, kept to map spans to lines.
#[derive(Debug)]
pub struct Source {
    pub path: Arc<PathBuf>,
    line_starts: Vec<usize>,
}

impl Source {
    fn new(path: PathBuf, text: &str) -> Source {
        let mut line_starts = vec![0];
        line_starts.extend(text.match_indices('\n').map(|(i, _)| i + 1));
        Source {
            path: Arc::new(path),
            line_starts,
        }
    }

    /// The location of a byte offset.
    pub fn loc(&self, offset: usize) -> Loc {
        let line = self.line_starts.partition_point(|&s| s <= offset).max(1);
        let start = self.line_starts[line - 1];
        Loc {
            file: self.path.clone(),
            line,
            column: offset - start + 1,
        }
    }
}

/// A parsed file with its source.
pub struct Parsed {
    pub source: Source,
    pub raw: RawFile,
}

/// Where config text comes from: the file system, or text embedded in the binary.
pub trait Loader {
    fn read(&self, path: &Path) -> Result<String, String>;
}

/// Reads files from disk.
pub struct FsLoader;

impl Loader for FsLoader {
    fn read(&self, path: &Path) -> Result<String, String> {
        std::fs::read_to_string(path).map_err(|e| e.to_string())
    }
}

/// Files held in memory (the embedded default system), by path.
pub struct MemLoader(pub Vec<(PathBuf, String)>);

impl Loader for MemLoader {
    fn read(&self, path: &Path) -> Result<String, String> {
        self.0
            .iter()
            .find(|(p, _)| p == path)
            .map(|(_, t)| t.clone())
            .ok_or_else(|| "no such embedded file".to_string())
    }
}

/// Maximum include depth; deeper is almost surely a cycle of includes.
const MAX_DEPTH: usize = 16;

/// Parses `path` and, depth first, every file it includes. A file included twice is read once.
pub fn load_all(loader: &dyn Loader, path: &Path) -> Result<Vec<Parsed>, ConfigError> {
    let mut out = Vec::new();
    let mut seen: Vec<PathBuf> = Vec::new();
    load_rec(loader, path, None, 0, &mut out, &mut seen)?;
    Ok(out)
}

fn load_rec(
    loader: &dyn Loader,
    path: &Path,
    from: Option<Loc>,
    depth: usize,
    out: &mut Vec<Parsed>,
    seen: &mut Vec<PathBuf>,
) -> Result<(), ConfigError> {
    let norm = normalize(path);
    if seen.contains(&norm) {
        return Ok(());
    }
    if depth > MAX_DEPTH {
        return Err(ConfigError {
            loc: from,
            kind: ConfigErrorKind::Invalid(format!(
                "includes nested deeper than {MAX_DEPTH} (a cycle of includes?)"
            )),
        });
    }
    seen.push(norm.clone());
    let text = loader.read(&norm).map_err(|e| ConfigError {
        loc: from.clone(),
        kind: ConfigErrorKind::Io(format!("{}: {e}", norm.display())),
    })?;
    let source = Source::new(norm.clone(), &text);
    let raw: RawFile = toml::from_str(&text).map_err(|e| ConfigError {
        loc: Some(
            e.span()
                .map_or_else(|| source.loc(0), |s| source.loc(s.start)),
        ),
        kind: ConfigErrorKind::Syntax(e.message().trim().to_string()),
    })?;
    let dir = norm.parent().map(Path::to_path_buf).unwrap_or_default();
    let includes: Vec<(PathBuf, Loc)> = raw
        .include
        .iter()
        .map(|inc| (dir.join(inc.get_ref()), source.loc(inc.span().start)))
        .collect();
    out.push(Parsed { source, raw });
    for (p, loc) in includes {
        load_rec(loader, &p, Some(loc), depth + 1, out, seen)?;
    }
    Ok(())
}

/// Removes `.` and resolves `..` lexically so one file is recognised under two spellings.
fn normalize(p: &Path) -> PathBuf {
    let mut out = PathBuf::new();
    for c in p.components() {
        match c {
            std::path::Component::CurDir => {}
            std::path::Component::ParentDir => {
                if !out.pop() {
                    out.push("..");
                }
            }
            other => out.push(other),
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn offsets_map_to_lines_and_columns() {
        let s = Source::new(PathBuf::from("a.toml"), "ab\ncd\n\nef");
        assert_eq!((s.loc(0).line, s.loc(0).column), (1, 1));
        assert_eq!((s.loc(4).line, s.loc(4).column), (2, 2));
        assert_eq!((s.loc(7).line, s.loc(7).column), (4, 1));
    }

    #[test]
    fn include_cycles_are_read_once() {
        let l = MemLoader(vec![
            (PathBuf::from("a.toml"), "include = [\"b.toml\"]".into()),
            (PathBuf::from("b.toml"), "include = [\"a.toml\"]".into()),
        ]);
        let all = load_all(&l, Path::new("a.toml")).unwrap();
        assert_eq!(all.len(), 2);
    }

    #[test]
    fn missing_include_names_the_including_line() {
        let l = MemLoader(vec![(
            PathBuf::from("a.toml"),
            "\n\ninclude = [\"nope.toml\"]".into(),
        )]);
        let e = load_all(&l, Path::new("a.toml")).err().unwrap();
        assert_eq!(e.loc.map(|l| l.line), Some(3));
    }
}

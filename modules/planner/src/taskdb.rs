//! The task information database (thesis 3.4.1, Table 3.1): task name, execution object,
//! 7-bit resource vector, watchdog timeout (-1 = unbounded) and description, read from a CSV
//! file such as `config/tasks.csv`.

use std::fmt;
use std::path::{Path, PathBuf};

use mca_robot::skill::ExecObject;

/// The seven shared resources, in the order of the resource string (SPEC-NOTES: Table 3.1
/// order; Table 3.2's strings lost characters in print).
pub const RESOURCE_NAMES: [&str; 7] = [
    "force-torque",
    "stereo camera",
    "tactile frames",
    "tactile forces",
    "head",
    "hand",
    "arm",
];

/// A resource vector: bit i is character i of the resource string.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct Resources(pub u8);

impl Resources {
    /// Parses exactly seven `0`/`1` characters.
    pub fn parse(s: &str) -> Option<Resources> {
        if s.len() != 7 {
            return None;
        }
        let mut bits = 0u8;
        for (i, c) in s.chars().enumerate() {
            match c {
                '0' => {}
                '1' => bits |= 1 << i,
                _ => return None,
            }
        }
        Some(Resources(bits))
    }

    pub fn shares(self, other: Resources) -> bool {
        self.0 & other.0 != 0
    }

    /// Table 3.2 style: `x` for a used resource, `-` otherwise.
    pub fn marks(self) -> String {
        (0..7)
            .map(|i| if self.0 & (1 << i) != 0 { 'x' } else { '-' })
            .collect()
    }
}

impl fmt::Display for Resources {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for i in 0..7 {
            f.write_str(if self.0 & (1 << i) != 0 { "1" } else { "0" })?;
        }
        Ok(())
    }
}

/// Index of a task in its database; what edges carry (as `id + 1`, 0 = none).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct TaskId(pub u16);

impl TaskId {
    pub fn to_f64(self) -> f64 {
        f64::from(self.0) + 1.0
    }

    /// Decodes an edge value; `None` for 0 or anything not a whole positive number.
    pub fn from_f64(v: f64) -> Option<TaskId> {
        (v.is_finite() && v >= 1.0 && v <= f64::from(u16::MAX) && v.fract() == 0.0)
            .then(|| TaskId(v as u16 - 1))
    }
}

/// One row of the database.
#[derive(Debug, Clone, PartialEq)]
pub struct TaskSpec {
    pub name: String,
    pub exec: ExecObject,
    pub resources: Resources,
    /// Watchdog limit in seconds; `None` for -1 (may run indefinitely).
    pub timeout: Option<f64>,
    pub description: String,
}

/// What is wrong with one line of a task database file.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LineError {
    /// The first non-comment line must name the five columns.
    #[error("expected the header 'name,exec_object,resources,timeout_s,description'")]
    Header,
    /// Fewer than five comma-separated fields.
    #[error("expected 5 fields (name,exec_object,resources,timeout_s,description), found {0}")]
    Fields(usize),
    /// The task name is empty or has characters other than a-z, 0-9 and '_'.
    #[error("bad task name '{0}' (use a-z, 0-9 and '_')")]
    Name(String),
    /// A second row with the same name.
    #[error("task '{0}' is defined twice (first on line {1})")]
    Duplicate(String, usize),
    /// The execution object is not one this system has.
    #[error("unknown execution object '{name}'{}", did_you_mean(.near))]
    ExecObject { name: String, near: Vec<String> },
    /// The resource vector is not seven 0/1 characters.
    #[error(
        "bad resource vector '{0}' (seven characters 0 or 1: force-torque, stereo camera, tactile frames, tactile forces, head, hand, arm)"
    )]
    Resources(String),
    /// The timeout is neither -1 nor a positive number of seconds.
    #[error("bad timeout '{0}' (seconds > 0, or -1 for unbounded)")]
    Timeout(String),
}

fn did_you_mean(names: &[String]) -> String {
    if names.is_empty() {
        String::new()
    } else {
        format!(" (did you mean {}?)", names.join(" or "))
    }
}

/// Loading a task database failed.
#[derive(Debug, thiserror::Error)]
pub enum TaskDbError {
    /// The file could not be read.
    #[error("cannot read task database {path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// A line is malformed.
    #[error("{path}:{line}: {error}")]
    Line {
        path: PathBuf,
        line: usize,
        error: LineError,
    },
    /// The file has a header but no task.
    #[error("{0}: the task database has no tasks")]
    Empty(PathBuf),
}

/// A task name that is not in the database.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown task '{name}'{}", did_you_mean(.near))]
pub struct UnknownTask {
    pub name: String,
    pub near: Vec<String>,
}

/// The task information database.
#[derive(Debug, Clone, PartialEq)]
pub struct TaskDb {
    tasks: Vec<TaskSpec>,
    origin: PathBuf,
}

const HEADER: [&str; 5] = [
    "name",
    "exec_object",
    "resources",
    "timeout_s",
    "description",
];

/// The database shipped in `config/tasks.csv`, compiled in so the tools run from anywhere.
pub const BUILTIN: &str = include_str!("../../../config/tasks.csv");

impl TaskDb {
    /// Reads a database file.
    pub fn load(path: &Path) -> Result<TaskDb, TaskDbError> {
        let text = std::fs::read_to_string(path).map_err(|source| TaskDbError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        TaskDb::parse(&text, path)
    }

    /// The compiled-in `config/tasks.csv`.
    pub fn builtin() -> Result<TaskDb, TaskDbError> {
        TaskDb::parse(BUILTIN, Path::new("config/tasks.csv"))
    }

    /// Parses database text; `origin` names the file in errors. Lines starting with `#` and
    /// blank lines are skipped; the description is everything after the fourth comma.
    pub fn parse(text: &str, origin: &Path) -> Result<TaskDb, TaskDbError> {
        let err = |line: usize, error: LineError| TaskDbError::Line {
            path: origin.to_path_buf(),
            line,
            error,
        };
        let mut tasks: Vec<TaskSpec> = Vec::new();
        let mut lines_of: Vec<usize> = Vec::new();
        let mut header_seen = false;
        for (i, raw) in text.lines().enumerate() {
            let line_no = i + 1;
            let line = raw.trim();
            if line.is_empty() || line.starts_with('#') {
                continue;
            }
            let fields: Vec<&str> = line.splitn(5, ',').map(str::trim).collect();
            if !header_seen {
                if fields != HEADER {
                    return Err(err(line_no, LineError::Header));
                }
                header_seen = true;
                continue;
            }
            let [name, exec, res, timeout, description] = fields[..] else {
                return Err(err(line_no, LineError::Fields(fields.len())));
            };
            let name_ok = !name.is_empty()
                && name
                    .chars()
                    .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_');
            if !name_ok {
                return Err(err(line_no, LineError::Name(name.to_string())));
            }
            if let Some(j) = tasks.iter().position(|t| t.name == name) {
                return Err(err(
                    line_no,
                    LineError::Duplicate(name.to_string(), lines_of[j]),
                ));
            }
            let Some(exec) = ExecObject::parse(exec) else {
                let known = ExecObject::ALL.iter().map(|e| e.name());
                let near = mca_core::near_names(exec, known);
                return Err(err(
                    line_no,
                    LineError::ExecObject {
                        name: exec.to_string(),
                        near,
                    },
                ));
            };
            let Some(resources) = Resources::parse(res) else {
                return Err(err(line_no, LineError::Resources(res.to_string())));
            };
            let timeout = match timeout.parse::<f64>() {
                Ok(-1.0) => None,
                Ok(t) if t.is_finite() && t > 0.0 => Some(t),
                _ => return Err(err(line_no, LineError::Timeout(timeout.to_string()))),
            };
            tasks.push(TaskSpec {
                name: name.to_string(),
                exec,
                resources,
                timeout,
                description: description.to_string(),
            });
            lines_of.push(line_no);
        }
        if !header_seen {
            return Err(err(text.lines().count().max(1), LineError::Header));
        }
        if tasks.is_empty() {
            return Err(TaskDbError::Empty(origin.to_path_buf()));
        }
        Ok(TaskDb {
            tasks,
            origin: origin.to_path_buf(),
        })
    }

    /// The file this database came from.
    pub fn origin(&self) -> &Path {
        &self.origin
    }

    pub fn get(&self, id: TaskId) -> Option<&TaskSpec> {
        self.tasks.get(usize::from(id.0))
    }

    /// Looks a task up by name.
    pub fn find(&self, name: &str) -> Result<TaskId, UnknownTask> {
        self.tasks
            .iter()
            .position(|t| t.name == name)
            .map(|i| TaskId(i as u16))
            .ok_or_else(|| UnknownTask {
                name: name.to_string(),
                near: mca_core::near_names(name, self.tasks.iter().map(|t| t.name.as_str())),
            })
    }

    /// Name of a task, `?` for an id past the table.
    pub fn name(&self, id: TaskId) -> &str {
        self.get(id).map_or("?", |t| t.name.as_str())
    }

    pub fn iter(&self) -> impl Iterator<Item = (TaskId, &TaskSpec)> {
        self.tasks
            .iter()
            .enumerate()
            .map(|(i, t)| (TaskId(i as u16), t))
    }

    pub fn len(&self) -> usize {
        self.tasks.len()
    }

    pub fn is_empty(&self) -> bool {
        self.tasks.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn parse(text: &str) -> Result<TaskDb, TaskDbError> {
        TaskDb::parse(text, Path::new("t.csv"))
    }

    const HEAD: &str = "name,exec_object,resources,timeout_s,description\n";

    #[test]
    fn the_builtin_database_loads_and_covers_every_execution_object() {
        let db = TaskDb::builtin().expect("config/tasks.csv parses");
        for e in ExecObject::ALL {
            assert!(
                db.iter().any(|(_, t)| t.exec == *e),
                "{} has no task",
                e.name()
            );
        }
        let start = db.find("startrarm").expect("startrarm");
        let t = db.get(start).expect("row");
        assert_eq!(t.timeout, Some(30.0));
        assert_eq!(t.resources.marks(), "------x");
    }

    #[test]
    fn errors_name_the_file_and_line() {
        let e = parse(&format!(
            "# c\n{HEAD}a,IdleExecObject,0100100,-1,x\nb,NoSuch,0000001,5,y\n"
        ))
        .expect_err("refused");
        assert_eq!(e.to_string(), "t.csv:4: unknown execution object 'NoSuch'");
        let e = parse(&format!("{HEAD}a,IdleExecObject,01001,-1,x\n")).expect_err("refused");
        assert!(
            e.to_string()
                .starts_with("t.csv:2: bad resource vector '01001'")
        );
        let e = parse(&format!("{HEAD}a,IdleExecObject,0100100,0,x\n")).expect_err("refused");
        assert_eq!(
            e.to_string(),
            "t.csv:2: bad timeout '0' (seconds > 0, or -1 for unbounded)"
        );
        let e = parse(&format!("{HEAD}a,IdleExecObject,0100100,-2,x\n")).expect_err("refused");
        assert!(matches!(
            e,
            TaskDbError::Line {
                line: 2,
                error: LineError::Timeout(_),
                ..
            }
        ));
        let e = parse(&format!(
            "{HEAD}a,IdleExecObject,0100100,-1,x\na,IdleExecObject,0100100,-1,x\n"
        ))
        .expect_err("refused");
        assert!(e.to_string().contains("defined twice (first on line 2)"));
        let e = parse("name,exec\n").expect_err("refused");
        assert!(matches!(
            e,
            TaskDbError::Line {
                line: 1,
                error: LineError::Header,
                ..
            }
        ));
        let e = parse(&format!("{HEAD}a,IdleExecObject,0100100\n")).expect_err("refused");
        assert!(matches!(
            e,
            TaskDbError::Line {
                error: LineError::Fields(3),
                ..
            }
        ));
    }

    #[test]
    fn unknown_task_names_are_refused_with_suggestions() {
        let db = TaskDb::builtin().expect("builtin");
        let e = db.find("startarm").expect_err("refused");
        assert!(
            e.to_string()
                .starts_with("unknown task 'startarm' (did you mean startrarm")
        );
    }

    #[test]
    fn descriptions_keep_their_commas() {
        let db = parse(&format!(
            "{HEAD}a,IdleExecObject,0100100,-1,look, then wait\n"
        ))
        .expect("parses");
        assert_eq!(
            db.get(TaskId(0)).map(|t| t.description.as_str()),
            Some("look, then wait")
        );
    }

    proptest! {
        #[test]
        fn resource_strings_round_trip(bits in 0u8..128) {
            let r = Resources(bits);
            prop_assert_eq!(Resources::parse(&r.to_string()), Some(r));
        }

        #[test]
        fn arbitrary_lines_never_panic(line in "\\PC{0,60}") {
            let _ = parse(&format!("{HEAD}{line}\n"));
        }

        #[test]
        fn task_ids_round_trip(i in 0u16..1000) {
            prop_assert_eq!(TaskId::from_f64(TaskId(i).to_f64()), Some(TaskId(i)));
        }
    }
}

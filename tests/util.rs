//! Helpers shared by the system tests.

#![allow(dead_code)]

use std::io::{BufRead, BufReader};
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// The `mca` binary built for these tests.
pub fn mca() -> Command {
    Command::new(env!("CARGO_BIN_EXE_mca"))
}

/// The repository root.
pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// `../shared/data/...` beside the repository, when present.
pub fn shared_data(rel: &str) -> Option<PathBuf> {
    let p = root().join("..").join("shared").join("data").join(rel);
    p.exists().then_some(p)
}

/// A launcher run whose output lines are collected while it runs.
pub struct Launch {
    pub child: Child,
    lines: Arc<Mutex<Vec<String>>>,
}

impl Launch {
    pub fn start(config: &str, prefix: &str, extra: &[&str]) -> Launch {
        let mut child = mca()
            .arg("launch")
            .arg(config)
            .args(["--prefix", prefix])
            .args(extra)
            .env("MCA_LOG", "info")
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("mca launch starts");
        let lines = Arc::new(Mutex::new(Vec::new()));
        for stream in [
            child
                .stdout
                .take()
                .map(|s| Box::new(s) as Box<dyn std::io::Read + Send>),
            child.stderr.take().map(|s| Box::new(s) as _),
        ]
        .into_iter()
        .flatten()
        {
            let lines = lines.clone();
            std::thread::spawn(move || {
                for l in BufReader::new(stream).lines().map_while(Result::ok) {
                    lines.lock().unwrap().push(l);
                }
            });
        }
        Launch { child, lines }
    }

    pub fn text(&self) -> String {
        self.lines.lock().unwrap().join("\n")
    }

    /// Waits (bounded) until a line containing `needle` appeared.
    pub fn wait_for(&self, needle: &str, timeout: Duration) -> Option<String> {
        let until = Instant::now() + timeout;
        while Instant::now() < until {
            if let Some(l) = self
                .lines
                .lock()
                .unwrap()
                .iter()
                .find(|l| l.contains(needle))
            {
                return Some(l.clone());
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        None
    }

    pub fn pid_of(&self, part: &str) -> i32 {
        let line = self
            .wait_for(
                &format!("started part {part} (pid "),
                Duration::from_secs(30),
            )
            .expect("part started");
        line.rsplit("(pid ")
            .next()
            .and_then(|s| s.trim_end_matches(')').parse().ok())
            .expect("pid in line")
    }

    /// Waits for the launcher to exit (bounded), returning its exit code and full output.
    pub fn finish(mut self, timeout: Duration) -> (Option<i32>, String) {
        let until = Instant::now() + timeout;
        loop {
            if let Ok(Some(status)) = self.child.try_wait() {
                std::thread::sleep(Duration::from_millis(100));
                return (status.code(), self.text());
            }
            if Instant::now() > until {
                let _ = self.child.kill();
                let _ = self.child.wait();
                panic!("launcher did not finish in time:\n{}", self.text());
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }
}

pub fn kill(pid: i32, sig: i32) {
    // SAFETY: kill(2) on a pid the test started (through the launcher).
    unsafe {
        libc::kill(pid, sig);
    }
}

/// Shared-memory files of a prefix (iceoryx2 names them after our file prefix).
pub fn shm_files(prefix: &str) -> Vec<String> {
    let want = format!(
        "mca_{}_",
        prefix.replace(|c: char| !c.is_ascii_alphanumeric() && c != '-', "_")
    );
    std::fs::read_dir("/dev/shm")
        .map(|d| {
            d.flatten()
                .map(|e| e.file_name().to_string_lossy().to_string())
                .filter(|n| n.starts_with(&want))
                .collect()
        })
        .unwrap_or_default()
}

/// Tests that start the whole robot system and judge its motion run alone among those that
/// start it. Each such system has two 1 kHz SCHED_FIFO threads (tactile, robot); two at once on
/// a 2-vCPU machine starve their normal-priority parts. In one CI run beside a fault test the
/// robot part overran 23 % of its cycles, the language part ran at 89 Hz with stalls of 500 ms,
/// and the demonstration's direct-mode strokes no longer moved the hand. Hold the guard for the
/// whole test.
pub fn robot_system_alone() -> std::sync::RwLockWriteGuard<'static, ()> {
    ROBOT_SYSTEMS.write().unwrap_or_else(|e| e.into_inner())
}

/// For tests that start the whole robot system but check only what survives load (faults,
/// stale flags, refusals): they may share the machine with each other, not with a
/// [`robot_system_alone`] test.
pub fn robot_system_shared() -> std::sync::RwLockReadGuard<'static, ()> {
    ROBOT_SYSTEMS.read().unwrap_or_else(|e| e.into_inner())
}

// A test that failed while holding it poisons it; the next one may still run.
static ROBOT_SYSTEMS: std::sync::RwLock<()> = std::sync::RwLock::new(());

pub fn prefix(name: &str) -> String {
    format!("t-{name}-{}", std::process::id())
}

pub fn tempdir(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("mca-test-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&d).expect("temp dir");
    d
}

impl Drop for Launch {
    /// A test that ends early (or fails) stops its system in order instead of leaving it running.
    fn drop(&mut self) {
        if let Ok(None) = self.child.try_wait() {
            kill(self.child.id() as i32, libc::SIGTERM);
            let until = Instant::now() + Duration::from_secs(10);
            while Instant::now() < until {
                if let Ok(Some(_)) = self.child.try_wait() {
                    return;
                }
                std::thread::sleep(Duration::from_millis(20));
            }
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}

/// Runs `mca bench ARGS` and returns its pid and its JSON lines. Exit status 2 means "ran,
/// targets not met": timings are the benchmark's business, not a test's (a debug build on a
/// loaded machine may miss them).
pub fn bench_json(args: &[&str]) -> (u32, Vec<serde_json::Value>) {
    let child = mca()
        .arg("bench")
        .args(args)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("starting mca");
    let pid = child.id();
    let out = child.wait_with_output().expect("mca bench");
    assert!(
        matches!(out.status.code(), Some(0 | 2)),
        "stderr: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let lines = String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).expect("a JSON line"))
        .collect();
    (pid, lines)
}

//! Edges between parts that go zero-copy (read in the received sample, written in a loaned one)
//! keep the runtime's semantics: values persist until overwritten, sequence and stamp arrive,
//! inputs go stale when the producing part stops, and the admin snapshot shows the values.
//! Two parts run in this process through [`run_part`], over iceoryx2 as between processes.

mod common;

use std::sync::atomic::AtomicBool;
use std::sync::{Arc, Mutex};
use std::time::Duration;

use common::ById;
use mca_core::*;
use mca_runtime::{RunOptions, ThreadShared, run_part};

/// What a sink saw, by its `id` parameter (tests run in parallel).
#[derive(Debug, Default, Clone)]
struct Seen {
    fresh: u64,
    /// Fresh samples whose element 1 was not the value written once at the start.
    lost_once_written: u64,
    last_count: f64,
    stale_after_fresh: bool,
    /// The producer's view of the sink's answer (element 1 written once by the sink).
    answers: u64,
    lost_answer: u64,
}

static SEEN: ById<Seen> = ById::new();

/// Writes its cycle count to element 0 every cycle and 42 to element 1 only in its first cycle:
/// element 1 must survive every later send. Reads the sink's answer on its control input.
struct Source {
    id: i64,
}

impl Module for Source {
    fn interface(&self) -> Interface {
        Interface::new()
            .sensor_out(EdgeSpec::indexed("v", 3))
            .control_in(EdgeSpec::indexed("a", 2))
    }
    fn sense(&mut self, cycle: &Cycle, io: &mut SenseIo<'_>) -> Result<(), ModuleError> {
        io.sensor_out.set(0, cycle.count as f64 + 1.0);
        if cycle.count == 0 {
            io.sensor_out.set(1, 42.0);
        }
        // Before the sink's first write its output is all zeros (sent as a heartbeat): only
        // answers carrying a count must carry element 1 too.
        if !io.control_in.is_stale(0) && io.control_in.get(0) > 0.0 {
            let ok = io.control_in.get(1) == 7.0;
            SEEN.with(self.id, |s| {
                s.answers += 1;
                s.lost_answer += u64::from(!ok);
            });
        }
        Ok(())
    }
}

/// Reacts to the source's samples; answers with the count it saw (element 0) and 7 in element
/// 1, written in its first cycle only.
struct Sink {
    id: i64,
    first: bool,
}

impl Module for Sink {
    fn interface(&self) -> Interface {
        Interface::new()
            .sensor_in(EdgeSpec::indexed("v", 3))
            .control_out(EdgeSpec::indexed("a", 2))
    }
    fn control(&mut self, _c: &Cycle, io: &mut ControlIo<'_>) -> Result<(), ModuleError> {
        let fresh = !io.sensor_in.is_stale(0);
        let (count, one) = (io.sensor_in.get(0), io.sensor_in.get(1));
        SEEN.with(self.id, |s| {
            if fresh {
                s.fresh += 1;
                s.lost_once_written += u64::from(one != 42.0);
                s.last_count = count;
            } else if s.fresh > 0 {
                s.stale_after_fresh = true;
                // Stale values keep the last ones.
                s.lost_once_written += u64::from(one != 42.0 || count != s.last_count);
            }
        });
        if fresh {
            io.control_out.set(0, count);
            if self.first {
                self.first = false;
                io.control_out.set(1, 7.0);
            }
        }
        Ok(())
    }
}

fn registry() -> Registry {
    let mut r = Registry::new();
    r.register(ModuleDescriptor {
        type_name: "zc.source",
        doc: "writes element 1 once",
        params: vec![ParamSpec::i64("id", 0, "key of what was seen")],
        build: |p| Ok(Box::new(Source { id: p.i64("id")? })),
    })
    .expect("register");
    r.register(ModuleDescriptor {
        type_name: "zc.sink",
        doc: "checks what arrives",
        params: vec![ParamSpec::i64("id", 0, "key of what was seen")],
        build: |p| {
            Ok(Box::new(Sink {
                id: p.i64("id")?,
                first: true,
            }))
        },
    })
    .expect("register");
    r
}

fn system(id: i64, sink_cycle: &str) -> mca_config::System {
    let text = format!(
        r#"
[system]
name = "zc{id}"
[parts.a.threads.main]
cycle = "2ms"
[parts.b.threads.main]
cycle = "{sink_cycle}"
[modules.source]
type = "zc.source"
part = "a"
params = {{ id = {id} }}
[modules.sink]
type = "zc.sink"
part = "b"
params = {{ id = {id} }}
[[edges]]
from = "source.sensor_out"
to = "sink.sensor_in"
stale_after = "30ms"
[[edges]]
from = "sink.control_out"
to = "source.control_in"
"#
    );
    mca_config::load_str("zc.toml", &text, &registry()).expect("config")
}

/// Runs part `a` for `a_ms` and part `b` for `b_ms`, both started together; returns the
/// snapshot of part b's thread after it stopped.
fn run(
    id: i64,
    sink_cycle: &str,
    a_ms: u64,
    b_ms: u64,
) -> Vec<mca_runtime::thread::ModuleSnapshot> {
    let sys = Arc::new(system(id, sink_cycle));
    let prefix = format!("t-zc-{id}-{}", std::process::id());
    let part = |name: &'static str, ms: u64| {
        let (sys, prefix) = (sys.clone(), prefix.clone());
        let shared: Arc<Mutex<Vec<Arc<ThreadShared>>>> = Arc::default();
        let out = shared.clone();
        let h = std::thread::spawn(move || {
            let opts = RunOptions {
                prefix,
                stop: Arc::new(AtomicBool::new(false)),
                duration: Some(Duration::from_millis(ms)),
            };
            run_part(&sys, name, &registry(), &opts, |h| {
                if let Ok(mut s) = out.lock() {
                    s.clone_from(&h.threads);
                }
            })
            .expect("part runs")
        });
        (h, shared)
    };
    let (ha, _) = part("a", a_ms);
    let (hb, shared_b) = part("b", b_ms);
    let ra = ha.join().expect("part a");
    let rb = hb.join().expect("part b");
    if let Ok(t) = mca_runtime::Transport::new(&prefix) {
        t.remove_idle_leftovers();
    }
    assert!(!ra.failed && !rb.failed);
    let threads = shared_b.lock().expect("handle").clone();
    threads[0].snapshot.lock().expect("snapshot").clone()
}

fn check(id: i64, sink_cycle: &str) {
    let snap = run(id, sink_cycle, 300, 900);
    let s = SEEN.get(id);
    assert!(s.fresh > 20, "the sink saw the source: {s:?}");
    assert_eq!(
        s.lost_once_written, 0,
        "element 1 survived every send: {s:?}"
    );
    assert!(s.answers > 10, "the source saw the sink's answers: {s:?}");
    assert_eq!(s.lost_answer, 0, "the answer's element 1 survived: {s:?}");
    assert!(
        s.stale_after_fresh,
        "the input went stale after part a stopped: {s:?}"
    );
    let sink = snap
        .iter()
        .find(|m| m.name == "sink")
        .expect("sink snapshot");
    let si = EdgeKind::SensorIn.index();
    assert_eq!(
        sink.values[si][1], 42.0,
        "the snapshot shows the sample's values"
    );
    assert_eq!(sink.values[si][0], s.last_count);
    assert!(sink.stale[si].iter().all(|x| *x), "and that they are stale");
    let co = EdgeKind::ControlOut.index();
    assert_eq!(
        sink.values[co][1], 7.0,
        "the snapshot shows the loaned output"
    );
}

#[test]
fn zero_copy_edges_keep_values_and_go_stale_with_an_input_triggered_sink() {
    check(300, "input");
}

#[test]
fn zero_copy_edges_keep_values_and_go_stale_with_a_periodic_sink() {
    check(400, "5ms");
}

//! Behaviour of writers and readers across threads and processes.

use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

use iceoryx2::prelude::*;
use mca_core::{BlackboardAccess, BlackboardReader, BlackboardWriter};

use crate::header::{BoardHeader, MAGIC, monotonic_ns};
use crate::set::Svc;
use crate::{Bindings, BlackboardError, BlackboardSet, pattern};

type TestResult = Result<(), Box<dyn std::error::Error>>;

static UNIQUE: AtomicU64 = AtomicU64::new(0);

/// A prefix no other test (or concurrent test run) uses; its leftovers go when it drops.
struct Prefix(String);

impl std::ops::Deref for Prefix {
    type Target = str;
    fn deref(&self) -> &str {
        &self.0
    }
}

impl Drop for Prefix {
    fn drop(&mut self) {
        BlackboardSet::remove_idle_leftovers(&self.0);
    }
}

fn prefix(what: &str) -> Prefix {
    Prefix(format!(
        "bbtest-{what}-{}-{}",
        std::process::id(),
        UNIQUE.fetch_add(1, Ordering::Relaxed)
    ))
}

/// Polls until `f` gives a value; None after a watchdog timeout (a hang, not a timing check).
fn eventually<T>(mut f: impl FnMut() -> Option<T>) -> Option<T> {
    let started = Instant::now();
    while started.elapsed() < Duration::from_secs(20) {
        if let Some(v) = f() {
            return Some(v);
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    None
}

#[test]
fn versions_count_from_one_and_carry_the_content() -> TestResult {
    let p = prefix("count");
    let set = BlackboardSet::new(&p)?;
    let mut w = set.writer("b", 256)?;
    let mut r = set.reader("b")?;
    assert!(r.latest().is_none(), "nothing published yet");
    for expected in 1..=3u64 {
        let v = w.write(&mut |a| pattern::fill(a, expected))?;
        assert_eq!(v, expected);
    }
    let view = r.latest().expect("version 3 after three writes");
    assert_eq!(view.version, 3);
    assert_eq!(view.bytes.len(), 256);
    assert_eq!(pattern::check(view.bytes), Some(3));
    Ok(())
}

#[test]
fn publish_as_keeps_another_writers_numbers_and_stamp() -> TestResult {
    let p = prefix("as");
    let set = BlackboardSet::new(&p)?;
    let mut w = set.writer("b", 64)?;
    let mut r = set.reader("b")?;
    // A bridge republishing versions 7 and 12 of a remote writer (8-11 dropped by the link).
    let stamp = crate::header::monotonic_ns().saturating_sub(2_000_000_000);
    w.publish_as(7, stamp, &mut |a| pattern::fill(a, 7))?;
    w.publish_as(12, stamp, &mut |a| pattern::fill(a, 12))?;
    let view = r.latest().expect("version 12");
    assert_eq!(view.version, 12);
    assert_eq!(
        pattern::check(view.bytes),
        Some(12),
        "content matches its number"
    );
    assert!(view.age >= Duration::from_secs(2), "age {:?}", view.age);
    assert_eq!(w.version(), 12);
    assert_eq!(w.write(&mut |a| pattern::fill(a, 13))?, 13, "counts on");
    assert!(w.publish_as(0, stamp, &mut |_| {}).is_err(), "0 means none");
    assert_eq!(r.latest().map(|v| v.version), Some(13));
    Ok(())
}

#[test]
fn age_measures_time_since_publication() -> TestResult {
    let p = prefix("age");
    let set = BlackboardSet::new(&p)?;
    let mut w = set.writer("b", 8)?;
    let mut r = set.reader("b")?;
    w.publish(&mut |a| a.fill(1))?;
    let first = r.latest().map(|v| v.age).expect("a version");
    std::thread::sleep(Duration::from_millis(30));
    let later = r
        .latest()
        .map(|v| (v.version, v.age))
        .expect("still the version");
    assert_eq!(later.0, 1, "no new version was written");
    assert!(
        later.1 >= Duration::from_millis(30),
        "age {:?} after sleeping 30 ms",
        later.1
    );
    assert!(later.1 > first);
    Ok(())
}

#[test]
fn late_reader_gets_the_current_version_of_a_quiet_writer() -> TestResult {
    let p = prefix("late");
    let set = BlackboardSet::new(&p)?;
    let mut w = set.writer("b", 64)?;
    for v in 1..=5 {
        w.publish(&mut |a| pattern::fill(a, v))?;
    }
    let other = BlackboardSet::new(set.prefix())?;
    let mut r = other.reader("b")?;
    // The writer publishes nothing more; its housekeeping refresh delivers the history.
    let got = eventually(|| {
        set.refresh();
        r.latest().map(|v| (v.version, pattern::check(v.bytes)))
    });
    assert_eq!(got, Some((5, Some(5))));
    Ok(())
}

#[test]
fn sizes_from_bytes_to_megabytes() -> TestResult {
    let p = prefix("sizes");
    let set = BlackboardSet::new(&p)?;
    for size in [8usize, 64 << 10, 4 << 20, 16 << 20] {
        let name = format!("b{size}");
        let mut w = set.writer(&name, size)?;
        let mut r = set.reader(&name)?;
        for v in 1..=3 {
            w.publish(&mut |a| pattern::fill(a, v))?;
        }
        let view = r.latest().expect("a version");
        assert_eq!((view.version, view.bytes.len()), (3, size));
        assert_eq!(pattern::check(view.bytes), Some(3), "size {size}");
    }
    Ok(())
}

#[test]
fn zero_size_is_refused() -> TestResult {
    let p = prefix("zero");
    let set = BlackboardSet::new(&p)?;
    assert!(matches!(
        set.writer("b", 0),
        Err(BlackboardError::ZeroSize { .. })
    ));
    Ok(())
}

#[test]
fn writer_goes_on_while_readers_hold_or_ignore_versions() -> TestResult {
    let p = prefix("slow");
    let set = BlackboardSet::new(&p)?;
    let mut w = set.writer("b", 4096)?;
    let mut holder = set.reader("b")?;
    let _ignorer = set.reader("b")?;
    w.publish(&mut |a| pattern::fill(a, 1))?;
    // `holder` keeps version 1 borrowed for the whole test, `_ignorer` never reads.
    let held = holder.latest().map(|v| v.version);
    assert_eq!(held, Some(1));
    for v in 2..=10_000 {
        w.publish(&mut |a| pattern::fill(a, v))?;
    }
    let held = holder.view().expect("still held");
    assert_eq!(
        (held.version, pattern::check(held.bytes)),
        (1, Some(1)),
        "a held version is never overwritten"
    );
    let mut fresh = set.reader("b")?;
    let got = eventually(|| {
        set.refresh();
        fresh.latest().map(|v| v.version)
    });
    assert_eq!(got, Some(10_000));
    Ok(())
}

#[test]
fn update_starts_from_the_latest_version() -> TestResult {
    let p = prefix("update");
    let set = BlackboardSet::new(&p)?;
    let mut w = set.writer("b", 16)?;
    let mut r = set.reader("b")?;
    w.update(&mut |a| a[0] = 1)?;
    assert_eq!(
        r.latest().map(|v| v.bytes.to_vec()),
        Some([&[1u8][..], &[0; 15]].concat()),
        "zeros before the first"
    );
    w.publish(&mut |a| a.fill(9))?;
    w.publish_update(&mut |a| a[15] = 2)?;
    let mut expected = vec![9u8; 16];
    expected[15] = 2;
    assert_eq!(r.latest().map(|v| v.bytes.to_vec()), Some(expected));
    Ok(())
}

#[test]
fn a_second_writer_is_refused() -> TestResult {
    let p = prefix("two");
    let set = BlackboardSet::new(&p)?;
    let _w = set.writer("b", 16)?;
    let err = set.writer("b", 16).err().map(|e| e.to_string());
    assert!(
        err.as_deref().is_some_and(|e| e.contains("publisher")),
        "{err:?}"
    );
    Ok(())
}

type RawPort = (
    Node<Svc>,
    iceoryx2::port::publisher::Publisher<Svc, [u8], BoardHeader>,
);

/// Publishes a raw sample with a hand-made header, as another build of the framework might.
/// Returns the port, which must stay alive until the sample was received.
fn send_raw(
    set: &BlackboardSet,
    name: &str,
    len: usize,
    header: BoardHeader,
) -> Result<RawPort, Box<dyn std::error::Error>> {
    let node = NodeBuilder::new()
        .config(&set_config(set))
        .create::<Svc>()
        .map_err(|e| crate::error::setup("node", name, e))?;
    let sn = ServiceName::new(&set.service_name(name))
        .map_err(|e| crate::error::setup("name", name, e))?;
    let service = node
        .service_builder(&sn)
        .publish_subscribe::<[u8]>()
        .user_header::<BoardHeader>()
        .enable_safe_overflow(true)
        .subscriber_max_buffer_size(1)
        .history_size(1)
        .subscriber_max_borrowed_samples(1)
        .max_publishers(1)
        .max_subscribers(9)
        .open_or_create()
        .map_err(|e| crate::error::setup("service", name, e))?;
    let publisher = service
        .publisher_builder()
        .initial_max_slice_len(len)
        .create()
        .map_err(|e| crate::error::setup("publisher", name, e))?;
    let mut s = publisher
        .loan_slice(len)
        .map_err(|e| crate::error::setup("loan", name, e))?;
    *s.user_header_mut() = header;
    s.send().map_err(|e| crate::error::setup("send", name, e))?;
    Ok((node, publisher))
}

fn set_config(set: &BlackboardSet) -> Config {
    let mut c = Config::default();
    if let Ok(p) = FileName::new(crate::file_prefix(set.prefix()).as_bytes()) {
        c.global.prefix = p;
    }
    c
}

#[test]
fn malformed_versions_are_refused_not_trusted() -> TestResult {
    let p = prefix("bad");
    let set = BlackboardSet::new(&p)?;
    let mut wrong_size = set.reader("size")?;
    let _port = send_raw(
        &set,
        "size",
        100,
        BoardHeader {
            magic: MAGIC,
            version: 1,
            stamp_ns: monotonic_ns(),
            size: 4096,
        },
    )?;
    assert!(wrong_size.latest().is_none());
    assert_eq!(wrong_size.refused(), 1);
    assert!(
        wrong_size
            .last_problem()
            .is_some_and(|p| p.contains("100 bytes")),
        "{:?}",
        wrong_size.last_problem()
    );

    let mut foreign = set.reader("magic")?;
    let _port2 = send_raw(
        &set,
        "magic",
        64,
        BoardHeader {
            magic: 7,
            version: 1,
            stamp_ns: 0,
            size: 64,
        },
    )?;
    assert!(foreign.latest().is_none());
    assert_eq!(foreign.refused(), 1);

    let mut typed = set.reader("typed")?.expect_size(32);
    let _port3 = send_raw(
        &set,
        "typed",
        64,
        BoardHeader {
            magic: MAGIC,
            version: 1,
            stamp_ns: 0,
            size: 64,
        },
    )?;
    assert!(typed.latest().is_none());
    assert!(
        typed
            .last_problem()
            .is_some_and(|p| p.contains("expected 32"))
    );
    Ok(())
}

#[test]
fn list_and_peek_report_what_exists() -> TestResult {
    let p = prefix("peek");
    let set = BlackboardSet::new(&p)?;
    let mut w = set.writer("frames", 1000)?;
    let _quiet = set.writer("skills", 10)?;
    w.publish(&mut |a| pattern::fill(a, 1))?;
    w.publish(&mut |a| pattern::fill(a, 2))?;
    assert_eq!(
        set.list()?,
        vec!["frames".to_string(), "skills".to_string()]
    );

    // Another process would peek while the writer's part refreshes in its housekeeping.
    let stop = AtomicBool::new(false);
    let info = std::thread::scope(|s| {
        s.spawn(|| {
            while !stop.load(Ordering::Relaxed) {
                set.refresh();
                std::thread::sleep(Duration::from_millis(5));
            }
        });
        let admin = BlackboardSet::new(set.prefix());
        let info = admin.and_then(|a| {
            Ok((
                a.peek("frames", Duration::from_secs(10))?,
                a.peek("skills", Duration::from_millis(50))?,
                a.peek("frame", Duration::ZERO).err(),
            ))
        });
        stop.store(true, Ordering::Relaxed);
        info
    })?;
    let (frames, skills, unknown) = info;
    assert_eq!(
        (frames.size, frames.version, frames.writers),
        (Some(1000), Some(2), 1)
    );
    assert!(frames.age.is_some());
    assert_eq!(
        (skills.size, skills.version),
        (Some(10), None),
        "a writer that never wrote"
    );
    let unknown = unknown.map(|e| e.to_string()).unwrap_or_default();
    assert!(unknown.contains("did you mean frames"), "{unknown}");
    Ok(())
}

#[test]
fn bindings_resolve_ports_and_name_unbound_ones() -> TestResult {
    let p = prefix("bind");
    let set = BlackboardSet::new(&p)?;
    let mut b = Bindings::new(&set, "tactile")
        .write("frame", "tactile_frame", 128)
        .read("skill", "skills");
    let mut w = b.writer("frame")?;
    assert_eq!(w.size(), 128);
    let mut r = b.reader("skill")?;
    assert!(r.latest().is_none());
    w.write(&mut |a| a.fill(3))?;
    let e = b
        .writer("fram")
        .err()
        .map(|e| e.to_string())
        .unwrap_or_default();
    assert!(
        e.contains("module 'tactile'") && e.contains("did you mean frame"),
        "{e}"
    );
    Ok(())
}

#[test]
fn no_torn_reads_between_threads() -> TestResult {
    let p = prefix("torn-threads");
    let done = AtomicBool::new(false);
    let (seen, last) = std::thread::scope(|s| -> Result<(u64, u64), BlackboardError> {
        let writer = s.spawn(|| -> Result<u64, BlackboardError> {
            let set = BlackboardSet::new(&p)?;
            let mut w = set.writer("b", 64 << 10)?;
            // Start when the reader is there, so it reads while versions are being written.
            let _ = eventually(|| (set.peek("b", Duration::ZERO).ok()?.readers > 0).then_some(()));
            for v in 1..=3000 {
                w.publish(&mut |a| pattern::fill(a, v))?;
            }
            // Keep the writer alive until the reader saw the last version.
            while !done.load(Ordering::Relaxed) {
                set.refresh();
                std::thread::sleep(Duration::from_millis(1));
            }
            Ok(w.version())
        });
        let set = BlackboardSet::new(&p)?;
        let mut r = set.reader("b")?;
        let mut seen = 0u64;
        let mut last = 0u64;
        let started = Instant::now();
        while last < 3000 && started.elapsed() < Duration::from_secs(30) {
            if let Some(v) = r.latest()
                && v.version != last
            {
                assert_eq!(
                    pattern::check(v.bytes),
                    Some(v.version),
                    "torn or mislabelled version {}",
                    v.version
                );
                assert!(v.version > last, "versions go forward");
                last = v.version;
                seen += 1;
            }
        }
        done.store(true, Ordering::Relaxed);
        let wrote = writer.join().map_err(|_| BlackboardError::List {
            prefix: p.to_string(),
            detail: "writer thread panicked".into(),
        })??;
        assert_eq!(wrote, 3000);
        Ok((seen, last))
    })?;
    assert_eq!(last, 3000);
    assert!(seen >= 1);
    Ok(())
}

const CHILD_ENV: &str = "MCA_BLACKBOARD_TEST_CHILD";

/// The writer process of `no_torn_reads_between_processes` (does nothing when run directly).
#[test]
#[ignore = "started by no_torn_reads_between_processes"]
fn child_writer() -> TestResult {
    let Ok(spec) = std::env::var(CHILD_ENV) else {
        return Ok(());
    };
    let mut it = spec.split(',');
    let (Some(p), Some(size), Some(n)) = (it.next(), it.next(), it.next()) else {
        return Ok(());
    };
    let (size, n): (usize, u64) = (size.parse().unwrap_or(64), n.parse().unwrap_or(1));
    let set = BlackboardSet::new(p)?;
    let mut w = set.writer("b", size)?;
    // Wait for the parent's reader so it sees the versions as they come.
    let _ = eventually(|| {
        let r = set.peek("b", Duration::ZERO).ok()?;
        (r.readers > 0).then_some(())
    });
    for v in 1..=n {
        w.publish(&mut |a| pattern::fill(a, v))?;
    }
    // Stay until the parent stops us, refreshing for the late reader case.
    let started = Instant::now();
    while started.elapsed() < Duration::from_secs(30) {
        set.refresh();
        std::thread::sleep(Duration::from_millis(2));
    }
    Ok(())
}

#[test]
fn no_torn_reads_between_processes() -> TestResult {
    let p = prefix("torn-procs");
    let set = BlackboardSet::new(&p)?;
    let mut r = set.reader("b")?;
    let n = 2000u64;
    let exe = std::env::current_exe().map_err(|e| crate::error::setup("test binary", "b", e))?;
    let mut child = Command::new(exe)
        .args(["--ignored", "--exact", "tests::child_writer", "--quiet"])
        .env(CHILD_ENV, format!("{},{},{n}", &*p, 256 << 10))
        .stdout(Stdio::null())
        .spawn()
        .map_err(|e| crate::error::setup("child process", "b", e))?;
    let mut seen = 0u64;
    let mut last = 0u64;
    let mut age_ok = true;
    let started = Instant::now();
    while last < n && started.elapsed() < Duration::from_secs(60) {
        if let Some(v) = r.latest()
            && v.version != last
        {
            assert_eq!(
                pattern::check(v.bytes),
                Some(v.version),
                "torn or mislabelled version {}",
                v.version
            );
            assert!(v.version > last);
            // The stamp comes from the other process: a clock mismatch would show as years.
            age_ok &= v.age < Duration::from_secs(60);
            last = v.version;
            seen += 1;
        }
    }
    let _ = child.kill();
    let _ = child.wait();
    assert_eq!(last, n, "the reader saw the writer's last version");
    assert!(seen >= 1 && age_ok);
    Ok(())
}

#[test]
fn pattern_modules_run_through_bindings() -> TestResult {
    let p = prefix("modules");
    let mut registry = mca_core::Registry::new();
    crate::register(&mut registry)?;
    let build = |t: &str, params: &[(&str, mca_core::ParamValue)]| {
        let d = registry.get(t)?;
        let mut ps = mca_core::ParamSet::defaults(&d.params);
        for (k, v) in params {
            ps.set(k, v.clone())?;
        }
        Ok::<_, Box<dyn std::error::Error>>(registry.build(t, &ps)?)
    };
    let mut writer = build(
        "blackboard.pattern_writer",
        &[("size", mca_core::ParamValue::I64(1000))],
    )?;
    let mut reader = build("blackboard.pattern_reader", &[])?;
    let wi = writer.interface();
    assert_eq!(wi.writes.first().map(|p| p.size), Some(1000));
    let ri = reader.interface();
    assert_eq!(
        ri.sensor_out.names().collect::<Vec<_>>(),
        ["version", "age", "size", "torn"],
        "each element once"
    );
    let set = BlackboardSet::new(&p)?;
    writer.attach(&mut Bindings::new(&set, "w").write("area", "board", 1000))?;
    reader.attach(&mut Bindings::new(&set, "r").read("area", "board"))?;
    let (mut wout, mut rout) = (vec![0.0; 1], vec![0.0; 4]);
    for count in 0..5 {
        let cycle = mca_core::Cycle {
            count,
            now: Duration::ZERO,
            period: Duration::from_millis(1),
        };
        let empty: [f64; 0] = [];
        let mut io = mca_core::ControlIo {
            control_in: mca_core::EdgeIn::new(&empty, &[]),
            sensor_in: mca_core::EdgeIn::new(&empty, &[]),
            sensor_out: &wout,
            control_out: mca_core::EdgeOut::new(&mut []),
        };
        writer.control(&cycle, &mut io)?;
        let mut sio = mca_core::SenseIo {
            sensor_in: mca_core::EdgeIn::new(&empty, &[]),
            control_in: mca_core::EdgeIn::new(&empty, &[]),
            sensor_out: mca_core::EdgeOut::new(&mut wout),
        };
        writer.sense(&cycle, &mut sio)?;
        let mut sio = mca_core::SenseIo {
            sensor_in: mca_core::EdgeIn::new(&empty, &[]),
            control_in: mca_core::EdgeIn::new(&empty, &[]),
            sensor_out: mca_core::EdgeOut::new(&mut rout),
        };
        reader.sense(&cycle, &mut sio)?;
    }
    assert_eq!(wout[0], 5.0);
    assert_eq!(
        (rout[0], rout[2], rout[3]),
        (5.0, 1000.0, 0.0),
        "version, size, torn"
    );
    Ok(())
}

#[test]
fn bench_loops_measure_both_sides() -> TestResult {
    let p = prefix("bench");
    let ready = AtomicBool::new(false);
    let (w, r) = std::thread::scope(|s| {
        let reader = s.spawn(|| {
            crate::bench::reader(&p, 4096, 200, Duration::from_secs(30), || {
                ready.store(true, Ordering::SeqCst)
            })
        });
        let w = crate::bench::writer(&p, 4096, 200, Duration::ZERO, || {
            ready.load(Ordering::SeqCst)
        });
        (w, reader.join())
    });
    let (w, r) = (w?, r.map_err(|_| "reader thread panicked")??);
    assert_eq!(
        (w.raw.len(), w.ours.len()),
        (200, 200),
        "one latency per write"
    );
    // In lockstep the reader takes every version of both sides.
    assert_eq!((r.raw.len(), r.ours.len()), (200, 200));
    Ok(())
}

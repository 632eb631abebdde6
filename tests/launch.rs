//! The framework core as a user sees it: `mca launch` of a three-part system, rates, values
//! crossing parts, stale inputs when a part dies, restarts, ordered stop and clean shared memory.

use std::time::{Duration, Instant};

use crate::util::{Launch, bench_json, kill, mca, prefix, root, shm_files, tempdir};

/// The cycles a part's thread reported at its end: "thread main: N cycles at R Hz".
fn cycles_of(out: &str, part: &str) -> u64 {
    out.lines()
        .filter(|l| l.starts_with(&format!("[{part}]")) && l.contains("thread main:"))
        .filter_map(|l| {
            l.split("thread main: ")
                .nth(1)?
                .split(' ')
                .next()?
                .parse()
                .ok()
        })
        .next_back()
        .unwrap_or(0)
}

fn demo_with(tmp: &std::path::Path, edit: impl Fn(String) -> String) -> String {
    let text = std::fs::read_to_string(root().join("config/demo.toml")).expect("demo config");
    let p = tmp.join("demo.toml");
    std::fs::write(&p, edit(text)).expect("write config");
    p.display().to_string()
}

#[test]
fn three_parts_run_at_their_own_rates_and_exchange_values() {
    let p = prefix("rates");
    let run = Launch::start(
        &root().join("config/demo.toml").display().to_string(),
        &p,
        &["--duration", "4"],
    );
    let (code, out) = run.finish(Duration::from_secs(60));
    assert_eq!(code, Some(0), "{out}");
    // 4 s at 1 kHz, 100 Hz and 10 Hz; generous bounds for a loaded 2-core machine (parts stop
    // one after the other, upper first, so the plant runs a little longer than 4 s).
    let (plant, ctrl, sup) = (
        cycles_of(&out, "plant"),
        cycles_of(&out, "controller"),
        cycles_of(&out, "supervisor"),
    );
    assert!(
        (2000..=5000).contains(&plant),
        "plant ran {plant} cycles\n{out}"
    );
    assert!(
        (200..=500).contains(&ctrl),
        "controller ran {ctrl} cycles\n{out}"
    );
    assert!(
        (20..=50).contains(&sup),
        "supervisor ran {sup} cycles\n{out}"
    );
    // The supervisor saw the plant's position (crossing two part boundaries) and it followed.
    let reports: Vec<&str> = out
        .lines()
        .filter(|l| l.starts_with("[supervisor]") && l.contains("position="))
        .collect();
    assert!(reports.len() >= 2, "{out}");
    assert!(
        !out.contains("stale"),
        "no input should be stale in a healthy run:\n{out}"
    );
    let last_error: f64 = reports
        .iter()
        .filter_map(|l| {
            l.split("error=")
                .nth(1)?
                .split_whitespace()
                .next()?
                .parse()
                .ok()
        })
        .map(f64::abs)
        .fold(f64::INFINITY, f64::min);
    assert!(
        last_error < 0.1,
        "the plant never got near its setpoint:\n{out}"
    );
    assert!(shm_files(&p).is_empty(), "left behind: {:?}", shm_files(&p));
}

#[test]
fn killed_part_makes_consumer_inputs_stale_while_others_run() {
    let p = prefix("stale");
    let tmp = tempdir("stale");
    let cfg = demo_with(&tmp, |t| {
        t.replace("restart = \"on-failure\"", "restart = \"never\"")
    });
    let run = Launch::start(&cfg, &p, &["--duration", "5"]);
    let plant = run.pid_of("plant");
    assert!(
        run.wait_for("t=  1s setpoint", Duration::from_secs(30))
            .is_some(),
        "{}",
        run.text()
    );
    kill(plant, libc::SIGKILL);
    let stale = run.wait_for("position input is stale", Duration::from_secs(10));
    assert!(
        stale.is_some(),
        "supervisor did not report stale input:\n{}",
        run.text()
    );
    let (code, out) = run.finish(Duration::from_secs(60));
    // A part failed: the launcher says so in its exit status.
    assert_eq!(code, Some(1), "{out}");
    assert!(out.contains("part plant ended (signal 9)"), "{out}");
    // The others kept cycling to the end.
    assert!(cycles_of(&out, "controller") >= 250, "{out}");
    assert!(cycles_of(&out, "supervisor") >= 25, "{out}");
    assert!(shm_files(&p).is_empty(), "left behind: {:?}", shm_files(&p));
    let _ = std::fs::remove_dir_all(tmp);
}

/// A launcher killed outright (SIGKILL: no chance to stop anything) still takes its parts
/// down: the kernel sends each SIGTERM, and they stop as on Ctrl-C, leaving no shared memory.
/// Before, they ran on unsupervised, and a second launch met them on the same prefix.
#[test]
fn parts_stop_when_their_launcher_is_killed() {
    let p = prefix("orphan");
    let run = Launch::start(
        &root().join("config/demo.toml").display().to_string(),
        &p,
        &["--duration", "120"],
    );
    let pids: Vec<i32> = ["plant", "controller", "supervisor"]
        .iter()
        .map(|part| run.pid_of(part))
        .collect();
    assert!(
        run.wait_for("t=  1s setpoint", Duration::from_secs(30))
            .is_some(),
        "{}",
        run.text()
    );
    assert!(pids.iter().all(|&pid| alive(pid)), "{}", run.text());
    kill(run.child.id() as i32, libc::SIGKILL);
    let until = Instant::now() + Duration::from_secs(20);
    while pids.iter().any(|&pid| alive(pid)) && Instant::now() < until {
        std::thread::sleep(Duration::from_millis(50));
    }
    let left: Vec<i32> = pids.iter().copied().filter(|&pid| alive(pid)).collect();
    for &pid in &left {
        kill(pid, libc::SIGKILL);
    }
    assert!(
        left.is_empty(),
        "parts still running after their launcher died: {left:?}"
    );
    // The last part to leave removes the prefix's files; it may still be at it.
    let until = Instant::now() + Duration::from_secs(10);
    while !shm_files(&p).is_empty() && Instant::now() < until {
        std::thread::sleep(Duration::from_millis(50));
    }
    assert!(shm_files(&p).is_empty(), "left behind: {:?}", shm_files(&p));
}

/// A process that exists and has not ended (a zombie, not yet reaped by whoever adopted it,
/// has ended).
fn alive(pid: i32) -> bool {
    std::fs::read_to_string(format!("/proc/{pid}/stat")).is_ok_and(|s| {
        // The state follows the command name in parentheses, which may itself hold spaces.
        s.rsplit_once(')')
            .and_then(|(_, rest)| rest.split_whitespace().next())
            .is_some_and(|state| state != "Z" && state != "X")
    })
}

#[test]
fn on_failure_restarts_a_killed_part_and_values_resume() {
    let p = prefix("restart");
    let run = Launch::start(
        &root().join("config/demo.toml").display().to_string(),
        &p,
        &["--duration", "6"],
    );
    let plant = run.pid_of("plant");
    assert!(
        run.wait_for("t=  1s setpoint", Duration::from_secs(30))
            .is_some(),
        "{}",
        run.text()
    );
    kill(plant, libc::SIGKILL);
    assert!(
        run.wait_for("restarting plant", Duration::from_secs(10))
            .is_some(),
        "{}",
        run.text()
    );
    let (code, out) = run.finish(Duration::from_secs(60));
    assert_eq!(
        code,
        Some(1),
        "a part failed, so the run reports failure:\n{out}"
    );
    let starts = out
        .lines()
        .filter(|l| l.contains("started part plant"))
        .count();
    assert_eq!(starts, 2, "{out}");
    // After the restart the supervisor sees fresh positions again.
    let restart_at = out.find("restarting plant").unwrap_or(0);
    assert!(
        out[restart_at..]
            .lines()
            .any(|l| l.starts_with("[supervisor]") && l.contains("position=")),
        "{out}"
    );
    assert!(shm_files(&p).is_empty(), "left behind: {:?}", shm_files(&p));
}

#[test]
fn sigterm_stops_parts_in_order() {
    let p = prefix("sigterm");
    let run = Launch::start(
        &root().join("config/demo.toml").display().to_string(),
        &p,
        &[],
    );
    assert!(
        run.wait_for("started part supervisor", Duration::from_secs(30))
            .is_some(),
        "{}",
        run.text()
    );
    assert!(
        run.wait_for("t=  1s setpoint", Duration::from_secs(30))
            .is_some(),
        "{}",
        run.text()
    );
    kill(run.child.id() as i32, libc::SIGTERM);
    let (code, out) = run.finish(Duration::from_secs(30));
    assert_eq!(code, Some(0), "{out}");
    let pos = |s: &str| {
        out.find(s)
            .unwrap_or_else(|| panic!("missing '{s}' in\n{out}"))
    };
    assert!(pos("part supervisor stopped") < pos("part controller stopped"));
    assert!(pos("part controller stopped") < pos("part plant stopped"));
    assert!(shm_files(&p).is_empty(), "left behind: {:?}", shm_files(&p));
}

#[test]
fn launch_without_config_runs_the_embedded_default_from_any_directory() {
    let _turn = crate::util::robot_system_shared();
    let p = prefix("embedded");
    let out = mca()
        .args(["launch", "--no-script", "--duration", "4", "--prefix", &p])
        .current_dir(std::env::temp_dir())
        .output()
        .expect("runs");
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{text}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(text.contains("system 'robot-system'"), "{text}");
    for part in ["tactile", "language", "robot", "planning", "dialog"] {
        assert!(
            text.contains(&format!("started part {part}")),
            "{part}: {text}"
        );
    }
    // The framework's own example stays embedded too.
    let out = mca()
        .args([
            "launch",
            "embedded:demo.toml",
            "--duration",
            "2",
            "--prefix",
            &p,
        ])
        .current_dir(std::env::temp_dir())
        .output()
        .expect("runs");
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{text}");
    assert!(text.contains("system 'demo'"), "{text}");
    assert!(text.contains("started part plant"), "{text}");
}

#[test]
fn bad_configs_name_file_and_line() {
    let tmp = tempdir("bad");
    let cases = [
        (
            "unknown-type.toml",
            "[system]\nname = \"x\"\n[parts.a.threads.t]\ncycle = \"1ms\"\n[modules.m]\ntype = \"demo.plnt\"\npart = \"a\"\n",
            ":6:",
            "unknown module type 'demo.plnt' (did you mean demo.plant?)",
        ),
        (
            "no-cycle.toml",
            "[system]\nname = \"x\"\n[parts.a.threads.t]\npriority = 3\n",
            ":3:",
            "has no cycle time",
        ),
        (
            "unknown-field.toml",
            "[system]\nname = \"x\"\ncolour = 1\n",
            ":3:",
            "unknown field `colour`",
        ),
        (
            "missing-include.toml",
            "include = [\"nope.toml\"]\n",
            ":1:",
            "cannot read file",
        ),
    ];
    for (file, text, line, msg) in cases {
        let path = tmp.join(file);
        std::fs::write(&path, text).expect("write");
        let out = mca().arg("check").arg(&path).output().expect("runs");
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{file}: {err}");
        assert!(err.contains(&format!("{file}{line}")), "{file}: {err}");
        assert!(err.contains(msg), "{file}: {err}");
    }
    let _ = std::fs::remove_dir_all(tmp);
}

#[test]
fn graph_formats_show_every_module_and_edge() {
    let cfg = root().join("config/demo.toml");
    for format in ["text", "dot", "json", "mermaid"] {
        let out = mca()
            .arg("graph")
            .arg(&cfg)
            .args(["--format", format])
            .output()
            .expect("runs");
        assert!(out.status.success());
        let s = String::from_utf8_lossy(&out.stdout);
        for m in ["slide", "pid", "setpoints"] {
            assert!(s.contains(m), "{format} lacks {m}:\n{s}");
        }
        match format {
            "dot" => {
                assert!(
                    s.contains("subgraph cluster_part_plant")
                        && s.contains("cluster_group_controller_axis"),
                    "{s}"
                );
                // Four data edges, and the trace blackboard with its writer and reader.
                assert_eq!(s.matches(", color=").count(), 4, "{s}");
                assert!(
                    s.contains("bb_trace [shape=cylinder")
                        && s.contains("slide -> bb_trace")
                        && s.contains("bb_trace -> setpoints"),
                    "{s}"
                );
            }
            "mermaid" => assert!(
                s.contains("subgraph part_plant")
                    && s.matches("==>").count() == 4
                    && s.contains("bb_trace"),
                "{s}"
            ),
            "json" => {
                let v: serde_json::Value = serde_json::from_str(&s).expect("json");
                assert_eq!(v["edges"].as_array().map(Vec::len), Some(4));
                assert_eq!(v["modules"][1]["path"], "axis/pid");
            }
            _ => assert!(
                s.contains(
                    "slide.sensor_out -> pid.sensor_in [position, velocity] (between parts)"
                ),
                "{s}"
            ),
        }
    }
}

/// `mca bench cycle` in short blocks: the bare loop and the framework thread take turns, every
/// block's samples are pooled, the rates and ratios come from them, and nothing is left in
/// /dev/shm. Normal scheduling, so the test runs unprivileged; the lateness itself is the
/// benchmark's business.
#[test]
fn bench_cycle_takes_turns_in_blocks_and_pools_them() {
    let (pid, lines) = bench_json(&[
        "cycle",
        "--json",
        "--seconds",
        "0.6",
        "--blocks",
        "3",
        "--priority",
        "0",
        "--phase",
        "250us",
    ]);
    assert_eq!(lines.len(), 1, "{lines:?}");
    let l = &lines[0];
    assert_eq!(l["case"].as_str(), Some("1kHz"), "{l}");
    assert_eq!(l["blocks"].as_u64(), Some(3), "{l}");
    assert_eq!(l["phase_us"].as_f64(), Some(250.0), "{l}");
    // 200 deadlines per bare block; the framework thread runs for the same 0.2 s per block, and
    // on a loaded machine may skip deadlines after a stall: more than two blocks' worth means
    // all three were pooled.
    assert_eq!(l["baseline_samples"].as_u64(), Some(600), "{l}");
    let samples = l["samples"].as_u64().unwrap_or(0);
    assert!((401..=660).contains(&samples), "{l}");
    for k in ["block_p50_us", "baseline_block_p50_us"] {
        let blocks = l[k].as_array().map(Vec::as_slice).unwrap_or_default();
        assert_eq!(blocks.len(), 3, "{k} in {l}");
        assert!(
            blocks.iter().all(|b| b.as_f64().is_some_and(|v| v >= 0.0)),
            "{k} in {l}"
        );
    }
    let f = |k: &str| l[k].as_f64().unwrap_or(f64::NAN);
    assert!(
        (f("ratio_p50") - f("p50_us") / f("baseline_p50_us").max(1e-3)).abs() < 1e-9,
        "ratio_p50 is ours / baseline: {l}"
    );
    // Generous: the blocks are short and the test shares the machine.
    for k in ["rate_hz", "baseline_rate_hz"] {
        assert!((500.0..1500.0).contains(&f(k)), "{k} in {l}");
    }
    assert!(shm_files(&format!("bench-cycle-{pid}")).is_empty());
}

/// `mca bench edge` with small counts: both cases, both sides measured in their windows, every
/// figure from those windows, and nothing left in /dev/shm. Its timings are the benchmark's
/// business, not this test's.
#[test]
fn bench_edge_measures_both_sides_in_their_windows_and_cleans_up() {
    let (pid, lines) = bench_json(&[
        "edge",
        "--json",
        "--windows",
        "4",
        "--window-ms",
        "20",
        "--guard-us",
        "2000",
        "--settle-ms",
        "50",
    ]);
    let cases: Vec<&str> = lines.iter().filter_map(|l| l["case"].as_str()).collect();
    assert_eq!(cases, ["8B", "4KiB"]);
    let cpus = std::thread::available_parallelism().map_or(1, usize::from);
    for l in &lines {
        assert_eq!(l["settle_ms"].as_u64(), Some(50), "{l}");
        assert_eq!(l["window_ms"].as_u64(), Some(20), "{l}");
        assert_eq!(l["guard_us"].as_u64(), Some(2000), "{l}");
        assert_eq!(l["windows"].as_u64(), Some(4), "{l}");
        // By default ping and echo run on two CPUs of their own (both sides alike) where there
        // are two.
        let pin: Vec<u64> = l["pin"]
            .as_array()
            .map(|a| a.iter().filter_map(|v| v.as_u64()).collect())
            .unwrap_or_default();
        if cpus >= 2 {
            assert!(pin.len() == 2 && pin[0] != pin[1], "pin in {l}");
        } else {
            assert!(l["pin"].is_null(), "pin in {l}");
        }
        let nums = |k: &str| -> Vec<f64> {
            l[k].as_array()
                .map(|a| a.iter().filter_map(|v| v.as_f64()).collect())
                .unwrap_or_default()
        };
        // Every round trip counted belongs to one of the side's four windows.
        for (total, per) in [
            ("samples", "window_samples"),
            ("baseline_samples", "baseline_window_samples"),
        ] {
            let per = nums(per);
            assert_eq!(per.len(), 4, "{l}");
            let n = l[total].as_f64().unwrap_or(0.0);
            assert!(n > 0.0 && per.iter().sum::<f64>() == n, "{total} in {l}");
        }
        for k in [
            "window_p50_ns",
            "baseline_window_p50_ns",
            "window_p99_ns",
            "baseline_window_p99_ns",
        ] {
            assert_eq!(nums(k).len(), 4, "{k} in {l}");
        }
        let (p50, b50, r50) = (
            l["p50_ns"].as_f64().unwrap_or(0.0),
            l["baseline_p50_ns"].as_f64().unwrap_or(0.0),
            l["ratio_p50"].as_f64().unwrap_or(0.0),
        );
        assert!(p50 > 0.0 && b50 > 0.0, "{l}");
        assert!(
            (r50 - p50 / b50).abs() < 1e-9,
            "ratio_p50 is ours / baseline: {l}"
        );
        // The paired ratio is the median of the ratios of the window pairs in which both
        // sides made round trips, recomputed here.
        let (ours_n, raw_n) = (nums("window_samples"), nums("baseline_window_samples"));
        for q in ["p50", "p99"] {
            let mut pairs: Vec<f64> = nums(&format!("window_{q}_ns"))
                .iter()
                .zip(nums(&format!("baseline_window_{q}_ns")))
                .zip(ours_n.iter().zip(&raw_n))
                .filter(|(_, (o, r))| **o > 0.0 && **r > 0.0)
                .map(|((o, r), _)| o / r)
                .collect();
            pairs.sort_by(f64::total_cmp);
            let key = format!("paired_ratio_{q}");
            // Within a few ulps: serde_json's default float parser may miss the last digit.
            let (got, want) = (l[&key].as_f64(), pairs.get(pairs.len() / 2).copied());
            assert!(
                got.zip(want)
                    .is_some_and(|(g, w)| (g - w).abs() <= 1e-12 * w.abs()),
                "{key} {got:?}, recomputed {want:?}, in {l}"
            );
        }
        // A window's p99 is never below its median.
        for (m, t) in nums("window_p50_ns").iter().zip(nums("window_p99_ns")) {
            assert!(t >= *m, "{l}");
        }
    }
    // The pings' round trips went through files of a folder of its own, removed at the end.
    let dir = std::env::temp_dir().join(format!("mca-bench-{pid}"));
    assert!(!dir.exists(), "{} left behind", dir.display());
    for width in [1, 512] {
        let prefix = format!("bench-edge{width}-{pid}");
        assert!(shm_files(&prefix).is_empty(), "{:?}", shm_files(&prefix));
    }
}

/// A `--pin` that is neither two CPU numbers nor a keyword is refused before anything starts.
#[test]
fn bench_edge_refuses_a_pin_that_is_not_two_cpus() {
    for bad in ["3", "0,x", "auto,1"] {
        assert_bench_refuses(&["edge", "--pin", bad], "--pin");
    }
}

/// `mca bench ARGS` exits with clap's usage error (2), names `flag` in its message and measures
/// nothing.
fn assert_bench_refuses(args: &[&str], flag: &str) {
    let out = mca().arg("bench").args(args).output().expect("mca bench");
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
    assert!(err.contains(flag), "{args:?}: {err}");
    assert!(out.stdout.is_empty(), "{args:?}: nothing measured");
}

/// A `--bytes` size of `bench edge` or `bench bridge` that is not whole f64 elements, or beyond
/// what the bench modules take, is refused before anything starts.
#[test]
fn benches_refuse_a_payload_size_that_is_not_whole_elements() {
    for bench in ["edge", "bridge"] {
        for bad in ["12", "0", "4096,9", "16777216"] {
            assert_bench_refuses(&[bench, "--bytes", bad], "--bytes");
        }
    }
}

/// A part run by hand as the only one of its prefix, and an admin tool still watching when the
/// launcher has stopped every part: whoever leaves last removes the prefix's iceoryx2 files.
#[test]
fn the_last_process_of_a_prefix_leaves_no_shared_memory() {
    let config = root().join("config/demo.toml").display().to_string();
    let p = prefix("bylast");
    let out = mca()
        .args(["part", &config, "plant", "--prefix", &p, "--duration", "1"])
        .output()
        .expect("mca part");
    assert!(out.status.success(), "{out:?}");
    assert!(
        shm_files(&p).is_empty(),
        "after mca part: {:?}",
        shm_files(&p)
    );

    let p = prefix("watchlast");
    let run = Launch::start(&config, &p, &["--duration", "4"]);
    assert!(
        run.wait_for("t=  1s setpoint", Duration::from_secs(30))
            .is_some(),
        "{}",
        run.text()
    );
    // Watches 10 s at 5 Hz: longer than the system runs.
    let watch = mca()
        .args([
            "admin", "watch", "slide", "--hz", "5", "--count", "50", "--prefix", &p,
        ])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("mca admin watch");
    let (code, out) = run.finish(Duration::from_secs(60));
    assert_eq!(code, Some(0), "{out}");
    let watched = watch.wait_with_output().expect("watch output");
    let seen = String::from_utf8_lossy(&watched.stdout).to_string();
    assert!(
        seen.contains("position"),
        "the watch saw nothing: {watched:?}"
    );
    assert!(
        shm_files(&p).is_empty(),
        "after the watch: {:?}",
        shm_files(&p)
    );
}

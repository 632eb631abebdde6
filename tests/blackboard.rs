//! `mca bench blackboard` end to end: two processes, both sides measured, nothing left behind.
//! Checks the report's shape and counts, never its timings (those are the benchmark's job).

use std::process::Stdio;

use crate::util::{mca, shm_files};

#[test]
fn bench_blackboard_reports_every_case_for_both_sides() {
    let child = mca()
        .args([
            "bench",
            "blackboard",
            "--json",
            "--writes",
            "200",
            "--runs",
            "1",
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("starting mca");
    let pid = child.id();
    let out = child.wait_with_output().expect("mca bench blackboard");
    // 2 means "ran, targets not met": a debug build on a loaded machine may miss them.
    assert!(
        matches!(out.status.code(), Some(0 | 2)),
        "stderr: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let lines: Vec<serde_json::Value> = String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).expect("a JSON line"))
        .collect();
    let cases: Vec<&str> = lines.iter().filter_map(|l| l["case"].as_str()).collect();
    assert_eq!(
        cases,
        [
            "write-64B",
            "read-64B",
            "write-64KiB",
            "read-64KiB",
            "write-4MiB",
            "read-4MiB"
        ]
    );
    for l in &lines {
        // 200 versions per side, the first 5 % dropped as warm-up; lockstep reads see them all.
        assert_eq!(
            (l["samples"].as_u64(), l["baseline_samples"].as_u64()),
            (Some(190), Some(190)),
            "{l}"
        );
        for k in [
            "p50_ns",
            "baseline_p50_ns",
            "p99_ns",
            "baseline_p99_ns",
            "ratio_p50",
            "ratio_p99",
        ] {
            assert!(l[k].as_f64().is_some_and(|v| v > 0.0), "{k} in {l}");
        }
        let is_read = l["case"].as_str().is_some_and(|c| c.starts_with("read"));
        assert_eq!(l["size_ratio"].is_f64(), is_read, "{l}");
    }
    assert_eq!(
        lines[1]["size_ratio"].as_f64(),
        Some(1.0),
        "64 B read against itself"
    );
    assert!(lines[5]["target_size_ratio"].is_f64());
    assert!(
        shm_files(&format!("bench-bb-{pid}")).is_empty(),
        "{:?}",
        shm_files(&format!("bench-bb-{pid}"))
    );
}

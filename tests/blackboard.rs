//! `mca bench blackboard` end to end: two processes, both sides measured, nothing left behind.
//! Checks the report's shape and counts, never its timings (those are the benchmark's job).

use crate::util::{bench_json, shm_files};

#[test]
fn bench_blackboard_reports_every_case_for_both_sides() {
    let (pid, lines) = bench_json(&["blackboard", "--json", "--writes", "200", "--runs", "1"]);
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

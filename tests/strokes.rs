//! `mca strokes`: evaluation on the $1 logs, classification, recording and bad files.

use std::path::PathBuf;

use crate::util::{mca, shared_data};

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("mca-strokes-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap_or_else(|e| panic!("{}: {e}", d.display()));
    d
}

fn json_of(out: &std::process::Output) -> serde_json::Value {
    assert!(
        out.status.success(),
        "stderr: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout)
        .unwrap_or_else(|e| panic!("{e}: {}", String::from_utf8_lossy(&out.stdout)))
}

/// Two subjects copied from the data set plus one broken file: the eval reports the broken file
/// by name, skips it, and still meets the accuracy of the full run.
#[test]
fn eval_on_two_subjects_skips_bad_files() {
    let Some(data) = shared_data("dollar1") else {
        println!("skipped: ../shared/data/dollar1 is absent");
        return;
    };
    let dir = scratch("eval");
    for s in ["s02", "s03"] {
        for speed in ["medium"] {
            let from = data.join(s).join(speed);
            let to = dir.join(s).join(speed);
            std::fs::create_dir_all(&to).unwrap_or_else(|e| panic!("{e}"));
            for e in std::fs::read_dir(&from).unwrap_or_else(|e| panic!("{}: {e}", from.display()))
            {
                let p = e.unwrap_or_else(|e| panic!("{e}")).path();
                if let Some(name) = p.file_name() {
                    std::fs::copy(&p, to.join(name)).unwrap_or_else(|e| panic!("{e}"));
                }
            }
        }
    }
    std::fs::write(
        dir.join("broken.xml"),
        "<Gesture Name=\"v01\">\n<Point X=\"1\" Y=\"oops\"/>\n</Gesture>\n",
    )
    .unwrap_or_else(|e| panic!("{e}"));

    let run = |args: &[&str]| {
        mca()
            .args(["strokes", "eval"])
            .arg(&dir)
            .args(args)
            .arg("--json")
            .output()
            .unwrap_or_else(|e| panic!("{e}"))
    };
    let out = run(&[
        "--protocol",
        "user-dependent",
        "--templates-per-class",
        "1",
        "--repeat",
        "1",
    ]);
    let stderr = String::from_utf8_lossy(&out.stderr).to_string();
    assert!(stderr.contains("broken.xml:2:"), "{stderr}");
    let v = json_of(&out);
    assert_eq!(v["protocol"], "user-dependent");
    assert_eq!(v["templates_per_class"], 1);
    assert_eq!(v["skipped"], 1);
    // 2 subjects x 1 speed x (160 - 16 templates).
    assert_eq!(v["candidates"], 2 * 144);
    let acc = v["accuracy"].as_f64().unwrap_or(-1.0);
    println!("user-dependent K=1 on s02+s03 medium: accuracy {acc}");
    assert!((0.95..=1.0).contains(&acc), "{v}");
    assert!((v["correct"].as_u64().unwrap_or(0) as f64 / 288.0 - acc).abs() < 1e-9);
    assert!(v["mean_classify_us"].as_f64().unwrap_or(-1.0) > 0.0);

    let v = json_of(&run(&["--protocol", "user-independent", "-k", "3"]));
    assert_eq!(v["candidates"], 2 * 160);
    let acc = v["accuracy"].as_f64().unwrap_or(-1.0);
    println!("user-independent K=3 on s02+s03 medium: accuracy {acc}");
    assert!(acc >= 0.9, "{v}");

    // The same seed gives the same draws; the default seed is fixed.
    let a = json_of(&run(&["--seed", "5"]));
    let b = json_of(&run(&["--seed", "5"]));
    assert_eq!(a["correct"], b["correct"]);
    let _ = std::fs::remove_dir_all(&dir);
}

/// A template recorded from stdin is found again by `classify` with that template directory.
#[test]
fn recorded_templates_classify_their_own_class() {
    let dir = scratch("record");
    let templates = dir.join("templates");
    std::fs::create_dir_all(&templates).unwrap_or_else(|e| panic!("{e}"));
    let shapes = [
        ("wave", "0 0\n10 10\n20 0\n30 10\n40 0\n"),
        ("hook", "0 0\n0 30\n10 40\n20 30\n"),
    ];
    for (class, points) in shapes {
        let mut child = mca()
            .args(["strokes", "record", "--class", class, "--out"])
            .arg(&templates)
            .stdin(std::process::Stdio::piped())
            .stdout(std::process::Stdio::piped())
            .spawn()
            .unwrap_or_else(|e| panic!("{e}"));
        if let Some(mut stdin) = child.stdin.take() {
            use std::io::Write;
            stdin
                .write_all(points.as_bytes())
                .unwrap_or_else(|e| panic!("{e}"));
        }
        let out = child.wait_with_output().unwrap_or_else(|e| panic!("{e}"));
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        assert!(templates.join(format!("{class}01.xml")).exists());
    }
    // A candidate: the wave, bigger and shifted, written by `record` to a file.
    let candidate = dir.join("candidate.xml");
    let mut child = mca()
        .args(["strokes", "record", "--class", "wave", "--out"])
        .arg(&candidate)
        .stdin(std::process::Stdio::piped())
        .stdout(std::process::Stdio::piped())
        .spawn()
        .unwrap_or_else(|e| panic!("{e}"));
    if let Some(mut stdin) = child.stdin.take() {
        use std::io::Write;
        stdin
            .write_all(b"100 100\n121 119\n140 101\n161 122\n180 100\n")
            .unwrap_or_else(|e| panic!("{e}"));
    }
    assert!(
        child
            .wait_with_output()
            .unwrap_or_else(|e| panic!("{e}"))
            .status
            .success()
    );
    let out = mca()
        .args(["strokes", "classify", "--json", "--templates"])
        .arg(&templates)
        .arg(&candidate)
        .output()
        .unwrap_or_else(|e| panic!("{e}"));
    let v = json_of(&out);
    assert_eq!(v["class"], "wave", "{v}");
    assert_eq!(v["class_id"], 1);
    let _ = std::fs::remove_dir_all(&dir);
}

/// The exported built-in set classifies each of its files as its own class, and a bad file
/// gets an error naming it and a failing exit code.
#[test]
fn builtin_templates_export_and_classify() {
    let dir = scratch("builtin");
    let out = mca()
        .args(["strokes", "export-builtin"])
        .arg(&dir)
        .output()
        .unwrap_or_else(|e| panic!("{e}"));
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{e}"))
        .filter_map(|e| e.ok().map(|e| e.path()))
        .collect();
    files.sort();
    assert!(files.len() >= 38, "{files:?}");
    let out = mca()
        .args(["strokes", "classify", "--json"])
        .args(&files)
        .output()
        .unwrap_or_else(|e| panic!("{e}"));
    assert!(out.status.success());
    for line in String::from_utf8_lossy(&out.stdout).lines() {
        let v: serde_json::Value =
            serde_json::from_str(line).unwrap_or_else(|e| panic!("{e}: {line}"));
        assert_eq!(v["class"], v["labelled"], "{v}");
    }
    let bad = dir.join("bad.xml");
    std::fs::write(&bad, "<Gesture Name=\"z1\">\n<Point X=\"1\"/>\n</Gesture>")
        .unwrap_or_else(|e| panic!("{e}"));
    let out = mca()
        .args(["strokes", "classify"])
        .arg(&bad)
        .output()
        .unwrap_or_else(|e| panic!("{e}"));
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("bad.xml:2: <Point> without Y"), "{stderr}");
    let _ = std::fs::remove_dir_all(&dir);
}

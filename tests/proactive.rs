//! `mca proactive`: replay, plot and simulate through the real binary.

use std::path::PathBuf;

use crate::util::{mca, root, shared_data};

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("mca-proactive-test-{}", std::process::id()));
    let _ = std::fs::create_dir_all(&d);
    d.join(name)
}

fn serving() -> PathBuf {
    root().join("config/pdfi/serving.csv")
}

#[test]
fn replay_writes_one_row_per_cycle_with_the_documented_columns() {
    let out = mca()
        .args(["proactive", "replay"])
        .arg(serving())
        .output()
        .expect("run mca");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap_or_default().split(',').collect();
    for col in [
        "t",
        "raw_happy",
        "filtered_happy",
        "posterior_happy",
        "possible_happy",
        "tendency_serve_water",
        "accumulated_serve_water",
        "selected_action",
        "pe_flag",
    ] {
        assert!(header.contains(&col), "missing column {col}");
    }
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    let input_rows = std::fs::read_to_string(serving())
        .expect("read serving.csv")
        .lines()
        .count()
        - 1;
    assert_eq!(rows.len(), input_rows);
    let sel = header
        .iter()
        .position(|c| *c == "selected_action")
        .unwrap_or(0);
    let pe = header.iter().position(|c| *c == "pe_flag").unwrap_or(0);
    // The serving scenario has both clear and ambiguous phases.
    assert!(rows.iter().any(|r| r[pe] == "1"));
    assert!(rows.iter().any(|r| r[pe] == "0" && r[sel] == "shake_hands"));
    assert!(rows.iter().any(|r| r[sel].is_empty()));
    assert!(rows.iter().all(|r| r[pe] == "0" || r[pe] == "1"));
}

#[test]
fn replay_to_file_then_plot_svg_and_png() {
    let run = tmp("run.csv");
    let out = mca()
        .args(["proactive", "replay"])
        .arg(serving())
        .arg("--out")
        .arg(&run)
        .output()
        .expect("run mca");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    for name in ["fig.svg", "fig.png"] {
        let fig = tmp(name);
        let out = mca()
            .args(["proactive", "plot"])
            .arg(&run)
            .arg("--out")
            .arg(&fig)
            .args(["--figure", "actions", "--from", "66", "--to", "100"])
            .output()
            .expect("run mca");
        let err = String::from_utf8_lossy(&out.stderr);
        if !out.status.success() && err.contains("no TrueType font") {
            eprintln!("no font on this machine: skipping the plot check");
            return;
        }
        assert!(out.status.success(), "{err}");
        assert!(std::fs::metadata(&fig).map(|m| m.len()).unwrap_or(0) > 1000);
    }
}

#[test]
fn bad_pdfi_file_names_file_and_line() {
    let bad = tmp("bad.csv");
    std::fs::write(&bad, "t,pour_drink,put_down_pot,give_object_to_robot,take_object_from_robot,shake_hands,happy\n0,0.1,0.1,0.1,0.1,0.1,0.5\n0.1,0.1,0.1,oops,0.1,0.1,0.5\n").expect("write");
    let out = mca()
        .args(["proactive", "replay"])
        .arg(&bad)
        .output()
        .expect("run mca");
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("bad.csv:3:") && err.contains("give_object_to_robot"),
        "{err}"
    );
    let out = mca()
        .args(["proactive", "replay"])
        .arg(serving())
        .args(["--mmi", "3:fly"])
        .output()
        .expect("run mca");
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("unknown action `fly`"));
}

#[test]
fn simulate_reproduces_the_shipped_serving_pdfi() {
    // config/pdfi/serving.csv is the output of `mca proactive simulate` (seed 1); regenerate it
    // with that command after changing the estimator or the script.
    let out = mca()
        .args(["proactive", "simulate"])
        .output()
        .expect("run mca");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let shipped = std::fs::read_to_string(serving()).expect("read serving.csv");
    assert_eq!(String::from_utf8_lossy(&out.stdout), shipped);
}

#[test]
fn mmi_command_runs_to_its_end() {
    let out = mca()
        .args(["proactive", "replay"])
        .arg(serving())
        .args(["--mmi", "70:serve_water"])
        .output()
        .expect("run mca");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    let header: Vec<&str> = text.lines().next().unwrap_or_default().split(',').collect();
    let exe = header
        .iter()
        .position(|c| *c == "executing_action")
        .unwrap_or(0);
    // serve_water lasts 8 s in the tables: it runs from 70.0 s through 77.9 s, PE_Flag or not.
    for l in text.lines().skip(1) {
        let f: Vec<&str> = l.split(',').collect();
        let t: f64 = f[0].parse().unwrap_or(-1.0);
        if (70.0..77.95).contains(&t) {
            assert_eq!(f[exe], "serve_water", "at {t}");
        }
    }
}

#[test]
fn config_tables_contain_the_shared_thesis_tables() {
    let Some(shared) = shared_data("proactive-tables.toml") else {
        eprintln!("../shared/data absent: skipping");
        return;
    };
    let shared = std::fs::read_to_string(shared).expect("read shared tables");
    let ours = std::fs::read_to_string(root().join("config/proactive-tables.toml"))
        .expect("read config tables");
    for l in shared
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty() && !l.starts_with('#'))
    {
        assert!(
            ours.lines().any(|o| o.trim() == l),
            "config/proactive-tables.toml lacks `{l}`"
        );
    }
}

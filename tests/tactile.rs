//! `mca tactile`: contacts of the Fig. 4.6 image, simulated gestures recorded and replayed,
//! and errors that name file and line.

use crate::util::{mca, shared_data};

fn stdout(args: &[&str]) -> String {
    let out = mca().args(args).output().expect("mca runs");
    assert!(
        out.status.success(),
        "mca {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

#[test]
fn figure_4_6_has_three_contacts() {
    let Some(image) = shared_data("figure-4-6-tactile-image.csv") else {
        println!("skipped: ../shared/data/figure-4-6-tactile-image.csv is absent");
        return;
    };
    let image = image.to_string_lossy().into_owned();
    let text = stdout(&["tactile", "contacts", &image]);
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 3, "{text}");
    let peaks: Vec<&str> = lines
        .iter()
        .filter_map(|l| l.split_whitespace().find_map(|f| f.strip_prefix("peak=")))
        .collect();
    assert_eq!(peaks, ["192", "180", "191"]);

    let json: serde_json::Value = serde_json::from_str(&stdout(&[
        "tactile",
        "contacts",
        &image,
        "--json",
        "--threshold",
        "0",
    ]))
    .expect("valid JSON");
    let contacts = json.as_array().expect("an array");
    assert_eq!(contacts.len(), 3);
    // The centroid of the 191 contact lies near its maximum at row 8, column 7.
    let (x, y) = (
        contacts[2]["x"].as_f64().unwrap_or(-1.0),
        contacts[2]["y"].as_f64().unwrap_or(-1.0),
    );
    assert!(
        (x - 7.0).abs() < 1.0 && (y - 8.0).abs() < 1.0,
        "{}",
        contacts[2]
    );
}

#[test]
fn simulated_gestures_record_and_replay_to_the_same_symbol() {
    let dir = std::env::temp_dir().join(format!("mca-tactile-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    for (gesture, file) in [("tablet", "g.bin"), ("object", "g.csv")] {
        let path = dir.join(file).to_string_lossy().into_owned();
        let live = stdout(&[
            "tactile", "simulate", gesture, "--out", &path, "--seed", "7",
        ]);
        assert!(live.contains(&format!("symbol={gesture} ")), "{live}");
        let replayed = stdout(&["tactile", "replay", &path]);
        assert!(
            replayed.contains(&format!("symbol={gesture} ")),
            "{replayed}"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bad_files_name_the_line() {
    let dir = std::env::temp_dir().join(format!("mca-tactile-bad-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let path = dir.join("bad.csv");
    std::fs::write(&path, "0,1,2\n0,1\n").expect("write");
    let out = mca()
        .args(["tactile", "contacts"])
        .arg(&path)
        .output()
        .expect("mca runs");
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("bad.csv") && err.contains("line 2"), "{err}");
    let out = mca()
        .args(["tactile", "simulate", "wave"])
        .output()
        .expect("mca runs");
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("unknown gesture 'wave'"));
    let _ = std::fs::remove_dir_all(&dir);
}

/// The three tactile modules wired in one 1 kHz part: the config checks and the part runs its
/// cycles without a module error.
#[test]
fn the_tactile_chain_runs_in_a_part() {
    let dir = std::env::temp_dir().join(format!("mca-tactile-part-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let config = dir.join("tactile.toml");
    std::fs::write(
        &config,
        r#"
[system]
name = "tactile"
[parts.skin.threads.main]
cycle = "1ms"
[modules.sensor]
type = "tactile.sensor"
part = "skin"
params = { gesture = "hook" }
[modules.contacts]
type = "tactile.contacts"
part = "skin"
[modules.recognizer]
type = "tactile.recognizer"
part = "skin"
[[edges]]
from = "sensor.sensor_out"
to = "contacts.sensor_in"
[[edges]]
from = "contacts.sensor_out"
to = "recognizer.sensor_in"
"#,
    )
    .expect("write config");
    let check = mca().arg("check").arg(&config).output().expect("mca runs");
    assert!(
        check.status.success(),
        "{}",
        String::from_utf8_lossy(&check.stderr)
    );
    let prefix = format!("tactile{}", std::process::id());
    let run = mca()
        .arg("launch")
        .arg(&config)
        .args(["--duration", "2", "--prefix", &prefix])
        .env("MCA_LOG", "info")
        .output()
        .expect("mca runs");
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&run.stdout),
        String::from_utf8_lossy(&run.stderr)
    );
    assert!(run.status.success(), "{text}");
    assert!(text.contains(" 0 module errors"), "{text}");
    let _ = std::fs::remove_dir_all(&dir);
}

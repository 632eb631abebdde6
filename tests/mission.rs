//! `mca mission`: both test missions of thesis 4.5.2 complete in the simulation.

use crate::util::mca;

fn mission_json(name: &str) -> serde_json::Value {
    let out = mca()
        .args(["mission", name, "--json"])
        .output()
        .expect("mca runs");
    assert!(
        out.status.success(),
        "mission {name} failed: {}",
        String::from_utf8_lossy(&out.stdout)
    );
    serde_json::from_slice(&out.stdout).expect("JSON on stdout")
}

#[test]
fn bottle_and_cup_missions_complete() {
    for name in ["bottle", "cup"] {
        let v = mission_json(name);
        assert_eq!(v["mission"], name);
        assert_eq!(v["completed"], true);
        assert_eq!(v["tasks_aborted"], 0);
        assert_eq!(v["tasks_started"], v["tasks_finished"]);
        assert!(v["mission_time_s"].as_f64().is_some_and(|t| t > 0.0));
    }
}

#[test]
fn text_output_names_the_outcome() {
    let out = mca().args(["mission", "cup"]).output().expect("mca runs");
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("completed: true"), "{text}");
    assert!(text.contains("gesture_cup_top"), "{text}");
}

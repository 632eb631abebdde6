//! The serving scenario end to end without the `mca` binary: scripted human -> intention
//! estimator -> PDFI file -> proactive execution -> RUN file -> plot.
//!
//!     cargo run -p mca-proactive --example serving -- OUT_DIR

use std::path::PathBuf;

use mca_proactive::intention::{EstimatorParams, IntentionEstimator};
use mca_proactive::plot::{self, Figure, RunData};
use mca_proactive::scenario::{self, Noise, Script};
use mca_proactive::{Tables, pdfi, replay};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let dir = PathBuf::from(std::env::args().nth(1).unwrap_or_else(|| ".".into()));
    std::fs::create_dir_all(&dir)?;
    let tables = Tables::default_tables()?;
    let script = Script::serving()?;
    let mut est = IntentionEstimator::new(&tables.intentions, EstimatorParams::default());
    let series = scenario::simulate(
        &script,
        &mut est,
        &tables.intentions,
        tables.params.cycle_s,
        Noise::default(),
        1,
    );
    std::fs::write(dir.join("serving.csv"), pdfi::to_csv(&series))?;
    let rows = replay::run(&tables, &series, &[]);
    let run = dir.join("serving-run.csv");
    std::fs::write(&run, replay::to_csv(&tables, &rows))?;
    let data = RunData::read(&run)?;
    plot::draw(&data, &dir.join("serving.png"), Figure::All, None, None)?;
    for r in rows.iter().filter(|r| !r.events.is_empty()) {
        println!(
            "{:6.1} {:?} pe={} phi={:.2}",
            r.t, r.events, r.pe_flag, r.phi
        );
    }
    Ok(())
}

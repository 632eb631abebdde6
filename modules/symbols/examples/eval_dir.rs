//! Runs the evaluation protocols without the `mca` binary:
//! `cargo run --release -p mca-symbols --example eval_dir -- DIR [ud|ui] [K] [R] [protractor|pcloud]`.

use std::path::PathBuf;

use mca_symbols::eval::{EvalConfig, Protocol, Sample, evaluate};
use mca_symbols::{Algorithm, Options, xml};

/// `MAXROT` (degrees), `STRETCH` (0/1) and `POINTS` override the $1-style defaults.
fn options() -> Options {
    let env = |k: &str| std::env::var(k).ok().and_then(|v| v.parse::<f64>().ok());
    let mut o = Options::INVARIANT;
    if let Some(d) = env("MAXROT") {
        o.max_rotation = d.to_radians();
    }
    if let Some(s) = env("STRETCH") {
        o.stretch = s != 0.0;
    }
    if let Some(n) = env("POINTS") {
        o.points = n as usize;
    }
    o
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let dir = PathBuf::from(
        args.first()
            .ok_or("usage: eval_dir DIR [ud|ui] [K] [R] [algorithm]")?,
    );
    let d = xml::read_dir(&dir)?;
    let bad = d.skipped;
    let samples: Vec<Sample> = d
        .gestures
        .into_iter()
        .map(|(p, l)| Sample::from_log(&p, &dir, l))
        .collect();
    let cfg = EvalConfig {
        protocol: if args.get(1).map(String::as_str) == Some("ui") {
            Protocol::UserIndependent
        } else {
            Protocol::UserDependent
        },
        templates_per_class: args.get(2).and_then(|s| s.parse().ok()).unwrap_or(1),
        repeat: args.get(3).and_then(|s| s.parse().ok()).unwrap_or(1),
        seed: 1,
        algorithm: args
            .get(4)
            .and_then(|s| Algorithm::parse(s))
            .unwrap_or_default(),
        options: options(),
    };
    let r = evaluate(&samples, &cfg);
    println!(
        "{} K={} R={} {}: {}/{} = {:.4}, {:.1} us; {} skipped",
        r.protocol,
        r.templates_per_class,
        r.repeat,
        r.algorithm,
        r.correct,
        r.candidates,
        r.accuracy,
        r.mean_classify_us,
        bad.len()
    );
    Ok(())
}

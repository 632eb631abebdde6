//! `mca tactile`: tactile image processing, the simulated DSAMOD-6, recording and replay.

use std::fmt::Write as _;
use std::io::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context as _;
use mca_tactile::synth::{Variation, gesture};
use mca_tactile::{
    ContactExtractor, Event, Geometry, ImageParams, Pipeline, PipelineParams, Recording,
    ReplaySource, SimConfig, SimulatedDsamod6, SymbolKind, TactileSource,
};

#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(subcommand)]
    command: Sub,
}

#[derive(clap::Subcommand, Debug)]
enum Sub {
    /// The contacts of a tactile image (CSV: one row of cells per line; or a recording).
    Contacts {
        /// The image file.
        image: PathBuf,
        /// Noise threshold: cells at or below it are background.
        #[arg(long, default_value_t = mca_tactile::DEFAULT_THRESHOLD)]
        threshold: f64,
        /// Print a JSON array instead of one line per contact.
        #[arg(long)]
        json: bool,
    },
    /// Play a multi-finger gesture on the simulated DSAMOD-6 and recognise it.
    Simulate {
        /// The gesture: prismatic2, prismatic5, rotate_up_prismatic, rotate_down_prismatic,
        /// hook, pointing, release, turn_back_down, home, tablet, object, stop.
        gesture: String,
        /// Finger pressure, kPa.
        #[arg(long, default_value_t = 70.0)]
        pressure: f64,
        /// Time from touch to lift, s.
        #[arg(long, default_value_t = 0.8)]
        duration: f64,
        /// Size factor of the gesture.
        #[arg(long, default_value_t = 1.0)]
        scale: f64,
        /// Seed of position, tremor and sensor noise.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Record the frames to this file (.bin: binary, otherwise CSV).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
    /// Write on the simulated pad of the running system (a tactile.sensor module):
    /// `play NAME..`, `draw FINGER X,Y.. [over S]`, `touch|move FINGER X Y`, `lift FINGER`,
    /// `clear`, `status` (cells: x = column, y = row).
    Pad {
        /// The request, e.g. `play prismatic5` or `draw 0 14.5,0.5` (put `--` before words
        /// that start with a minus).
        #[arg(required = true, num_args = 1..)]
        request: Vec<String>,
        /// The sensor module (default: the running system's tactile.sensor module).
        #[arg(long)]
        module: Option<String>,
        #[arg(long)]
        prefix: Option<String>,
        /// Wait (at most this many seconds) until what was queued has finished (done_seq).
        #[arg(long)]
        wait: Option<f64>,
    },
    /// Replay a recording (CSV or .bin) through image processing, tracking and recognition.
    Replay {
        file: PathBuf,
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
}

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    match args.command {
        Sub::Contacts {
            image,
            threshold,
            json,
        } => contacts(image, threshold, json),
        Sub::Simulate {
            gesture: name,
            pressure,
            duration,
            scale,
            seed,
            out,
            json,
        } => {
            let kind = SymbolKind::from_name(&name)
                .filter(|k| SymbolKind::GESTURES.contains(k))
                .with_context(|| {
                    let known: Vec<&str> = SymbolKind::GESTURES.iter().map(|k| k.name()).collect();
                    format!("unknown gesture '{name}' (known: {})", known.join(", "))
                })?;
            anyhow::ensure!(
                duration > 0.0 && scale > 0.0,
                "--duration and --scale must be positive"
            );
            let g = Geometry::DSAMOD6;
            let v = Variation {
                pressure_kpa: pressure,
                duration_s: duration,
                scale,
                seed,
            };
            let config = SimConfig {
                seed,
                ..SimConfig::default()
            };
            let mut sim = SimulatedDsamod6::new(config, gesture(kind, &v, &g), false);
            let mut recording = Recording::new(g);
            let events = play(&mut sim, duration + 0.6, |t, f| recording.push(t, f))?;
            if let Some(path) = out {
                recording.save(&path)?;
                eprintln!(
                    "recorded {} frames to {}",
                    recording.frames.len(),
                    path.display()
                );
            }
            print_events(&events, json)
        }
        Sub::Pad {
            request,
            module,
            prefix,
            wait,
        } => pad(&request.join(" "), module, prefix, wait),
        Sub::Replay { file, json } => {
            let recording = Recording::load(&file)?;
            let last = recording.frames.last().map_or(0.0, |f| f.0);
            let first = recording.frames.first().map_or(0.0, |f| f.0);
            let mut source = ReplaySource::new(recording);
            let events = play(&mut source, last - first + 0.6, |_, _| {})?;
            print_events(&events, json)
        }
    }
}

fn contacts(image: PathBuf, threshold: f64, json: bool) -> anyhow::Result<ExitCode> {
    let recording = Recording::load(&image)?;
    let params = ImageParams { threshold };
    let mut extractor = ContactExtractor::new();
    let many = recording.frames.len() > 1;
    let mut all = Vec::new();
    let mut text = String::new();
    for (t, frame) in &recording.frames {
        let found = extractor.process(frame, &params);
        if json {
            all.push(serde_json::json!({ "t": t, "contacts": found }));
            continue;
        }
        if many {
            writeln!(text, "# t={t}")?;
        }
        for c in found {
            writeln!(
                text,
                "x={:.3} y={:.3} peak={} area={:.1} eccentricity={:.3} a={:.3} theta={:.3} pixels={}",
                c.x, c.y, c.peak, c.area, c.eccentricity, c.axis_a, c.angle, c.pixels
            )?;
        }
    }
    if json {
        // One frame: the array of its contacts, as documented; several: per frame.
        let value = match all.as_slice() {
            [one] => one["contacts"].clone(),
            _ => serde_json::Value::Array(all),
        };
        writeln!(text, "{}", serde_json::to_string_pretty(&value)?)?;
    }
    emit(&text)
}

/// Writes the command's output; a reader that went away (`| head`) is not an error.
fn emit(text: &str) -> anyhow::Result<ExitCode> {
    match std::io::stdout().lock().write_all(text.as_bytes()) {
        Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => Err(e.into()),
        _ => Ok(ExitCode::SUCCESS),
    }
}

/// Polls `source` at 1 kHz through the whole chain; `seen` gets every new frame.
fn play(
    source: &mut dyn TactileSource,
    seconds: f64,
    mut seen: impl FnMut(f64, &mca_tactile::Frame),
) -> anyhow::Result<Vec<Event>> {
    let mut pipeline = Pipeline::new(source.geometry(), PipelineParams::default());
    let mut events = Vec::new();
    for i in 0..=(seconds * 1000.0).ceil() as u64 {
        let t = i as f64 / 1000.0;
        let event = match source.poll(t)? {
            Some(reading) => {
                if let mca_tactile::Sample::Frame(f) = reading.sample {
                    seen(reading.t, f);
                }
                pipeline.step(&reading)
            }
            None => pipeline.idle(t),
        };
        events.extend(event);
    }
    Ok(events)
}

fn print_events(events: &[Event], json: bool) -> anyhow::Result<ExitCode> {
    let mut text = String::new();
    if json {
        let list: Vec<_> = events
            .iter()
            .map(|e| {
                serde_json::json!({
                    "t": e.t,
                    "symbol": e.recognition.kind.name(),
                    "id": e.recognition.kind.id(),
                    "features": e.recognition.features,
                    "paths": e.recognition.paths,
                })
            })
            .collect();
        writeln!(text, "{}", serde_json::to_string_pretty(&list)?)?;
        return emit(&text);
    }
    if events.is_empty() {
        writeln!(text, "no symbol entered")?;
    }
    for e in events {
        let f = &e.recognition.features;
        writeln!(
            text,
            "t={:.3} symbol={} fingers={} pressure={:.2} duration={:.2}s speed={:.1}mm/s length={:.1}mm direction={:.0}deg arc={:.0}deg spread={:.1}->{:.1}mm size={:.1}mm",
            e.t,
            e.recognition.kind.name(),
            f.fingers,
            f.pressure,
            f.duration,
            f.speed,
            f.length,
            f.direction.to_degrees(),
            f.arc_angle.to_degrees(),
            f.spread_start,
            f.spread_end,
            f.size
        )?;
        for p in &e.recognition.paths {
            writeln!(
                text,
                "    path {:?}: length={:.1}mm direction={:.0}deg speed={:.1}mm/s pressure={:.2} arc={:.0}deg",
                p.turn,
                p.length,
                p.direction.to_degrees(),
                p.speed,
                p.pressure,
                p.arc_angle.to_degrees()
            )?;
        }
    }
    emit(&text)
}

/// `mca tactile pad`: one request to the running pad, optionally waiting for its items.
fn pad(
    text: &str,
    module: Option<String>,
    prefix: Option<String>,
    wait: Option<f64>,
) -> anyhow::Result<ExitCode> {
    let admin = mca_admin::Admin::new(&prefix.unwrap_or_else(crate::system::default_prefix))?;
    let module = match module {
        Some(m) => m,
        None => admin
            .modules_of_type("tactile.sensor")?
            .into_iter()
            .next()
            .ok_or_else(|| anyhow::anyhow!("the running system has no tactile.sensor module"))?,
    };
    let answer = admin.request(&module, text)?;
    println!("{answer}");
    let Some(limit) = wait else {
        return Ok(ExitCode::SUCCESS);
    };
    // The pad says which done_seq means "everything just queued has finished".
    let Some(target) = answer
        .split("done_seq reaches ")
        .nth(1)
        .and_then(|r| r.split_whitespace().next())
        .and_then(|n| n.parse::<f64>().ok())
    else {
        return Ok(ExitCode::SUCCESS);
    };
    let path = mca_admin::Path::parse(&format!("{module}.sensor_out.done_seq"))
        .map_err(|e| anyhow::anyhow!(e))?;
    let until = std::time::Instant::now() + std::time::Duration::from_secs_f64(limit.max(0.0));
    loop {
        let v = admin.values(&path)?;
        let done = v["element"]["value"].as_f64().unwrap_or(0.0);
        if done >= target {
            println!("done_seq {done}");
            return Ok(ExitCode::SUCCESS);
        }
        if std::time::Instant::now() > until {
            eprintln!("error: done_seq is {done}, still short of {target} after {limit} s");
            return Ok(ExitCode::FAILURE);
        }
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
}

//! `mca proactive`: offline proactive execution over PDFI files, the scripted human, and the
//! plots of thesis Figs 5.12-5.17.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, bail};
use mca_proactive::intention::{EstimatorParams, IntentionEstimator};
use mca_proactive::plot::{self, Figure};
use mca_proactive::replay::{self, MmiCommand};
use mca_proactive::scenario::{self, Noise, Script};
use mca_proactive::{Tables, pdfi};

#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(subcommand)]
    command: Sub,
}

#[derive(clap::Subcommand, Debug)]
enum Sub {
    /// Run proactive execution over a PDFI file and write one RUN row per cycle.
    Replay {
        /// PDFI CSV: header `t,<intention>,...`, one row per cycle.
        pdfi: PathBuf,
        /// Tables file (default: the embedded config/proactive-tables.toml).
        #[arg(long)]
        tables: Option<PathBuf>,
        /// RUN file to write (default: stdout).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Inject an explicit MMI command `T:ACTION` (seconds:action name); repeatable.
        #[arg(long, value_name = "T:ACTION")]
        mmi: Vec<String>,
    },
    /// Draw a RUN file as the thesis figures (SVG or PNG by the extension of --out).
    Plot {
        /// RUN file from `mca proactive replay` or a recording of `proactive.execution`.
        run: PathBuf,
        #[arg(long)]
        out: PathBuf,
        /// Which panels: `all`, `intentions` (as Figs 5.12/5.14/5.16) or `actions` (5.13/5.15/5.17).
        #[arg(long, default_value = "all")]
        figure: String,
        /// Start of the time window (s).
        #[arg(long)]
        from: Option<f64>,
        /// End of the time window (s).
        #[arg(long)]
        to: Option<f64>,
    },
    /// Run the intention estimator over a scripted human and write the PDFI file.
    Simulate {
        /// Script CSV `t,person_distance,cup,plate,context` (default: the serving scenario of 5.9).
        #[arg(long)]
        script: Option<PathBuf>,
        #[arg(long)]
        tables: Option<PathBuf>,
        /// Seed of the tracker noise.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// No tracker noise and no glitches.
        #[arg(long)]
        no_noise: bool,
        /// PDFI file to write (default: stdout).
        #[arg(long)]
        out: Option<PathBuf>,
    },
}

fn tables(path: &Option<PathBuf>) -> anyhow::Result<Tables> {
    Ok(match path {
        Some(p) => Tables::load(p)?,
        None => Tables::default_tables()?,
    })
}

fn write_out(out: &Option<PathBuf>, text: &str) -> anyhow::Result<()> {
    match out {
        Some(p) => std::fs::write(p, text).with_context(|| format!("cannot write {}", p.display())),
        None => {
            use std::io::Write;
            std::io::stdout()
                .lock()
                .write_all(text.as_bytes())
                .context("cannot write to stdout")
        }
    }
}

fn parse_mmi(t: &Tables, spec: &str) -> anyhow::Result<MmiCommand> {
    let Some((time, action)) = spec.split_once(':') else {
        bail!("--mmi `{spec}`: expected T:ACTION, e.g. 12.5:serve_water");
    };
    let t_s: f64 = time
        .trim()
        .parse()
        .ok()
        .filter(|v: &f64| v.is_finite())
        .with_context(|| format!("--mmi `{spec}`: `{time}` is not a time in seconds"))?;
    let Some(a) = t.action_index(action.trim()) else {
        bail!(
            "--mmi `{spec}`: unknown action `{action}` (known: {})",
            t.actions.join(", ")
        );
    };
    Ok(MmiCommand { t: t_s, action: a })
}

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    match args.command {
        Sub::Replay {
            pdfi: file,
            tables: tp,
            out,
            mmi,
        } => {
            let t = tables(&tp)?;
            let series = pdfi::read(&file, &t.intentions)?;
            let cmds = mmi
                .iter()
                .map(|m| parse_mmi(&t, m))
                .collect::<anyhow::Result<Vec<_>>>()?;
            let rows = replay::run(&t, &series, &cmds);
            write_out(&out, &replay::to_csv(&t, &rows))?;
            if out.is_some() {
                let suggested = rows
                    .windows(2)
                    .filter(|w| w[1].instance != w[0].instance)
                    .count();
                let pe = rows.iter().filter(|r| r.pe_flag).count();
                eprintln!(
                    "{} cycles, {} suggestions, PE_Flag on in {} cycles, final phi {:.3}",
                    rows.len(),
                    suggested + usize::from(rows.first().is_some_and(|r| r.instance > 0)),
                    pe,
                    rows.last().map_or(0.0, |r| r.phi)
                );
            }
        }
        Sub::Plot {
            run,
            out,
            figure,
            from,
            to,
        } => {
            let figure = match figure.as_str() {
                "all" => Figure::All,
                "intentions" => Figure::Intentions,
                "actions" => Figure::Actions,
                f => bail!("--figure `{f}`: expected all, intentions or actions"),
            };
            let data = plot::RunData::read(&run)?;
            plot::draw(&data, &out, figure, from, to)
                .with_context(|| format!("cannot draw {}", out.display()))?;
            eprintln!("wrote {}", out.display());
        }
        Sub::Simulate {
            script,
            tables: tp,
            seed,
            no_noise,
            out,
        } => {
            let t = tables(&tp)?;
            let s = match &script {
                Some(p) => {
                    let text = std::fs::read_to_string(p)
                        .with_context(|| format!("cannot read {}", p.display()))?;
                    Script::parse(&text, &p.display().to_string())?
                }
                None => Script::serving()?,
            };
            let mut est = IntentionEstimator::new(&t.intentions, EstimatorParams::default());
            let noise = if no_noise {
                Noise {
                    person_sigma_m: 0.0,
                    hand_sigma_m: 0.0,
                    glitch_probability: 0.0,
                }
            } else {
                Noise::default()
            };
            let series =
                scenario::simulate(&s, &mut est, &t.intentions, t.params.cycle_s, noise, seed);
            write_out(&out, &pdfi::to_csv(&series))?;
        }
    }
    Ok(ExitCode::SUCCESS)
}

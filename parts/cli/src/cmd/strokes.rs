//! `mca strokes`: handwriting and gesture templates: evaluate, classify, record, list.

use std::io::BufRead;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, bail};
use mca_symbols::eval::{EvalConfig, Protocol, Sample};
use mca_symbols::{Algorithm, Gesture, Options, Point, TemplateSet, builtin, xml};

#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(subcommand)]
    command: Sub,
}

#[derive(clap::Subcommand, Debug)]
enum Sub {
    /// Run the $1 evaluation protocols over every gesture XML below DIR.
    Eval(EvalArgs),
    /// Classify gesture files against the built-in templates or a template directory.
    Classify(ClassifyArgs),
    /// Record a template of one class from a gesture file or from points on stdin.
    Record(RecordArgs),
    /// List the classes of a template set with their ids (the ids `symbols.handwriting` publishes).
    Classes(ClassesArgs),
    /// Write the built-in templates as gesture XML files into DIR (one file per class).
    ExportBuiltin {
        /// Target directory (created when missing).
        dir: PathBuf,
    },
}

#[derive(clap::ValueEnum, Debug, Clone, Copy)]
enum ProtocolArg {
    UserDependent,
    UserIndependent,
}

#[derive(clap::ValueEnum, Debug, Clone, Copy)]
enum AlgorithmArg {
    Protractor,
    Pcloud,
}

impl From<AlgorithmArg> for Algorithm {
    fn from(a: AlgorithmArg) -> Algorithm {
        match a {
            AlgorithmArg::Protractor => Algorithm::Protractor,
            AlgorithmArg::Pcloud => Algorithm::PointCloud,
        }
    }
}

#[derive(clap::ValueEnum, Debug, Clone, Copy)]
enum RotationArg {
    /// Align the indicative angle, then up to 45 degrees (as $1).
    Invariant,
    /// No alignment, up to 20 degrees (letters).
    Sensitive,
}

impl From<RotationArg> for Options {
    fn from(r: RotationArg) -> Options {
        match r {
            RotationArg::Invariant => Options::INVARIANT,
            RotationArg::Sensitive => Options::SENSITIVE,
        }
    }
}

#[derive(clap::Args, Debug)]
struct EvalArgs {
    /// Directory searched recursively for *.xml gesture logs.
    dir: PathBuf,
    #[arg(long, value_enum, default_value = "user-dependent")]
    protocol: ProtocolArg,
    /// Templates drawn per class (per other subject, for user-independent).
    #[arg(long = "templates-per-class", short = 'k', default_value_t = 1)]
    templates_per_class: usize,
    /// Repetitions with fresh random draws.
    #[arg(long, default_value_t = 1)]
    repeat: usize,
    /// Seed of the random template choice.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    #[arg(long, value_enum, default_value = "protractor")]
    algorithm: AlgorithmArg,
    #[arg(long, value_enum, default_value = "invariant")]
    rotation: RotationArg,
    /// Only these subjects (the Subject attribute or first directory), comma-separated.
    #[arg(long, value_delimiter = ',')]
    subjects: Vec<String>,
    /// Print JSON.
    #[arg(long)]
    json: bool,
}

#[derive(clap::Args, Debug)]
struct ClassifyArgs {
    /// Gesture XML files.
    #[arg(required = true)]
    files: Vec<PathBuf>,
    /// Template directory (gesture XML files); the built-in set when omitted.
    #[arg(long)]
    templates: Option<PathBuf>,
    #[arg(long, value_enum, default_value = "protractor")]
    algorithm: AlgorithmArg,
    #[arg(long, value_enum, default_value = "sensitive")]
    rotation: RotationArg,
    /// Print JSON lines.
    #[arg(long)]
    json: bool,
}

#[derive(clap::Args, Debug)]
struct RecordArgs {
    /// The class the template belongs to (letters, digits, `_`, `-`).
    #[arg(long)]
    class: String,
    /// Output file, or a directory to get the next free `<class>NN.xml` in it.
    #[arg(long)]
    out: PathBuf,
    /// Take the points from this gesture file instead of stdin. Stdin holds one point per
    /// line, `x y [t_ms [pressure]]`; an empty line separates strokes; `#` starts a comment.
    #[arg(long)]
    from: Option<PathBuf>,
    /// Subject attribute written into the file.
    #[arg(long)]
    subject: Option<String>,
}

#[derive(clap::Args, Debug)]
struct ClassesArgs {
    /// Template directory; the built-in set when omitted.
    #[arg(long)]
    templates: Option<PathBuf>,
}

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    match args.command {
        Sub::Eval(a) => eval(a),
        Sub::Classify(a) => classify(a),
        Sub::Record(a) => record(a),
        Sub::Classes(a) => classes(a),
        Sub::ExportBuiltin { dir } => export_builtin(&dir),
    }
}

fn eval(a: EvalArgs) -> anyhow::Result<ExitCode> {
    let contents = xml::read_dir(&a.dir).with_context(|| format!("reading {}", a.dir.display()))?;
    let (ok, bad) = (contents.gestures, contents.skipped);
    for e in &bad {
        eprintln!("skipped {e}");
    }
    let files = ok.len() + bad.len();
    let samples: Vec<Sample> = ok
        .into_iter()
        .map(|(p, log)| Sample::from_log(&p, &a.dir, log))
        .filter(|s| a.subjects.is_empty() || a.subjects.contains(&s.subject))
        .collect();
    if samples.is_empty() {
        bail!(
            "no usable gesture files below {} ({} skipped)",
            a.dir.display(),
            bad.len()
        );
    }
    let cfg = EvalConfig {
        protocol: match a.protocol {
            ProtocolArg::UserDependent => Protocol::UserDependent,
            ProtocolArg::UserIndependent => Protocol::UserIndependent,
        },
        templates_per_class: a.templates_per_class,
        repeat: a.repeat,
        seed: a.seed,
        algorithm: a.algorithm.into(),
        options: a.rotation.into(),
    };
    let r = mca_symbols::eval::evaluate(&samples, &cfg);
    if a.json {
        let mut v = serde_json::to_value(&r)?;
        if let Some(o) = v.as_object_mut() {
            o.insert("files".into(), files.into());
            o.insert("skipped".into(), bad.len().into());
        }
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        println!(
            "{} K={} ({}, seed {}, {} repeat(s), {} subjects): {} of {} correct, accuracy {:.4}, {:.1} us per classification",
            r.protocol,
            r.templates_per_class,
            r.algorithm,
            r.seed,
            r.repeat,
            r.subjects,
            r.correct,
            r.candidates,
            r.accuracy,
            r.mean_classify_us
        );
        println!(
            "{} files read, {} skipped, {} candidates rejected",
            files,
            bad.len(),
            r.rejected
        );
        let mut worst: Vec<_> = r.per_class.iter().collect();
        worst.sort_by(|x, y| rate(x.1).total_cmp(&rate(y.1)));
        let list: Vec<String> = worst
            .iter()
            .take(5)
            .map(|(c, n)| format!("{c} {:.3}", rate(n)))
            .collect();
        println!("lowest classes: {}", list.join(", "));
    }
    Ok(ExitCode::SUCCESS)
}

fn rate(c: &mca_symbols::eval::ClassCount) -> f64 {
    if c.candidates == 0 {
        0.0
    } else {
        c.correct as f64 / c.candidates as f64
    }
}

fn template_set(dir: Option<&Path>) -> anyhow::Result<TemplateSet> {
    let Some(dir) = dir else {
        return Ok(builtin::templates());
    };
    let (set, bad) = xml::read_template_set(dir)
        .with_context(|| format!("reading templates in {}", dir.display()))?;
    for e in &bad {
        eprintln!("skipped template {e}");
    }
    if set.is_empty() {
        bail!("no usable templates in {}", dir.display());
    }
    Ok(set)
}

fn classify(a: ClassifyArgs) -> anyhow::Result<ExitCode> {
    let set = template_set(a.templates.as_deref())?;
    let r = mca_symbols::build(a.algorithm.into(), &set, a.rotation.into());
    let mut failed = 0;
    for f in &a.files {
        let outcome = xml::read_file(f)
            .map_err(anyhow::Error::from)
            .and_then(|log| {
                r.classify(&log.gesture)
                    .map(|m| (log, m))
                    .map_err(|e| anyhow::anyhow!("{}: {e}", f.display()))
            });
        match outcome {
            Ok((log, m)) => {
                let class = r
                    .classes()
                    .get(m.class_id)
                    .map(String::as_str)
                    .unwrap_or("?");
                if a.json {
                    let v = serde_json::json!({
                        "file": f, "class": class, "class_id": m.class_id, "score": m.score,
                        "distance": m.distance, "labelled": log.class,
                    });
                    println!("{v}");
                } else {
                    println!(
                        "{}: {class} (id {}, score {:.3})",
                        f.display(),
                        m.class_id,
                        m.score
                    );
                }
            }
            Err(e) => {
                failed += 1;
                eprintln!("error: {e}");
            }
        }
    }
    Ok(if failed == 0 {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
}

/// Points from text: `x y [t_ms [pressure]]` per line, empty lines between strokes.
fn read_points(input: impl BufRead, source: &str) -> anyhow::Result<Gesture> {
    let mut g: Gesture = vec![Vec::new()];
    for (n, line) in input.lines().enumerate() {
        let line = line.with_context(|| format!("{source}:{}", n + 1))?;
        let text = line.split('#').next().unwrap_or("").trim();
        if text.is_empty() {
            if g.last().is_some_and(|s| !s.is_empty()) {
                g.push(Vec::new());
            }
            continue;
        }
        let nums: Vec<f64> = text
            .split(|c: char| c.is_whitespace() || c == ',')
            .filter(|s| !s.is_empty())
            .map(|s| s.parse::<f64>().ok().filter(|v| v.is_finite()))
            .collect::<Option<_>>()
            .with_context(|| format!("{source}:{}: '{text}' is not a list of numbers", n + 1))?;
        if !(2..=4).contains(&nums.len()) {
            bail!(
                "{source}:{}: expected 'x y [t_ms [pressure]]', got {} numbers",
                n + 1,
                nums.len()
            );
        }
        let p = Point {
            x: nums[0],
            y: nums[1],
            t_ms: nums.get(2).copied().unwrap_or(0.0),
            pressure: nums.get(3).copied(),
        };
        if let Some(s) = g.last_mut() {
            s.push(p);
        }
    }
    g.retain(|s| !s.is_empty());
    if g.iter().map(Vec::len).sum::<usize>() < 2 {
        bail!("{source}: a template needs at least 2 points");
    }
    Ok(g)
}

fn record(a: RecordArgs) -> anyhow::Result<ExitCode> {
    if a.class.is_empty()
        || !a
            .class
            .chars()
            .all(|c| c.is_alphanumeric() || c == '_' || c == '-')
    {
        bail!("class '{}' must be letters, digits, '_' or '-'", a.class);
    }
    if a.class.ends_with(|c: char| c.is_ascii_digit()) {
        bail!(
            "class '{}' must not end in a digit (the number is the sample counter)",
            a.class
        );
    }
    let gesture = match &a.from {
        Some(f) => xml::read_file(f)?.gesture,
        None => read_points(std::io::stdin().lock(), "stdin")?,
    };
    let out = if a.out.is_dir() {
        (1..10000)
            .map(|n| a.out.join(format!("{}{n:02}.xml", a.class)))
            .find(|p| !p.exists())
            .with_context(|| {
                format!(
                    "no free file name for class {} in {}",
                    a.class,
                    a.out.display()
                )
            })?
    } else {
        a.out.clone()
    };
    let stem = out
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    // The Name keeps the file's number so the file reads back as the requested class.
    let name = if xml::class_of(&stem) == a.class {
        stem
    } else {
        format!("{}01", a.class)
    };
    let text = xml::to_xml(&name, a.subject.as_deref(), None, &gesture);
    std::fs::write(&out, text).with_context(|| format!("writing {}", out.display()))?;
    let points: usize = gesture.iter().map(Vec::len).sum();
    println!(
        "recorded {} ({} stroke(s), {points} points) to {}",
        a.class,
        gesture.len(),
        out.display()
    );
    Ok(ExitCode::SUCCESS)
}

fn classes(a: ClassesArgs) -> anyhow::Result<ExitCode> {
    let set = template_set(a.templates.as_deref())?;
    for (id, c) in set.classes().iter().enumerate() {
        let n = set.templates().iter().filter(|(k, _)| *k == id).count();
        println!("{id:3}  {c}  ({n} templates)");
    }
    Ok(ExitCode::SUCCESS)
}

fn export_builtin(dir: &Path) -> anyhow::Result<ExitCode> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    for class in builtin::CLASSES {
        let g =
            builtin::gesture(class).with_context(|| format!("no built-in shape for {class}"))?;
        let path = dir.join(format!("{class}01.xml"));
        std::fs::write(&path, xml::to_xml(&format!("{class}01"), None, None, &g))
            .with_context(|| format!("writing {}", path.display()))?;
    }
    println!(
        "wrote {} templates to {}",
        builtin::CLASSES.len(),
        dir.display()
    );
    Ok(ExitCode::SUCCESS)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn points_from_text_split_strokes_and_name_bad_lines() {
        let g = read_points("0 0\n1 1 10\n\n2 2 20 0.5\n3,3\n".as_bytes(), "t").unwrap_or_default();
        assert_eq!(g.len(), 2);
        assert_eq!(g[1][0].pressure, Some(0.5));
        let e = read_points("0 0\n1 x\n".as_bytes(), "t")
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default();
        assert!(e.starts_with("t:2:"), "{e}");
    }
}

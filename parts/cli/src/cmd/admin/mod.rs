//! `mca admin ...`: inspect and tune a running system (MCA2's mcabrowser) from a second terminal.

use std::collections::BTreeMap;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use mca_admin::{Admin, Path};
use serde_json::Value;

use crate::system::default_prefix;

mod top;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// iceoryx2 service prefix of the system (default: $MCA_PREFIX or "mca").
    #[arg(long, global = true)]
    prefix: Option<String>,
    /// JSON output for scripts.
    #[arg(long, global = true)]
    json: bool,
    #[command(subcommand)]
    what: What,
}

#[derive(clap::Subcommand, Debug)]
enum What {
    /// The parts alive on this host and, through the bridge, on the other hosts: name, pid,
    /// state, host, threads and cycle times.
    Ls,
    /// The live hierarchy parts > groups > modules with all edges.
    Graph {
        /// text, dot, json or mermaid.
        #[arg(long, default_value = "text")]
        format: String,
    },
    /// Current values of a module's edges (MODULE, MODULE.EDGE, MODULE.EDGE.ELEMENT) and its parameters.
    Show { path: String },
    /// Stream values until Ctrl-C.
    Watch {
        path: String,
        /// Updates per second.
        #[arg(long, default_value_t = 5.0)]
        hz: f64,
        /// Stop after this many updates (default: until Ctrl-C).
        #[arg(long)]
        count: Option<u64>,
    },
    /// Change a parameter at run time: `mca admin set pid.kp 55`.
    Set { path: String, value: String },
    /// Timing table for every thread of every part.
    Stats,
    /// Blackboards of the running system: `bb ls`, `bb show NAME`.
    Bb {
        #[command(subcommand)]
        what: Bb,
    },
    /// A live terminal view of parts, threads, timing and values; q quits.
    Top {
        /// Modules whose values to show (default: the first few).
        #[arg(long)]
        module: Vec<String>,
        /// Stop after this many seconds (for scripted use).
        #[arg(long)]
        seconds: Option<f64>,
    },
}

#[derive(clap::Subcommand, Debug)]
enum Bb {
    /// Every blackboard with size, version, age, writers and readers.
    Ls,
    /// One blackboard.
    Show { name: String },
}

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let prefix = args.prefix.clone().unwrap_or_else(default_prefix);
    let admin = Admin::new(&prefix)?;
    match args.what {
        What::Ls => ls(&admin, args.json),
        What::Graph { format } => graph(&admin, &format),
        What::Show { path } => show(&admin, &path, args.json),
        What::Watch { path, hz, count } => watch(&admin, &path, hz, count, args.json),
        What::Set { path, value } => set(&admin, &path, &value, args.json),
        What::Stats => stats(&admin, args.json),
        What::Top { module, seconds } => top::run(&admin, &module, seconds),
        What::Bb { what } => blackboards(&prefix, what, args.json),
    }
}

fn ls(admin: &Admin, json: bool) -> anyhow::Result<ExitCode> {
    // Other hosts' parts come from this host's bridge, marked `remote` and with their host.
    let parts = admin.all_parts();
    if json {
        println!("{}", serde_json::to_string_pretty(&parts)?);
        return Ok(ExitCode::SUCCESS);
    }
    if parts.is_empty() {
        println!("no parts running (is a system launched with this --prefix?)");
        return Ok(ExitCode::FAILURE);
    }
    println!(
        "{:<16} {:>8}  {:<14} {:<10} threads",
        "PART", "PID", "STATE", "HOST"
    );
    for p in &parts {
        let threads: Vec<String> = p
            .threads
            .iter()
            .map(|t| {
                format!(
                    "{} {}",
                    t["name"].as_str().unwrap_or("?"),
                    t["cycle"].as_str().unwrap_or("?")
                )
            })
            .collect();
        println!(
            "{:<16} {:>8}  {:<14} {:<10} {}",
            p.name,
            p.pid,
            p.state,
            p.host.as_deref().unwrap_or("local"),
            threads.join(", ")
        );
    }
    Ok(ExitCode::SUCCESS)
}

fn graph(admin: &Admin, format: &str) -> anyhow::Result<ExitCode> {
    let (g, parts) = admin.graph()?;
    let mut states = BTreeMap::new();
    for p in g["parts"].as_array().into_iter().flatten() {
        let name = p["name"].as_str().unwrap_or_default().to_string();
        let state = match parts.iter().find(|l| l.name == name) {
            Some(l) if l.state == "running" => format!("running pid {}", l.pid),
            Some(l) => format!("{} pid {}", l.state, l.pid),
            None => "not running".to_string(),
        };
        states.insert(name, state);
    }
    let asker = parts
        .iter()
        .find(|p| p.state == "running")
        .map(|p| p.name.clone())
        .unwrap_or_default();
    let drawn = admin.call(
        &asker,
        &mca_runtime::admin::AdminRequest::Render {
            format: format.to_string(),
            states,
        },
    )?;
    print!("{}", drawn.as_str().unwrap_or_default());
    Ok(ExitCode::SUCCESS)
}

fn print_edges(v: &Value) {
    let module = v["module"].as_str().unwrap_or("?");
    for (edge, elems) in v["edges"].as_object().into_iter().flatten() {
        let Some(elems) = elems.as_array() else {
            continue;
        };
        if elems.is_empty() {
            continue;
        }
        println!("{module}.{edge}");
        for e in elems {
            print_element(e);
        }
    }
}

fn print_element(e: &Value) {
    let unit = e["unit"]
        .as_str()
        .map(|u| format!(" {u}"))
        .unwrap_or_default();
    let stale = if e["stale"].as_bool() == Some(true) {
        "  (stale)"
    } else {
        ""
    };
    println!(
        "  {:<20} {:>14.6}{unit}{stale}",
        e["name"].as_str().unwrap_or("?"),
        e["value"].as_f64().unwrap_or(f64::NAN)
    );
}

fn show(admin: &Admin, path: &str, json: bool) -> anyhow::Result<ExitCode> {
    let p = Path::parse(path).map_err(anyhow::Error::msg)?;
    if let Some(param) = &p.param {
        let params = admin.params(&p.module)?;
        let found = params["params"]
            .as_array()
            .into_iter()
            .flatten()
            .find(|x| x["name"] == param.as_str())
            .cloned();
        let Some(found) = found else {
            anyhow::bail!(
                "'{path}': no edge or parameter '{param}' in module '{}'",
                p.module
            );
        };
        if json {
            println!("{found}");
        } else {
            print_params(&[found]);
        }
        return Ok(ExitCode::SUCCESS);
    }
    let values = admin.values(&p)?;
    if json {
        let mut out = values.clone();
        if p.edge.is_none() {
            out["params"] = admin.params(&p.module)?["params"].clone();
        }
        println!("{}", serde_json::to_string_pretty(&out)?);
        return Ok(ExitCode::SUCCESS);
    }
    if p.element.is_some() {
        println!("{}.{}", p.module, values["edge"].as_str().unwrap_or("?"));
        print_element(&values["element"]);
    } else {
        // Known by now (the values came from it); a remote part is named with its host.
        let host = match admin.place_of(&p.module) {
            Ok(mca_admin::Place { host: Some(h), .. }) => format!(" on host {h}"),
            _ => String::new(),
        };
        println!(
            "module {} (part {}{host})",
            p.module,
            values["part"].as_str().unwrap_or("?")
        );
        print_edges(&values);
        if p.edge.is_none() {
            let params = admin.params(&p.module)?;
            if let Some(list) = params["params"].as_array().filter(|l| !l.is_empty()) {
                println!("{}: parameters", p.module);
                print_params(list);
            }
        }
    }
    Ok(ExitCode::SUCCESS)
}

fn print_params(list: &[Value]) {
    for x in list {
        let range = match (x["min"].as_f64(), x["max"].as_f64()) {
            (Some(a), Some(b)) => format!(" [{a}, {b}]"),
            _ => String::new(),
        };
        let fixed = if x["runtime"].as_bool() == Some(false) {
            ", fixed at start"
        } else {
            ""
        };
        println!(
            "  {:<20} = {:<12} ({}{range}, default {}{fixed}) {}",
            x["name"].as_str().unwrap_or("?"),
            x["value"],
            x["type"].as_str().unwrap_or("?"),
            x["default"],
            x["doc"].as_str().unwrap_or("")
        );
    }
}

fn watch(
    admin: &Admin,
    path: &str,
    hz: f64,
    count: Option<u64>,
    json: bool,
) -> anyhow::Result<ExitCode> {
    let p = Path::parse(path).map_err(anyhow::Error::msg)?;
    let period = Duration::from_secs_f64(1.0 / hz.clamp(0.1, 50.0));
    let started = Instant::now();
    let mut n = 0;
    loop {
        let v = admin.values(&p)?;
        let t = started.elapsed().as_secs_f64();
        if json {
            println!("{}", serde_json::json!({ "t": t, "values": v }));
        } else {
            let mut cells = Vec::new();
            let mut push = |edge: &str, e: &Value| {
                let stale = if e["stale"].as_bool() == Some(true) {
                    "(stale)"
                } else {
                    ""
                };
                cells.push(format!(
                    "{edge}.{}={:.4}{stale}",
                    e["name"].as_str().unwrap_or("?"),
                    e["value"].as_f64().unwrap_or(f64::NAN)
                ));
            };
            if p.element.is_some() {
                push(v["edge"].as_str().unwrap_or("?"), &v["element"]);
            } else {
                for (edge, elems) in v["edges"].as_object().into_iter().flatten() {
                    for e in elems.as_array().into_iter().flatten() {
                        push(edge, e);
                    }
                }
            }
            println!("{t:8.2}s  {}", cells.join("  "));
        }
        n += 1;
        if count.is_some_and(|c| n >= c) {
            return Ok(ExitCode::SUCCESS);
        }
        std::thread::sleep(period);
    }
}

fn set(admin: &Admin, path: &str, value: &str, json: bool) -> anyhow::Result<ExitCode> {
    let p = Path::parse(path).map_err(anyhow::Error::msg)?;
    let Some(param) = &p.param else {
        anyhow::bail!(
            "'{path}' names an edge; set takes MODULE.PARAMETER (see `mca admin show {}`)",
            p.module
        );
    };
    match admin.set(&p.module, param, value) {
        Ok(v) => {
            if json {
                println!("{v}");
            } else {
                println!("{}.{param} = {}", p.module, v["value"]);
            }
            Ok(ExitCode::SUCCESS)
        }
        Err(e) => {
            eprintln!("error: {path}: {e}");
            Ok(ExitCode::FAILURE)
        }
    }
}

fn board_json(b: &mca_blackboard::BoardInfo) -> Value {
    serde_json::json!({
        "name": b.name, "size": b.size, "version": b.version,
        "age_ms": b.age.map(|a| a.as_secs_f64() * 1e3), "writers": b.writers, "readers": b.readers,
    })
}

fn blackboards(prefix: &str, what: Bb, json: bool) -> anyhow::Result<ExitCode> {
    let set = mca_blackboard::BlackboardSet::new(prefix)?;
    let wait = Duration::from_millis(300);
    let boards = match what {
        Bb::Ls => set
            .list()?
            .iter()
            .map(|n| set.peek(n, wait))
            .collect::<Result<Vec<_>, _>>()?,
        Bb::Show { name } => vec![set.peek(&name, wait)?],
    };
    if json {
        println!(
            "{}",
            serde_json::to_string_pretty(&boards.iter().map(board_json).collect::<Vec<_>>())?
        );
        return Ok(ExitCode::SUCCESS);
    }
    if boards.is_empty() {
        println!("no blackboards under prefix '{prefix}'");
    } else {
        println!(
            "{:<20} {:>10} {:>10} {:>10} {:>8} {:>8}",
            "BLACKBOARD", "BYTES", "VERSION", "AGE ms", "WRITERS", "READERS"
        );
    }
    for b in &boards {
        let opt = |v: Option<String>| v.unwrap_or_else(|| "-".into());
        println!(
            "{:<20} {:>10} {:>10} {:>10} {:>8} {:>8}",
            b.name,
            opt(b.size.map(|s| s.to_string())),
            opt(b.version.map(|v| v.to_string())),
            opt(b.age.map(|a| format!("{:.1}", a.as_secs_f64() * 1e3))),
            b.writers,
            b.readers
        );
    }
    Ok(ExitCode::SUCCESS)
}

fn stats(admin: &Admin, json: bool) -> anyhow::Result<ExitCode> {
    let all = admin.stats();
    if json {
        let list: Vec<Value> = all
            .iter()
            .map(|(p, s)| {
                let mut o = serde_json::json!({ "part": p.name, "state": p.state, "host": p.host, "remote": p.remote });
                match s {
                    Ok(v) => o["threads"] = v.clone(),
                    Err(e) => o["error"] = e.to_string().into(),
                }
                o
            })
            .collect();
        println!("{}", serde_json::to_string_pretty(&list)?);
        return Ok(ExitCode::SUCCESS);
    }
    println!(
        "{:<18} {:<8} {:>9} {:>10} {:>9} {:>9} {:>9} {:>9} {:>9} {:>9} {:>8}",
        "PART",
        "THREAD",
        "CYCLE",
        "CYCLES",
        "RATE Hz",
        "LAST us",
        "MEAN us",
        "MAX us",
        "LATE p50",
        "LATE p99",
        "OVERRUNS"
    );
    for (p, s) in &all {
        // Another host's part is named with its host, as `mca admin ls` marks it.
        let name = match (&p.host, p.remote) {
            (Some(h), true) => format!("{}@{h}", p.name),
            _ => p.name.clone(),
        };
        match s {
            Ok(v) => {
                for t in v.as_array().into_iter().flatten() {
                    let f = |k: &str| t[k].as_f64().unwrap_or(f64::NAN);
                    let cycle = if f("cycle_us") > 0.0 {
                        format!("{:.0}us", f("cycle_us"))
                    } else {
                        "input".into()
                    };
                    println!(
                        "{:<18} {:<8} {:>9} {:>10} {:>9.1} {:>9.1} {:>9.1} {:>9.1} {:>9.1} {:>9.1} {:>8}",
                        name,
                        t["thread"].as_str().unwrap_or("?"),
                        cycle,
                        t["cycles"],
                        f("rate_hz"),
                        f("last_exec_us"),
                        f("mean_exec_us"),
                        f("max_exec_us"),
                        f("lateness_p50_us"),
                        f("lateness_p99_us"),
                        t["overruns"]
                    );
                }
            }
            Err(_) => println!("{:<18} {}", name, p.state),
        }
    }
    Ok(ExitCode::SUCCESS)
}

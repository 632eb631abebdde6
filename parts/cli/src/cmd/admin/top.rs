//! `mca admin top`: a live terminal view of parts, threads, timing and selected values.

use std::process::ExitCode;
use std::time::{Duration, Instant};

use mca_admin::{Admin, Path};
use ratatui::Frame;
use ratatui::crossterm::event::{self, Event, KeyCode, KeyEventKind};
use ratatui::layout::{Constraint, Layout};
use ratatui::style::{Color, Modifier, Style};
use ratatui::widgets::{Block, Borders, Cell, Paragraph, Row, Table};

/// How often the screen refreshes.
const REFRESH: Duration = Duration::from_millis(250);

struct Snapshot {
    threads: Vec<[String; 9]>,
    values: Vec<[String; 3]>,
    parts: usize,
}

fn gather(admin: &Admin, modules: &[String]) -> Snapshot {
    let mut threads = Vec::new();
    let stats = admin.stats();
    let parts = stats.len();
    for (p, s) in &stats {
        match s {
            Ok(v) => {
                for t in v.as_array().into_iter().flatten() {
                    let f = |k: &str| t[k].as_f64().unwrap_or(f64::NAN);
                    threads.push([
                        p.name.clone(),
                        t["thread"].as_str().unwrap_or("?").to_string(),
                        if f("cycle_us") > 0.0 {
                            format!("{:.0} us", f("cycle_us"))
                        } else {
                            "input".into()
                        },
                        format!("{:.1}", f("rate_hz")),
                        format!("{:.1}", f("mean_exec_us")),
                        format!("{:.1}", f("max_exec_us")),
                        format!("{:.1}", f("lateness_p99_us")),
                        t["overruns"].to_string(),
                        p.state.clone(),
                    ]);
                }
            }
            Err(_) => threads.push([
                p.name.clone(),
                "-".into(),
                "-".into(),
                "-".into(),
                "-".into(),
                "-".into(),
                "-".into(),
                "-".into(),
                p.state.clone(),
            ]),
        }
    }
    let mut values = Vec::new();
    for m in modules {
        let Ok(path) = Path::parse(m) else { continue };
        match admin.values(&path) {
            Ok(v) => {
                for (edge, elems) in v["edges"].as_object().into_iter().flatten() {
                    for e in elems.as_array().into_iter().flatten() {
                        let stale = if e["stale"].as_bool() == Some(true) {
                            "stale"
                        } else {
                            ""
                        };
                        values.push([
                            format!(
                                "{}.{edge}.{}",
                                path.module,
                                e["name"].as_str().unwrap_or("?")
                            ),
                            format!("{:.5}", e["value"].as_f64().unwrap_or(f64::NAN)),
                            stale.to_string(),
                        ]);
                    }
                }
            }
            Err(e) => values.push([m.clone(), String::new(), e.to_string()]),
        }
    }
    Snapshot {
        threads,
        values,
        parts,
    }
}

fn draw(f: &mut Frame, s: &Snapshot, prefix: &str) {
    let [title, threads, values] = Layout::vertical([
        Constraint::Length(1),
        Constraint::Length(s.threads.len() as u16 + 3),
        Constraint::Min(3),
    ])
    .areas(f.area());
    f.render_widget(
        Paragraph::new(format!(
            "mca admin top — {} part(s) under prefix '{prefix}' — q quits",
            s.parts
        ))
        .style(Style::new().add_modifier(Modifier::BOLD)),
        title,
    );
    let header = Row::new([
        "PART", "THREAD", "CYCLE", "RATE Hz", "MEAN us", "MAX us", "LATE p99", "OVERRUNS", "STATE",
    ])
    .style(Style::new().fg(Color::Yellow));
    let rows = s.threads.iter().map(|r| {
        let style = if r[8] == "running" {
            Style::new()
        } else {
            Style::new().fg(Color::Red)
        };
        Row::new(r.iter().cloned().map(Cell::from)).style(style)
    });
    let widths = [
        Constraint::Length(14),
        Constraint::Length(8),
        Constraint::Length(9),
        Constraint::Length(9),
        Constraint::Length(9),
        Constraint::Length(9),
        Constraint::Length(9),
        Constraint::Length(9),
        Constraint::Min(8),
    ];
    f.render_widget(
        Table::new(rows, widths)
            .header(header)
            .block(Block::default().borders(Borders::ALL).title("threads")),
        threads,
    );
    let rows = s
        .values
        .iter()
        .map(|r| Row::new(r.iter().cloned().map(Cell::from)));
    let widths = [
        Constraint::Length(40),
        Constraint::Length(16),
        Constraint::Min(6),
    ];
    f.render_widget(
        Table::new(rows, widths)
            .header(Row::new(["ELEMENT", "VALUE", ""]).style(Style::new().fg(Color::Yellow)))
            .block(Block::default().borders(Borders::ALL).title("values")),
        values,
    );
}

pub fn run(admin: &Admin, modules: &[String], seconds: Option<f64>) -> anyhow::Result<ExitCode> {
    let modules: Vec<String> = if modules.is_empty() {
        admin
            .modules()
            .map(|modules| {
                modules
                    .iter()
                    .take(3)
                    .filter_map(|m| m["name"].as_str().map(str::to_string))
                    .collect()
            })
            .unwrap_or_default()
    } else {
        modules.to_vec()
    };
    let prefix = std::env::var("MCA_PREFIX").unwrap_or_default();
    let mut terminal = ratatui::init();
    let started = Instant::now();
    let result: anyhow::Result<()> = (|| loop {
        let snap = gather(admin, &modules);
        terminal.draw(|f| draw(f, &snap, &prefix))?;
        if event::poll(REFRESH)?
            && let Event::Key(k) = event::read()?
            && k.kind == KeyEventKind::Press
            && matches!(k.code, KeyCode::Char('q') | KeyCode::Esc)
        {
            return Ok(());
        }
        if seconds.is_some_and(|s| started.elapsed().as_secs_f64() > s) {
            return Ok(());
        }
    })();
    ratatui::restore();
    result?;
    Ok(ExitCode::SUCCESS)
}

//! A drawing pad in the terminal for `mca launch --interactive`: the mouse is a finger on the
//! simulated DSAMOD-6. Pressing, dragging and releasing send `touch`, `move` and `lift` requests
//! to the pad module, so the frames go through the whole tactile chain like a real touch; the
//! pad shows the frames the sensor actually produces.

use std::time::{Duration, Instant};

use mca_admin::Admin;
use ratatui::crossterm::event::{
    self, DisableMouseCapture, EnableMouseCapture, Event, KeyCode, KeyEventKind, MouseButton,
    MouseEventKind,
};
use ratatui::crossterm::execute;
use ratatui::layout::Rect;
use ratatui::style::{Color, Style};
use ratatui::text::{Line, Span};
use ratatui::widgets::{Block, Borders, Paragraph};

const FINGERS: [&str; 5] = ["thumb", "index", "middle", "ring", "little"];
/// Terminal characters per sensor cell, across and down.
const CW: u16 = 4;
const CH: u16 = 2;

struct Geometry {
    rows: usize,
    cols: usize,
}

fn geometry(admin: &Admin, pad: &str) -> Geometry {
    let get = |n: &str, d: usize| {
        admin
            .params(pad)
            .ok()
            .and_then(|v| {
                v["params"]
                    .as_array()
                    .and_then(|ps| ps.iter().find(|p| p["name"] == n).cloned())
            })
            .and_then(|p| p["value"].as_f64())
            .map_or(d, |v| v as usize)
    };
    Geometry {
        rows: get("rows", 12),
        cols: get("cols", 16),
    }
}

/// The current frame, row-major, from the pad's sensor output (`cRR_CC` elements or the first
/// rows x cols values).
fn frame(admin: &Admin, pad: &str, g: &Geometry) -> Vec<f64> {
    let Ok(path) = mca_admin::Path::parse(&format!("{pad}.sensor_out")) else {
        return Vec::new();
    };
    admin
        .values(&path)
        .ok()
        .and_then(|v| v["edges"]["sensor_out"].as_array().cloned())
        .map(|els| {
            els.iter()
                .take(g.rows * g.cols)
                .map(|e| e["value"].as_f64().unwrap_or(0.0))
                .collect()
        })
        .unwrap_or_default()
}

pub fn draw(admin: &Admin, pad: &str) -> anyhow::Result<String> {
    let g = geometry(admin, pad);
    let mut terminal = ratatui::init();
    execute!(std::io::stdout(), EnableMouseCapture)?;
    let result = run(admin, pad, &g, &mut terminal);
    let _ = execute!(std::io::stdout(), DisableMouseCapture);
    ratatui::restore();
    result
}

fn run(
    admin: &Admin,
    pad: &str,
    g: &Geometry,
    terminal: &mut ratatui::DefaultTerminal,
) -> anyhow::Result<String> {
    let mut finger = 2usize;
    let mut down = false;
    let mut sent = 0u64;
    let mut last_answer = String::new();
    let mut last_move = Instant::now();
    let mut area = Rect::default();
    loop {
        let cells = frame(admin, pad, g);
        terminal.draw(|f| {
            let full = f.area();
            area = Rect {
                x: full.x,
                y: full.y,
                width: (g.cols as u16 * CW + 2).min(full.width),
                height: (g.rows as u16 * CH + 2).min(full.height.saturating_sub(3)),
            };
            let mut lines = Vec::new();
            for r in 0..g.rows {
                for _ in 0..CH {
                    let spans: Vec<Span> = (0..g.cols)
                        .map(|c| {
                            let v = cells.get(r * g.cols + c).copied().unwrap_or(0.0);
                            let level = (v / 4095.0 * 255.0).clamp(0.0, 255.0) as u8;
                            Span::styled(
                                " ".repeat(CW as usize),
                                Style::default().bg(Color::Rgb(level, level / 3, 255 - level)),
                            )
                        })
                        .collect();
                    lines.push(Line::from(spans));
                }
            }
            f.render_widget(
                Paragraph::new(lines).block(
                    Block::default()
                        .borders(Borders::ALL)
                        .title(format!(" pad {pad}: finger {} ", FINGERS[finger])),
                ),
                area,
            );
            let help = Rect {
                x: full.x,
                y: area.y + area.height,
                width: full.width,
                height: 3.min(full.height.saturating_sub(area.height)),
            };
            f.render_widget(
                Paragraph::new(vec![
                    Line::from("drag with the mouse to touch; 1-5 thumb..little finger; q or Esc to go back"),
                    Line::from(format!("{sent} request(s); last answer: {last_answer}")),
                ]),
                help,
            );
        })?;
        if !event::poll(Duration::from_millis(40))? {
            continue;
        }
        let send = |text: String, sent: &mut u64, last: &mut String| {
            *sent += 1;
            *last = match admin.request(pad, &text) {
                Ok(a) => a,
                Err(e) => format!("error: {e}"),
            };
        };
        match event::read()? {
            Event::Key(k) if k.kind == KeyEventKind::Press => match k.code {
                KeyCode::Char('q') | KeyCode::Esc => {
                    if down {
                        send(
                            format!("lift {}", FINGERS[finger]),
                            &mut sent,
                            &mut last_answer,
                        );
                    }
                    return Ok(format!("pad closed after {sent} request(s)"));
                }
                KeyCode::Char(c @ '1'..='5') if !down => finger = (c as u8 - b'1') as usize,
                _ => {}
            },
            Event::Mouse(m) => {
                let inside = m.column > area.x
                    && m.row > area.y
                    && m.column < area.x + area.width - 1
                    && m.row < area.y + area.height - 1;
                let x = f64::from(m.column - area.x.min(m.column)).max(1.0) - 1.0;
                let y = f64::from(m.row - area.y.min(m.row)).max(1.0) - 1.0;
                // Cell coordinates: column across, row down, centre of a cell at .5.
                let (cx, cy) = (x / f64::from(CW), y / f64::from(CH));
                let f = FINGERS[finger];
                match m.kind {
                    MouseEventKind::Down(MouseButton::Left) if inside => {
                        down = true;
                        send(
                            format!("touch {f} {cx:.2} {cy:.2}"),
                            &mut sent,
                            &mut last_answer,
                        );
                    }
                    // The pad samples at its frame rate; more requests would only queue.
                    MouseEventKind::Drag(MouseButton::Left)
                        if down && inside && last_move.elapsed() >= Duration::from_millis(15) =>
                    {
                        last_move = Instant::now();
                        send(
                            format!("move {f} {cx:.2} {cy:.2}"),
                            &mut sent,
                            &mut last_answer,
                        );
                    }
                    MouseEventKind::Up(MouseButton::Left) if down => {
                        down = false;
                        send(format!("lift {f}"), &mut sent, &mut last_answer);
                    }
                    _ => {}
                }
            }
            _ => {}
        }
    }
}

//! The figures of thesis 5.9 from a RUN file: intention probabilities raw and after each step
//! (Figs 5.12, 5.14, 5.16), possible intentions, action tendencies and the selected action with
//! PE_Flag (Figs 5.13, 5.15, 5.17). SVG or PNG by the output's extension.
//!
//! Text needs a TrueType font: the first of `$MCA_FONT` and a few usual system paths
//! (DejaVu Sans, Liberation Sans, Arial) that exists is used.

use std::path::Path;
use std::sync::OnceLock;

use plotters::coord::Shift;
use plotters::prelude::*;

/// A RUN file could not be read or drawn.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{0}")]
pub struct PlotError(pub String);

/// Which panels to draw.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Figure {
    /// Every panel, top to bottom.
    All,
    /// Raw, filtered, a-posteriori and possible intentions (Figs 5.12, 5.14, 5.16).
    Intentions,
    /// Possible intentions, accumulated tendencies, selected action (Figs 5.13, 5.15, 5.17).
    Actions,
}

/// The columns of a RUN file the plots use.
#[derive(Debug, Clone, PartialEq)]
pub struct RunData {
    pub intentions: Vec<String>,
    pub actions: Vec<String>,
    pub t: Vec<f64>,
    /// Per group (raw, filtered, posterior, possible): `[cycle][intention]`.
    pub raw: Vec<Vec<f64>>,
    pub filtered: Vec<Vec<f64>>,
    pub posterior: Vec<Vec<f64>>,
    pub possible: Vec<Vec<f64>>,
    /// `[cycle][action]`.
    pub tendency: Vec<Vec<f64>>,
    pub accumulated: Vec<Vec<f64>>,
    pub selected: Vec<Option<usize>>,
    pub executing: Vec<Option<usize>>,
    pub pe_flag: Vec<bool>,
    /// The action reported done in a cycle, if any.
    pub done: Vec<Option<usize>>,
}

impl RunData {
    pub fn read(path: &Path) -> Result<RunData, PlotError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| PlotError(format!("{}: cannot read: {e}", path.display())))?;
        RunData::parse(&text, &path.display().to_string())
    }

    pub fn parse(text: &str, file: &str) -> Result<RunData, PlotError> {
        let err = |line: usize, m: String| PlotError(format!("{file}:{line}: {m}"));
        let mut lines = text
            .lines()
            .enumerate()
            .filter(|(_, l)| !l.trim().is_empty());
        let Some((_, header)) = lines.next() else {
            return Err(err(1, "empty RUN file".into()));
        };
        let cols: Vec<&str> = header.split(',').map(str::trim).collect();
        let group = |prefix: &str| -> (Vec<String>, Vec<usize>) {
            cols.iter()
                .enumerate()
                .filter_map(|(i, c)| c.strip_prefix(prefix).map(|n| (n.to_string(), i)))
                .unzip()
        };
        let (intentions, raw_i) = group("raw_");
        let (_, filt_i) = group("filtered_");
        let (_, post_i) = group("posterior_");
        let (_, poss_i) = group("possible_");
        let (actions, tend_i) = group("tendency_");
        let (_, acc_i) = group("accumulated_");
        let col = |name: &str| {
            cols.iter()
                .position(|c| *c == name)
                .ok_or_else(|| err(1, format!("no column `{name}`: not a RUN file")))
        };
        let (t_i, sel_i, pe_i) = (col("t")?, col("selected_action")?, col("pe_flag")?);
        let exe_i = cols.iter().position(|c| *c == "executing_action");
        let ev_i = cols.iter().position(|c| *c == "event");
        let n = intentions.len();
        if n == 0
            || [&filt_i, &post_i, &poss_i].iter().any(|g| g.len() != n)
            || acc_i.len() != actions.len()
        {
            return Err(err(1, "the raw_/filtered_/posterior_/possible_ or tendency_/accumulated_ columns do not match".into()));
        }
        let mut d = RunData {
            intentions,
            actions,
            t: vec![],
            raw: vec![],
            filtered: vec![],
            posterior: vec![],
            possible: vec![],
            tendency: vec![],
            accumulated: vec![],
            selected: vec![],
            executing: vec![],
            pe_flag: vec![],
            done: vec![],
        };
        for (i, l) in lines {
            let ln = i + 1;
            let f: Vec<&str> = l.split(',').map(str::trim).collect();
            if f.len() != cols.len() {
                return Err(err(
                    ln,
                    format!("expected {} fields, got {}", cols.len(), f.len()),
                ));
            }
            let num = |k: usize| -> Result<f64, PlotError> {
                f[k].parse::<f64>()
                    .ok()
                    .filter(|v| v.is_finite())
                    .ok_or_else(|| err(ln, format!("{}: `{}` is not a number", cols[k], f[k])))
            };
            let nums = |idx: &[usize]| idx.iter().map(|k| num(*k)).collect::<Result<Vec<_>, _>>();
            let action = |s: &str| -> Result<Option<usize>, PlotError> {
                if s.is_empty() {
                    return Ok(None);
                }
                d_actions_index(&cols, s)
                    .map(Some)
                    .ok_or_else(|| err(ln, format!("unknown action `{s}`")))
            };
            d.t.push(num(t_i)?);
            d.raw.push(nums(&raw_i)?);
            d.filtered.push(nums(&filt_i)?);
            d.posterior.push(nums(&post_i)?);
            d.possible.push(nums(&poss_i)?);
            d.tendency.push(nums(&tend_i)?);
            d.accumulated.push(nums(&acc_i)?);
            d.selected.push(action(f[sel_i])?);
            d.executing.push(match exe_i {
                Some(k) => action(f[k])?,
                None => None,
            });
            d.pe_flag.push(num(pe_i)? != 0.0);
            let done = ev_i.and_then(|k| {
                f[k].split("; ")
                    .find_map(|e| e.strip_prefix("done "))
                    .and_then(|a| d_actions_index(&cols, a))
            });
            d.done.push(done);
        }
        Ok(d)
    }
}

/// Index of action `name` among the `tendency_` columns.
fn d_actions_index(cols: &[&str], name: &str) -> Option<usize> {
    cols.iter()
        .filter_map(|c| c.strip_prefix("tendency_"))
        .position(|a| a == name)
}

const COLORS: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];
const GOLD: RGBColor = RGBColor(230, 180, 0);

fn color(i: usize) -> RGBColor {
    COLORS[i % COLORS.len()]
}

/// Registers a system TrueType font once; the plots need one for their text.
fn ensure_font() -> Result<(), PlotError> {
    static FONT: OnceLock<Result<(), String>> = OnceLock::new();
    FONT.get_or_init(|| {
        let mut candidates: Vec<String> = std::env::var("MCA_FONT").into_iter().collect();
        candidates.extend(
            [
                "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
                "/usr/share/fonts/TTF/DejaVuSans.ttf",
                "/usr/share/fonts/dejavu/DejaVuSans.ttf",
                "/usr/share/fonts/dejavu-sans-fonts/DejaVuSans.ttf",
                "/usr/share/fonts/truetype/liberation/LiberationSans-Regular.ttf",
                "/Library/Fonts/Arial.ttf",
                "C:\\Windows\\Fonts\\arial.ttf",
            ]
            .map(String::from),
        );
        for c in &candidates {
            if let Ok(bytes) = std::fs::read(c) {
                // The font registry wants 'static data; one font per process is leaked once.
                let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
                if plotters::style::register_font("sans-serif", FontStyle::Normal, bytes).is_ok() {
                    return Ok(());
                }
            }
        }
        Err(format!(
            "no TrueType font found for the plot text (tried {}); set MCA_FONT to a .ttf file",
            candidates.join(", ")
        ))
    })
    .clone()
    .map_err(PlotError)
}

/// Draws `data` into `out` (`.svg` or `.png`), limited to `[from, to]` seconds when given.
pub fn draw(
    data: &RunData,
    out: &Path,
    figure: Figure,
    from: Option<f64>,
    to: Option<f64>,
) -> Result<(), PlotError> {
    ensure_font()?;
    let lo = data.t.partition_point(|t| from.is_some_and(|f| *t < f));
    let hi = data.t.partition_point(|t| to.is_none_or(|e| *t <= e));
    if hi <= lo {
        return Err(PlotError("no cycles in the chosen time window".into()));
    }
    let panels = match figure {
        Figure::All => 7,
        Figure::Intentions => 4,
        Figure::Actions => 3,
    };
    let size = (1400, 60 + panels * 230);
    let ext = out
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    match ext.as_deref() {
        Some("svg") => render(
            SVGBackend::new(out, size).into_drawing_area(),
            data,
            figure,
            lo,
            hi,
        ),
        Some("png") => render(
            BitMapBackend::new(out, size).into_drawing_area(),
            data,
            figure,
            lo,
            hi,
        ),
        _ => Err(PlotError(format!(
            "{}: the extension must be .svg or .png",
            out.display()
        ))),
    }
}

fn pe<E: std::fmt::Debug>(e: E) -> PlotError {
    PlotError(format!("drawing failed: {e:?}"))
}

fn render<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    d: &RunData,
    figure: Figure,
    lo: usize,
    hi: usize,
) -> Result<(), PlotError>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE).map_err(pe)?;
    let (title, body) = root.split_vertically(50);
    let what = match figure {
        Figure::All => "Proactive execution",
        Figure::Intentions => "Progress of the intention probabilities",
        Figure::Actions => "Action tendencies and selected actions",
    };
    title
        .titled(
            &format!("{what}, t = {:.1} s .. {:.1} s", d.t[lo], d.t[hi - 1]),
            ("sans-serif", 24),
        )
        .map_err(pe)?;
    let kinds: &[Panel] = match figure {
        Figure::All => &[
            Panel::Raw,
            Panel::Filtered,
            Panel::Posterior,
            Panel::Possible,
            Panel::Tendency,
            Panel::Accumulated,
            Panel::Selected,
        ],
        Figure::Intentions => &[
            Panel::Raw,
            Panel::Filtered,
            Panel::Posterior,
            Panel::Possible,
        ],
        Figure::Actions => &[Panel::Possible, Panel::Accumulated, Panel::Selected],
    };
    let areas = body.split_evenly((kinds.len(), 1));
    for (area, kind) in areas.iter().zip(kinds) {
        let (chart, legend) = area.split_horizontally(area.dim_in_pixel().0 as i32 - 230);
        match kind {
            Panel::Selected => selected_panel(&chart, &legend, d, lo, hi)?,
            _ => line_panel(&chart, &legend, d, *kind, lo, hi)?,
        }
    }
    root.present().map_err(pe)
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Panel {
    Raw,
    Filtered,
    Posterior,
    Possible,
    Tendency,
    Accumulated,
    Selected,
}

fn line_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    legend: &DrawingArea<DB, Shift>,
    d: &RunData,
    kind: Panel,
    lo: usize,
    hi: usize,
) -> Result<(), PlotError>
where
    DB::ErrorType: 'static,
{
    let (title, series, names) = match kind {
        Panel::Raw => ("raw PDFI p(I)", &d.raw, &d.intentions),
        Panel::Filtered => ("after median and IIR filter", &d.filtered, &d.intentions),
        Panel::Posterior => (
            "a-posteriori PDFI (Bayesian filter)",
            &d.posterior,
            &d.intentions,
        ),
        Panel::Possible => ("possible intentions", &d.possible, &d.intentions),
        Panel::Tendency => ("action tendencies t(a)", &d.tendency, &d.actions),
        _ => (
            "accumulated action tendencies t_f(a)",
            &d.accumulated,
            &d.actions,
        ),
    };
    let y_max = series[lo..hi].iter().flatten().copied().fold(1.0, f64::max);
    let mut chart = ChartBuilder::on(area)
        .caption(title, ("sans-serif", 16))
        .margin(6)
        .x_label_area_size(22)
        .y_label_area_size(50)
        .build_cartesian_2d(d.t[lo]..d.t[hi - 1].max(d.t[lo] + 0.1), 0.0..y_max * 1.05)
        .map_err(pe)?;
    chart
        .configure_mesh()
        .x_labels(16)
        .y_labels(5)
        .light_line_style(WHITE.mix(0.0))
        .label_style(("sans-serif", 12))
        .draw()
        .map_err(pe)?;
    for (k, _) in names.iter().enumerate() {
        let pts = (lo..hi).map(|i| (d.t[i], series[i][k]));
        chart
            .draw_series(LineSeries::new(pts, color(k).stroke_width(1)))
            .map_err(pe)?;
    }
    draw_legend(
        legend,
        names
            .iter()
            .map(String::as_str)
            .enumerate()
            .map(|(k, n)| (n, color(k))),
    )
}

fn draw_legend<'a, DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    items: impl Iterator<Item = (&'a str, RGBColor)>,
) -> Result<(), PlotError>
where
    DB::ErrorType: 'static,
{
    for (i, (name, c)) in items.enumerate() {
        let y = 22 + i as i32 * 18;
        area.draw(&PathElement::new(vec![(6, y), (30, y)], c.stroke_width(3)))
            .map_err(pe)?;
        area.draw(&Text::new(
            name.to_string(),
            (36, y - 7),
            ("sans-serif", 13),
        ))
        .map_err(pe)?;
    }
    Ok(())
}

/// The bottom graph of Figs 5.13/5.15/5.17: the selected action as a step line over the action
/// axis, the executed action in grey, done reports as black dots, PE_Flag as a gold bar.
fn selected_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    legend: &DrawingArea<DB, Shift>,
    d: &RunData,
    lo: usize,
    hi: usize,
) -> Result<(), PlotError>
where
    DB::ErrorType: 'static,
{
    let m = d.actions.len();
    let level = |a: Option<usize>| a.map_or(0.0, |a| (a + 1) as f64);
    let names = d.actions.clone();
    let mut chart = ChartBuilder::on(area)
        .caption("selected action and PE_Flag", ("sans-serif", 16))
        .margin(6)
        .x_label_area_size(22)
        .y_label_area_size(160)
        .build_cartesian_2d(
            d.t[lo]..d.t[hi - 1].max(d.t[lo] + 0.1),
            -1.5..(m as f64 + 0.5),
        )
        .map_err(pe)?;
    let label = move |y: &f64| {
        let k = y.round();
        if (y - k).abs() > 1e-6 {
            return String::new();
        }
        match k as i64 {
            -1 => "PE_Flag".to_string(),
            0 => "no action".to_string(),
            k if k >= 1 && (k as usize) <= names.len() => names[k as usize - 1].clone(),
            _ => String::new(),
        }
    };
    chart
        .configure_mesh()
        .x_labels(16)
        .y_labels(m + 3)
        .y_label_formatter(&label)
        .light_line_style(WHITE.mix(0.0))
        .label_style(("sans-serif", 12))
        .draw()
        .map_err(pe)?;
    // PE_Flag runs as gold bars on the bottom line.
    let mut i = lo;
    while i < hi {
        if d.pe_flag[i] {
            let start = i;
            while i < hi && d.pe_flag[i] {
                i += 1;
            }
            let end = if i < hi { d.t[i] } else { d.t[hi - 1] };
            chart
                .draw_series(std::iter::once(Rectangle::new(
                    [(d.t[start], -1.35), (end, -0.65)],
                    GOLD.filled(),
                )))
                .map_err(pe)?;
        } else {
            i += 1;
        }
    }
    let steps = |f: &dyn Fn(usize) -> f64| {
        let mut pts = Vec::with_capacity(2 * (hi - lo));
        for i in lo..hi {
            let y = f(i);
            pts.push((d.t[i], y));
            pts.push((d.t[(i + 1).min(hi - 1)], y));
        }
        pts
    };
    chart
        .draw_series(LineSeries::new(
            steps(&|i| level(d.executing[i])),
            RGBColor(170, 170, 170).stroke_width(6),
        ))
        .map_err(pe)?;
    chart
        .draw_series(LineSeries::new(
            steps(&|i| level(d.selected[i])),
            color(0).stroke_width(2),
        ))
        .map_err(pe)?;
    chart
        .draw_series(
            (lo..hi)
                .filter_map(|i| d.done[i].map(|a| (d.t[i], level(Some(a)))))
                .map(|p| Circle::new(p, 4, BLACK.filled())),
        )
        .map_err(pe)?;
    draw_legend(
        legend,
        [
            ("selected (suggested)", color(0)),
            ("executing", RGBColor(170, 170, 170)),
            ("done reported", BLACK),
            ("PE_Flag", GOLD),
        ]
        .into_iter(),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    const RUN: &str = "t,raw_a,raw_b,filtered_a,filtered_b,posterior_a,posterior_b,possible_a,possible_b,\
tendency_x,accumulated_x,selected_action,pe_flag,instance,case,executing_action,event,phi,cutoff_hz\n\
0.0,0.9,0.1,0.9,0.1,0.9,0.1,0.9,0,1,0.9,x,0,1,2,,start x,0.1,0.8\n\
0.1,0.9,0.1,0.9,0.1,0.9,0.1,0.9,0,1,1.8,x,1,1,3,x,done x,0.1,0.8\n";

    #[test]
    fn run_file_is_read_by_column_name() -> Result<(), PlotError> {
        let d = RunData::parse(RUN, "r.csv")?;
        assert_eq!(d.intentions, ["a", "b"]);
        assert_eq!(d.actions, ["x"]);
        assert_eq!(d.selected, [Some(0), Some(0)]);
        assert_eq!(d.executing, [None, Some(0)]);
        assert_eq!(d.pe_flag, [false, true]);
        assert_eq!(d.done, [None, Some(0)]);
        assert_eq!(d.accumulated[1], [1.8]);
        Ok(())
    }

    #[test]
    fn bad_rows_name_the_line() {
        let bad = RUN.replace("\n0.1,0.9,", "\n0.1,zz,");
        let e = RunData::parse(&bad, "r.csv")
            .err()
            .map(|e| e.0)
            .unwrap_or_default();
        assert!(e.starts_with("r.csv:3: raw_a"), "{e}");
        let bad = RUN.replace(",x,1,1,3", ",y,1,1,3");
        assert!(RunData::parse(&bad, "r.csv").is_err());
    }

    #[test]
    fn draws_svg_and_png() -> Result<(), PlotError> {
        if ensure_font().is_err() {
            eprintln!("no system font: skipping the drawing test");
            return Ok(());
        }
        let d = RunData::parse(RUN, "r.csv")?;
        let dir = std::env::temp_dir().join(format!("mca-proactive-plot-{}", std::process::id()));
        std::fs::create_dir_all(&dir).map_err(|e| PlotError(e.to_string()))?;
        for name in ["f.svg", "f.png"] {
            let p = dir.join(name);
            draw(&d, &p, Figure::All, None, None)?;
            let len = std::fs::metadata(&p).map(|m| m.len()).unwrap_or(0);
            assert!(len > 1000, "{name} is {len} bytes");
        }
        assert!(draw(&d, &dir.join("f.jpg"), Figure::All, None, None).is_err());
        assert!(draw(&d, &dir.join("g.svg"), Figure::All, Some(5.0), None).is_err());
        let _ = std::fs::remove_dir_all(&dir);
        Ok(())
    }
}

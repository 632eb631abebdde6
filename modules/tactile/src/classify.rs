//! Multi-finger symbol classification (thesis 4.3.1, Table 4.1, Figs. 4.9-4.10): the functions
//! of Table 4.1 and the rules built on them.
//!
//! The figures of the symbols are missing from the thesis text, so the gestures are read from
//! their names and the one rule the text spells out (Rotate Up + Prismatic: all paths curves,
//! closer together at the end, all left turns, simultaneous contacts):
//!
//! | symbol | rule |
//! | --- | --- |
//! | prismatic grasp 2 / 5 | 2 / 5 simultaneous lines, closer together at the end |
//! | rotate up + prismatic | >= 2 left-turning curves, closer together at the end |
//! | rotate down + prismatic | >= 2 right-turning curves, closer together at the end |
//! | hook grasp | 4 parallel lines (one direction), spacing kept |
//! | pointing index finger | 1 finger held, 1 line moving away from it |
//! | release grasp | >= 2 lines, further apart at the end |
//! | turn back of hand down | >= 2 right-turning curves, spacing kept (a rotation) |
//! | home | 5 fingers held still |
//! | tablet grasp | 1 finger (thumb) held, 4 parallel lines |
//! | object | 1 finger held, 1 closed curve drawn around it |
//! | stop | one large contact (fist), axis a >= `stop_min_axis_mm` |

use crate::path::{Path, Symbol};
use crate::stroke::{PathFeatures, StrokeParams, Turn, features};

/// The symbols this recogniser knows. The discriminant is the id sent on module edges.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "snake_case")]
pub enum SymbolKind {
    /// Multi-finger input matching no rule.
    Unknown = 0,
    Prismatic2 = 1,
    Prismatic5 = 2,
    RotateUpPrismatic = 3,
    RotateDownPrismatic = 4,
    Hook = 5,
    Pointing = 6,
    Release = 7,
    TurnBackDown = 8,
    Home = 9,
    Tablet = 10,
    Object = 11,
    Stop = 12,
    /// One finger path: a character, vector or arc for handwriting or indirect control.
    SingleStroke = 13,
}

impl SymbolKind {
    /// Every multi-finger symbol of Figs. 4.9-4.10.
    pub const GESTURES: [SymbolKind; 12] = [
        SymbolKind::Prismatic2,
        SymbolKind::Prismatic5,
        SymbolKind::RotateUpPrismatic,
        SymbolKind::RotateDownPrismatic,
        SymbolKind::Hook,
        SymbolKind::Pointing,
        SymbolKind::Release,
        SymbolKind::TurnBackDown,
        SymbolKind::Home,
        SymbolKind::Tablet,
        SymbolKind::Object,
        SymbolKind::Stop,
    ];

    /// The name used on the command line and in JSON.
    pub fn name(self) -> &'static str {
        match self {
            SymbolKind::Unknown => "unknown",
            SymbolKind::Prismatic2 => "prismatic2",
            SymbolKind::Prismatic5 => "prismatic5",
            SymbolKind::RotateUpPrismatic => "rotate_up_prismatic",
            SymbolKind::RotateDownPrismatic => "rotate_down_prismatic",
            SymbolKind::Hook => "hook",
            SymbolKind::Pointing => "pointing",
            SymbolKind::Release => "release",
            SymbolKind::TurnBackDown => "turn_back_down",
            SymbolKind::Home => "home",
            SymbolKind::Tablet => "tablet",
            SymbolKind::Object => "object",
            SymbolKind::Stop => "stop",
            SymbolKind::SingleStroke => "single_stroke",
        }
    }

    pub fn from_name(name: &str) -> Option<SymbolKind> {
        Self::GESTURES
            .into_iter()
            .chain([SymbolKind::Unknown, SymbolKind::SingleStroke])
            .find(|k| k.name() == name)
    }

    pub fn id(self) -> u32 {
        self as u32
    }
}

/// Thresholds of the rules, with defaults found on the simulated DSAMOD-6.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClassifierParams {
    pub stroke: StrokeParams,
    /// `allAtSameTime`: paths start within this many seconds of each other. Default 0.3 s.
    pub same_time_s: f64,
    /// Directions within this angle count as one direction. Default 30 deg.
    pub direction_tol_deg: f64,
    /// `isSmaller` / `isBigger`: relative change of the finger spread. Default 0.15.
    pub spread_change: f64,
    /// A single contact at least this long (axis a) is a fist. Default 20 mm.
    pub stop_min_axis_mm: f64,
}

impl Default for ClassifierParams {
    fn default() -> ClassifierParams {
        ClassifierParams {
            stroke: StrokeParams::default(),
            same_time_s: 0.3,
            direction_tol_deg: 30.0,
            spread_change: 0.15,
            stop_min_axis_mm: 20.0,
        }
    }
}

/// The features of a whole symbol, sent with its id.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SymbolFeatures {
    /// Number of paths (fingers).
    pub fingers: usize,
    /// Mean of the paths' mean pressures, 0 to 1.
    pub pressure: f64,
    /// First touch to last lift, s.
    pub duration: f64,
    /// Mean path speed, mm/s.
    pub speed: f64,
    /// Mean path length, mm.
    pub length: f64,
    /// Direction of the mean displacement (start centroid to end centroid), radians
    /// counter-clockwise as seen from +x.
    pub direction: f64,
    /// Mean signed arc angle of the curved paths, radians (positive = left).
    pub arc_angle: f64,
    /// Mean distance of the start / end points from their centroid, mm.
    pub spread_start: f64,
    pub spread_end: f64,
    /// Largest contact size (axis a), mm.
    pub size: f64,
    /// Centroid of the start points, mm.
    pub x: f64,
    pub y: f64,
}

/// A classified symbol.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Recognition {
    pub kind: SymbolKind,
    pub features: SymbolFeatures,
    pub paths: Vec<PathFeatures>,
}

// ---- The functions of Table 4.1 ---------------------------------------------------------

/// `isLineSegment(path, factor)`: eq. 4.15 with k = `factor`.
pub fn is_line_segment(path: &Path, factor: f64) -> bool {
    crate::stroke::is_line_segment(&path.points, factor)
}

/// `isCurve(path, d)`: not a line and not held still, with the polygon split threshold `d` mm.
pub fn is_curve(path: &Path, params: &StrokeParams, d: f64) -> bool {
    get_pattern(
        path,
        &StrokeParams {
            dp_epsilon_mm: d,
            ..*params
        },
    )
    .is_curve()
}

/// `allAtSameTime(paths, t)`: every path starts within `t` seconds of the first one.
pub fn all_at_same_time(paths: &[Path], t: f64) -> bool {
    get_same_start_time_paths(paths, t).len() == paths.len()
}

/// `getSameTimePaths(paths, t)`: indices of the paths that start and end within `t` of the
/// earliest-starting path.
pub fn get_same_time_paths(paths: &[Path], t: f64) -> Vec<usize> {
    let Some(first) = paths
        .iter()
        .min_by(|a, b| a.start_t().total_cmp(&b.start_t()))
    else {
        return Vec::new();
    };
    (0..paths.len())
        .filter(|&i| {
            (paths[i].start_t() - first.start_t()).abs() <= t
                && (paths[i].end_t() - first.end_t()).abs() <= t
        })
        .collect()
}

/// `getSameStartTimePaths(paths, t)`: indices of the paths starting within `t` of the earliest.
pub fn get_same_start_time_paths(paths: &[Path], t: f64) -> Vec<usize> {
    let earliest = paths
        .iter()
        .map(Path::start_t)
        .fold(f64::INFINITY, f64::min);
    (0..paths.len())
        .filter(|&i| paths[i].start_t() - earliest <= t)
        .collect()
}

/// `getSameEndTimePaths(paths, t)`: indices of the paths ending within `t` of the latest.
pub fn get_same_end_time_paths(paths: &[Path], t: f64) -> Vec<usize> {
    let latest = paths
        .iter()
        .map(Path::end_t)
        .fold(f64::NEG_INFINITY, f64::max);
    (0..paths.len())
        .filter(|&i| latest - paths[i].end_t() <= t)
        .collect()
}

/// How two paths' directions relate.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RelativeDirection {
    Same,
    Opposite,
    Other,
}

/// `getRelativeDirection(path1, path2, val)`: same or opposite within `val` radians.
pub fn get_relative_direction(a: &PathFeatures, b: &PathFeatures, val: f64) -> RelativeDirection {
    let d = angle_diff(a.direction, b.direction);
    if d <= val {
        RelativeDirection::Same
    } else if d >= std::f64::consts::PI - val {
        RelativeDirection::Opposite
    } else {
        RelativeDirection::Other
    }
}

/// `getNumberOfOneDirection(paths, i, val)`: how many paths (path i included) run in the
/// direction of path i within `val` radians.
pub fn get_number_of_one_direction(paths: &[PathFeatures], i: usize, val: f64) -> usize {
    let Some(reference) = paths.get(i) else {
        return 0;
    };
    paths
        .iter()
        .filter(|p| get_relative_direction(reference, p, val) == RelativeDirection::Same)
        .count()
}

/// Mean distance of the paths' first (or last) points from their centroid, mm.
pub fn spread(paths: &[Path], at_end: bool) -> f64 {
    let pts: Vec<(f64, f64)> = paths
        .iter()
        .filter_map(|p| if at_end { p.last() } else { p.first() })
        .map(|p| (p.x, p.y))
        .collect();
    if pts.is_empty() {
        return 0.0;
    }
    let n = pts.len() as f64;
    let (cx, cy) = pts
        .iter()
        .fold((0.0, 0.0), |s, p| (s.0 + p.0 / n, s.1 + p.1 / n));
    pts.iter().map(|p| (p.0 - cx).hypot(p.1 - cy)).sum::<f64>() / n
}

/// `isSmaller(paths, val)`: the contacts are closer together at the end than at the start,
/// by more than the fraction `val` (a grasp).
pub fn is_smaller(paths: &[Path], val: f64) -> bool {
    spread(paths, true) < (1.0 - val) * spread(paths, false)
}

/// `isBigger(paths, val)`: further apart at the end by more than the fraction `val`.
pub fn is_bigger(paths: &[Path], val: f64) -> bool {
    spread(paths, true) > (1.0 + val) * spread(paths, false)
}

/// `isOnLine(paths, val)`: the start points lie within `val` mm of one straight line (fingers
/// side by side).
pub fn is_on_line(paths: &[Path], val: f64) -> bool {
    let pts: Vec<(f64, f64)> = paths
        .iter()
        .filter_map(Path::first)
        .map(|p| (p.x, p.y))
        .collect();
    if pts.len() < 3 {
        return true;
    }
    let n = pts.len() as f64;
    let (cx, cy) = pts
        .iter()
        .fold((0.0, 0.0), |s, p| (s.0 + p.0 / n, s.1 + p.1 / n));
    let (mut sxx, mut syy, mut sxy) = (0.0, 0.0, 0.0);
    for p in &pts {
        sxx += (p.0 - cx).powi(2);
        syy += (p.1 - cy).powi(2);
        sxy += (p.0 - cx) * (p.1 - cy);
    }
    let theta = 0.5 * (2.0 * sxy).atan2(sxx - syy);
    let (s, c) = theta.sin_cos();
    pts.iter()
        .all(|p| ((p.1 - cy) * c - (p.0 - cx) * s).abs() <= val)
}

/// `getPattern(path)`: the turn type.
pub fn get_pattern(path: &Path, params: &StrokeParams) -> Turn {
    crate::stroke::turn_type(&path.points, params)
}

fn angle_diff(a: f64, b: f64) -> f64 {
    let d = (a - b).rem_euclid(std::f64::consts::TAU);
    d.min(std::f64::consts::TAU - d)
}

// ---- The rules ----------------------------------------------------------------------------

/// Classifies a finished symbol and computes its features.
pub fn classify(symbol: &Symbol, params: &ClassifierParams) -> Recognition {
    let paths = &symbol.paths;
    let pf: Vec<PathFeatures> = paths.iter().map(|p| features(p, &params.stroke)).collect();
    let features = symbol_features(paths, &pf);
    let kind = rule(paths, &pf, &features, params);
    Recognition {
        kind,
        features,
        paths: pf,
    }
}

fn rule(
    paths: &[Path],
    pf: &[PathFeatures],
    f: &SymbolFeatures,
    p: &ClassifierParams,
) -> SymbolKind {
    let n = paths.len();
    let tol = p.direction_tol_deg.to_radians();
    let count = |t: Turn| pf.iter().filter(|x| x.turn == t).count();
    let (held, lines, left, right) = (
        count(Turn::Stationary),
        count(Turn::Line),
        count(Turn::Left),
        count(Turn::Right),
    );
    match n {
        0 => return SymbolKind::Unknown,
        1 if f.size >= p.stop_min_axis_mm => return SymbolKind::Stop,
        1 => return SymbolKind::SingleStroke,
        _ => {}
    }
    if !all_at_same_time(paths, p.same_time_s) {
        return SymbolKind::Unknown;
    }
    let smaller = is_smaller(paths, p.spread_change);
    let bigger = is_bigger(paths, p.spread_change);
    let moving: Vec<PathFeatures> = pf
        .iter()
        .filter(|x| x.turn != Turn::Stationary)
        .copied()
        .collect();
    let one_direction = get_number_of_one_direction(&moving, 0, tol);
    match (held, n) {
        (5, 5) => return SymbolKind::Home,
        (1, 2) if moving[0].turn.is_curve() && moving[0].closed => return SymbolKind::Object,
        (1, 2) if moving[0].turn == Turn::Line && bigger => return SymbolKind::Pointing,
        (1, 5) if lines == 4 && one_direction == 4 => return SymbolKind::Tablet,
        (0, _) => {}
        _ => return SymbolKind::Unknown,
    }
    if lines == n {
        if smaller {
            return match n {
                2 => SymbolKind::Prismatic2,
                5 => SymbolKind::Prismatic5,
                _ => SymbolKind::Unknown,
            };
        }
        if bigger {
            return SymbolKind::Release;
        }
        if n == 4 && one_direction == 4 {
            return SymbolKind::Hook;
        }
        return SymbolKind::Unknown;
    }
    if left == n && smaller {
        return SymbolKind::RotateUpPrismatic;
    }
    if right == n && smaller {
        return SymbolKind::RotateDownPrismatic;
    }
    if right == n && !bigger {
        return SymbolKind::TurnBackDown;
    }
    SymbolKind::Unknown
}

fn symbol_features(paths: &[Path], pf: &[PathFeatures]) -> SymbolFeatures {
    let n = paths.len().max(1) as f64;
    let start = paths
        .iter()
        .map(Path::start_t)
        .fold(f64::INFINITY, f64::min);
    let end = paths
        .iter()
        .map(Path::end_t)
        .fold(f64::NEG_INFINITY, f64::max);
    let centroid = |at_end: bool| {
        paths
            .iter()
            .filter_map(|p| if at_end { p.last() } else { p.first() })
            .fold((0.0, 0.0), |s, q| (s.0 + q.x / n, s.1 + q.y / n))
    };
    let (c0, c1) = (centroid(false), centroid(true));
    let curves: Vec<f64> = pf
        .iter()
        .filter(|x| x.turn.is_curve())
        .map(|x| x.arc_angle)
        .collect();
    SymbolFeatures {
        fingers: paths.len(),
        pressure: pf.iter().map(|x| x.pressure).sum::<f64>() / n,
        duration: if end > start { end - start } else { 0.0 },
        speed: pf.iter().map(|x| x.speed).sum::<f64>() / n,
        length: pf.iter().map(|x| x.length).sum::<f64>() / n,
        direction: (-(c1.1 - c0.1)).atan2(c1.0 - c0.0),
        arc_angle: if curves.is_empty() {
            0.0
        } else {
            curves.iter().sum::<f64>() / curves.len() as f64
        },
        spread_start: spread(paths, false),
        spread_end: spread(paths, true),
        size: pf.iter().map(|x| x.size).fold(0.0, f64::max),
        x: c0.0,
        y: c0.1,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::path::PathPoint;

    fn path(id: u32, t0: f64, from: (f64, f64), to: (f64, f64)) -> Path {
        let points = (0..=10)
            .map(|i| {
                let s = f64::from(i) / 10.0;
                PathPoint {
                    t: t0 + s,
                    x: from.0 + (to.0 - from.0) * s,
                    y: from.1 + (to.1 - from.1) * s,
                    pressure: 0.5,
                    size: 10.0,
                }
            })
            .collect();
        Path { id, points }
    }

    #[test]
    fn table_4_1_functions() {
        let p = StrokeParams::default();
        let a = path(1, 0.0, (0.0, 0.0), (30.0, 0.0));
        let b = path(2, 0.1, (0.0, 20.0), (30.0, 20.0));
        let c = path(3, 0.5, (60.0, 20.0), (30.0, 20.0));
        let all = [a.clone(), b.clone(), c.clone()];
        assert!(is_line_segment(&a, 8.0));
        assert!(!is_curve(&a, &p, 1.5));
        assert!(all_at_same_time(&all[..2], 0.2));
        assert!(!all_at_same_time(&all, 0.2));
        assert_eq!(get_same_start_time_paths(&all, 0.2), vec![0, 1]);
        assert_eq!(get_same_end_time_paths(&all, 0.2), vec![2]);
        assert_eq!(get_same_time_paths(&all, 0.2), vec![0, 1]);
        let f: Vec<PathFeatures> = all.iter().map(|x| features(x, &p)).collect();
        let tol = 0.3;
        assert_eq!(
            get_relative_direction(&f[0], &f[1], tol),
            RelativeDirection::Same
        );
        assert_eq!(
            get_relative_direction(&f[0], &f[2], tol),
            RelativeDirection::Opposite
        );
        assert_eq!(get_number_of_one_direction(&f, 0, tol), 2);
        // b and c close in on each other; a and b keep their distance.
        assert!(is_smaller(&[b.clone(), c.clone()], 0.2));
        assert!(!is_smaller(&[a.clone(), b.clone()], 0.2) && !is_bigger(&[a.clone(), b], 0.2));
        assert!(is_on_line(
            &[a.clone(), c.clone(), path(4, 0.0, (30.0, 25.0), (0.0, 0.0))],
            25.0
        ));
        assert!(!is_on_line(
            &[a, c, path(4, 0.0, (30.0, 25.0), (0.0, 0.0))],
            5.0
        ));
        assert_eq!(get_pattern(&all[0], &p), Turn::Line);
    }

    #[test]
    fn names_round_trip() {
        for k in SymbolKind::GESTURES
            .into_iter()
            .chain([SymbolKind::Unknown, SymbolKind::SingleStroke])
        {
            assert_eq!(SymbolKind::from_name(k.name()), Some(k));
        }
    }
}

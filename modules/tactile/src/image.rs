//! Tactile image processing (thesis 4.2.3): local maxima, the modified watershed with shared
//! boundary pixels (eq. 4.1), moments up to 2nd order and the ellipse features (eq. 4.2-4.14).
//!
//! [`ContactExtractor`] owns every buffer it needs, so processing a frame allocates nothing once
//! the buffers have grown to the frame size.

use crate::frame::Frame;

/// One contact region of a tactile image.
///
/// Coordinates are in cell units: `x` is the column, `y` the row of the centroid, 0-based cell
/// centres with the origin at the top-left cell (so y grows downwards, as the image is printed).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Contact {
    /// Centroid column (eq. 4.3).
    pub x: f64,
    /// Centroid row (eq. 4.4).
    pub y: f64,
    /// Value of the region's maximum.
    pub peak: f64,
    /// m'00: sum of the region's (boundary-shared) values (eq. 4.2).
    pub area: f64,
    /// Geometric eccentricity sqrt(1 - b^2/a^2) from the covariance eigenvalues (eq. 4.10).
    pub eccentricity: f64,
    /// The moment form of eq. 4.9, ((l1-l2)/(l1+l2))^2; kept for comparison with the thesis.
    pub eccentricity_moments: f64,
    /// Principal axis length a in cells (eq. 4.13, see [`ContactExtractor`] for the area used).
    pub axis_a: f64,
    /// Angle of the principal axis against the x axis, radians in (-pi/2, pi/2] (eq. 4.14).
    pub angle: f64,
    /// Number of pixels of the region, boundary pixels included.
    pub pixels: usize,
}

/// Parameters of the image processing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImageParams {
    /// Noise threshold: cells with a value at or below it are background.
    pub threshold: f64,
}

impl Default for ImageParams {
    fn default() -> ImageParams {
        ImageParams {
            threshold: DEFAULT_THRESHOLD,
        }
    }
}

/// Default noise threshold in raw cell values: 5 sigma of the simulated DSAMOD-6 noise (sigma 8
/// of 4095) and below the faintest pixel of interest in the Fig. 4.6 image. On its own it is
/// not enough: a cell passes it with probability 2.1e-7 per frame, which on 192 cells at 50
/// frames/s is about 7 one-pixel phantom contacts per hour ([`crate::NoiseModel`]). Raising it
/// far enough would cost light touches and the faint pixels of Fig. 4.6, so the threshold stays
/// and the [`crate::Tracker`] confirms a contact over consecutive frames instead.
pub const DEFAULT_THRESHOLD: f64 = 40.0;

const UNSET: u32 = u32::MAX;
const DAM: u32 = u32::MAX - 1;
/// Pixels below a dam only: water does not spread from dams (thesis), so they join no region.
const SHADOW: u32 = u32::MAX - 2;
/// The frame of the padded label grid, so neighbour lookups need no bounds checks.
const BORDER: u32 = u32::MAX - 3;
/// Marks a pixel while its plateau is being explored.
const VISIT: u32 = u32::MAX - 4;
const MAX_SHARED: usize = 8;

/// True for labels that are region ids.
#[inline]
fn is_region(label: u32) -> bool {
    label < VISIT
}

/// A boundary pixel and the regions it borders.
#[derive(Clone, Copy)]
struct Dam {
    row: u16,
    col: u16,
    value: f64,
    regions: [u32; MAX_SHARED],
    count: usize,
}

/// Per-region accumulators.
#[derive(Clone, Copy, Default)]
struct Region {
    peak: f64,
    /// Position of the maximum (the mean position for a plateau).
    mx: f64,
    my: f64,
    m00: f64,
    m10: f64,
    m01: f64,
    m20: f64,
    m02: f64,
    m11: f64,
    /// Pixel area with boundary pixels counted by their share, for eq. 4.13.
    share_area: f64,
    pixels: usize,
    /// Row-major index of the maximum (the first plateau pixel), for the output order.
    first: usize,
}

impl Region {
    fn add(&mut self, x: f64, y: f64, value: f64, share: f64) {
        self.m00 += value;
        self.m10 += x * value;
        self.m01 += y * value;
        self.m20 += x * x * value;
        self.m02 += y * y * value;
        self.m11 += x * y * value;
        self.share_area += share;
        self.pixels += 1;
    }

    fn contact(&self) -> Contact {
        let m00 = self.m00.max(f64::MIN_POSITIVE);
        let x = self.m10 / m00;
        let y = self.m01 / m00;
        // Central moments from raw moments, on the same shared values f'_R (SPEC-NOTES: eq.
        // 4.5-4.8 use f'_R, not f), normalised by m00 so they are a covariance in cells^2.
        // Each cell is a unit square, not a point: its own variance 1/12 is added so that a
        // one-pixel-wide region is a thin ellipse rather than a degenerate line (eps = 1 would
        // make eq. 4.13 divide by zero).
        let mu20 = (self.m20 / m00 - x * x).max(0.0) + 1.0 / 12.0;
        let mu02 = (self.m02 / m00 - y * y).max(0.0) + 1.0 / 12.0;
        let mu11 = self.m11 / m00 - x * y;
        let trace = mu20 + mu02;
        let root = ((mu20 - mu02).powi(2) + 4.0 * mu11 * mu11).sqrt();
        let l1 = (trace + root) / 2.0;
        let l2 = ((trace - root) / 2.0).max(0.0);
        // SPEC-NOTES: eq. 4.9 is ((l1-l2)/(l1+l2))^2, not the geometric eccentricity of eq.
        // 4.10; eq. 4.13 needs the geometric one, sqrt(1 - b^2/a^2) with b^2/a^2 = l2/l1.
        let (eccentricity, eccentricity_moments) = if l1 > 0.0 {
            ((1.0 - l2 / l1).max(0.0).sqrt(), (root / trace).powi(2))
        } else {
            (0.0, 0.0)
        };
        // Eq. 4.13 takes A = m00 as the region's area. For a pressure image m00 is in value
        // units and grows with pressure, so a would measure force, not size. We use the pixel
        // area (boundary pixels counted by their share of eq. 4.1) to keep a in cells.
        let flat = (1.0 - eccentricity * eccentricity).max(1e-6).sqrt();
        let axis_a = (self.share_area / (std::f64::consts::PI * flat)).sqrt();
        // atan2 instead of the printed arctan keeps the quadrant when mu20 < mu02.
        let angle = 0.5 * (2.0 * mu11).atan2(mu20 - mu02);
        Contact {
            x,
            y,
            peak: self.peak,
            area: self.m00,
            eccentricity,
            eccentricity_moments,
            axis_a,
            angle,
            pixels: self.pixels,
        }
    }
}

/// Finds the contacts of tactile images. Reuse one extractor for a stream of frames.
///
/// The watershed floods from the maxima downwards in order of decreasing value. A pixel joins a
/// region when a covered neighbour (which has a greater or equal value, by the processing order)
/// belongs to exactly one region; when covered neighbours of two or more regions meet, the pixel
/// becomes a dam shared by all of them, weighted by eq. 4.1, and water spreads no further from
/// it. Pixels of equal value are decided together in rounds from the state before each round,
/// so the result does not depend on scan order. A plateau (connected equal pixels with only
/// lower neighbours) is one maximum placed at its mean position.
#[derive(Default)]
pub struct ContactExtractor {
    /// Pixels above the threshold: (descending-value key, padded index, row, column).
    keyed: Vec<(u64, u32, u16, u16)>,
    scratch: Vec<(u64, u32, u16, u16)>,
    /// Labels on a grid padded by one cell of [`BORDER`] all round.
    label: Vec<u32>,
    width: usize,
    decisions: Vec<(u32, u32, [u32; MAX_SHARED], usize)>,
    dams: Vec<Dam>,
    regions: Vec<Region>,
    stack: Vec<u32>,
    component: Vec<u32>,
    contacts: Vec<Contact>,
}

impl ContactExtractor {
    pub fn new() -> ContactExtractor {
        ContactExtractor::default()
    }

    /// The contacts of `frame`, ordered by their maximum's position (row-major).
    pub fn process(&mut self, frame: &Frame, params: &ImageParams) -> &[Contact] {
        // Coordinates are kept as u16; larger grids than 65535 cells a side are cut off (the
        // file readers refuse more than MAX_SIDE anyway).
        let (rows, cols) = (
            frame.geometry.rows.min(65535),
            frame.geometry.cols.min(65535),
        );
        let v = &frame.values;
        let w = cols + 2;
        self.width = w;
        self.label.clear();
        self.label.resize((rows + 2) * w, BORDER);
        self.keyed.clear();
        self.dams.clear();
        self.regions.clear();
        self.contacts.clear();
        let mut integral = true;
        for r in 0..rows.min(v.len() / frame.geometry.cols.max(1)) {
            let base = (r + 1) * w + 1;
            self.label[base..base + cols].fill(UNSET);
            let row = &v[r * frame.geometry.cols..r * frame.geometry.cols + cols];
            for (c, &value) in row.iter().enumerate() {
                // Values above a threshold >= 0 are positive, so their IEEE bits order like
                // the values and one integer key sorts much faster than comparing floats.
                if value > params.threshold {
                    integral &= value <= 65535.0 && value.fract() == 0.0;
                    let key = u64::MAX - value.max(0.0).to_bits();
                    self.keyed
                        .push((key, (base + c) as u32, r as u16, c as u16));
                }
            }
        }
        // Descending value, then row-major position: a total order, so the result is
        // deterministic. Sensors deliver integer counts, for which a stable radix sort on the
        // scan (row-major) order gives the same order at a fraction of the cost.
        if integral {
            radix_sort_descending(&mut self.keyed, &mut self.scratch);
        } else {
            self.keyed.sort_unstable();
        }
        let mut start = 0;
        while start < self.keyed.len() {
            let key = self.keyed[start].0;
            let mut end = start + 1;
            while end < self.keyed.len() && self.keyed[end].0 == key {
                end += 1;
            }
            self.flood_level(frame, start, end, f64::from_bits(u64::MAX - key));
            start = end;
        }
        self.accumulate();
        // Regions were numbered by decreasing peak; report them in image order instead.
        self.regions.sort_unstable_by_key(|r| r.first);
        self.contacts
            .extend(self.regions.iter().map(Region::contact));
        &self.contacts
    }

    /// The neighbour offsets on the padded grid.
    #[inline]
    fn offsets(&self) -> [isize; 8] {
        let w = self.width as isize;
        [-w - 1, -w, -w + 1, -1, 1, w - 1, w, w + 1]
    }

    /// Decides every pixel of one value level, `keyed[start..end]`.
    fn flood_level(&mut self, frame: &Frame, start: usize, end: usize, level: f64) {
        let offsets = self.offsets();
        loop {
            self.decisions.clear();
            for k in start..end {
                let q = self.keyed[k].1 as usize;
                if self.label[q] != UNSET {
                    continue;
                }
                let mut found = [0u32; MAX_SHARED];
                let mut n = 0;
                for off in offsets {
                    let l = self.label[q.wrapping_add_signed(off)];
                    if is_region(l) && !found[..n].contains(&l) && n < MAX_SHARED {
                        found[n] = l;
                        n += 1;
                    }
                }
                match n {
                    0 => {}
                    1 => self.decisions.push((q as u32, found[0], found, 1)),
                    _ => self.decisions.push((q as u32, DAM, found, n)),
                }
            }
            if self.decisions.is_empty() {
                break;
            }
            let all_decided = self.decisions.len() == end - start;
            for &(q, l, regions, count) in &self.decisions {
                self.label[q as usize] = l;
                if l == DAM {
                    let (r, c) = (q as usize / self.width - 1, q as usize % self.width - 1);
                    self.dams.push(Dam {
                        row: r as u16,
                        col: c as u16,
                        value: level,
                        regions,
                        count,
                    });
                }
            }
            // Another round only matters when undecided pixels may now touch decided ones.
            if all_decided {
                break;
            }
        }
        // What is left of this level touches no region: a new maximum (plateau) unless a
        // higher pixel, which can only be a dam or shadow, is next to it.
        let w = self.width;
        let stride = frame.geometry.cols;
        let value = |q: usize| frame.values[(q / w - 1) * stride + q % w - 1];
        for k in start..end {
            let q = self.keyed[k].1;
            if self.label[q as usize] != UNSET {
                continue;
            }
            self.component.clear();
            self.stack.clear();
            self.stack.push(q);
            self.label[q as usize] = VISIT;
            let mut is_max = true;
            while let Some(p) = self.stack.pop() {
                self.component.push(p);
                for off in offsets {
                    let n = (p as usize).wrapping_add_signed(off);
                    let l = self.label[n];
                    if l == BORDER || l == VISIT {
                        continue;
                    }
                    let vn = value(n);
                    if vn > level {
                        is_max = false;
                    } else if vn == level && l == UNSET {
                        self.label[n] = VISIT;
                        self.stack.push(n as u32);
                    }
                }
            }
            let id = self.regions.len() as u32;
            let mark = if is_max { id } else { SHADOW };
            let (mut sr, mut sc, mut first) = (0.0, 0.0, usize::MAX);
            for &p in &self.component {
                self.label[p as usize] = mark;
                let (r, c) = (p as usize / w - 1, p as usize % w - 1);
                sr += r as f64;
                sc += c as f64;
                first = first.min(r * stride + c);
            }
            if is_max {
                let n = self.component.len() as f64;
                self.regions.push(Region {
                    peak: level,
                    mx: sc / n,
                    my: sr / n,
                    first,
                    ..Region::default()
                });
            }
        }
    }

    /// Moments of every region, dams shared by eq. 4.1.
    fn accumulate(&mut self) {
        for &(key, q, r, c) in &self.keyed {
            let l = self.label[q as usize];
            if is_region(l) {
                let value = f64::from_bits(u64::MAX - key);
                self.regions[l as usize].add(f64::from(c), f64::from(r), value, 1.0);
            }
        }
        for dam in &self.dams {
            let (x, y) = (f64::from(dam.col), f64::from(dam.row));
            let weight = |r: &Region| r.peak / ((x - r.mx).powi(2) + (y - r.my).powi(2));
            let total: f64 = dam.regions[..dam.count]
                .iter()
                .map(|&r| weight(&self.regions[r as usize]))
                .sum();
            for &r in &dam.regions[..dam.count] {
                let share = weight(&self.regions[r as usize]) / total;
                self.regions[r as usize].add(x, y, dam.value * share, share);
            }
        }
    }
}

/// Sorts by descending value, stably, for integer values in [0, 65535] encoded as in the key.
fn radix_sort_descending(
    items: &mut Vec<(u64, u32, u16, u16)>,
    scratch: &mut Vec<(u64, u32, u16, u16)>,
) {
    let digit = |item: &(u64, u32, u16, u16)| 65535 - f64::from_bits(u64::MAX - item.0) as u16;
    for shift in [0u32, 8] {
        let mut count = [0usize; 257];
        for it in items.iter() {
            count[((digit(it) >> shift) & 0xff) as usize + 1] += 1;
        }
        for i in 1..257 {
            count[i] += count[i - 1];
        }
        scratch.clear();
        scratch.resize(items.len(), (0, 0, 0, 0));
        for it in items.iter() {
            let d = ((digit(it) >> shift) & 0xff) as usize;
            scratch[count[d]] = *it;
            count[d] += 1;
        }
        std::mem::swap(items, scratch);
    }
}

/// Convenience for one frame: the contacts of `frame` with `params`.
pub fn contacts(frame: &Frame, params: &ImageParams) -> Vec<Contact> {
    ContactExtractor::new().process(frame, params).to_vec()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::frame::Frame;
    use proptest::prelude::*;

    const FIG_4_6: &str = include_str!("../testdata/figure-4-6-tactile-image.csv");

    fn frame(text: &str) -> Frame {
        Frame::parse_csv(text, 6.0, 4095.0, 1).unwrap()
    }

    #[test]
    fn figure_4_6_gives_three_contacts_at_the_printed_maxima() {
        let c = contacts(&frame(FIG_4_6), &ImageParams { threshold: 0.0 });
        assert_eq!(c.len(), 3, "{c:?}");
        let peaks: Vec<f64> = c.iter().map(|c| c.peak).collect();
        assert_eq!(peaks, vec![192.0, 180.0, 191.0]);
        // Each centroid lies within a cell of its maximum (row 3 col 8, row 4 col 5, row 8 col 7).
        for (c, (r, col)) in c.iter().zip([(3.0, 8.0), (4.0, 5.0), (8.0, 7.0)]) {
            assert!((c.y - r).abs() < 1.0 && (c.x - col).abs() < 1.0, "{c:?}");
            assert!((0.0..1.0).contains(&c.eccentricity));
        }
        // The two touching contacts share boundary pixels: their areas sum to less than the
        // image total only by the background, so shared values are split, not duplicated.
        let total: f64 = frame(FIG_4_6).values.iter().sum();
        let sum: f64 = c.iter().map(|c| c.area).sum();
        assert!((sum - total).abs() < 1e-6, "{sum} vs {total}");
    }

    #[test]
    fn boundary_pixels_are_shared_by_eq_4_1() {
        // Two equal peaks with a valley pixel between them exactly in the middle.
        let f = frame("0,0,0,0,0\n0,9,5,9,0\n0,0,0,0,0\n");
        let c = contacts(&f, &ImageParams { threshold: 0.0 });
        assert_eq!(c.len(), 2);
        assert!((c[0].area - 11.5).abs() < 1e-9 && (c[1].area - 11.5).abs() < 1e-9);
        assert_eq!(c[0].pixels, 2);
    }

    #[test]
    fn a_plateau_is_one_maximum_at_its_centre() {
        let f = frame("0,0,0,0\n0,7,7,0\n0,7,7,0\n0,0,0,0\n");
        let c = contacts(&f, &ImageParams { threshold: 0.0 });
        assert_eq!(c.len(), 1);
        assert!((c[0].x - 1.5).abs() < 1e-12 && (c[0].y - 1.5).abs() < 1e-12);
        assert_eq!(c[0].eccentricity, 0.0);
    }

    #[test]
    fn threshold_removes_noise() {
        let f = frame("3,0,2\n0,0,0\n1,0,50\n");
        assert_eq!(contacts(&f, &ImageParams { threshold: 0.0 }).len(), 4);
        assert_eq!(contacts(&f, &ImageParams { threshold: 10.0 }).len(), 1);
    }

    #[test]
    fn elongated_contact_has_axis_and_angle() {
        // A horizontal bar: principal axis along x, angle 0, high eccentricity.
        let f = frame("0,0,0,0,0,0,0\n0,5,8,9,8,5,0\n0,0,0,0,0,0,0\n");
        let c = contacts(&f, &ImageParams { threshold: 0.0 });
        assert_eq!(c.len(), 1);
        assert!(c[0].angle.abs() < 1e-9);
        assert!(c[0].eccentricity > 0.95, "{:?}", c[0]);
        // A vertical one: angle pi/2.
        let f = frame("0,0,0\n0,5,0\n0,9,0\n0,5,0\n0,0,0\n");
        let c = contacts(&f, &ImageParams { threshold: 0.0 });
        assert!((c[0].angle.abs() - std::f64::consts::FRAC_PI_2).abs() < 1e-9);
    }

    proptest! {
        /// The radix path (integer values) orders exactly like the comparison sort.
        #[test]
        fn radix_and_comparison_sorts_agree(cells in proptest::collection::vec(0u16..4096, 1..300)) {
            let mut a: Vec<(u64, u32, u16, u16)> = cells
                .iter()
                .enumerate()
                .map(|(i, &c)| (u64::MAX - f64::from(c).to_bits(), i as u32, 0, 0))
                .collect();
            let mut b = a.clone();
            a.sort_unstable();
            radix_sort_descending(&mut b, &mut Vec::new());
            prop_assert_eq!(a, b);
        }

        /// Every pixel above the threshold is counted exactly once across regions (dams by
        /// their shares, shadows not at all), and results do not depend on reuse.
        #[test]
        fn mass_is_conserved_and_reuse_is_stable(
            cells in proptest::collection::vec(0u16..300, 6 * 7),
            threshold in 0.0f64..100.0,
        ) {
            let values: Vec<f64> = cells.iter().map(|&c| f64::from(c)).collect();
            let f = Frame { geometry: crate::Geometry { rows: 6, cols: 7, pitch_mm: 6.0, max_value: 4095.0 }, values };
            let mut ex = ContactExtractor::new();
            let first = ex.process(&f, &ImageParams { threshold }).to_vec();
            let again = ex.process(&f, &ImageParams { threshold }).to_vec();
            prop_assert_eq!(&first, &again);
            let above: f64 = f.values.iter().filter(|v| **v > threshold).sum();
            let sum: f64 = first.iter().map(|c| c.area).sum();
            prop_assert!(sum <= above + 1e-6);
            for c in &first {
                let inside = |v: f64, max: f64| (-1e-9..=max + 1e-9).contains(&v);
                prop_assert!(inside(c.x, 6.0) && inside(c.y, 5.0), "{:?} in {:?}", c, f.values);
                prop_assert!(c.eccentricity >= 0.0 && c.eccentricity < 1.0);
                // a is at most half the grid's diagonal plus a cell.
                prop_assert!(c.axis_a.is_finite() && c.axis_a > 0.0 && c.axis_a < 6.0, "{:?}", c);
            }
        }
    }
}

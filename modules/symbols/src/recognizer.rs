//! The [`Recognizer`] trait, the [`TemplateSet`] it is built from and the result of a match.

use crate::geometry::Gesture;

/// Labelled example gestures. Class ids are positions in the sorted list of class names, so
/// the same set of names always gives the same ids (the module publishes ids, not names).
#[derive(Debug, Clone, Default)]
pub struct TemplateSet {
    classes: Vec<String>,
    templates: Vec<(usize, Gesture)>,
}

impl TemplateSet {
    pub fn new() -> TemplateSet {
        TemplateSet::default()
    }

    /// Builds a set from (class, gesture) pairs.
    pub fn from_pairs<I, S>(pairs: I) -> TemplateSet
    where
        I: IntoIterator<Item = (S, Gesture)>,
        S: Into<String>,
    {
        let pairs: Vec<(String, Gesture)> = pairs.into_iter().map(|(c, g)| (c.into(), g)).collect();
        let mut classes: Vec<String> = pairs.iter().map(|(c, _)| c.clone()).collect();
        classes.sort();
        classes.dedup();
        let templates = pairs
            .into_iter()
            .filter_map(|(c, g)| classes.binary_search(&c).ok().map(|id| (id, g)))
            .collect();
        TemplateSet { classes, templates }
    }

    /// Class names; the index is the class id.
    pub fn classes(&self) -> &[String] {
        &self.classes
    }

    /// (class id, gesture) of every template.
    pub fn templates(&self) -> &[(usize, Gesture)] {
        &self.templates
    }

    pub fn class_id(&self, name: &str) -> Option<usize> {
        self.classes.iter().position(|c| c == name)
    }

    pub fn is_empty(&self) -> bool {
        self.templates.is_empty()
    }

    pub fn len(&self) -> usize {
        self.templates.len()
    }
}

/// The best template for a candidate.
#[derive(Debug, Clone, PartialEq)]
pub struct Match {
    /// Index into [`Recognizer::classes`].
    pub class_id: usize,
    /// Similarity in [0, 1], 1 for a perfect match; comparable only within one algorithm.
    pub score: f64,
    /// The algorithm's raw distance to the best template (smaller is better).
    pub distance: f64,
}

/// Why a gesture could not be classified.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ClassifyError {
    /// The recogniser was built without templates.
    #[error("no templates to match against")]
    NoTemplates,
    /// Too few points to have a shape.
    #[error("gesture has {points} points, at least {min} are needed")]
    TooFewPoints { points: usize, min: usize },
    /// All points lie on one spot: a tap, not a stroke.
    #[error("gesture has no extent (a tap)")]
    NoExtent,
}

/// A template matcher. Implementations preprocess their templates at construction, so
/// `classify` does no allocation proportional to the template count.
pub trait Recognizer: Send + Sync {
    /// Short name for reports: `protractor`, `pcloud`.
    fn name(&self) -> &'static str;
    /// Class names; [`Match::class_id`] indexes this.
    fn classes(&self) -> &[String];
    /// The nearest template's class.
    fn classify(&self, gesture: &Gesture) -> Result<Match, ClassifyError>;
}

/// The matcher families this crate offers.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Algorithm {
    /// $1 preprocessing with Protractor's closed-form rotation: fast, stroke-order dependent.
    #[default]
    Protractor,
    /// $P point-cloud matching: any stroke order or direction, slower.
    PointCloud,
}

impl Algorithm {
    /// Parses `protractor` or `pcloud`.
    pub fn parse(s: &str) -> Option<Algorithm> {
        match s {
            "protractor" | "dollar1" | "$1" => Some(Algorithm::Protractor),
            "pcloud" | "p" | "$p" => Some(Algorithm::PointCloud),
            _ => None,
        }
    }

    pub fn as_str(self) -> &'static str {
        match self {
            Algorithm::Protractor => "protractor",
            Algorithm::PointCloud => "pcloud",
        }
    }
}

/// How rotation is treated: the $1 data set is scored rotation-invariant (as $1 is), while the
/// command alphabet needs orientation (`u` vs `n`-like shapes, `v` vs `caret`, `i` vs `slash`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Options {
    /// Rotate every shape so its indicative angle (centroid to first point) is 0 before matching.
    pub rotation_invariant: bool,
    /// Largest extra rotation, in radians, the matcher may apply to fit a template.
    pub max_rotation: f64,
    /// Scale 2-D shapes non-uniformly to a square as $1 does, so a wide and a tall rectangle
    /// match; shapes thinner than [`ONE_D_RATIO`] are still scaled uniformly (the $N rule) so
    /// lines keep their direction.
    pub stretch: bool,
    /// Points per resampled shape ($1 uses 64).
    pub points: usize,
}

/// Below this ratio of the bounding box's short to long side a shape counts as a line ($N).
pub const ONE_D_RATIO: f64 = 0.3;

impl Options {
    /// As $1: indicative-angle alignment plus up to 45 degrees.
    pub const INVARIANT: Options = Options {
        rotation_invariant: true,
        max_rotation: std::f64::consts::FRAC_PI_4,
        stretch: true,
        points: 64,
    };
    /// For letters: no alignment, up to 20 degrees of slant (more would let `i` become `slash`).
    pub const SENSITIVE: Options = Options {
        rotation_invariant: false,
        max_rotation: 20.0 * std::f64::consts::PI / 180.0,
        stretch: false,
        points: 64,
    };
}

impl Default for Options {
    fn default() -> Options {
        Options::SENSITIVE
    }
}

/// Builds a recogniser of the given family.
pub fn build(algorithm: Algorithm, set: &TemplateSet, options: Options) -> Box<dyn Recognizer> {
    match algorithm {
        Algorithm::Protractor => Box::new(crate::protractor::Protractor::new(set, options)),
        Algorithm::PointCloud => Box::new(crate::pcloud::PointCloud::new(set)),
    }
}

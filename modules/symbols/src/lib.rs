//! Handwriting and gesture recognition: template matching of single- and multi-stroke input
//! (the role JMerlin plays in the thesis, section 4.3.2).
//!
//! * [`Point`], [`Stroke`] and [`Gesture`] are the input: what a contact tracker delivers.
//! * A [`TemplateSet`] holds labelled example gestures, from gesture-log XML files
//!   ([`xml`]), from the [`builtin`] command alphabet, or recorded by the user.
//! * A [`Recognizer`] is built from a template set and classifies gestures into a [`Match`]:
//!   [`Protractor`] ($1 preprocessing, closed-form rotation; stroke order matters) or
//!   [`PointCloud`] ($P; any stroke order).
//! * [`eval`] runs the user-dependent and user-independent protocols of the $1 paper.
//! * [`Segmenter`] turns a per-cycle contact stream into gestures (lift time ends a symbol) and
//!   [`modules`] wraps it with a recogniser as the `symbols.handwriting` module.
//!
//! ```
//! use mca_symbols::{Algorithm, Options, builtin, build};
//! let set = builtin::templates();
//! let r = build(Algorithm::Protractor, &set, Options::SENSITIVE);
//! let z = builtin::gesture("z").unwrap_or_default();
//! let m = r.classify(&z).map_err(|e| e.to_string())?;
//! assert_eq!(r.classes()[m.class_id], "z");
//! # Ok::<(), String>(())
//! ```

pub mod builtin;
pub mod eval;
pub mod geometry;
pub mod modules;
pub mod pcloud;
pub mod protractor;
pub mod recognizer;
pub mod segmenter;
pub mod xml;

pub use geometry::{Gesture, Point, Stroke};
pub use modules::register;
pub use pcloud::PointCloud;
pub use protractor::Protractor;
pub use recognizer::{Algorithm, ClassifyError, Match, Options, Recognizer, TemplateSet, build};
pub use segmenter::Segmenter;

//! Proactive execution (thesis chapter 5): from a probability distribution over the human's
//! intentions (the PDFI) to a suggested robot task.
//!
//! * [`IntentionEstimator`] turns what the robot perceives (person distance, hand-object
//!   distances, the robot's context) into a PDFI over the six intentions of Table 5.6 — the
//!   stand-in for the thesis' hybrid dynamic Bayes net. [`scenario`] scripts a human for it.
//! * [`ProactiveEngine`] runs the loop of 5.4 each cycle over [`Tables`] (Tables 5.1-5.4):
//!   filters ([`filter`]), base and a-posteriori probability ([`bayes`]), the possible
//!   intentions ([`possible`]), the cases of 5.8 with the four criteria ([`entropy`],
//!   [`success`], [`valence`], [`sequence`]) and the psycho-hydraulic filter ([`hydraulic`]),
//!   and emits a [`Suggestion`] (action, PE_Flag, task instance) while learning from the
//!   supervisor's [`Signal`]s.
//! * [`replay`] runs the engine offline over a PDFI file ([`pdfi`]) with a simulated supervisor
//!   and produces the RUN table that [`plot`] draws as Figs 5.12-5.17.
//! * [`modules`] wraps all this as `mca_core` modules (`proactive.intention`,
//!   `proactive.execution`, `proactive.human_sim`, `proactive.pdfi_replay`).
//!
//! ```
//! use mca_proactive::{ProactiveEngine, Tables};
//! let tables = Tables::default_tables().unwrap();
//! let shake = tables.intention_index("shake_hands").unwrap();
//! let mut engine = ProactiveEngine::new(tables);
//! let mut pdfi = [0.02; 6];
//! pdfi[shake] = 0.9;
//! let mut s = engine.suggestion();
//! for n in 0..20 {
//!     s = engine.step(n as f64 * 0.1, &pdfi, &[]);
//! }
//! assert_eq!(s.action.map(|a| engine.tables().actions[a].as_str()), Some("shake_hands"));
//! assert!(!s.pe_flag);
//! ```

pub mod bayes;
pub mod engine;
pub mod entropy;
pub mod filter;
pub mod hydraulic;
pub mod intention;
pub mod modules;
pub mod pdfi;
pub mod plot;
pub mod possible;
pub mod replay;
pub mod scenario;
pub mod sequence;
pub mod success;
pub mod tables;
pub mod valence;

pub use engine::{Case, ProactiveEngine, Signal, Suggestion};
pub use intention::{IntentionEstimator, Percept};
pub use modules::register;
pub use tables::{Tables, TablesError};

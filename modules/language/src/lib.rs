//! The tactile language (thesis sections 4.3-4.4): a DFA read from a text file interprets
//! recognised tactile symbols and sends commands to the robot control.
//!
//! * [`Dfa`] is the automaton, loaded from a "DFA-File 1.0" text by [`Dfa::load`] or
//!   [`Dfa::parse`], which check it and report every problem as `FILE:LINE: message`
//!   ([`Diagnostic`], [`DfaError`]).
//! * [`Interpreter`] runs a `Dfa`: it takes one [`Input`] per finished entry (a recognised
//!   [`Symbol`] and/or a finished [`Stroke`]'s [`StrokeSummary`]) and emits [`Event`]s, among
//!   them the [`Command`]s for the robot (ids in [`command`], symbol ids in [`symbol`]).
//!   The abstract, indirect and button modes all live here.
//! * [`DirectMapper`] is the direct mode: per-finger [`ContactSample`]s in, TCP, elbow and head
//!   [`DirectSetpoint`]s out, at the sensor rate.
//! * [`tactile`] adapts the tactile chain (`mca-tactile`) and handwriting classes
//!   (`mca-symbols`): symbol ids by name, finished entries as `Input`s, contacts as finger samples.
//! * [`modules`] wraps both as the module types `language.dfa` and `language.direct`;
//!   [`word`] reads and runs the words typed to `mca language run`.
//! * [`bridge_modules`] puts the language into the system: `language.from_tactile` (tactile
//!   recogniser symbols and the live contact in), `language.from_handwriting` (handwritten
//!   letters in) and `language.to_planner` (commands out on the planner's tactile ring).
//!
//! ```
//! use mca_language::{Dfa, Event, Input, Interpreter, Scales, Symbol};
//!
//! let text = "DFA-File 1.0\nS:\n2\nSIGMA:\nhome\nSTART:\n0\nEND:\n1\nDELTA:\n0,home=1\nCOMMAND:\n1=home\n";
//! let loaded = Dfa::parse(text, "example.dfa").unwrap();
//! let mut run = Interpreter::new(loaded.dfa, Scales::default());
//! let mut events = Vec::new();
//! run.feed(&Input::symbol(Symbol::named("home")), 0.0, &mut events);
//! assert!(events.iter().any(|e| matches!(e, Event::Command(c) if c.kind.name() == "home")));
//! assert_eq!(run.state(), 0); // a final state returns to START
//! ```

pub mod bridge_modules;
pub mod command;
mod dfa;
mod direct;
mod interpreter;
pub mod modules;
mod parse;
mod stroke;
pub mod symbol;
pub mod tactile;
pub mod word;

pub use command::{Command, CommandKind};
pub use dfa::{Dfa, DfaError, Diagnostic, Field, Loaded, Severity};
pub use direct::{ContactSample, DirectMapper, DirectScales, DirectSetpoint, Finger, Target};
pub use interpreter::{Event, Input, Interpreter, Mode, Scales};
pub use modules::register;
pub use stroke::{Stroke, StrokePoint, StrokeSummary, arc_angle, circle_through, vector};
pub use symbol::{Symbol, SymbolId, SymbolKey, SymbolParams};

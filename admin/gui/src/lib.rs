//! The GUI tool (MCA2's mcagui) as a web page: `mca gui LAYOUT` serves widgets bound to edge
//! elements, parameters and blackboards of a running system.
//!
//! A [`Layout`] (TOML in `config/gui/`) lists the widgets. When the system answers, `resolve`
//! binds their signal patterns to a flat signal table ([`Resolved`]); the [`Sampler`] thread reads
//! those signals through the admin client at the layout's rate into one frame and carries out the
//! page's sliders and buttons; [`Gui`] serves the embedded page, the bound layout, the frames as
//! server-sent events and the controls over a small std-only HTTP server (`http`), refusing
//! controls that do not come from loopback or carry the configured token.

pub mod http;
mod layout;
mod live;
mod resolve;
mod sampler;
mod server;

pub use layout::{Kind, Layout, LayoutError, Page, Widget};
pub use live::Live;
pub use resolve::{Bound, Resolved, Schema, Signal, Source, resolve};
pub use sampler::{Backend, BoardValues, Job, Sampler, Shared, Snapshot};
pub use server::{Gui, GuiError, Options, control_refusal};

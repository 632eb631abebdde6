//! Multi-process system tests: each starts real `mca` processes and checks what they print,
//! publish and leave behind. One module per capability; shared helpers in `util`.

// The framework core: launch, rates, stale inputs, restarts, config errors, graphs.
mod launch;
mod util;

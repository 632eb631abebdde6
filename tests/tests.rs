//! Multi-process system tests: each starts real `mca` processes and checks what they print,
//! publish and leave behind. One module per capability; shared helpers in `util`.

// The admin tool against a running system, and its terminal UI.
mod admin;
// Blackboards: the two-process benchmark runs both sides and leaves nothing behind.
mod blackboard;
// The TCP bridge between hosts: values cross, restarts, certificates, bad input.
mod bridge;
// The web GUI: layouts bound to running systems, controls, the page in headless Chromium.
mod gui;
// The default robot system's scripted demonstration, its summary and run folder.
mod demo;
// Bad input: proptest fuzzing of every file and socket reader (config, DFA, tasks, XML, tactile, bridge).
mod fuzz;
// Faults in the default robot system: SIGKILL and restart, stale inputs, safe hold, stop under load.
mod faults;
// The framework core: launch, rates, stale inputs, restarts, config errors, graphs.
mod launch;
mod mission;
mod util;
// Proactive execution: replay a PDFI file, plot the run, simulate the serving scenario.
mod proactive;
// Handwriting and gestures: eval on the $1 logs, record, classify, bad files.
mod strokes;
// The tactile language: DFA files checked and run through `mca language`.
mod language;
// Tactile sensing: contacts of an image, simulated gestures, record and replay.
mod tactile;

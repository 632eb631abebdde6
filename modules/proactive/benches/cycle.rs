//! Placeholder so the workspace manifest parses until the proactive benchmark lands.
fn main() {}

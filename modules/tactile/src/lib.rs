//! Tactile sensors (simulated DSAMOD-6, replay, contact lists), tactile image processing, contact tracking, stroke features and multi-finger symbols.

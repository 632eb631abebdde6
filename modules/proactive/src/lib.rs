//! Proactive execution: intention estimation, filtering, possible intentions, action tendencies and selection.

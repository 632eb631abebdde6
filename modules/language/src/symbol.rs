//! Input symbols: what a recogniser hands to the language, and their ids on module edges.
//!
//! Edges carry only `f64`, so every symbol has a numeric id:
//!
//! * ids `0..=255` are single characters by their Latin-1 code point, which covers JMerlin's whole
//!   stroke alphabet (Fig. 4.8: `a`-`z`, `ã ä ö`, `@ & \ ! % ? / ,` and the controls `\0 \b \t \n`
//!   `ESC SPACE`), so `h` is 104 and `@` is 64;
//! * ids `1000..` are the custom multi-finger symbols of Figs. 4.9 and 4.10 ([`CUSTOM`]);
//! * ids `256..=999` are unused, so a bad id is recognisable.
//!
//! In a DFA file a character is written as itself, except the ones the file syntax needs
//! (`,` is `COMMA`, `=` is `EQUALS`) and the controls (`\0`, `\b`, `\t`, `\n`, `ESC`, `SPACE`).
//! Custom symbol names compare case-insensitively (the thesis' excerpt writes `Stop` and
//! `Prismatic2`); characters are case-sensitive, since `H` and `h` are different letters.

/// The numeric id of a symbol on a module edge.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct SymbolId(pub u32);

/// The first id of the custom symbols.
pub const CUSTOM_BASE: u32 = 1000;

/// The custom symbols, id = `CUSTOM_BASE + index`. Never reorder: ids are the wire format.
pub const CUSTOM: &[&str] = &[
    "stop",                  // 1000: fist on the pad (Fig. 4.10f), always gets through
    "prismatic2",            // 1001: prismatic grasp, 2 fingers (Fig. 4.9a)
    "prismatic3",            // 1002
    "prismatic4",            // 1003
    "prismatic5",            // 1004: prismatic grasp, 5 fingers (Fig. 4.9b)
    "rotate_up_prismatic",   // 1005: turn back of hand upwards + prismatic grasp (Fig. 4.9c)
    "rotate_down_prismatic", // 1006: turn back of hand downwards + prismatic grasp (Fig. 4.9d)
    "hook",                  // 1007: hook grasp (Fig. 4.9e)
    "pointing",              // 1008: pointing index finger (Fig. 4.9f)
    "release",               // 1009: release grasp (Fig. 4.10a)
    "turn_back_down",        // 1010: turn back of hand downwards (Fig. 4.10b)
    "home",                  // 1011: home gesture (Fig. 4.10c)
    "tablet",                // 1012: tablet grasp (Fig. 4.10d)
    "object",                // 1013: symbol for 'object' (Fig. 4.10e)
    "dir",                   // 1014: a vector/arc stroke of the indirect mode (section 4.3.3)
];

/// The custom symbol that always gets through, from any state.
pub const STOP: SymbolId = SymbolId(CUSTOM_BASE);
/// The symbol an indirect-mode stroke becomes.
pub const DIR: SymbolId = SymbolId(CUSTOM_BASE + 14);

/// Characters whose DFA-file spelling is a name rather than the character itself.
const NAMED_CHARS: &[(u32, &str)] = &[
    (0, "\\0"),
    (8, "\\b"),
    (9, "\\t"),
    (10, "\\n"),
    (27, "ESC"),
    (32, "SPACE"),
    (44, "COMMA"),
    (61, "EQUALS"),
];

impl SymbolId {
    /// The id of a DFA-file symbol name, if the recognisers can produce it.
    pub fn from_name(name: &str) -> Option<SymbolId> {
        if let Some((id, _)) = NAMED_CHARS.iter().find(|(_, n)| *n == name) {
            return Some(SymbolId(*id));
        }
        let mut chars = name.chars();
        if let (Some(c), None) = (chars.next(), chars.next()) {
            let code = u32::from(c);
            return (code <= 255).then_some(SymbolId(code));
        }
        CUSTOM
            .iter()
            .position(|c| c.eq_ignore_ascii_case(name))
            .map(|i| SymbolId(CUSTOM_BASE + i as u32))
    }

    /// Decodes an edge value; `None` for ids outside both ranges or non-integral values.
    pub fn from_f64(v: f64) -> Option<SymbolId> {
        if !(v.is_finite() && v >= 0.0 && v.fract() == 0.0 && v <= f64::from(u32::MAX)) {
            return None;
        }
        let id = SymbolId(v as u32);
        id.name().map(|_| id)
    }

    /// The canonical DFA-file name, `None` for an unused id.
    pub fn name(self) -> Option<String> {
        if let Some((_, n)) = NAMED_CHARS.iter().find(|(id, _)| *id == self.0) {
            return Some((*n).to_string());
        }
        if self.0 <= 255 {
            return char::from_u32(self.0).map(String::from);
        }
        let i = self.0.checked_sub(CUSTOM_BASE)? as usize;
        CUSTOM.get(i).map(|s| (*s).to_string())
    }

    /// True for the custom multi-finger symbols.
    pub fn is_custom(self) -> bool {
        self.0 >= CUSTOM_BASE
    }
}

/// True when `name` is the stop symbol (case-insensitive, as the excerpt writes `Stop`).
pub fn is_stop_name(name: &str) -> bool {
    name.eq_ignore_ascii_case(CUSTOM[0])
}

/// Features of a recognised symbol (section 4.3.1, "Further symbol interpretation").
/// Units are the sensor's (mm or cells); the interpreter's scale factors map them to the robot.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct SymbolParams {
    /// Mean pressure over all contacts of all paths.
    pub pressure: f64,
    /// Inverse of the time between first and last contact, 1/s.
    pub speed: f64,
    /// Euclidean first-to-last distance of a line, summed point distances of a turn.
    pub length: f64,
    /// Direction of a line, radians from the sensor's y axis towards +x (section 4.3.3).
    pub direction: f64,
    /// Central angle of the arc approximating a turn, radians, counter-clockwise positive.
    pub angle: f64,
}

/// How an input names its symbol: by edge id (modules) or by file name (the CLI, tests).
#[derive(Debug, Clone, PartialEq)]
pub enum SymbolKey {
    Id(SymbolId),
    Name(String),
}

/// One recognised symbol with its features.
#[derive(Debug, Clone, PartialEq)]
pub struct Symbol {
    pub key: SymbolKey,
    pub params: SymbolParams,
}

impl Symbol {
    /// A symbol by name with zero features.
    pub fn named(name: &str) -> Symbol {
        Symbol {
            key: SymbolKey::Name(name.to_string()),
            params: SymbolParams::default(),
        }
    }

    /// The name for messages.
    pub fn display_name(&self) -> String {
        match &self.key {
            SymbolKey::Name(n) => n.clone(),
            SymbolKey::Id(id) => id.name().unwrap_or_else(|| format!("#{}", id.0)),
        }
    }

    /// True for the stop symbol, by id or name.
    pub fn is_stop(&self) -> bool {
        match &self.key {
            SymbolKey::Id(id) => *id == STOP,
            SymbolKey::Name(n) => is_stop_name(n),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn thesis_names_map_to_ids() {
        assert_eq!(SymbolId::from_name("h"), Some(SymbolId(104)));
        assert_eq!(SymbolId::from_name("@"), Some(SymbolId(64)));
        assert_eq!(SymbolId::from_name("Stop"), Some(STOP));
        assert_eq!(SymbolId::from_name("Prismatic2"), Some(SymbolId(1001)));
        assert_eq!(SymbolId::from_name("ESC"), Some(SymbolId(27)));
        assert_eq!(SymbolId::from_name("ä"), Some(SymbolId(228)));
        assert_eq!(SymbolId::from_name("nonsense"), None);
        assert_eq!(SymbolId::from_name("€"), None);
    }

    #[test]
    fn edge_values_outside_the_tables_are_refused() {
        assert_eq!(SymbolId::from_f64(500.0), None);
        assert_eq!(SymbolId::from_f64(104.5), None);
        assert_eq!(SymbolId::from_f64(-1.0), None);
        assert_eq!(SymbolId::from_f64(f64::NAN), None);
        assert_eq!(SymbolId::from_f64(1014.0), Some(DIR));
    }

    proptest! {
        #[test]
        fn every_id_round_trips_through_its_name(id in prop_oneof![0u32..256, 1000u32..1015]) {
            let name = SymbolId(id).name();
            prop_assert!(name.is_some());
            prop_assert_eq!(name.and_then(|n| SymbolId::from_name(&n)), Some(SymbolId(id)));
        }
    }
}

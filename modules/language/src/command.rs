//! The commands the language sends to the robot control, with their ids on module edges.
//!
//! The thesis binds commands to action states inside its Java code; here a DFA file binds them in
//! its `COMMAND:` section (`state=name`), so the command set is fixed by this table but which
//! word triggers which command is not compiled in.
//!
//! Arguments travel as six `f64` (`a0`..`a5` on the `language.dfa` edge); unused ones are 0.
//!
//! | id | name | a0 | a1 | a2 | a3 | a4 |
//! | -- | ---- | -- | -- | -- | -- | -- |
//! | 0 | none | | | | | |
//! | 1 | stop | | | | | |
//! | 2 | exit | | | | | |
//! | 3 | home | speed | | | | |
//! | 4 | release | speed | | | | |
//! | 5 | grasp | grasp type ([`GRASP_TYPES`]) | force | speed | object (code point of its letter, 0 = any) | |
//! | 6 | direct_tcp | | | | | |
//! | 7 | direct_head | | | | | |
//! | 8 | direct_orientation | | | | | |
//! | 9 | indirect_translate | | | | | |
//! | 10 | indirect_rotate | | | | | |
//! | 11 | translate | dx (m) | dy (m) | length (m) | direction (rad from +y) | speed |
//! | 12 | rotate | angle (rad, ccw) | speed | | | |
//! | 13 | turn_hand_down | speed | | | | |
//! | 14 | point | object (code point, 0 = none) | | | | |
//! | 15 | state_info | state number | | | | |
//!
//! `speed` is the symbol's speed (1/s) times the speed scale, `force` its pressure times the
//! pressure scale, lengths sensor units times the translation scale.

use crate::interpreter::Mode;

/// Number of argument slots of a command.
pub const ARGS: usize = 6;

/// The command kinds. The discriminant is the edge id; never renumber.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum CommandKind {
    Stop = 1,
    Exit = 2,
    Home = 3,
    Release = 4,
    Grasp = 5,
    DirectTcp = 6,
    DirectHead = 7,
    DirectOrientation = 8,
    IndirectTranslate = 9,
    IndirectRotate = 10,
    Translate = 11,
    Rotate = 12,
    TurnHandDown = 13,
    Point = 14,
    /// What an action state without a `COMMAND:` binding sends: its own number, as
    /// "information to the robot control" (section 4.4, action state).
    StateInfo = 15,
}

const KINDS: &[(CommandKind, &str)] = &[
    (CommandKind::Stop, "stop"),
    (CommandKind::Exit, "exit"),
    (CommandKind::Home, "home"),
    (CommandKind::Release, "release"),
    (CommandKind::Grasp, "grasp"),
    (CommandKind::DirectTcp, "direct_tcp"),
    (CommandKind::DirectHead, "direct_head"),
    (CommandKind::DirectOrientation, "direct_orientation"),
    (CommandKind::IndirectTranslate, "indirect_translate"),
    (CommandKind::IndirectRotate, "indirect_rotate"),
    (CommandKind::Translate, "translate"),
    (CommandKind::Rotate, "rotate"),
    (CommandKind::TurnHandDown, "turn_hand_down"),
    (CommandKind::Point, "point"),
    (CommandKind::StateInfo, "state_info"),
];

/// Grasp types (argument `a0` of `grasp`), by the symbol that selects them. Index = id.
pub const GRASP_TYPES: &[&str] = &[
    "any", // 0: the planner chooses
    "prismatic2",
    "prismatic3",
    "prismatic4",
    "prismatic5",
    "rotate_up_prismatic",
    "rotate_down_prismatic",
    "hook",
    "tablet",
];

impl CommandKind {
    /// Every kind, in id order.
    pub fn all() -> impl Iterator<Item = CommandKind> {
        KINDS.iter().map(|(k, _)| *k)
    }

    /// The name used in `COMMAND:` sections and printed by the CLI.
    pub fn name(self) -> &'static str {
        KINDS
            .iter()
            .find(|(k, _)| *k == self)
            .map(|(_, n)| *n)
            .unwrap_or("?")
    }

    /// Parses a `COMMAND:` name.
    pub fn from_name(name: &str) -> Option<CommandKind> {
        KINDS.iter().find(|(_, n)| *n == name).map(|(k, _)| *k)
    }

    /// The edge id.
    pub fn id(self) -> u32 {
        self as u32
    }

    /// The input mode the language is in after this command was sent, if it changes it.
    pub fn mode_after(self) -> Option<Mode> {
        match self {
            CommandKind::DirectTcp => Some(Mode::DirectTcp),
            CommandKind::DirectHead => Some(Mode::DirectHead),
            CommandKind::DirectOrientation => Some(Mode::DirectOrientation),
            CommandKind::IndirectTranslate => Some(Mode::IndirectTranslate),
            CommandKind::IndirectRotate => Some(Mode::IndirectRotate),
            CommandKind::Exit | CommandKind::Stop => Some(Mode::Abstract),
            _ => None,
        }
    }
}

/// The grasp type id selected by a symbol name, if it is a grasp symbol.
pub fn grasp_type(symbol: &str) -> Option<usize> {
    GRASP_TYPES
        .iter()
        .skip(1)
        .position(|g| g.eq_ignore_ascii_case(symbol))
        .map(|i| i + 1)
}

/// A command as sent to the robot control.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Command {
    pub kind: CommandKind,
    pub args: [f64; ARGS],
    /// The DFA state that sent it.
    pub state: usize,
}

impl std::fmt::Display for Command {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{} ({})", self.kind.name(), self.kind.id())?;
        let named: &[&str] = match self.kind {
            CommandKind::Home | CommandKind::Release | CommandKind::TurnHandDown => &["speed"],
            CommandKind::Grasp => &["type", "force", "speed", "object"],
            CommandKind::Translate => &["dx", "dy", "length", "direction", "speed"],
            CommandKind::Rotate => &["angle", "speed"],
            CommandKind::Point => &["object"],
            CommandKind::StateInfo => &["state"],
            _ => &[],
        };
        for (name, v) in named.iter().zip(self.args) {
            match *name {
                "type" => {
                    let g = GRASP_TYPES.get(v as usize).copied().unwrap_or("?");
                    write!(f, " type={g}")?;
                }
                "object" if v > 0.0 => match char::from_u32(v as u32) {
                    Some(c) => write!(f, " object={c}")?,
                    None => write!(f, " object=#{v}")?,
                },
                "object" => write!(f, " object=any")?,
                "state" => write!(f, " state={v}")?,
                _ => write!(f, " {name}={v:.4}")?,
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_and_ids_are_one_to_one() {
        for k in CommandKind::all() {
            assert_eq!(CommandKind::from_name(k.name()), Some(k));
        }
        let ids: Vec<u32> = CommandKind::all().map(CommandKind::id).collect();
        assert_eq!(ids, (1..=15).collect::<Vec<_>>());
    }

    #[test]
    fn grasp_symbols_select_their_type() {
        assert_eq!(grasp_type("Prismatic2"), Some(1));
        assert_eq!(grasp_type("tablet"), Some(8));
        assert_eq!(grasp_type("any"), None);
        assert_eq!(grasp_type("h"), None);
    }
}

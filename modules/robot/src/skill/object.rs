//! The plain-data side of skills: which execution object to run ([`ExecObject`]), the
//! fixed-size [`SkillObject`] a planner instantiates (thesis 3.4.1: through a blackboard, see
//! [`crate::skill::wire`]; in-process it is handed over directly), the requests an executor takes and the
//! signals it raises. Every request and signal carries the task instance id (the 5.9.4 fix).

use serde::{Deserialize, Serialize};

/// Which planner runs an execution object (thesis 3.4.1: arm or hand execution objects).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Domain {
    Arm,
    Hand,
}

macro_rules! exec_objects {
    ($( $(#[$doc:meta])* $variant:ident = $name:literal, $domain:ident; )*) => {
        /// An execution object: the skill a task of the task database maps to.
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
        pub enum ExecObject { $( $(#[$doc])* $variant, )* }

        impl ExecObject {
            /// Every execution object, in id order.
            pub const ALL: &'static [ExecObject] = &[ $( ExecObject::$variant, )* ];

            /// The name used in the task database.
            pub fn name(self) -> &'static str {
                match self { $( ExecObject::$variant => $name, )* }
            }

            pub fn domain(self) -> Domain {
                match self { $( ExecObject::$variant => Domain::$domain, )* }
            }
        }
    };
}

exec_objects! {
    /// Idle behaviour: scan with the head for people who need help; never finishes.
    Idle = "IdleExecObject", Arm;
    /// Joint move to the start posture.
    MoveStartPos = "ArmExecMoveStartPos", Arm;
    /// Zero-force guiding: the tool follows the force on the wrist; never finishes.
    GuideUpperArm = "ArmExecCont_ua", Arm;
    /// Cartesian move by (dx, dy, dz) metres, orientation kept (direct robot control).
    MoveRel = "ArmExecMoveRel", Arm;
    /// Cartesian move to (x, y, z) in the base frame, orientation kept.
    MoveTo = "ArmExecMoveTo", Arm;
    /// Turns the hand by p1 degrees about the tool axis p2 (0 = pitch, 1 = roll).
    RotateHand = "ArmExecRotateHand", Arm;
    /// Fetches object p1 (1 cup, 2 plate, 3 pot, 4 bottle) and brings it to the hand-over pose.
    Fetch = "ArmExecFetch", Arm;
    /// Brings the held object to the hand-over pose and lets go when a human hand takes it.
    HandOver = "ArmExecHandOver", Arm;
    /// Parks the arm at the safe place and lowers the head; stays there.
    Standby = "ArmExecStandby", Arm;
    /// Pours from the held pot (Table 5.6 a1); rollback puts the pot upright and back.
    ServeWater = "ArmExecServeWater", Arm;
    /// Puts the held pot on the plate (a2).
    PlacePot = "ArmExecPlacePot", Arm;
    /// Presents the open hand to take an object, p1 = 0 vertical, 1 horizontal (a3, a4).
    TakeObject = "ArmExecTakeObject", Arm;
    /// Offers the hand for a handshake (a6).
    ShakeHands = "ArmExecShakeHands", Arm;
    /// Nods with the head (a7).
    Nod = "HeadExecNod", Arm;
    /// Moves the hand towards the user as an offer of help (a8).
    OfferHelp = "ArmExecOfferHelp", Arm;
    /// Hand: prismatic grasp with 2 fingers.
    GraspPrism2 = "Grasp_Prism_2_Fg", Hand;
    /// Hand: prismatic grasp with 5 fingers.
    GraspPrism5 = "Grasp_Prism_5_Fg", Hand;
    /// Hand: turn back of hand upwards and prismatic grasp with 4 fingers.
    GraspRotUpPrism4 = "Grasp_RotUp_Prism_4_Fg", Hand;
    /// Hand: turn back of hand downwards and prismatic grasp.
    GraspRotDownPrism = "Grasp_RotDown_Prism", Hand;
    /// Hand: hook grasp.
    GraspHook = "Grasp_Hook", Hand;
    /// Hand: tablet grasp.
    GraspTablet = "Grasp_Tablet", Hand;
    /// Hand: two fingers inside a rim, thumb outside (the top cup grasp).
    GraspRim = "Grasp_Rim_2In_ThumbOut", Hand;
    /// Hand: pointing index finger.
    Point = "Hand_Point", Hand;
    /// Hand: open the hand and let go.
    Release = "Hand_Release", Hand;
}

impl ExecObject {
    /// Looks a database name up. Table 3.1 spells `IdleExecObject` once as `IdleExeObject`
    /// (row `follow_human`); that misprint is accepted as the same object.
    pub fn parse(name: &str) -> Option<ExecObject> {
        if name == "IdleExeObject" {
            return Some(ExecObject::Idle);
        }
        ExecObject::ALL.iter().copied().find(|e| e.name() == name)
    }

    /// Edge encoding: the position in [`ExecObject::ALL`] plus one (0 = none).
    pub fn id(self) -> u16 {
        let i = ExecObject::ALL.iter().position(|e| *e == self).unwrap_or(0);
        i as u16 + 1
    }

    pub fn from_f64(v: f64) -> Option<ExecObject> {
        let i = v.round();
        if !(1.0..=ExecObject::ALL.len() as f64).contains(&i) {
            return None;
        }
        ExecObject::ALL.get(i as usize - 1).copied()
    }
}

/// One instantiated skill: plain, fixed-size data, so a blackboard can carry it as is.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SkillObject {
    /// The task instance this skill runs for; unique per start, never reused.
    pub instance: u32,
    pub exec: ExecObject,
    /// The three task parameters of the task buffer (Table 3.2).
    pub params: [f64; 3],
}

/// What the execution supervisor asks of a planner (arm or hand).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum ExecRequest {
    Start(SkillObject),
    /// Go to the safe state (via rollback where needed), then signal it.
    Abort {
        instance: u32,
    },
    /// The watchdog fired: same as abort, for a different reason (thesis Fig. 3.7).
    Timeout {
        instance: u32,
    },
}

/// Why a skill cannot go on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum ExceptionCode {
    /// The arm made no progress towards a target (out of reach or at a joint limit).
    Unreachable,
    /// The hand closed on nothing.
    GraspMissed,
    /// A held object is no longer in the hand.
    ObjectLost,
    /// The object the task needs is not seen or not where the task needs it.
    NoObject,
    /// The task's precondition does not hold (e.g. serving water without holding the pot).
    Precondition,
    /// A start request carried parameters the skill cannot use.
    BadParameter,
    /// The start request named a skill object on the blackboard that never showed up there.
    NoSkillObject,
}

impl ExceptionCode {
    pub const ALL: [ExceptionCode; 7] = [
        ExceptionCode::Unreachable,
        ExceptionCode::GraspMissed,
        ExceptionCode::ObjectLost,
        ExceptionCode::NoObject,
        ExceptionCode::Precondition,
        ExceptionCode::BadParameter,
        ExceptionCode::NoSkillObject,
    ];

    /// Edge encoding 1..=7.
    pub fn id(self) -> u8 {
        self as u8 + 1
    }

    pub fn from_f64(v: f64) -> Option<ExceptionCode> {
        ExceptionCode::ALL
            .into_iter()
            .find(|c| f64::from(c.id()) == v.round())
    }

    pub fn describe(self) -> &'static str {
        match self {
            ExceptionCode::Unreachable => "the arm cannot reach the target",
            ExceptionCode::GraspMissed => "the grasp missed",
            ExceptionCode::ObjectLost => "the object slipped out of the hand",
            ExceptionCode::NoObject => "the object is not there",
            ExceptionCode::Precondition => "the task cannot start in this situation",
            ExceptionCode::BadParameter => "the task parameters are invalid",
            ExceptionCode::NoSkillObject => "the skill object did not arrive",
        }
    }
}

/// What a skill reports.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum SignalKind {
    /// Finished normally.
    Done,
    /// Cannot go on; the skill now goes to its safe state and will signal `SafeReached`.
    Exception(ExceptionCode),
    /// The safe state is reached (after an abort, a timeout or an exception).
    SafeReached,
}

impl SignalKind {
    /// Edge encoding: 1 done, 2 exception, 3 safe reached.
    pub fn id(self) -> u8 {
        match self {
            SignalKind::Done => 1,
            SignalKind::Exception(_) => 2,
            SignalKind::SafeReached => 3,
        }
    }
}

/// A signal with the instance it belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct SkillSignal {
    pub instance: u32,
    pub kind: SignalKind,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_and_ids_round_trip() {
        for e in ExecObject::ALL {
            assert_eq!(ExecObject::parse(e.name()), Some(*e));
            assert_eq!(ExecObject::from_f64(f64::from(e.id())), Some(*e));
        }
        assert_eq!(ExecObject::from_f64(0.0), None);
        assert_eq!(ExecObject::parse("IdleExeObject"), Some(ExecObject::Idle));
        assert_eq!(ExecObject::parse("NoSuchObject"), None);
    }

    #[test]
    fn skill_object_is_fixed_size_plain_data() {
        // Copy + no heap: a blackboard can hold it as bytes.
        fn is_copy<T: Copy>() {}
        is_copy::<SkillObject>();
        assert!(std::mem::size_of::<SkillObject>() <= 40);
    }
}

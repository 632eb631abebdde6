//! The multi-finger hand: the grasp types the tactile symbols name (thesis Figs 4.9, 4.10) and
//! a kinematic finger closure that stops on contact with an object.

use serde::{Deserialize, Serialize};

/// A hand posture. The numeric id is what control and sensor edges carry.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum GraspType {
    /// Prismatic grasp with 2 fingers (Fig. 4.9a).
    Prismatic2,
    /// Prismatic grasp with 5 fingers (Fig. 4.9b); the sideways bottle grasp of mission 1.
    Prismatic5,
    /// Turn back of hand upwards and prismatic grasp (Fig. 4.9c, `ROTUPPRISMATIC4`).
    RotUpPrismatic4,
    /// Turn back of hand downwards and prismatic grasp (Fig. 4.9d).
    RotDownPrismatic,
    /// Hook grasp (Fig. 4.9e), e.g. a pot handle.
    Hook,
    /// Pointing index finger (Fig. 4.9f).
    Point,
    /// Tablet grasp (Fig. 4.10d), flat objects such as a plate.
    Tablet,
    /// Two fingers inside a rim, thumb outside: the top cup grasp of mission 2 (thesis 4.5.2).
    RimTwoInThumbOut,
}

impl GraspType {
    pub const ALL: [GraspType; 8] = [
        GraspType::Prismatic2,
        GraspType::Prismatic5,
        GraspType::RotUpPrismatic4,
        GraspType::RotDownPrismatic,
        GraspType::Hook,
        GraspType::Point,
        GraspType::Tablet,
        GraspType::RimTwoInThumbOut,
    ];

    /// Edge encoding: 1..=8 (0 means "no grasp", an open hand).
    pub fn id(self) -> u8 {
        match self {
            GraspType::Prismatic2 => 1,
            GraspType::Prismatic5 => 2,
            GraspType::RotUpPrismatic4 => 3,
            GraspType::RotDownPrismatic => 4,
            GraspType::Hook => 5,
            GraspType::Point => 6,
            GraspType::Tablet => 7,
            GraspType::RimTwoInThumbOut => 8,
        }
    }

    /// Decodes an edge value; `None` for 0 and for anything that is not a known id.
    pub fn from_f64(v: f64) -> Option<GraspType> {
        GraspType::ALL
            .into_iter()
            .find(|g| f64::from(g.id()) == v.round())
    }

    /// The fingers that move, as a bit mask thumb=0 .. little=4.
    pub fn fingers(self) -> u8 {
        match self {
            GraspType::Prismatic2 | GraspType::RimTwoInThumbOut => 0b00111,
            GraspType::Point => 0b11101,
            GraspType::Hook => 0b11110,
            _ => 0b11111,
        }
    }
}

/// What the hand is told to do.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct HandCommand {
    /// The posture to close into; `None` opens the hand.
    pub grasp: Option<GraspType>,
    /// Grip force in newtons when closed on an object (from the symbol's pressure).
    pub force: f64,
}

/// The hand's measured state.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct HandState {
    pub grasp: Option<GraspType>,
    /// 0 = fully open, 1 = fully closed.
    pub closure: f64,
    /// The fingers touch an object and stopped on it.
    pub contact: bool,
    /// Grip force applied, newtons.
    pub force: f64,
}

/// Kinematic hand: fingers move at a fixed speed towards open or closed.
#[derive(Debug, Clone)]
pub struct Hand {
    pub state: HandState,
    /// Closure change per second.
    pub speed: f64,
}

impl Default for Hand {
    fn default() -> Hand {
        Hand {
            state: HandState::default(),
            speed: 1.25,
        }
    }
}

impl Hand {
    /// Advances by `dt`. `stop_at` is the closure at which the fingers would touch the object
    /// in the grasp zone, if any.
    pub fn step(&mut self, dt: f64, cmd: &HandCommand, stop_at: Option<f64>) {
        let s = &mut self.state;
        match cmd.grasp {
            None => {
                s.closure = (s.closure - self.speed * dt).max(0.0);
                s.contact = false;
                s.force = 0.0;
                if s.closure == 0.0 {
                    s.grasp = None;
                }
            }
            Some(g) => {
                if s.grasp != Some(g) && s.closure > 0.0 {
                    // Changing posture needs the fingers open first.
                    s.closure = (s.closure - self.speed * dt).max(0.0);
                    s.contact = false;
                    s.force = 0.0;
                    return;
                }
                s.grasp = Some(g);
                let limit = stop_at.unwrap_or(1.0).clamp(0.0, 1.0);
                if s.closure + self.speed * dt >= limit {
                    s.closure = limit;
                    s.contact = stop_at.is_some();
                    s.force = if s.contact { cmd.force.max(0.0) } else { 0.0 };
                } else {
                    s.closure += self.speed * dt;
                    s.contact = false;
                    s.force = 0.0;
                }
            }
        }
    }

    /// Fully closed on nothing: a grasp that missed.
    pub fn closed_empty(&self) -> bool {
        self.state.grasp.is_some() && self.state.closure >= 1.0 && !self.state.contact
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grasp_ids_round_trip_and_zero_is_open() {
        for g in GraspType::ALL {
            assert_eq!(GraspType::from_f64(f64::from(g.id())), Some(g));
        }
        assert_eq!(GraspType::from_f64(0.0), None);
        assert_eq!(GraspType::from_f64(99.0), None);
    }

    #[test]
    fn fingers_stop_on_the_object() {
        let mut h = Hand::default();
        let cmd = HandCommand {
            grasp: Some(GraspType::Prismatic5),
            force: 10.0,
        };
        for _ in 0..2000 {
            h.step(0.001, &cmd, Some(0.6));
        }
        assert_eq!(h.state.closure, 0.6);
        assert!(h.state.contact);
        assert_eq!(h.state.force, 10.0);
        assert!(!h.closed_empty());
    }

    #[test]
    fn closing_on_nothing_is_detected_and_opening_clears_the_grasp() {
        let mut h = Hand::default();
        let close = HandCommand {
            grasp: Some(GraspType::Prismatic2),
            force: 5.0,
        };
        for _ in 0..1000 {
            h.step(0.001, &close, None);
        }
        assert!(h.closed_empty());
        for _ in 0..1000 {
            h.step(0.001, &HandCommand::default(), None);
        }
        assert_eq!(h.state.grasp, None);
        assert_eq!(h.state.closure, 0.0);
    }
}

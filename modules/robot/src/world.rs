//! The simulated kitchen counter: a table and four objects (cup, plate, pot, bottle) that can be
//! grasped, held, put down and handed over to a human hand.

use nalgebra::{Rotation3, Vector3};
use serde::{Deserialize, Serialize};

use crate::hand::{GraspType, HandState};
use crate::kinematics::Pose;

/// Height of the table top in the base frame (the shoulder is at 0).
pub const TABLE_Z: f64 = -0.40;

/// The objects of the scenario (thesis 5.9.2 names cups, plates and pots; 4.5.2 a bottle).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum ObjectKind {
    Cup,
    Plate,
    Pot,
    Bottle,
}

impl ObjectKind {
    pub const ALL: [ObjectKind; 4] = [
        ObjectKind::Cup,
        ObjectKind::Plate,
        ObjectKind::Pot,
        ObjectKind::Bottle,
    ];

    /// Edge encoding 1..=4; 0 means "no object".
    pub fn id(self) -> u8 {
        self as u8 + 1
    }

    pub fn from_f64(v: f64) -> Option<ObjectKind> {
        ObjectKind::ALL
            .into_iter()
            .find(|k| f64::from(k.id()) == v.round())
    }

    pub fn name(self) -> &'static str {
        match self {
            ObjectKind::Cup => "cup",
            ObjectKind::Plate => "plate",
            ObjectKind::Pot => "pot",
            ObjectKind::Bottle => "bottle",
        }
    }

    pub fn parse(s: &str) -> Option<ObjectKind> {
        ObjectKind::ALL.into_iter().find(|k| k.name() == s)
    }

    /// Height above the table of the point the hand closes on, mass, and the finger closure at
    /// which the fingers touch it.
    fn geometry(self) -> (f64, f64, f64) {
        match self {
            // The top grasp of mission 2 closes at the rim (fingers inside, thumb outside).
            ObjectKind::Cup => (0.09, 0.25, 0.45),
            ObjectKind::Plate => (0.01, 0.30, 0.80),
            ObjectKind::Pot => (0.15, 1.20, 0.70),
            ObjectKind::Bottle => (0.12, 0.60, 0.55),
        }
    }

    /// The grasps that hold this object, each with the approach direction it needs.
    pub fn grasps(self) -> &'static [(GraspType, Approach)] {
        match self {
            ObjectKind::Cup => &[
                (GraspType::RimTwoInThumbOut, Approach::FromTop),
                (GraspType::Prismatic5, Approach::Sideways),
            ],
            ObjectKind::Plate => &[(GraspType::Tablet, Approach::Sideways)],
            ObjectKind::Pot => &[
                (GraspType::Hook, Approach::Sideways),
                (GraspType::Prismatic5, Approach::Sideways),
            ],
            ObjectKind::Bottle => &[
                (GraspType::Prismatic5, Approach::Sideways),
                (GraspType::Prismatic2, Approach::Sideways),
            ],
        }
    }

    pub fn mass(self) -> f64 {
        self.geometry().1
    }
}

/// Direction the hand's approach axis must point for a grasp.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Approach {
    /// Horizontal approach axis.
    Sideways,
    /// Approach axis pointing down.
    FromTop,
}

impl Approach {
    /// Within 25 degrees of the wanted direction.
    pub fn matches(self, approach: &Vector3<f64>) -> bool {
        let tol = 25f64.to_radians();
        match self {
            Approach::Sideways => approach.z.abs() <= tol.sin(),
            Approach::FromTop => -approach.z >= tol.cos(),
        }
    }
}

/// Where an object is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Place {
    OnTable,
    InHand,
    WithHuman,
    /// Released outside the table: fell to the floor.
    Dropped,
}

impl Place {
    /// Edge encoding.
    pub fn id(self) -> u8 {
        match self {
            Place::OnTable => 0,
            Place::InHand => 1,
            Place::WithHuman => 2,
            Place::Dropped => 3,
        }
    }
}

/// One object: the position of its grasp point, and where it is.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Object {
    pub kind: ObjectKind,
    pub grasp_point: Vector3<f64>,
    pub place: Place,
    /// The grasp it is held with while in the hand.
    pub held_with: Option<GraspType>,
    /// Offset of the grasp point from the tool centre point while held, tool frame.
    offset: Vector3<f64>,
}

/// The table, the objects and an optional human hand to hand objects to.
#[derive(Debug, Clone)]
pub struct World {
    pub objects: Vec<Object>,
    /// Where a human hand waits for a handover, when there is one.
    pub human_hand: Option<Vector3<f64>>,
}

/// Distance from the grasp point within which closing the hand takes the object.
pub const GRASP_TOLERANCE: f64 = 0.03;

impl World {
    /// An empty counter.
    pub fn empty() -> World {
        World {
            objects: Vec::new(),
            human_hand: None,
        }
    }

    /// Puts an object on the table with its base at (x, y).
    pub fn place(&mut self, kind: ObjectKind, x: f64, y: f64) {
        self.objects.retain(|o| o.kind != kind);
        self.objects.push(Object {
            kind,
            grasp_point: Vector3::new(x, y, TABLE_Z + kind.geometry().0),
            place: Place::OnTable,
            held_with: None,
            offset: Vector3::zeros(),
        });
    }

    pub fn object(&self, kind: ObjectKind) -> Option<&Object> {
        self.objects.iter().find(|o| o.kind == kind)
    }

    /// The object held by the hand, if any.
    pub fn held(&self) -> Option<&Object> {
        self.objects.iter().find(|o| o.place == Place::InHand)
    }

    /// The closure at which the fingers would touch an object, for the hand at `tool` closing
    /// into `grasp`. A held object keeps the fingers where they are.
    pub fn contact_closure(&self, tool: &Pose, grasp: Option<GraspType>) -> Option<f64> {
        if let Some(o) = self.held() {
            return Some(o.kind.geometry().2);
        }
        let g = grasp?;
        self.graspable(tool, g).map(|o| o.kind.geometry().2)
    }

    fn graspable(&self, tool: &Pose, g: GraspType) -> Option<&Object> {
        let approach = tool.approach();
        self.objects.iter().find(|o| {
            o.place == Place::OnTable
                && (o.grasp_point - tool.position).norm() <= GRASP_TOLERANCE
                && o.kind
                    .grasps()
                    .iter()
                    .any(|(t, a)| *t == g && a.matches(&approach))
        })
    }

    /// Updates objects after the hand moved: takes an object the fingers closed on, carries
    /// the held one with the tool, and lets go of it when the hand opens.
    pub fn step(&mut self, tool: &Pose, hand: &HandState) {
        let holding = self.objects.iter().position(|o| o.place == Place::InHand);
        match holding {
            Some(i) => {
                let o = &mut self.objects[i];
                if hand.contact {
                    o.grasp_point = tool.position + tool.rotation * o.offset;
                } else {
                    let human = self.human_hand;
                    let o = &mut self.objects[i];
                    o.held_with = None;
                    o.place = release_place(o.grasp_point, o.kind, human);
                    if o.place == Place::OnTable {
                        o.grasp_point.z = TABLE_Z + o.kind.geometry().0;
                    }
                }
            }
            None => {
                let Some(g) = hand.grasp.filter(|_| hand.contact) else {
                    return;
                };
                let picked = self.graspable(tool, g).map(|o| o.kind);
                if let Some(kind) = picked {
                    let inv: Rotation3<f64> = tool.rotation.inverse();
                    if let Some(o) = self.objects.iter_mut().find(|o| o.kind == kind) {
                        o.place = Place::InHand;
                        o.held_with = Some(g);
                        o.offset = inv * (o.grasp_point - tool.position);
                    }
                }
            }
        }
    }
}

fn release_place(p: Vector3<f64>, kind: ObjectKind, human: Option<Vector3<f64>>) -> Place {
    if human.is_some_and(|h| (h - p).norm() <= 0.12) {
        return Place::WithHuman;
    }
    let base = p.z - kind.geometry().0;
    let over_table = (0.2..=1.2).contains(&p.x) && p.y.abs() <= 0.8;
    // Set down gently: the base must be within 5 cm of the table top.
    if over_table && (base - TABLE_Z).abs() <= 0.05 {
        Place::OnTable
    } else {
        Place::Dropped
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn closed(g: GraspType) -> HandState {
        HandState {
            grasp: Some(g),
            closure: 0.5,
            contact: true,
            force: 10.0,
        }
    }

    #[test]
    fn a_cup_is_taken_only_from_the_top_with_the_rim_grasp() {
        let mut w = World::empty();
        w.place(ObjectKind::Cup, 0.6, 0.0);
        let rim = w.object(ObjectKind::Cup).map(|o| o.grasp_point);
        let Some(rim) = rim else {
            panic!("cup placed");
        };
        let sideways = Pose {
            position: rim,
            rotation: Rotation3::identity(),
        };
        assert_eq!(
            w.contact_closure(&sideways, Some(GraspType::RimTwoInThumbOut)),
            None
        );
        let top = Pose {
            position: rim,
            rotation: Rotation3::from_euler_angles(0.0, std::f64::consts::FRAC_PI_2, 0.0),
        };
        assert!(
            w.contact_closure(&top, Some(GraspType::RimTwoInThumbOut))
                .is_some()
        );
        w.step(&top, &closed(GraspType::RimTwoInThumbOut));
        assert_eq!(w.held().map(|o| o.kind), Some(ObjectKind::Cup));
        let lifted = Pose {
            position: rim + Vector3::new(0.0, 0.0, 0.1),
            ..top
        };
        w.step(&lifted, &closed(GraspType::RimTwoInThumbOut));
        let z = w.object(ObjectKind::Cup).map(|o| o.grasp_point.z);
        assert!(z.is_some_and(|z| (z - rim.z - 0.1).abs() < 1e-9));
    }

    #[test]
    fn release_goes_to_the_human_hand_the_table_or_the_floor() {
        let p = Vector3::new(0.5, 0.0, TABLE_Z + 0.12);
        assert_eq!(release_place(p, ObjectKind::Bottle, None), Place::OnTable);
        assert_eq!(
            release_place(p, ObjectKind::Bottle, Some(p)),
            Place::WithHuman
        );
        let high = Vector3::new(0.5, 0.0, 0.2);
        assert_eq!(
            release_place(high, ObjectKind::Bottle, None),
            Place::Dropped
        );
    }
}

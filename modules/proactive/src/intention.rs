//! Intention estimation (5.3, 5.9.2): from perception to a PDFI over the intentions of Table 5.6.
//!
//! The thesis takes its PDFI from a hybrid dynamic Bayes net that it does not include. This
//! estimator follows the conditions of 5.9.2 instead:
//!
//! * grasping: the probability that a hand holds an object is 1 up to 20 cm hand-object distance
//!   and then falls as a Gaussian tail to zero (the "maximum value up to 20 cm" density);
//! * `happy` when the person is about 1.8 m away or more (or not seen);
//! * close and empty-handed: `shake_hands`; close with an object: `give_object_to_robot`;
//! * the robot holds a cup or plate and is approached: `take_object_from_robot` (a person who
//!   brings an object of their own makes `give_object_to_robot` nearly as likely, an ambiguity);
//! * the robot holds a pot: with a cup `pour_drink`, with a plate `put_down_pot`, empty-handed
//!   `take_object_from_robot` (the person takes the pot).
//!
//! Each condition gives a score in [0, 1]; score plus a floor, normalised, is the instantaneous
//! distribution. The temporal model assumes the intention persists from cycle to cycle: the
//! estimate moves towards the instantaneous distribution by `rate` per cycle (a first-order
//! low-pass, the simplest dynamic model), so it evolves smoothly and a single-frame tracker
//! glitch moves it only a little.

/// What the robot holds (the situation context of 5.9.2), encoded on edges as 0, 1, 2.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RobotContext {
    Nothing,
    CupOrPlate,
    Pot,
}

impl RobotContext {
    /// Decodes the edge value (rounded); anything else is `None`.
    pub fn from_code(v: f64) -> Option<RobotContext> {
        match v.round() as i64 {
            0 if v.is_finite() => Some(RobotContext::Nothing),
            1 => Some(RobotContext::CupOrPlate),
            2 => Some(RobotContext::Pot),
            _ => None,
        }
    }

    pub fn code(self) -> f64 {
        match self {
            RobotContext::Nothing => 0.0,
            RobotContext::CupOrPlate => 1.0,
            RobotContext::Pot => 2.0,
        }
    }
}

/// The tracked objects of the scenario, in edge order.
pub const OBJECTS: [&str; 2] = ["cup", "plate"];
/// The tracked hands, in edge order.
pub const HANDS: [&str; 2] = ["left", "right"];

/// One cycle's perception.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Percept {
    /// Person-robot distance in m; `None` when no person is tracked.
    pub person_distance: Option<f64>,
    /// `hand_object[h][o]`: distance of hand `h` to object `o` in m (`INFINITY` = not tracked).
    pub hand_object: [[f64; 2]; 2],
    pub context: RobotContext,
}

/// Tunable constants of the estimator.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EstimatorParams {
    /// Distance at which "close" is 0.5; 1.8 m and beyond is far (5.9.2).
    pub near_m: f64,
    /// Width of the close/far transition.
    pub near_width_m: f64,
    /// Grasp probability is 1 up to this hand-object distance (5.9.2: 20 cm).
    pub grasp_flat_m: f64,
    /// Standard deviation of the tail beyond `grasp_flat_m`.
    pub grasp_sigma_m: f64,
    /// Score floor: no intention is ever impossible.
    pub floor: f64,
    /// Fraction of the way to the instantaneous distribution per cycle.
    pub rate: f64,
}

impl Default for EstimatorParams {
    fn default() -> EstimatorParams {
        EstimatorParams {
            near_m: 1.5,
            near_width_m: 0.1,
            grasp_flat_m: 0.2,
            grasp_sigma_m: 0.1,
            floor: 0.01,
            rate: 0.2,
        }
    }
}

/// Probability that a hand at distance `d` holds the object (1 up to `flat`, then a Gaussian tail).
pub fn grasp_probability(d: f64, flat: f64, sigma: f64) -> f64 {
    if !d.is_finite() || d < 0.0 {
        return 0.0;
    }
    if d <= flat {
        1.0
    } else {
        let x = (d - flat) / sigma.max(1e-9);
        (-0.5 * x * x).exp()
    }
}

/// The six intentions the model knows, as named in the tables file.
const KNOWN: [&str; 6] = [
    "pour_drink",
    "put_down_pot",
    "give_object_to_robot",
    "take_object_from_robot",
    "shake_hands",
    "happy",
];

/// The estimator: maps each known intention to its index in the tables' intention list.
#[derive(Debug, Clone)]
pub struct IntentionEstimator {
    params: EstimatorParams,
    /// `slot[k]` = table index of `KNOWN[k]`, if the tables have it.
    slot: [Option<usize>; 6],
    n: usize,
    estimate: Vec<f64>,
    instant: Vec<f64>,
    primed: bool,
}

impl IntentionEstimator {
    /// `intentions`: the names in the order of the PDFI to produce. Names the model does not
    /// know get only the floor; known names missing from the list are dropped.
    pub fn new(intentions: &[String], params: EstimatorParams) -> IntentionEstimator {
        let mut slot = [None; 6];
        for (k, name) in KNOWN.iter().enumerate() {
            slot[k] = intentions.iter().position(|i| i == name);
        }
        let n = intentions.len();
        IntentionEstimator {
            params,
            slot,
            n,
            estimate: vec![1.0 / n.max(1) as f64; n],
            instant: vec![0.0; n],
            primed: false,
        }
    }

    /// The instantaneous scores of 5.9.2 in `KNOWN` order.
    pub fn scores(&self, p: &Percept) -> [f64; 6] {
        let q = &self.params;
        let near = match p.person_distance {
            Some(d) if d.is_finite() => 1.0 / (1.0 + ((d - q.near_m) / q.near_width_m).exp()),
            _ => 0.0,
        };
        let far = 1.0 - near;
        let held = |o: usize| {
            (0..2)
                .map(|h| grasp_probability(p.hand_object[h][o], q.grasp_flat_m, q.grasp_sigma_m))
                .fold(0.0, f64::max)
        };
        let (cup, plate) = (held(0), held(1));
        let holds = 1.0 - (1.0 - cup) * (1.0 - plate);
        let mut s = [0.0; 6];
        let [pour, put, give, take, shake, happy] = &mut s;
        *happy = far;
        match p.context {
            RobotContext::Nothing => {
                *shake = near * (1.0 - holds);
                *give = near * holds;
            }
            RobotContext::CupOrPlate => {
                *take = near * (1.0 - 0.5 * holds);
                *give = 0.6 * near * holds;
            }
            RobotContext::Pot => {
                *pour = near * cup;
                *put = near * plate;
                *take = near * (1.0 - holds);
            }
        }
        s
    }

    /// One cycle: updates and returns the PDFI (sums to 1, in the tables' intention order).
    pub fn step(&mut self, p: &Percept) -> &[f64] {
        let s = self.scores(p);
        self.instant.iter_mut().for_each(|v| *v = self.params.floor);
        for (k, slot) in self.slot.iter().enumerate() {
            if let Some(j) = slot {
                self.instant[*j] += s[k];
            }
        }
        let total: f64 = self.instant.iter().sum();
        if total > 0.0 {
            self.instant.iter_mut().for_each(|v| *v /= total);
        }
        if self.primed {
            let r = self.params.rate;
            for (e, i) in self.estimate.iter_mut().zip(&self.instant) {
                *e += r * (i - *e);
            }
        } else {
            self.estimate.copy_from_slice(&self.instant);
            self.primed = true;
        }
        &self.estimate
    }

    /// Starts the temporal model from `p` (e.g. the estimate of a previous instance).
    pub fn seed(&mut self, p: &[f64]) {
        if p.len() == self.estimate.len() {
            self.estimate.copy_from_slice(p);
            self.primed = true;
        }
    }

    pub fn estimate(&self) -> &[f64] {
        &self.estimate
    }

    pub fn n_intentions(&self) -> usize {
        self.n
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names() -> Vec<String> {
        KNOWN.iter().map(|s| s.to_string()).collect()
    }

    fn percept(d: f64, cup: f64, plate: f64, context: RobotContext) -> Percept {
        Percept {
            person_distance: Some(d),
            hand_object: [[cup, f64::INFINITY], [f64::INFINITY, plate]],
            context,
        }
    }

    fn settle(p: &Percept) -> Vec<f64> {
        let mut e = IntentionEstimator::new(&names(), EstimatorParams::default());
        for _ in 0..100 {
            e.step(p);
        }
        e.estimate().to_vec()
    }

    fn argmax(v: &[f64]) -> usize {
        (0..v.len()).fold(0, |b, i| if v[i] > v[b] { i } else { b })
    }

    #[test]
    fn grasp_is_flat_to_20_cm_then_falls_to_zero() {
        assert_eq!(grasp_probability(0.0, 0.2, 0.1), 1.0);
        assert_eq!(grasp_probability(0.2, 0.2, 0.1), 1.0);
        let g = grasp_probability(0.3, 0.2, 0.1);
        assert!((g - (-0.5f64).exp()).abs() < 1e-12);
        assert!(grasp_probability(0.8, 0.2, 0.1) < 1e-6);
        assert_eq!(grasp_probability(f64::INFINITY, 0.2, 0.1), 0.0);
    }

    #[test]
    fn conditions_of_5_9_2() {
        use RobotContext::*;
        let far = 9.0;
        assert_eq!(
            argmax(&settle(&percept(2.5, far, far, Nothing))),
            5,
            "happy"
        );
        assert_eq!(
            argmax(&settle(&percept(0.8, far, far, Nothing))),
            4,
            "shake hands"
        );
        assert_eq!(
            argmax(&settle(&percept(0.8, 0.1, far, Nothing))),
            2,
            "give object"
        );
        assert_eq!(
            argmax(&settle(&percept(0.8, far, far, CupOrPlate))),
            3,
            "take object"
        );
        assert_eq!(
            argmax(&settle(&percept(0.8, 0.1, far, Pot))),
            0,
            "pour drink"
        );
        assert_eq!(
            argmax(&settle(&percept(0.8, far, 0.1, Pot))),
            1,
            "put down pot"
        );
        let none = Percept {
            person_distance: None,
            hand_object: [[far; 2]; 2],
            context: Pot,
        };
        assert_eq!(argmax(&settle(&none)), 5, "nobody there");
    }

    #[test]
    fn cup_and_plate_with_a_pot_is_ambiguous() {
        let p = settle(&percept(0.8, 0.12, 0.3, RobotContext::Pot));
        assert!(p[0] > p[1] && p[1] > 0.25, "{p:?}");
    }

    #[test]
    fn estimate_is_a_distribution_and_moves_smoothly() {
        let mut e = IntentionEstimator::new(&names(), EstimatorParams::default());
        let far = percept(2.5, 9.0, 9.0, RobotContext::Nothing);
        let near = percept(0.8, 9.0, 9.0, RobotContext::Nothing);
        for _ in 0..50 {
            e.step(&far);
        }
        let before = e.estimate()[4];
        let after = e.step(&near)[4];
        assert!((e.estimate().iter().sum::<f64>() - 1.0).abs() < 1e-9);
        // one cycle moves the estimate by `rate` of the way, not all of it
        assert!(after > before && after < 0.3, "{before} -> {after}");
    }

    #[test]
    fn unknown_intentions_get_the_floor_only() {
        let mut names = names();
        names.push("dance".into());
        let mut e = IntentionEstimator::new(&names, EstimatorParams::default());
        let p = e
            .step(&percept(0.8, 9.0, 9.0, RobotContext::Nothing))
            .to_vec();
        assert!(p[6] < 0.02 && p[4] > 0.8, "{p:?}");
    }

    #[test]
    fn context_codes_round_trip() {
        for c in [
            RobotContext::Nothing,
            RobotContext::CupOrPlate,
            RobotContext::Pot,
        ] {
            assert_eq!(RobotContext::from_code(c.code()), Some(c));
        }
        assert_eq!(RobotContext::from_code(f64::NAN), None);
        assert_eq!(RobotContext::from_code(3.0), None);
    }
}

//! The direct control mode (section 4.3.2, Fig. 4.13): contacts drive the robot at the sensor
//! rate, relative to where the first finger touched down.
//!
//! Translating the TCP: the middle finger moves it in x-y; while the index finger also touches,
//! the TCP moves towards +z, while the ring finger touches towards -z, with a speed proportional
//! to that finger's distance from the middle finger; the thumb moves the redundant elbow of the
//! 7-DOF arm. Rotating the TCP or the head: one finger's x-y motion becomes pan and tilt.
//! When the driving finger lifts, motion stops; the next touch starts from a new origin.
//!
//! Setpoints are offsets from the robot pose at touch-down: every touch-down increments
//! [`DirectSetpoint::origin_seq`], which tells the robot to latch its current pose as origin.
//! z is integrated here from the finger speed so all outputs have one meaning (an offset);
//! the speed itself is output too.

/// A finger role. Assigning roles to tracked contacts is the tactile layer's job.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Finger {
    Thumb = 0,
    Index = 1,
    Middle = 2,
    Ring = 3,
    Little = 4,
}

impl Finger {
    pub const ALL: [Finger; 5] = [
        Finger::Thumb,
        Finger::Index,
        Finger::Middle,
        Finger::Ring,
        Finger::Little,
    ];

    pub fn name(self) -> &'static str {
        ["thumb", "index", "middle", "ring", "little"][self as usize]
    }
}

/// One contact sample: position in sensor units (mm or cells) and pressure.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactSample {
    pub finger: Finger,
    pub x: f64,
    pub y: f64,
    pub pressure: f64,
    pub touching: bool,
}

/// What the contacts drive.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Target {
    /// TCP translation (x-y, z, elbow).
    Tcp,
    /// Head pan and tilt.
    Head,
    /// TCP pan and tilt.
    Orientation,
}

/// Scale factors of the direct mode.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DirectScales {
    /// Metres of TCP motion per sensor unit of middle-finger motion.
    pub xy: f64,
    /// m/s of z speed per sensor unit of index- or ring-to-middle distance.
    pub z_speed: f64,
    /// Radians of elbow motion per sensor unit of thumb motion along x.
    pub elbow: f64,
    /// Radians of pan or tilt per sensor unit of finger motion.
    pub angle: f64,
    /// Push force per unit of pressure ("how strongly the robot should push", 4.3.1).
    pub pressure: f64,
}

impl Default for DirectScales {
    fn default() -> DirectScales {
        DirectScales {
            xy: 0.002,
            z_speed: 0.002,
            elbow: 0.02,
            angle: 0.02,
            pressure: 1.0,
        }
    }
}

/// The direct-mode output.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct DirectSetpoint {
    /// True while the driving finger touches; false means hold still.
    pub active: bool,
    /// Incremented at every touch-down: latch the current pose as origin.
    pub origin_seq: u64,
    /// TCP offset from the origin, m.
    pub tcp: [f64; 3],
    /// TCP z speed from index/ring finger, m/s (already integrated into `tcp[2]`).
    pub tcp_vz: f64,
    /// Elbow offset, rad.
    pub elbow: f64,
    /// TCP pan and tilt offsets, rad.
    pub tcp_pan: f64,
    pub tcp_tilt: f64,
    /// Head pan and tilt offsets, rad.
    pub head_pan: f64,
    pub head_tilt: f64,
    /// Requested push force.
    pub push: f64,
}

/// The direct-mode mapping, one [`DirectMapper::update`] per sensor frame.
#[derive(Debug, Clone)]
pub struct DirectMapper {
    scales: DirectScales,
    target: Option<Target>,
    driver: Option<Finger>,
    origin: (f64, f64),
    thumb: Option<((f64, f64), f64)>,
    out: DirectSetpoint,
}

impl DirectMapper {
    pub fn new(scales: DirectScales) -> DirectMapper {
        DirectMapper {
            scales,
            target: None,
            driver: None,
            origin: (0.0, 0.0),
            thumb: None,
            out: DirectSetpoint::default(),
        }
    }

    pub fn set_scales(&mut self, scales: DirectScales) {
        self.scales = scales;
    }

    /// Selects what the contacts drive; `None` outside the direct mode. A change ends the
    /// current motion, so a finger already down does not jump the new target.
    pub fn set_target(&mut self, target: Option<Target>) {
        if self.target != target {
            self.target = target;
            self.release();
        }
    }

    pub fn target(&self) -> Option<Target> {
        self.target
    }

    pub fn setpoint(&self) -> &DirectSetpoint {
        &self.out
    }

    fn release(&mut self) {
        self.driver = None;
        self.thumb = None;
        self.out.active = false;
        self.out.tcp_vz = 0.0;
        self.out.push = 0.0;
    }

    /// Maps one frame of contacts (any order, missing fingers are not touching); `dt` is the
    /// time since the previous frame, s.
    pub fn update(&mut self, frame: &[ContactSample], dt: f64) -> &DirectSetpoint {
        let Some(target) = self.target else {
            self.release();
            return &self.out;
        };
        let touching = |f: Finger| frame.iter().find(|c| c.finger == f && c.touching);
        let driver = match (target, self.driver) {
            // Translation is always driven by the middle finger (Fig. 4.13).
            (Target::Tcp, _) => touching(Finger::Middle),
            // Rotation keeps the finger that touched first until it lifts.
            (_, Some(f)) => touching(f),
            (_, None) => Finger::ALL.into_iter().find_map(touching),
        };
        let Some(d) = driver.copied() else {
            self.release();
            return &self.out;
        };
        let s = self.scales;
        if self.driver != Some(d.finger) {
            self.driver = Some(d.finger);
            self.origin = (d.x, d.y);
            self.thumb = None;
            self.out.origin_seq += 1;
            self.out.tcp = [0.0; 3];
            self.out.elbow = 0.0;
            match target {
                Target::Tcp => {}
                Target::Head => (self.out.head_pan, self.out.head_tilt) = (0.0, 0.0),
                Target::Orientation => (self.out.tcp_pan, self.out.tcp_tilt) = (0.0, 0.0),
            }
        }
        self.out.active = true;
        self.out.push = d.pressure * s.pressure;
        let (dx, dy) = (d.x - self.origin.0, d.y - self.origin.1);
        match target {
            Target::Tcp => {
                self.out.tcp[0] = dx * s.xy;
                self.out.tcp[1] = dy * s.xy;
                let dist = |c: &ContactSample| (c.x - d.x).hypot(c.y - d.y);
                let up = touching(Finger::Index).map_or(0.0, dist);
                let down = touching(Finger::Ring).map_or(0.0, dist);
                self.out.tcp_vz = (up - down) * s.z_speed;
                self.out.tcp[2] += self.out.tcp_vz * dt.max(0.0);
                match (touching(Finger::Thumb), self.thumb) {
                    (Some(t), None) => self.thumb = Some(((t.x, t.y), self.out.elbow)),
                    (Some(t), Some((o, base))) => self.out.elbow = base + (t.x - o.0) * s.elbow,
                    (None, _) => self.thumb = None,
                }
            }
            Target::Head => {
                self.out.head_pan = dx * s.angle;
                self.out.head_tilt = dy * s.angle;
            }
            Target::Orientation => {
                self.out.tcp_pan = dx * s.angle;
                self.out.tcp_tilt = dy * s.angle;
            }
        }
        &self.out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn c(finger: Finger, x: f64, y: f64) -> ContactSample {
        ContactSample {
            finger,
            x,
            y,
            pressure: 2.0,
            touching: true,
        }
    }

    fn unit() -> DirectScales {
        DirectScales {
            xy: 1.0,
            z_speed: 1.0,
            elbow: 1.0,
            angle: 1.0,
            pressure: 1.0,
        }
    }

    #[test]
    fn the_middle_finger_moves_the_tcp_from_its_touch_down() {
        let mut m = DirectMapper::new(unit());
        m.set_target(Some(Target::Tcp));
        let p = *m.update(&[c(Finger::Middle, 10.0, 10.0)], 0.01);
        assert!(p.active && p.origin_seq == 1 && p.tcp == [0.0, 0.0, 0.0]);
        let p = *m.update(&[c(Finger::Middle, 13.0, 6.0)], 0.01);
        assert_eq!((p.tcp[0], p.tcp[1]), (3.0, -4.0));
        let p = *m.update(&[], 0.01);
        assert!(!p.active);
        let p = *m.update(&[c(Finger::Middle, 50.0, 50.0)], 0.01);
        assert_eq!((p.origin_seq, p.tcp[0]), (2, 0.0));
    }

    #[test]
    fn index_lifts_and_ring_lowers_with_speed_from_their_distance() {
        let mut m = DirectMapper::new(unit());
        m.set_target(Some(Target::Tcp));
        m.update(&[c(Finger::Middle, 0.0, 0.0)], 0.1);
        let p = *m.update(
            &[c(Finger::Middle, 0.0, 0.0), c(Finger::Index, 3.0, 4.0)],
            0.1,
        );
        assert!((p.tcp_vz - 5.0).abs() < 1e-12 && (p.tcp[2] - 0.5).abs() < 1e-12);
        let p = *m.update(
            &[c(Finger::Middle, 0.0, 0.0), c(Finger::Ring, 0.0, 2.0)],
            0.1,
        );
        assert!((p.tcp_vz + 2.0).abs() < 1e-12 && (p.tcp[2] - 0.3).abs() < 1e-12);
    }

    #[test]
    fn the_thumb_moves_the_elbow_and_rotation_takes_the_first_finger() {
        let mut m = DirectMapper::new(unit());
        m.set_target(Some(Target::Tcp));
        m.update(
            &[c(Finger::Middle, 0.0, 0.0), c(Finger::Thumb, -20.0, 0.0)],
            0.1,
        );
        let p = *m.update(
            &[c(Finger::Middle, 0.0, 0.0), c(Finger::Thumb, -25.0, 3.0)],
            0.1,
        );
        assert_eq!(p.elbow, -5.0);
        m.set_target(Some(Target::Head));
        assert!(!m.setpoint().active);
        m.update(&[c(Finger::Index, 5.0, 5.0)], 0.1);
        let p = *m.update(
            &[c(Finger::Index, 6.0, 3.0), c(Finger::Thumb, 0.0, 0.0)],
            0.1,
        );
        assert_eq!((p.head_pan, p.head_tilt), (1.0, -2.0));
    }
}

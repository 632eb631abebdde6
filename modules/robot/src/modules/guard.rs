//! `robot.guard`: the stop line of the robot part. It sits between the skills (or whoever sends
//! setpoints) and the driver, and listens to the MMIs' own command channels directly, so a
//! 'stop' from the dialog manager or the tactile language halts the arm in the robot part's next
//! cycle, however busy the planning part is (the thesis: the human stays in control; stop always
//! wins). The task planner still gets the same stop and aborts the task properly; the guard only
//! makes sure nothing moves in between.
//!
//! | edge | elements |
//! | --- | --- |
//! | control_in | the setpoint layout of [`crate::edges`] (wire `skills.control_out` with `by_name = true`), then `dlg_kind dlg_seq tac_kind tac_seq`: two command channels, a new `seq` is a new command, `kind` equal to the parameter `dlg_stop`/`tac_stop` is a stop (2 on the planner's MMI channel layout, 1 for `language.dfa`'s `command`) |
//! | sensor_in | the robot state (from the driver), to see when the arm is at rest |
//! | control_out | the setpoint layout, to the driver |
//! | sensor_out | `stopped` (1 while the stop holds), `stops` (count), `halt_cycles` (cycles from the stop reaching this part to the arm at rest, last stop), `releases` (count) |
//!
//! While stopped the arm holds (mode 0) and the hand and head keep the setpoints they had at the
//! stop: opening the hand could drop what it holds. The stop holds until the user gives a new
//! command (a new non-stop command on either channel). Stale setpoints are passed on as a hold.

use mca_core::{
    ControlIo, Cycle, EdgeSpec, Interface, Module, ModuleDescriptor, ModuleError, ParamSpec,
    SenseIo,
};

use crate::edges::{SETPOINTS, setpoints_spec, state_spec};
use crate::kinematics::DOF;

/// The MMI channel code of `mca-planner`'s wire layout for stop (the default of both channels).
const STOP: f64 = 2.0;
const CHANNELS: [&str; 2] = ["dlg", "tac"];

struct Channel {
    kind: usize,
    seq: usize,
    /// The `kind` value that means stop on this channel (parameters `dlg_stop`, `tac_stop`).
    stop: f64,
    last: Option<f64>,
}

struct Guard {
    channels: Vec<Channel>,
    dq: Vec<usize>,
    at_rest: f64,
    stopped: bool,
    frozen: [f64; SETPOINTS],
    stops: u64,
    releases: u64,
    /// Cycles since the stop latched while the arm was still moving; `None` once at rest.
    halting: Option<u64>,
    halt_cycles: f64,
}

fn control_in_spec() -> EdgeSpec {
    let mut names: Vec<String> = setpoints_spec().names().map(str::to_string).collect();
    for c in CHANNELS {
        names.push(format!("{c}_kind"));
        names.push(format!("{c}_seq"));
    }
    EdgeSpec::new(names)
}

impl Guard {
    fn new(at_rest: f64, stop_codes: [f64; 2]) -> Result<Guard, mca_core::BuildError> {
        let spec = control_in_spec();
        let state = state_spec();
        let idx = |s: &EdgeSpec, n: &str| {
            s.index_of(n)
                .ok_or_else(|| mca_core::BuildError::Invalid(format!("no element {n}")))
        };
        let channels = CHANNELS
            .iter()
            .zip(stop_codes)
            .map(|(c, stop)| {
                Ok(Channel {
                    kind: idx(&spec, &format!("{c}_kind"))?,
                    seq: idx(&spec, &format!("{c}_seq"))?,
                    stop,
                    last: None,
                })
            })
            .collect::<Result<Vec<_>, mca_core::BuildError>>()?;
        let dq = (0..DOF)
            .map(|i| idx(&state, &format!("dq{i}")))
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Guard {
            channels,
            dq,
            at_rest,
            stopped: false,
            frozen: [0.0; SETPOINTS],
            stops: 0,
            releases: 0,
            halting: None,
            halt_cycles: 0.0,
        })
    }

    /// New commands on the MMI channels since the last cycle: (any stop, any other command).
    fn poll(&mut self, io: &ControlIo<'_>) -> (bool, bool) {
        let (mut stop, mut other) = (false, false);
        for c in &mut self.channels {
            if io.control_in.is_stale(c.seq) {
                continue;
            }
            let seq = io.control_in.get(c.seq);
            let kind = io.control_in.get(c.kind);
            // The first value seen is where the channel stands, not a new command: a guard
            // restarted mid-run must not replay an old stop.
            if let Some(last) = c.last
                && seq != last
                && seq.is_finite()
            {
                if kind == c.stop {
                    stop = true;
                } else if kind > 0.0 {
                    other = true;
                }
            }
            c.last = Some(seq);
        }
        (stop, other)
    }
}

impl Module for Guard {
    fn interface(&self) -> Interface {
        Interface::new()
            .control_in(control_in_spec())
            .control_out(setpoints_spec())
            .sensor_in(state_spec())
            .sensor_out(EdgeSpec::new([
                "stopped",
                "stops",
                "halt_cycles",
                "releases",
            ]))
    }

    fn sense(&mut self, _cycle: &Cycle, io: &mut SenseIo<'_>) -> Result<(), ModuleError> {
        if let Some(n) = self.halting {
            let moving = self
                .dq
                .iter()
                .any(|&i| io.sensor_in.get(i).abs() > self.at_rest || io.sensor_in.is_stale(i));
            if moving {
                self.halting = Some(n + 1);
            } else {
                self.halt_cycles = n as f64;
                self.halting = None;
            }
        }
        let out = &mut io.sensor_out;
        out.set(0, f64::from(u8::from(self.stopped)));
        out.set(1, self.stops as f64);
        out.set(2, self.halt_cycles);
        out.set(3, self.releases as f64);
        Ok(())
    }

    fn control(&mut self, _cycle: &Cycle, io: &mut ControlIo<'_>) -> Result<(), ModuleError> {
        let (stop, other) = self.poll(io);
        let setpoints = &io.control_in.values()[..SETPOINTS];
        if stop {
            if !self.stopped {
                self.frozen.copy_from_slice(setpoints);
                self.frozen[0] = 0.0;
                // Counted from this cycle: the hold goes out now and the driver applies it in
                // its next step, so a halt within one or two cycles is what a working stop shows.
                self.halting = Some(1);
            }
            self.stopped = true;
            self.stops += 1;
        } else if other && self.stopped {
            self.stopped = false;
            self.releases += 1;
        }
        let stale = (0..SETPOINTS).any(|i| io.control_in.is_stale(i));
        let out = io.control_out.values_mut();
        if self.stopped {
            out.copy_from_slice(&self.frozen);
        } else {
            out.copy_from_slice(setpoints);
            if stale {
                out[0] = 0.0;
            }
        }
        Ok(())
    }
}

pub fn descriptor() -> ModuleDescriptor {
    ModuleDescriptor {
        type_name: "robot.guard",
        doc: "stop line of the robot part: MMI stop commands in, setpoints held until the next user command",
        params: vec![
            ParamSpec::f64(
                "at_rest",
                1e-3,
                "joint speed below which the arm counts as halted (rad/s)",
            )
            .range(0.0, 10.0),
            ParamSpec::f64("dlg_stop", STOP, "dlg_kind value that means stop (planner MMI channel: 2)")
                .range(1.0, 1e6),
            ParamSpec::f64(
                "tac_stop",
                STOP,
                "tac_kind value that means stop (planner MMI channel: 2; language.dfa's `command`: 1)",
            )
            .range(1.0, 1e6),
        ],
        build: |p| {
            let f = |n| p.f64(n).map_err(mca_core::BuildError::from);
            Ok(Box::new(Guard::new(
                f("at_rest")?,
                [f("dlg_stop")?, f("tac_stop")?],
            )?))
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::edges::STATE;
    use mca_core::{EdgeIn, EdgeOut, ParamSet};
    use std::time::Duration;

    struct Rig {
        m: Box<dyn Module>,
        cin: Vec<f64>,
        state: Vec<f64>,
        out: Vec<f64>,
        report: Vec<f64>,
        n: u64,
    }

    impl Rig {
        fn new() -> Rig {
            let d = descriptor();
            let m = (d.build)(&ParamSet::defaults(&d.params)).expect("builds");
            let w = m.interface().control_in.width();
            Rig {
                m,
                cin: vec![0.0; w],
                state: vec![0.0; STATE],
                out: vec![0.0; SETPOINTS],
                report: vec![0.0; 4],
                n: 0,
            }
        }

        fn step(&mut self) {
            let cycle = Cycle {
                count: self.n,
                now: Duration::from_millis(self.n),
                period: Duration::from_millis(1),
            };
            self.n += 1;
            let fresh_c = vec![false; self.cin.len()];
            let fresh_s = vec![false; STATE];
            self.m
                .sense(
                    &cycle,
                    &mut SenseIo {
                        sensor_in: EdgeIn::new(&self.state, &fresh_s),
                        control_in: EdgeIn::new(&self.cin, &fresh_c),
                        sensor_out: EdgeOut::new(&mut self.report),
                    },
                )
                .expect("sense");
            self.m
                .control(
                    &cycle,
                    &mut ControlIo {
                        control_in: EdgeIn::new(&self.cin, &fresh_c),
                        sensor_in: EdgeIn::new(&self.state, &fresh_s),
                        sensor_out: &self.report,
                        control_out: EdgeOut::new(&mut self.out),
                    },
                )
                .expect("control");
        }

        fn command(&mut self, channel: usize, kind: f64) {
            let base = SETPOINTS + 2 * channel;
            self.cin[base] = kind;
            self.cin[base + 1] += 1.0;
        }
    }

    #[test]
    fn stop_holds_the_arm_until_the_next_user_command() {
        let mut r = Rig::new();
        r.cin[0] = 2.0; // Cartesian motion from the skills
        r.cin[SETPOINTS - 4] = 3.0; // grasp
        r.state[DOF] = 0.5; // dq0: moving
        r.step();
        assert_eq!(r.out[0], 2.0, "passes setpoints through");
        r.command(0, STOP);
        r.step();
        assert_eq!(r.out[0], 0.0, "holds in the cycle the stop arrives");
        assert_eq!(r.out[SETPOINTS - 4], 3.0, "keeps the grip");
        assert_eq!(r.report[0], 0.0, "report lags one cycle");
        r.state[DOF] = 0.0;
        r.step();
        assert_eq!(r.report[0], 1.0);
        assert_eq!(r.report[2], 1.0, "at rest one cycle after the stop");
        // The planner keeps sending its motion for a while: still held.
        for _ in 0..10 {
            r.step();
            assert_eq!(r.out[0], 0.0);
        }
        r.command(1, 1.0); // a new tactile task command releases it
        r.step();
        assert_eq!(r.out[0], 2.0);
        r.step();
        assert_eq!((r.report[0], r.report[1], r.report[3]), (0.0, 1.0, 1.0));
    }

    #[test]
    fn the_first_value_seen_is_not_a_command() {
        let mut r = Rig::new();
        r.cin[0] = 2.0;
        r.cin[SETPOINTS] = STOP;
        r.cin[SETPOINTS + 1] = 7.0;
        r.step();
        r.step();
        assert_eq!(r.out[0], 2.0, "an old stop on the channel is not replayed");
    }
}

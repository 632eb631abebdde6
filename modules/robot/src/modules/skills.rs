//! `robot.skills`: the arm planner and the hand planner of thesis 3.4.1 as one module of the
//! fast part. It takes the execution supervisor's requests, instantiates the skill objects,
//! runs the skill state machines every cycle against the robot state and raises their signals,
//! each tagged with its task instance.
//!
//! | edge | layout |
//! | ---- | ------ |
//! | control_in | request ring `x0_seq x0_op x0_domain x0_instance x0_exec x0_p1 x0_p2 x0_p3 x0_board_slot` ... `x7_*` ([`crate::skill::wire`]) |
//! | sensor_in | the robot state ([`crate::edges`]): wire `robot.sim.sensor_out` here |
//! | control_out | the setpoints ([`crate::edges`]): wire to `robot.sim.control_in` |
//! | sensor_out | signal ring `s0_seq s0_instance s0_kind s0_code` ... `s7_*`, then `arm_instance arm_phase hand_instance hand_phase bad_requests lost_requests` |
//!
//! Phases: 0 idle, 1 running, 2 rolling back. With parameter `blackboard = true` the module
//! also reads the blackboard port `skills` ([`crate::skill::wire::SkillBoard`]): a start
//! request with `exec = 0` names the board slot its skill object is in. A start whose object
//! does not show up there within 200 cycles (or with no board attached) raises the exception
//! `NoSkillObject` and reports the safe state.
//!
//! Safety: a stale robot state holds the arm and runs no skill; requests that go stale after
//! they were live (the supervisor's part is gone, and with it the watchdog) abort every skill
//! into its safe state.
//!
//! Direct control (parameter `direct = true`, [`crate::direct`]): control_in gets the direct
//! block after the request ring, the element names of `language.direct`'s control_out
//! ([`crate::direct::DIRECT_IN`]: `active origin_seq tcp_dx tcp_dy tcp_dz tcp_vz elbow tcp_pan
//! tcp_tilt head_pan head_tilt push beat`). Wire both producers with `by_name = true`
//! (`supervisor.control_out` and `direct.control_out` to `skills.control_in`). While no arm
//! skill runs, the finger offsets move the TCP (and head) from the pose at touch-down; an arm
//! skill, an abort or timeout request for the arm (what a stop from any MMI becomes) and a stale
//! direct input (edge stale, or `beat` frozen for `direct_stale_s`) end the motion with a hold;
//! after a skill or a stop it resumes only at the next touch-down, after a stale input when
//! the input is fresh again (logged: "direct control drives the arm", "direct
//! control ended"; sensor_out stays the supervisor's layout).

use mca_core::{
    BlackboardAccess, BlackboardReader, ControlIo, Cycle, Interface, Module, ModuleDescriptor,
    ModuleError, ParamSpec, SenseIo,
};

use crate::direct::{DIRECT_IN, DirectControl, DirectInput, DirectOutput, DirectParams};
use crate::driver::{ArmCommand, RobotState, Setpoints};
use crate::edges::{STATE, decode_state, encode_setpoints, setpoints_spec, state_spec};
use crate::ring::{RingReader, RingWriter, ring_spec};
use crate::skill::wire::{
    BOARD_PORT, EXEC_FIELDS, EXEC_SLOTS, ExecWire, SIGNAL_FIELDS, SIGNAL_SLOTS, SkillBoard,
    decode_exec, encode_signal,
};
use crate::skill::{Domain, ExceptionCode, ExecRequest, Executor, Phase, SignalKind, SkillSignal};
use crate::world::ObjectKind;

/// Cycles a start waits for its skill object on the blackboard.
const BOARD_WAIT_CYCLES: u32 = 200;

const STATUS: [&str; 6] = [
    "arm_instance",
    "arm_phase",
    "hand_instance",
    "hand_phase",
    "bad_requests",
    "lost_requests",
];

#[derive(Debug, Clone, Copy)]
struct Waiting {
    domain: Domain,
    instance: u32,
    slot: usize,
    cycles: u32,
}

/// The module; public so tests elsewhere can build it without a registry.
pub struct SkillsModule {
    arm: Executor,
    hand: Executor,
    state: RobotState,
    setpoints: Setpoints,
    requests: RingReader,
    signals: RingWriter,
    use_board: bool,
    board: Option<Box<dyn BlackboardReader>>,
    waiting: Vec<Waiting>,
    inbox: Vec<Option<(Domain, ExecWire)>>,
    outbox: Vec<SkillSignal>,
    requests_live: bool,
    held: Option<ObjectKind>,
    bad_requests: u64,
    direct: Option<DirectControl>,
    direct_input: DirectInput,
}

impl SkillsModule {
    pub fn new(use_board: bool) -> SkillsModule {
        SkillsModule {
            arm: Executor::new(Domain::Arm),
            hand: Executor::new(Domain::Hand),
            state: RobotState::default(),
            setpoints: Setpoints::default(),
            requests: RingReader::new(EXEC_SLOTS, EXEC_FIELDS.len()),
            signals: RingWriter::new(SIGNAL_SLOTS, SIGNAL_FIELDS.len()),
            use_board,
            board: None,
            waiting: Vec::with_capacity(4),
            inbox: Vec::with_capacity(EXEC_SLOTS),
            outbox: Vec::with_capacity(8),
            requests_live: false,
            held: None,
            bad_requests: 0,
            direct: None,
            direct_input: DirectInput::default(),
        }
    }

    /// Adds the direct-control input (parameter `direct`).
    pub fn with_direct(mut self, params: DirectParams) -> SkillsModule {
        self.direct = Some(DirectControl::new(params));
        self
    }

    fn executor(&mut self, d: Domain) -> &mut Executor {
        match d {
            Domain::Arm => &mut self.arm,
            Domain::Hand => &mut self.hand,
        }
    }

    /// Ends a start that never ran: exception, then the safe state (nothing moved).
    fn refuse(&mut self, instance: u32, code: ExceptionCode) {
        tracing::warn!("skill instance {instance} refused: {}", code.describe());
        self.outbox.push(SkillSignal {
            instance,
            kind: SignalKind::Exception(code),
        });
        self.outbox.push(SkillSignal {
            instance,
            kind: SignalKind::SafeReached,
        });
    }

    fn handle(&mut self, domain: Domain, wire: ExecWire) {
        match wire {
            ExecWire::Request(req) => {
                let instance = match req {
                    ExecRequest::Start(o) => o.instance,
                    ExecRequest::Abort { instance } | ExecRequest::Timeout { instance } => instance,
                };
                if let Some(pos) = self.waiting.iter().position(|w| w.instance == instance) {
                    // Aborted before its skill object arrived: it never moved anything.
                    self.waiting.remove(pos);
                    self.outbox.push(SkillSignal {
                        instance,
                        kind: SignalKind::SafeReached,
                    });
                    return;
                }
                if matches!(req, ExecRequest::Start(_)) {
                    self.waiting.retain(|w| w.domain != domain);
                }
                if domain == Domain::Arm
                    && !matches!(req, ExecRequest::Start(_))
                    && let Some(d) = self.direct.as_mut()
                {
                    // A stop from any MMI reaches the arm as an abort: it ends direct motion too.
                    d.stop(&self.direct_input);
                }
                let st = self.state.clone();
                if self.executor(domain).request(&req, &st).is_err() {
                    self.refuse(instance, ExceptionCode::BadParameter);
                }
            }
            ExecWire::StartFromBoard { instance, slot } => {
                self.waiting.retain(|w| w.domain != domain);
                self.waiting.push(Waiting {
                    domain,
                    instance,
                    slot,
                    cycles: 0,
                });
            }
        }
    }

    /// Starts the skills whose objects have arrived on the blackboard.
    fn poll_board(&mut self) {
        let mut i = 0;
        while i < self.waiting.len() {
            let w = self.waiting[i];
            let found = self.board.as_mut().and_then(|b| {
                let view = b.latest()?;
                let board: &SkillBoard = view.as_pod()?;
                board.slots.get(w.slot)?.object()
            });
            match found {
                Some(obj) if obj.instance == w.instance => {
                    self.waiting.remove(i);
                    let st = self.state.clone();
                    if self
                        .executor(w.domain)
                        .request(&ExecRequest::Start(obj), &st)
                        .is_err()
                    {
                        self.refuse(w.instance, ExceptionCode::BadParameter);
                    }
                }
                _ if self.board.is_none() || w.cycles >= BOARD_WAIT_CYCLES => {
                    self.waiting.remove(i);
                    self.refuse(w.instance, ExceptionCode::NoSkillObject);
                }
                _ => {
                    self.waiting[i].cycles += 1;
                    i += 1;
                }
            }
        }
    }
}

fn phase_id(p: Option<Phase>) -> f64 {
    match p {
        Some(Phase::Running) => 1.0,
        Some(Phase::RollingBack) => 2.0,
        _ => 0.0,
    }
}

impl Module for SkillsModule {
    fn interface(&self) -> Interface {
        let mut out = ring_spec("s", SIGNAL_SLOTS, &SIGNAL_FIELDS);
        out.elements
            .extend(mca_core::EdgeSpec::new(STATUS).elements);
        let mut cin = ring_spec("x", EXEC_SLOTS, &EXEC_FIELDS);
        if self.direct.is_some() {
            cin.elements
                .extend(mca_core::EdgeSpec::new(DIRECT_IN).elements);
        }
        let i = Interface::new()
            .control_in(cin)
            .sensor_in(state_spec())
            .control_out(setpoints_spec())
            .sensor_out(out);
        if self.use_board {
            i.reads(BOARD_PORT)
        } else {
            i
        }
    }

    fn attach(&mut self, blackboards: &mut dyn BlackboardAccess) -> Result<(), ModuleError> {
        if self.use_board {
            match blackboards.reader(BOARD_PORT) {
                Ok(r) => self.board = Some(r),
                Err(e) => tracing::warn!(
                    "no skill blackboard ({e}): skill objects must come on the request edge"
                ),
            }
        }
        Ok(())
    }

    fn sense(&mut self, cycle: &Cycle, io: &mut SenseIo<'_>) -> Result<(), ModuleError> {
        let state_ok = io.sensor_in.width() >= STATE && !io.sensor_in.any_stale();
        if state_ok {
            decode_state(io.sensor_in.values(), &mut self.state);
        }
        let width = self.requests.width().min(io.control_in.width());
        if self.direct.is_some() {
            let base = self.requests.width();
            let v = io.control_in.values();
            let block = v.get(base..base + DIRECT_IN.len()).unwrap_or(&[]);
            let fresh = (base..base + DIRECT_IN.len()).all(|i| !io.control_in.is_stale(i));
            self.direct_input = DirectInput::from_elements(block, fresh);
        }
        if width > 0 && !io.control_in.is_stale(0) {
            self.requests_live = true;
            let region = &io.control_in.values()[..width];
            let inbox = &mut self.inbox;
            inbox.clear();
            self.requests.read(region, |f| inbox.push(decode_exec(f)));
            for k in 0..self.inbox.len() {
                match self.inbox[k] {
                    Some((d, w)) => self.handle(d, w),
                    None => self.bad_requests += 1,
                }
            }
        } else if self.requests_live {
            self.requests_live = false;
            tracing::warn!(
                "supervisor requests went stale: aborting every skill into its safe state"
            );
            let st = self.state.clone();
            for ex in [&mut self.arm, &mut self.hand] {
                if let Some(instance) = ex.current() {
                    let _ = ex.request(&ExecRequest::Abort { instance }, &st);
                }
            }
        }
        self.poll_board();
        if state_ok {
            let dt = if cycle.dt() > 0.0 { cycle.dt() } else { 0.001 };
            for ex in [&mut self.arm, &mut self.hand] {
                if let Some(sig) = ex.step(&self.state, dt, &mut self.setpoints) {
                    self.outbox.push(sig);
                }
            }
            let arm_free = self.arm.current().is_none()
                && !self.waiting.iter().any(|w| w.domain == Domain::Arm);
            if let Some(d) = self.direct.as_mut() {
                let was = d.moving();
                let out = d.step(&self.direct_input, &self.state, arm_free, dt);
                if d.moving() != was {
                    // The sensor_out stays the supervisor's layout, so the log tells.
                    if d.moving() {
                        tracing::info!("direct control drives the arm");
                    } else {
                        tracing::info!("direct control ended: the arm holds");
                    }
                }
                match out {
                    DirectOutput::Idle => {}
                    DirectOutput::Hold => self.setpoints.arm = ArmCommand::Hold,
                    DirectOutput::Move { pose, elbow, head } => {
                        self.setpoints.arm = ArmCommand::Cartesian { pose, elbow };
                        self.setpoints.head = head;
                    }
                }
            }
            if self.state.held != self.held {
                match (self.held, self.state.held) {
                    (_, Some(k)) => tracing::info!("robot holds the {}", k.name()),
                    (Some(k), None) => tracing::info!("robot let go of the {}", k.name()),
                    (None, None) => {}
                }
                self.held = self.state.held;
            }
        } else {
            self.setpoints.arm = ArmCommand::Hold;
        }
        let ring = self.signals.width();
        let out = io.sensor_out.values_mut();
        let (region, status) = out.split_at_mut(ring.min(out.len()));
        for s in self.outbox.drain(..) {
            tracing::debug!("skill signal {:?} for instance {}", s.kind, s.instance);
            self.signals.push(region, &encode_signal(&s));
        }
        let st = [
            self.arm.current().map_or(0.0, f64::from),
            phase_id(self.arm.phase()),
            self.hand.current().map_or(0.0, f64::from),
            phase_id(self.hand.phase()),
            self.bad_requests as f64,
            self.requests.lost as f64,
        ];
        let n = st.len().min(status.len());
        status[..n].copy_from_slice(&st[..n]);
        Ok(())
    }

    fn control(&mut self, _cycle: &Cycle, io: &mut ControlIo<'_>) -> Result<(), ModuleError> {
        encode_setpoints(&self.setpoints, io.control_out.values_mut());
        Ok(())
    }
}

pub fn descriptor() -> ModuleDescriptor {
    ModuleDescriptor {
        type_name: "robot.skills",
        doc: "arm and hand planners: supervisor requests in, skills run against the robot state, setpoints and instance-tagged signals out (1 kHz)",
        params: vec![
            ParamSpec::bool(
                "blackboard",
                false,
                "read skill objects from the blackboard port 'skills' (else they come on the request edge)",
            )
            .startup_only(),
            ParamSpec::bool(
                "direct",
                false,
                "take direct-control offsets from language.direct on control_in (after the request ring)",
            )
            .startup_only(),
            ParamSpec::f64(
                "direct_stale_s",
                DirectParams::default().stale_s,
                "s without a new direct 'beat' after which the direct input is stale (hold)",
            )
            .range(0.001, 10.0)
            .startup_only(),
            ParamSpec::f64(
                "direct_max_offset",
                DirectParams::default().max_offset,
                "largest TCP offset from the touch-down pose in direct control, m",
            )
            .range(0.0, 2.0)
            .startup_only(),
        ],
        build: |p| {
            let m = SkillsModule::new(p.bool("blackboard")?);
            Ok(Box::new(if p.bool("direct")? {
                m.with_direct(DirectParams {
                    stale_s: p.f64("direct_stale_s")?,
                    max_offset: p.f64("direct_max_offset")?,
                })
            } else {
                m
            }))
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::modules::harness::{Harness, cycle};
    use crate::skill::wire::{SkillObjectPod, encode_exec};
    use crate::skill::{ExecObject, SkillObject};
    use mca_core::{BlackboardView, BlackboardWriter, ParamSet};
    use std::sync::{Arc, Mutex};
    use std::time::Duration;

    const MS: Duration = Duration::from_millis(1);

    /// `robot.sim` and `robot.skills` in one 1 kHz thread, fed by a fake supervisor.
    struct Rig {
        sim: Harness,
        skills: Harness,
        requests: RingWriter,
        signals: RingReader,
        count: u64,
        got: Vec<SkillSignal>,
    }

    impl Rig {
        fn new(skills: SkillsModule) -> Rig {
            let d = crate::modules::sim::descriptor();
            let sim = (d.build)(&ParamSet::defaults(&d.params)).expect("sim builds");
            let mut skills = Harness::new(Box::new(skills));
            // The supervisor is there from the start, with nothing to say yet.
            let w = skills.control_in.len();
            skills.feed_control(0, &vec![0.0; w]);
            Rig {
                sim: Harness::new(sim),
                skills,
                requests: RingWriter::new(EXEC_SLOTS, EXEC_FIELDS.len()),
                signals: RingReader::new(SIGNAL_SLOTS, SIGNAL_FIELDS.len()),
                count: 0,
                got: Vec::new(),
            }
        }

        fn send(&mut self, domain: Domain, req: ExecRequest, slot: Option<usize>) {
            let mut region = self.skills.control_in.clone();
            self.requests
                .push(&mut region, &encode_exec(domain, &req, slot));
            self.skills.feed_control(0, &region);
        }

        /// One cycle of the thread: sense lower first, then control upper first.
        fn step(&mut self) -> Vec<SkillSignal> {
            let c = cycle(self.count, MS);
            self.count += 1;
            let sp = self.skills.control_out.clone();
            self.sim.feed_control(0, &sp);
            self.sim.sense(&c).expect("sim senses");
            let st = self.sim.sensor_out.clone();
            self.skills.feed_sensor(0, &st);
            self.skills.sense(&c).expect("skills sense");
            self.skills.control(&c).expect("skills control");
            let mut new = Vec::new();
            let ring = self.signals.width();
            self.signals.read(&self.skills.sensor_out[..ring], |f| {
                new.extend(crate::skill::wire::decode_signal(f));
            });
            self.got.extend(&new);
            new
        }

        fn state(&self, name: &str) -> f64 {
            self.sim.sensor_out[state_spec().index_of(name).expect("state element")]
        }

        fn mode(&self) -> f64 {
            self.skills.control_out[0]
        }
    }

    fn move_rel(instance: u32, dx: f64) -> ExecRequest {
        ExecRequest::Start(SkillObject {
            instance,
            exec: ExecObject::MoveRel,
            params: [dx, 0.0, 0.0],
        })
    }

    #[test]
    fn a_move_started_on_the_edge_signals_done_with_its_instance() {
        let mut rig = Rig::new(SkillsModule::new(false));
        rig.step();
        let x0 = rig.state("x");
        rig.send(Domain::Arm, move_rel(5, 0.05), None);
        for _ in 0..3000 {
            if !rig.step().is_empty() {
                break;
            }
        }
        assert_eq!(
            rig.got,
            [SkillSignal {
                instance: 5,
                kind: SignalKind::Done
            }]
        );
        assert!(
            (rig.state("x") - x0 - 0.05).abs() < 0.003,
            "moved {}",
            rig.state("x") - x0
        );
    }

    #[test]
    fn an_abort_halts_the_arm_within_two_cycles() {
        let mut rig = Rig::new(SkillsModule::new(false));
        rig.step();
        rig.send(Domain::Arm, move_rel(8, 0.20), None);
        for _ in 0..300 {
            rig.step();
        }
        assert_eq!(rig.mode(), 2.0, "moving in Cartesian mode");
        assert!(rig.state("dq0").abs() + rig.state("dq1").abs() + rig.state("dq3").abs() > 1e-3);
        rig.send(Domain::Arm, ExecRequest::Abort { instance: 8 }, None);
        let mut signals = rig.step();
        signals.extend(rig.step());
        assert_eq!(
            signals,
            [SkillSignal {
                instance: 8,
                kind: SignalKind::SafeReached
            }]
        );
        assert_eq!(rig.mode(), 0.0, "the arm holds");
        let dq: f64 = (0..7).map(|i| rig.state(&format!("dq{i}")).abs()).sum();
        assert_eq!(dq, 0.0, "the robot stands still two cycles after the abort");
    }

    #[test]
    fn an_abort_for_another_instance_is_ignored() {
        let mut rig = Rig::new(SkillsModule::new(false));
        rig.step();
        rig.send(Domain::Arm, move_rel(3, 0.10), None);
        rig.step();
        rig.send(Domain::Arm, ExecRequest::Abort { instance: 2 }, None);
        for _ in 0..50 {
            assert!(rig.step().is_empty());
        }
        assert_eq!(rig.mode(), 2.0, "still moving");
    }

    #[test]
    fn stale_requests_abort_the_running_skill() {
        let mut rig = Rig::new(SkillsModule::new(false));
        rig.step();
        rig.send(Domain::Arm, move_rel(4, 0.10), None);
        for _ in 0..100 {
            rig.step();
        }
        rig.skills.control_gone();
        let signals = rig.step();
        assert_eq!(
            signals.first().map(|s| (s.instance, s.kind)),
            Some((4, SignalKind::SafeReached))
        );
    }

    /// An in-memory blackboard shared by one writer and the module's reader.
    #[derive(Clone, Default)]
    struct FakeBoard(Arc<Mutex<(Vec<u8>, u64)>>);

    struct FakeReader {
        board: FakeBoard,
        copy: Vec<u8>,
        version: u64,
    }

    impl BlackboardReader for FakeReader {
        fn latest(&mut self) -> Option<BlackboardView<'_>> {
            let g = self.board.0.lock().ok()?;
            if g.1 == 0 {
                return None;
            }
            self.copy.clone_from(&g.0);
            self.version = g.1;
            drop(g);
            Some(BlackboardView {
                bytes: &self.copy,
                version: self.version,
                age: Duration::ZERO,
            })
        }
    }

    impl BlackboardWriter for FakeBoard {
        fn size(&self) -> usize {
            SkillBoard::SIZE
        }
        fn write(&mut self, fill: &mut dyn FnMut(&mut [u8])) -> Result<u64, ModuleError> {
            let mut g = self.0.lock().map_err(|_| ModuleError::failed("poisoned"))?;
            g.0.resize(SkillBoard::SIZE, 0);
            fill(&mut g.0);
            g.1 += 1;
            Ok(g.1)
        }
    }

    impl BlackboardAccess for FakeBoard {
        fn writer(&mut self, _port: &str) -> Result<Box<dyn BlackboardWriter>, ModuleError> {
            Ok(Box::new(self.clone()))
        }
        fn reader(&mut self, _port: &str) -> Result<Box<dyn BlackboardReader>, ModuleError> {
            Ok(Box::new(FakeReader {
                board: self.clone(),
                copy: Vec::new(),
                version: 0,
            }))
        }
    }

    #[test]
    fn a_skill_object_on_the_blackboard_is_instantiated() {
        let mut board = FakeBoard::default();
        let mut m = SkillsModule::new(true);
        assert_eq!(m.interface().reads.len(), 1);
        m.attach(&mut board).expect("attaches");
        let mut rig = Rig::new(m);
        rig.step();
        let obj = SkillObject {
            instance: 11,
            exec: ExecObject::GraspPrism5,
            params: [10.0, 0.0, 0.0],
        };
        // The request names slot 2; the object arrives there a few cycles later.
        rig.send(Domain::Hand, ExecRequest::Start(obj), Some(2));
        for _ in 0..5 {
            rig.step();
        }
        let mut b = SkillBoard::default();
        b.slots[2] = SkillObjectPod::from(obj);
        mca_core::write_pod(&mut board, &b).expect("writes");
        for _ in 0..5 {
            rig.step();
        }
        let hand = rig
            .skills
            .index(mca_core::EdgeKind::SensorOut, "hand_instance")
            .expect("element");
        assert_eq!(
            rig.skills.sensor_out[hand], 11.0,
            "the hand planner runs instance 11"
        );
        assert!(rig.got.is_empty());
    }

    /// Feeds the direct block: active, origin, pad offsets dx (right) and dy (away), beat.
    fn direct(rig: &mut Rig, active: bool, origin: f64, dx: f64, dy: f64, beat: f64) {
        let base = EXEC_SLOTS * (EXEC_FIELDS.len() + 1);
        let mut v = [0.0; 13];
        v[0] = f64::from(u8::from(active));
        v[1] = origin;
        v[2] = dx;
        v[3] = dy;
        v[12] = beat;
        rig.skills.feed_control(base, &v);
    }

    #[test]
    fn direct_offsets_move_the_tcp_and_stop_when_the_beat_freezes() {
        let mut rig = Rig::new(SkillsModule::new(false).with_direct(DirectParams::default()));
        rig.step();
        let (x0, y0) = (rig.state("x"), rig.state("y"));
        // The finger moves 4 cm right and 2 cm away over 1 s, then rests.
        for i in 0..2500 {
            let s = (f64::from(i) / 1000.0).min(1.0);
            direct(&mut rig, true, 1.0, 0.04 * s, 0.02 * s, f64::from(i));
            rig.step();
        }
        let (dx, dy) = (rig.state("x") - x0, rig.state("y") - y0);
        assert!(
            (dx - 0.02).abs() < 0.003 && (dy + 0.04).abs() < 0.003,
            "{dx} {dy}"
        );
        assert_eq!(rig.mode(), 2.0, "Cartesian towards the finger's offset");
        // The language part freezes: the beat stops while the finger "moves" on.
        for _ in 0..150 {
            direct(&mut rig, true, 1.0, 0.10, 0.02, 9999.0);
            rig.step();
        }
        assert_eq!(rig.mode(), 0.0, "a frozen beat holds the arm");
        // The beat comes back: the same touch goes on from the same touch-down pose, so the
        // arm heads for 10 cm right of where the finger first touched.
        for i in 0..3000 {
            direct(&mut rig, true, 1.0, 0.10, 0.02, 10000.0 + f64::from(i));
            rig.step();
        }
        let dy = rig.state("y") - y0;
        assert!((dy + 0.10).abs() < 0.005, "dy {dy}");
    }

    #[test]
    fn an_arm_skill_and_an_abort_take_the_arm_from_direct_control() {
        let mut rig = Rig::new(SkillsModule::new(false).with_direct(DirectParams::default()));
        rig.step();
        for i in 0..50 {
            direct(&mut rig, true, 1.0, 0.0, 0.05, f64::from(i));
            rig.step();
        }
        rig.send(Domain::Arm, move_rel(3, 0.05), None);
        let mut beat = 100.0;
        for _ in 0..3000 {
            beat += 1.0;
            direct(&mut rig, true, 1.0, 0.0, 0.05, beat);
            if !rig.step().is_empty() {
                break;
            }
        }
        assert_eq!(rig.got.first().map(|s| s.kind), Some(SignalKind::Done));
        // The skill ended with the finger still down: direct motion waits for a new touch.
        for _ in 0..50 {
            beat += 1.0;
            direct(&mut rig, true, 1.0, 0.0, 0.05, beat);
            rig.step();
        }
        assert_eq!(rig.mode(), 0.0);
        beat += 1.0;
        direct(&mut rig, true, 2.0, 0.0, 0.05, beat);
        rig.step();
        assert_eq!(rig.mode(), 2.0, "a new touch-down drives again");
        rig.send(Domain::Arm, ExecRequest::Abort { instance: 77 }, None);
        beat += 1.0;
        direct(&mut rig, true, 2.0, 0.0, 0.05, beat);
        rig.step();
        rig.step();
        assert_eq!(
            rig.mode(),
            0.0,
            "a stop (abort for the arm) ends direct motion"
        );
    }

    #[test]
    fn a_board_start_without_a_board_is_refused_into_the_safe_state() {
        let mut rig = Rig::new(SkillsModule::new(true));
        rig.step();
        rig.send(Domain::Arm, move_rel(6, 0.1), Some(0));
        rig.step();
        assert_eq!(
            rig.got,
            [
                SkillSignal {
                    instance: 6,
                    kind: SignalKind::Exception(ExceptionCode::NoSkillObject)
                },
                SkillSignal {
                    instance: 6,
                    kind: SignalKind::SafeReached
                }
            ]
        );
    }
}

//! Running a [`Dfa`] on inputs, with the state semantics of section 4.4:
//!
//! * an input without a transition is reported ([`Event::Rejected`], the "intermittent error
//!   state") and the state is left unchanged;
//! * entering an action state sends its command;
//! * a time-dependent action state sends its command only when no valid input arrives within
//!   its time t ([`Interpreter::tick`]); valid input before that makes it an intermediate state;
//! * a final state acts, then returns to START;
//! * `stop` always gets through: it follows the current state's own `stop` transition, else
//!   START's, and a `stop` command is sent even if the state reached does not send one.
//!
//! One [`Input`] is one finished entry, seen both as a recognised symbol and as a stroke: the
//! button mode and the indirect mode decide on the stroke, the abstract mode on the symbol.

use crate::command::{ARGS, Command, CommandKind, grasp_type};
use crate::dfa::Dfa;
use crate::stroke::StrokeSummary;
use crate::symbol::{DIR, Symbol, SymbolKey, SymbolParams};

/// The input mode of section 4.3, as set by the last mode command. Button fields are per state
/// and work in every mode. The discriminant is the edge id.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Mode {
    /// Symbols and characters go to the DFA after the lift.
    #[default]
    Abstract = 0,
    /// Contacts stream to the TCP position (x-y, z by index/ring finger, elbow by thumb).
    DirectTcp = 1,
    /// Contacts stream to the head's pan and tilt.
    DirectHead = 2,
    /// Contacts stream to the TCP's pan and tilt.
    DirectOrientation = 3,
    /// A stroke's vector becomes a translation.
    IndirectTranslate = 4,
    /// A stroke's arc becomes a rotation.
    IndirectRotate = 5,
}

impl Mode {
    pub fn id(self) -> u32 {
        self as u32
    }

    pub fn from_id(id: f64) -> Option<Mode> {
        [
            Mode::Abstract,
            Mode::DirectTcp,
            Mode::DirectHead,
            Mode::DirectOrientation,
            Mode::IndirectTranslate,
            Mode::IndirectRotate,
        ]
        .into_iter()
        .find(|m| f64::from(m.id()) == id)
    }

    pub fn is_direct(self) -> bool {
        matches!(
            self,
            Mode::DirectTcp | Mode::DirectHead | Mode::DirectOrientation
        )
    }

    pub fn name(self) -> &'static str {
        match self {
            Mode::Abstract => "abstract",
            Mode::DirectTcp => "direct_tcp",
            Mode::DirectHead => "direct_head",
            Mode::DirectOrientation => "direct_orientation",
            Mode::IndirectTranslate => "indirect_translate",
            Mode::IndirectRotate => "indirect_rotate",
        }
    }
}

/// The scaling factors that map symbol features to command arguments (4.3.1: "adjusted freely
/// by scaling factors").
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Scales {
    /// Metres of robot motion per sensor unit of stroke.
    pub translate: f64,
    /// Robot rotation per radian of arc.
    pub rotate: f64,
    /// Grip force per unit of pressure.
    pub pressure: f64,
    /// Robot speed per 1/s of symbol speed.
    pub speed: f64,
}

impl Default for Scales {
    fn default() -> Scales {
        Scales {
            translate: 0.002,
            rotate: 1.0,
            pressure: 1.0,
            speed: 1.0,
        }
    }
}

/// One finished entry. Either part may be missing: a word typed on the command line has no
/// stroke, a stroke nobody recognised has no symbol.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Input {
    pub symbol: Option<Symbol>,
    pub stroke: Option<StrokeSummary>,
}

impl Input {
    pub fn symbol(s: Symbol) -> Input {
        Input {
            symbol: Some(s),
            stroke: None,
        }
    }
    pub fn stroke(s: StrokeSummary) -> Input {
        Input {
            symbol: None,
            stroke: Some(s),
        }
    }
}

/// What happened on an input or a tick, in order.
#[derive(Debug, Clone, PartialEq)]
pub enum Event {
    /// delta(from, symbol) = to.
    Transition {
        from: usize,
        symbol: String,
        to: usize,
    },
    /// A single path ended inside a field valid in `from`.
    Button {
        from: usize,
        field: String,
        label: String,
        to: usize,
    },
    /// No transition: the error message of the intermittent error state; state unchanged.
    Rejected { state: usize, input: String },
    /// No transition while the contacts drive the robot directly: not an error.
    Ignored { state: usize, input: String },
    /// A time-dependent state was entered; it acts at `deadline` unless valid input comes.
    TimerStarted { state: usize, deadline: f64 },
    /// The time of a time-dependent state ran out.
    TimerExpired { state: usize },
    /// A command for the robot control.
    Command(Command),
    /// The input mode changed.
    Mode(Mode),
    /// A final state acted and the automaton went back to START.
    Returned { from: usize },
}

#[derive(Debug, Clone)]
struct Item {
    symbol: usize,
    params: SymbolParams,
}

/// The automaton's run-time state.
#[derive(Debug, Clone)]
pub struct Interpreter {
    dfa: Dfa,
    scales: Scales,
    state: usize,
    mode: Mode,
    timer: Option<(usize, f64)>,
    /// The symbols since the last START: commands take their arguments from the word.
    word: Vec<Item>,
}

impl Interpreter {
    pub fn new(dfa: Dfa, scales: Scales) -> Interpreter {
        let state = dfa.start();
        Interpreter {
            dfa,
            scales,
            state,
            mode: Mode::Abstract,
            timer: None,
            word: Vec::new(),
        }
    }

    /// Swaps in a reloaded automaton. State numbers may mean something else in the new file, so
    /// the run restarts at START (in abstract mode).
    pub fn replace(&mut self, dfa: Dfa) {
        *self = Interpreter::new(dfa, self.scales);
    }

    pub fn dfa(&self) -> &Dfa {
        &self.dfa
    }
    pub fn state(&self) -> usize {
        self.state
    }
    pub fn mode(&self) -> Mode {
        self.mode
    }
    pub fn set_scales(&mut self, scales: Scales) {
        self.scales = scales;
    }
    /// When the pending time-dependent state acts, if one is pending.
    pub fn deadline(&self) -> Option<f64> {
        self.timer.map(|(_, t)| t)
    }

    /// Feeds one finished entry at time `now` (s); events are appended to `out`.
    pub fn feed(&mut self, input: &Input, now: f64, out: &mut Vec<Event>) {
        if let Some(sym) = input.symbol.as_ref().filter(|s| s.is_stop()) {
            self.stop(sym.params, now, out);
            return;
        }
        if let Some(stroke) = input.stroke.filter(|s| s.paths == 1) {
            let (x, y) = stroke.last;
            let hit = self
                .dfa
                .fields_in(self.state)
                .find(|f| f.contains(x, y))
                .map(|f| (f.word.clone(), f.label.clone(), f.state));
            if let Some((field, label, to)) = hit {
                self.timer = None;
                self.word.clear();
                out.push(Event::Button {
                    from: self.state,
                    field,
                    label,
                    to,
                });
                self.enter(to, now, out);
                return;
            }
        }
        if let Some(sym) = &input.symbol
            && let Some(si) = self.resolve(&sym.key)
            && let Some(to) = self.dfa.next(self.state, si)
        {
            self.take(si, sym.params, to, now, out);
            return;
        }
        if let Some(stroke) = input.stroke.filter(|s| s.paths == 1)
            && let Some(di) = self.dfa.symbol_by_id(DIR)
            && let Some(to) = self.dfa.next(self.state, di)
        {
            self.take(di, stroke.params(), to, now, out);
            return;
        }
        let name = match (&input.symbol, &input.stroke) {
            (Some(s), _) => s.display_name(),
            (None, Some(s)) => format!("an unrecognised {}-path stroke", s.paths),
            (None, None) => "an empty input".to_string(),
        };
        out.push(if self.mode.is_direct() {
            Event::Ignored {
                state: self.state,
                input: name,
            }
        } else {
            Event::Rejected {
                state: self.state,
                input: name,
            }
        });
    }

    /// Lets a pending time-dependent state act once its time has run out.
    pub fn tick(&mut self, now: f64, out: &mut Vec<Event>) {
        if let Some((s, deadline)) = self.timer
            && now >= deadline
        {
            self.timer = None;
            if s == self.state {
                out.push(Event::TimerExpired { state: s });
                self.act(s, out);
                if self.dfa.is_final(s) {
                    self.back_to_start(s, out);
                }
            }
        }
    }

    fn resolve(&self, key: &SymbolKey) -> Option<usize> {
        match key {
            SymbolKey::Id(id) => self.dfa.symbol_by_id(*id),
            SymbolKey::Name(n) => self.dfa.symbol_by_name(n),
        }
    }

    fn take(&mut self, si: usize, params: SymbolParams, to: usize, now: f64, out: &mut Vec<Event>) {
        // Valid input inside a time-dependent state's time: it was an intermediate state.
        self.timer = None;
        out.push(Event::Transition {
            from: self.state,
            symbol: self.dfa.sigma()[si].clone(),
            to,
        });
        self.word.push(Item { symbol: si, params });
        self.enter(to, now, out);
    }

    fn stop(&mut self, params: SymbolParams, now: f64, out: &mut Vec<Event>) {
        self.timer = None;
        let from = self.state;
        let stop_sym = self.dfa.symbol_by_id(crate::symbol::STOP);
        let own = stop_sym.and_then(|si| self.dfa.next(self.state, si).map(|to| (si, to)));
        let route = own.or_else(|| {
            let si = stop_sym?;
            let to = self.dfa.next(self.dfa.start(), si)?;
            // Leaving the current word: the stop is a word of its own from START.
            self.word.clear();
            self.state = self.dfa.start();
            Some((si, to))
        });
        let before = out.len();
        if let Some((si, to)) = route {
            self.take(si, params, to, now, out);
            // Report where the stop came from, not the START it was routed through.
            if let Some(Event::Transition { from: f, .. }) = out.get_mut(before) {
                *f = from;
            }
        }
        // A DFA may route stop to a time-dependent state or one that sends something else;
        // the robot stops now regardless, and the word starts over.
        let stopped = out[before..]
            .iter()
            .any(|e| matches!(e, Event::Command(c) if c.kind == CommandKind::Stop));
        if !stopped {
            out.push(Event::Command(Command {
                kind: CommandKind::Stop,
                args: [0.0; ARGS],
                state: self.state,
            }));
            if self.state == self.dfa.start() {
                self.timer = None;
                self.set_mode(Mode::Abstract, out);
            } else {
                self.back_to_start(self.state, out);
            }
        }
    }

    fn enter(&mut self, s: usize, now: f64, out: &mut Vec<Event>) {
        self.state = s;
        if s == self.dfa.start() {
            self.word.clear();
            self.set_mode(Mode::Abstract, out);
        }
        if let Some(t) = self.dfa.timeout(s) {
            let deadline = now + t;
            self.timer = Some((s, deadline));
            out.push(Event::TimerStarted { state: s, deadline });
            return;
        }
        if self.dfa.is_action(s) || self.dfa.is_final(s) {
            self.act(s, out);
        }
        if self.dfa.is_final(s) {
            self.back_to_start(s, out);
        }
    }

    fn back_to_start(&mut self, from: usize, out: &mut Vec<Event>) {
        self.state = self.dfa.start();
        self.word.clear();
        self.timer = None;
        out.push(Event::Returned { from });
        self.set_mode(Mode::Abstract, out);
    }

    fn set_mode(&mut self, m: Mode, out: &mut Vec<Event>) {
        if self.mode != m {
            self.mode = m;
            out.push(Event::Mode(m));
        }
    }

    fn act(&mut self, s: usize, out: &mut Vec<Event>) {
        let kind = self.dfa.command(s).unwrap_or(CommandKind::StateInfo);
        let args = self.args(kind, s);
        out.push(Event::Command(Command {
            kind,
            args,
            state: s,
        }));
        if let Some(m) = kind.mode_after() {
            self.set_mode(m, out);
        }
    }

    fn name(&self, item: &Item) -> &str {
        &self.dfa.sigma()[item.symbol]
    }

    fn is_letter(&self, item: &Item) -> bool {
        let mut c = self.name(item).chars();
        matches!((c.next(), c.next()), (Some(ch), None) if ch.is_alphabetic())
    }

    /// The object of a word: the letter right after an `object` symbol, else (for letter
    /// commands such as `g b`) the last letter after the first symbol; 0 = none.
    fn object(&self) -> f64 {
        let after_object = self
            .word
            .windows(2)
            .rev()
            .find(|w| self.name(&w[0]).eq_ignore_ascii_case("object") && self.is_letter(&w[1]))
            .map(|w| &w[1]);
        let letter =
            after_object.or_else(|| self.word.iter().skip(1).rev().find(|i| self.is_letter(i)));
        letter
            .and_then(|i| self.name(i).chars().next())
            .map_or(0.0, |c| f64::from(u32::from(c)))
    }

    fn args(&self, kind: CommandKind, s: usize) -> [f64; ARGS] {
        let sc = self.scales;
        let last = self.word.last().map(|i| i.params).unwrap_or_default();
        let mut a = [0.0; ARGS];
        match kind {
            CommandKind::Home | CommandKind::Release | CommandKind::TurnHandDown => {
                a[0] = last.speed * sc.speed;
            }
            CommandKind::Grasp => {
                let g = self
                    .word
                    .iter()
                    .rev()
                    .find_map(|i| grasp_type(self.name(i)).map(|g| (g, i.params)));
                let (g, p) = g.unwrap_or((0, last));
                a[0] = g as f64;
                a[1] = p.pressure * sc.pressure;
                a[2] = p.speed * sc.speed;
                a[3] = self.object();
            }
            CommandKind::Translate => {
                let len = last.length * sc.translate;
                a[0] = len * last.direction.sin();
                a[1] = len * last.direction.cos();
                a[2] = len;
                a[3] = last.direction;
                a[4] = last.speed * sc.speed;
            }
            CommandKind::Rotate => {
                a[0] = last.angle * sc.rotate;
                a[1] = last.speed * sc.speed;
            }
            CommandKind::Point => a[0] = self.object(),
            CommandKind::StateInfo => a[0] = s as f64,
            _ => {}
        }
        a
    }
}

//! Words typed on the command line (`mca language run --word "@ h dir e"`) and running them.
//!
//! A word is tokens separated by spaces:
//!
//! * `NAME` or `NAME(key=value,..)`: a recognised symbol; keys `p` (pressure), `v` (speed, 1/s),
//!   `len` (length), `dir` (direction, degrees from +y towards +x), `angle` (degrees, ccw);
//! * `tap(X,Y)`, `line(X0,Y0,X1,Y1)`, `arc(X0,Y0,XM,YM,X1,Y1)`: a one-finger stroke with no
//!   recognised symbol, for the button and indirect modes (sensor units, lasting 0.5 s);
//! * `wait(SECONDS)`: no input for that long (lets time-dependent states act).
//!
//! Inputs are `gap` seconds apart. After the last token the clock runs on until a pending
//! time-dependent state has acted, as if the user stopped typing.

use std::fmt;

use crate::dfa::Dfa;
use crate::interpreter::{Event, Input, Interpreter};
use crate::stroke::{Stroke, StrokePoint};
use crate::symbol::{Symbol, SymbolKey, SymbolParams};

/// One token of a word.
#[derive(Debug, Clone, PartialEq)]
pub enum Token {
    Input { text: String, input: Input },
    Wait(f64),
}

/// A token could not be read; `index` counts tokens from 1.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("token {index} '{token}': {message}")]
pub struct WordError {
    pub index: usize,
    pub token: String,
    pub message: String,
}

/// Parses a word.
pub fn parse_word(word: &str) -> Result<Vec<Token>, WordError> {
    word.split_whitespace()
        .enumerate()
        .map(|(i, tok)| {
            parse_token(tok).map_err(|message| WordError {
                index: i + 1,
                token: tok.to_string(),
                message,
            })
        })
        .collect()
}

fn numbers(args: &str, want: usize) -> Result<Vec<f64>, String> {
    let v: Vec<f64> = args
        .split(',')
        .map(|a| {
            a.trim()
                .parse::<f64>()
                .ok()
                .filter(|x| x.is_finite())
                .ok_or_else(|| format!("'{}' is not a number", a.trim()))
        })
        .collect::<Result<_, _>>()?;
    if v.len() == want {
        Ok(v)
    } else {
        Err(format!("expects {want} numbers, got {}", v.len()))
    }
}

fn stroke(xy: &[f64]) -> Input {
    let pts: Vec<(f64, f64)> = xy.chunks(2).map(|c| (c[0], c[1])).collect();
    let last = pts.len().saturating_sub(1).max(1) as f64;
    let stroke = Stroke {
        points: pts
            .iter()
            .enumerate()
            .map(|(i, (x, y))| StrokePoint {
                x: *x,
                y: *y,
                pressure: 1.0,
                t: 0.5 * i as f64 / last,
            })
            .collect(),
        paths: 1,
    };
    Input {
        symbol: None,
        stroke: stroke.summary(),
    }
}

fn parse_token(tok: &str) -> Result<Token, String> {
    let (name, args) = match tok.find('(') {
        Some(i) if i > 0 => {
            let args = tok[i + 1..]
                .strip_suffix(')')
                .ok_or("missing ')' at the end")?;
            (&tok[..i], Some(args))
        }
        _ => (tok, None),
    };
    let input = |input| Token::Input {
        text: tok.to_string(),
        input,
    };
    match (name, args) {
        ("wait", Some(a)) => {
            let v = numbers(a, 1)?;
            if v[0] < 0.0 {
                return Err("cannot wait a negative time".into());
            }
            Ok(Token::Wait(v[0]))
        }
        ("tap", Some(a)) => {
            let v = numbers(a, 2)?;
            Ok(input(stroke(&[v[0], v[1], v[0], v[1]])))
        }
        ("line", Some(a)) => Ok(input(stroke(&numbers(a, 4)?))),
        ("arc", Some(a)) => Ok(input(stroke(&numbers(a, 6)?))),
        (name, args) => {
            let mut params = SymbolParams::default();
            for kv in args
                .into_iter()
                .flat_map(|a| a.split(','))
                .filter(|s| !s.is_empty())
            {
                let (k, v) = kv
                    .split_once('=')
                    .ok_or_else(|| format!("'{kv}' is not key=value"))?;
                let v: f64 = v
                    .trim()
                    .parse()
                    .ok()
                    .filter(|x: &f64| x.is_finite())
                    .ok_or_else(|| format!("'{v}' is not a number"))?;
                match k.trim() {
                    "p" => params.pressure = v,
                    "v" => params.speed = v,
                    "len" => params.length = v,
                    "dir" => params.direction = v.to_radians(),
                    "angle" => params.angle = v.to_radians(),
                    other => return Err(format!("unknown key '{other}' (p, v, len, dir, angle)")),
                }
            }
            Ok(input(Input::symbol(Symbol {
                key: SymbolKey::Name(name.to_string()),
                params,
            })))
        }
    }
}

/// What one token (or the end of input) did.
#[derive(Debug, Clone, PartialEq)]
pub struct Step {
    /// The time of the input, s.
    pub at: f64,
    /// The token, or `(end)` for the time-out after the last one.
    pub token: String,
    pub events: Vec<Event>,
}

/// Runs the tokens `gap` seconds apart, firing time-dependent states when their time has come.
pub fn run_word(run: &mut Interpreter, tokens: &[Token], gap: f64) -> Vec<Step> {
    let mut steps = Vec::new();
    let mut now = 0.0;
    for tok in tokens {
        let mut events = Vec::new();
        match tok {
            Token::Wait(s) => {
                now += s;
                run.tick(now, &mut events);
                steps.push(Step {
                    at: now,
                    token: format!("wait({s})"),
                    events,
                });
            }
            Token::Input { text, input } => {
                run.tick(now, &mut events);
                run.feed(input, now, &mut events);
                steps.push(Step {
                    at: now,
                    token: text.clone(),
                    events,
                });
                now += gap;
            }
        }
    }
    if let Some(deadline) = run.deadline() {
        let mut events = Vec::new();
        run.tick(deadline, &mut events);
        steps.push(Step {
            at: deadline,
            token: "(end)".into(),
            events,
        });
    }
    steps
}

/// Formats an event with the DFA's state descriptions where they help.
pub struct Describe<'a>(pub &'a Event, pub &'a Dfa);

impl fmt::Display for Describe<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.0 {
            Event::Transition { from, symbol, to } => write!(f, "{from} --{symbol}--> {to}"),
            Event::Button {
                from, label, to, ..
            } => write!(f, "{from} --button '{label}'--> {to}"),
            Event::Rejected { state, input } => {
                write!(
                    f,
                    "error: no transition for {input} in state {state}; state unchanged"
                )
            }
            Event::Ignored { state, input } => {
                write!(f, "{input} ignored in state {state} (direct mode)")
            }
            Event::TimerStarted { state, deadline } => {
                write!(
                    f,
                    "state {state} waits until t={deadline:.2} s for more input"
                )
            }
            Event::TimerExpired { state } => write!(f, "state {state}: no further input in time"),
            Event::Command(c) => write!(f, "command {c}"),
            Event::Mode(m) => write!(f, "mode {}", m.name()),
            Event::Returned { from } => write!(f, "final state {from} -> START {}", self.1.start()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn tokens_of_every_kind_parse() {
        let t = parse_word("@ h dir(len=30,dir=90) tap(1,2) arc(0,0,1,1,2,0) wait(2)");
        let t = t.map_err(|e| e.to_string());
        assert!(matches!(&t, Ok(v) if v.len() == 6), "{t:?}");
        if let Ok(v) = &t {
            assert!(matches!(&v[2], Token::Input { input, .. }
                if input.symbol.as_ref().is_some_and(|s| (s.params.direction - std::f64::consts::FRAC_PI_2).abs() < 1e-12 && s.params.length == 30.0)));
            assert!(
                matches!(&v[3], Token::Input { input, .. } if input.stroke.is_some_and(|s| s.last == (1.0, 2.0)))
            );
            assert_eq!(v[5], Token::Wait(2.0));
        }
    }

    #[test]
    fn bad_tokens_are_named() {
        let e = parse_word("@ tap(1) h").err().map(|e| e.to_string());
        assert_eq!(
            e.as_deref(),
            Some("token 2 'tap(1)': expects 2 numbers, got 1")
        );
        let e = parse_word("dir(len=3").err().map(|e| e.to_string());
        assert_eq!(
            e.as_deref(),
            Some("token 1 'dir(len=3': missing ')' at the end")
        );
    }

    proptest! {
        #[test]
        fn the_parser_never_panics(s in "\\PC{0,40}") {
            let _ = parse_word(&s);
        }

        #[test]
        fn plain_names_are_symbols(names in proptest::collection::vec("[a-z@&][a-z0-9_]{0,8}", 1..6)) {
            let word = names.join(" ");
            let t = parse_word(&word);
            prop_assert!(t.is_ok());
            let n = t.map(|v| v.len()).unwrap_or(0);
            prop_assert_eq!(n, names.len());
        }
    }
}

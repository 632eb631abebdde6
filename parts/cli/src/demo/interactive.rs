//! `mca launch --interactive`: the default system keeps running and the user acts in place of
//! the script — talks to the dialog manager, writes on the simulated pad, moves the simulated
//! person — from a line console on the terminal.

use std::io::{BufRead, Write};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use mca_admin::Admin;

const HELP: &str = "\
  anything else        is said to the dialog manager (e.g. `bring me the cup`, `stop`, `yes`)
  :pad REQUEST         a request to the simulated pad, e.g. `:pad play prismatic5` (`:pad help`)
  :draw                draw on the pad with the mouse (a terminal drawing pad)
  :scene D CUP PLATE C [S]  the person at D m, hands CUP/PLATE m from cup and plate, robot holds C (0/1/2)
  :status              task planner, stop guard and robot state
  :help                this text
  :quit                stop the system";

/// Module names of the default system the console talks to.
pub struct Names {
    pub dialog: &'static str,
    pub pad: &'static str,
    pub human: &'static str,
}

pub const NAMES: Names = Names {
    dialog: "dialog",
    pad: "sensor",
    human: "human",
};

pub fn run(prefix: &str, parts: &[String], stop: &AtomicBool) -> anyhow::Result<()> {
    let admin = Admin::new(prefix)?;
    super::wait_ready(&admin, parts, stop, Duration::from_secs(30))?;
    println!("interactive: the system runs. Type to the robot; `:help` lists the commands.");
    // The terminal is read on its own thread, so this one can also show what the robot says
    // on its own (questions, exceptions) while the user has not typed anything.
    let (tx, rx) = std::sync::mpsc::channel::<String>();
    std::thread::spawn(move || {
        let stdin = std::io::stdin();
        let mut line = String::new();
        loop {
            line.clear();
            match stdin.lock().read_line(&mut line) {
                Ok(0) | Err(_) => break,
                Ok(_) => {
                    if tx.send(line.trim().to_string()).is_err() {
                        break;
                    }
                }
            }
        }
    });
    let mut replies = ReplyWatch::default();
    replies.poll(&admin);
    prompt();
    loop {
        if stop.load(Ordering::Relaxed) {
            return Ok(());
        }
        match rx.recv_timeout(Duration::from_millis(200)) {
            Ok(text) if text.is_empty() => prompt(),
            Ok(text) => {
                match handle(&admin, &text) {
                    Ok(Some(answer)) if answer.is_empty() => {
                        // An utterance: wait briefly for the reply it causes.
                        for _ in 0..10 {
                            std::thread::sleep(Duration::from_millis(100));
                            if replies.poll(&admin) {
                                break;
                            }
                        }
                    }
                    Ok(Some(answer)) => println!("{answer}"),
                    Ok(None) => return Ok(()),
                    Err(e) => println!("error: {e:#}"),
                }
                prompt();
            }
            Err(std::sync::mpsc::RecvTimeoutError::Timeout) => {
                if replies.poll(&admin) {
                    prompt();
                }
            }
            Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => return Ok(()),
        }
    }
}

fn prompt() {
    print!("you> ");
    let _ = std::io::stdout().flush();
}

/// The dialog manager's latest reply (`reply_seq`, `reply_len`, `r0..`: character codes).
#[derive(Default)]
struct ReplyWatch {
    last: Option<f64>,
}

impl ReplyWatch {
    /// Prints a reply that is new since the last call; true when it printed one.
    fn poll(&mut self, admin: &Admin) -> bool {
        let Ok(path) = mca_admin::Path::parse(&format!("{}.sensor_out", NAMES.dialog)) else {
            return false;
        };
        let Ok(v) = admin.values(&path) else {
            return false;
        };
        let els = v["edges"]["sensor_out"]
            .as_array()
            .cloned()
            .unwrap_or_default();
        let get = |i: usize| els.get(i).and_then(|e| e["value"].as_f64()).unwrap_or(0.0);
        let seq = get(0);
        let new = self.last.is_some_and(|l| l != seq);
        self.last = Some(seq);
        if new {
            let len = get(1).clamp(0.0, 128.0) as usize;
            let text: String = (0..len)
                .filter_map(|i| char::from_u32(get(2 + i) as u32))
                .collect();
            println!("\rrobot: {text}");
        }
        new
    }
}

/// One console line; `None` ends the session.
pub fn handle(admin: &Admin, text: &str) -> anyhow::Result<Option<String>> {
    let (cmd, rest) = text.split_once(' ').unwrap_or((text, ""));
    let rest = rest.trim();
    Ok(Some(match cmd {
        ":quit" | ":q" | ":exit" => return Ok(None),
        ":help" => HELP.to_string(),
        ":pad" => admin.request(NAMES.pad, rest)?,
        ":draw" => super::pad::draw(admin, NAMES.pad)?,
        ":scene" => admin.request(NAMES.human, &format!("scene {rest}"))?,
        ":status" => status(admin),
        c if c.starts_with(':') => format!("unknown command {c}; `:help` lists them"),
        // The answer comes back through the reply watch, like everything the robot says.
        _ => {
            admin.request(NAMES.dialog, text)?;
            String::new()
        }
    }))
}

fn status(admin: &Admin) -> String {
    let get = |p: &str| {
        mca_admin::Path::parse(p)
            .ok()
            .and_then(|p| admin.values(&p).ok())
            .and_then(|v| v["element"]["value"].as_f64())
            .map_or("?".to_string(), |v| {
                format!("{v:.3}")
                    .trim_end_matches('0')
                    .trim_end_matches('.')
                    .to_string()
            })
    };
    format!(
        "planner: state {} task {} (started {}, finished {}, aborted {}); guard stopped {}; tool at ({}, {}, {}) m, holding {}",
        get("planner.sensor_out.state"),
        get("planner.sensor_out.task"),
        get("planner.sensor_out.started"),
        get("planner.sensor_out.finished"),
        get("planner.sensor_out.aborted"),
        get("guard.sensor_out.stopped"),
        get("sim.sensor_out.x"),
        get("sim.sensor_out.y"),
        get("sim.sensor_out.z"),
        get("sim.sensor_out.held"),
    )
}

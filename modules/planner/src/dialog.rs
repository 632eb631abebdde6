//! The dialog manager MMI: a keyword grammar over typed utterances. An utterance becomes a
//! command for the task planner (a task or "stop"), or the answer to the question the planner
//! put to the user; every utterance gets a one-line text reply.
//!
//! This is the API `mca say "TEXT"` calls on the running system:
//! [`DialogManager::hear`] for the user's text, [`DialogManager::ask`] for the planner's
//! questions (the text to print after the reply).

use mca_robot::ObjectKind;

use crate::planner::{Answer, MmiAction, Question};
use crate::taskdb::TaskDb;

/// What an utterance means for the task planner.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum DialogOutput {
    Command(MmiAction),
    Answer(Answer),
}

/// The result of one utterance.
#[derive(Debug, Clone, PartialEq)]
pub struct DialogReply {
    pub output: Option<DialogOutput>,
    pub text: String,
}

impl DialogReply {
    fn say(text: impl Into<String>) -> DialogReply {
        DialogReply {
            output: None,
            text: text.into(),
        }
    }
}

/// The dialog manager.
#[derive(Debug, Clone)]
pub struct DialogManager {
    db: TaskDb,
    /// A yes/no question is open.
    pending: Option<Question>,
}

const HELP: &str = "try 'get the cup', 'move left 10 cm', 'turn the hand down', 'grasp', \
'release', 'hand it over', 'go home', 'stop', or 'yes'/'no' to a question";

/// Default step of "move left" and friends, metres.
const DEFAULT_STEP: f64 = 0.05;

impl DialogManager {
    pub fn new(db: TaskDb) -> DialogManager {
        DialogManager { db, pending: None }
    }

    /// The open question, if any.
    pub fn pending(&self) -> Option<Question> {
        self.pending
    }

    /// The planner puts a question to the user; returns the text to say.
    pub fn ask(&mut self, q: Question) -> String {
        self.pending = Some(q);
        match q {
            Question::ConfirmStop { running, new } => format!(
                "I am still busy with '{}'. Shall I stop it and do '{}' instead? (yes/no)",
                self.describe(running.0),
                self.describe(new.0)
            ),
            Question::Exception { task, code } => format!(
                "I could not finish '{}': {}. Shall I try again? (yes/no)",
                self.describe(task.0),
                code.map_or("it took too long", |c| c.describe())
            ),
        }
    }

    fn describe(&self, id: u16) -> String {
        self.db
            .get(crate::taskdb::TaskId(id))
            .map_or_else(|| "?".to_string(), |t| t.description.clone())
    }

    fn task(&self, name: &str, params: [f64; 3], text: String) -> DialogReply {
        match self.db.find(name) {
            Ok(task) => DialogReply {
                output: Some(DialogOutput::Command(MmiAction::Task { task, params })),
                text,
            },
            Err(_) => DialogReply::say(format!("I cannot do that here (no task '{name}').")),
        }
    }

    /// Interprets one utterance.
    pub fn hear(&mut self, utterance: &str) -> DialogReply {
        let lower = utterance.to_lowercase();
        let words: Vec<&str> = lower
            .split(|c: char| !(c.is_alphanumeric() || c == '.' || c == '-'))
            .map(|w| w.trim_matches('.'))
            .filter(|w| {
                !w.is_empty() && !matches!(*w, "the" | "a" | "an" | "please" | "me" | "robot")
            })
            .collect();
        let has = |w: &str| words.contains(&w);
        let number = words
            .iter()
            .find_map(|w| w.parse::<f64>().ok().filter(|v| v.is_finite()));
        if words.is_empty() {
            return DialogReply::say(format!("I did not hear anything; {HELP}."));
        }
        if ["stop", "halt", "abort", "cancel", "freeze"]
            .iter()
            .any(|w| has(w))
        {
            self.pending = None;
            return DialogReply {
                output: Some(DialogOutput::Command(MmiAction::Stop)),
                text: "Stopping.".to_string(),
            };
        }
        let yes = ["yes", "yeah", "yep", "ok", "okay", "sure"]
            .iter()
            .any(|w| has(w));
        let no = ["no", "nope", "don't", "dont"].iter().any(|w| has(w));
        if words.len() <= 2 && (yes || no) {
            let Some(_) = self.pending.take() else {
                return DialogReply::say("There is nothing to confirm.");
            };
            let (answer, text) = if yes {
                (Answer::Yes, "OK.")
            } else {
                (Answer::No, "OK, I will carry on.")
            };
            return DialogReply {
                output: Some(DialogOutput::Answer(answer)),
                text: text.to_string(),
            };
        }
        let object = words.iter().find_map(|w| ObjectKind::parse(w));
        let verb = |list: &[&str]| list.iter().any(|w| has(w));
        if verb(&["get", "fetch", "bring", "pick"]) {
            let Some(o) = object else {
                return DialogReply::say(
                    "What shall I get? I know the cup, plate, pot and bottle.",
                );
            };
            let name = format!("fetch_{}", o.name());
            let force = if has("gently") || has("carefully") {
                4.0
            } else {
                10.0
            };
            return self.task(
                &name,
                [f64::from(o.id()), force, 0.0],
                format!("OK, I will get the {}.", o.name()),
            );
        }
        if (has("hand") && has("over")) || (has("give") && has("it")) {
            return self.task("hand_over", [0.0; 3], "Here you are.".to_string());
        }
        if verb(&["release", "drop"]) || (has("let") && has("go")) || (has("open") && has("hand")) {
            return self.task("release", [0.0; 3], "Opening the hand.".to_string());
        }
        if has("home") || (has("start") && has("position")) {
            return self.task("home", [0.0; 3], "Going home.".to_string());
        }
        if verb(&["standby", "rest", "sleep"]) {
            return self.task("standby", [0.0; 3], "Going to standby.".to_string());
        }
        if verb(&["turn", "rotate"]) {
            let deg = number.unwrap_or(90.0);
            let (sign, axis) = if has("up") {
                (-1.0, 0.0)
            } else if has("left") {
                (-1.0, 1.0)
            } else if has("right") {
                (1.0, 1.0)
            } else {
                (1.0, 0.0)
            };
            return self.task(
                "rotate_hand",
                [sign * deg, axis, 0.0],
                format!("Turning the hand by {deg} degrees."),
            );
        }
        if verb(&["move", "go"]) {
            let metres = match number {
                Some(v) if has("mm") => v / 1000.0,
                Some(v) if has("m") && !has("cm") => v,
                Some(v) => v / 100.0,
                None => DEFAULT_STEP,
            };
            let dir = if has("left") {
                [0.0, 1.0, 0.0]
            } else if has("right") {
                [0.0, -1.0, 0.0]
            } else if has("up") {
                [0.0, 0.0, 1.0]
            } else if has("down") {
                [0.0, 0.0, -1.0]
            } else if has("forward") || has("forwards") || has("ahead") {
                [1.0, 0.0, 0.0]
            } else if has("back") || has("backward") || has("backwards") {
                [-1.0, 0.0, 0.0]
            } else {
                return DialogReply::say("Which way? Say left, right, up, down, forward or back.");
            };
            return self.task(
                "move_tcp",
                dir.map(|d| d * metres),
                format!("Moving {:.0} cm.", metres * 100.0),
            );
        }
        if verb(&["grasp", "grab", "hold"]) {
            let (name, what) = if has("top") || has("rim") {
                ("gesture_cup_top", "from the top")
            } else if has("hook") {
                ("gesture_hook", "with a hook grasp")
            } else if has("two") || has("2") {
                ("gesture_prismatic2", "with two fingers")
            } else {
                ("gesture_prismatic5", "with five fingers")
            };
            return self.task(name, [10.0, 0.0, 0.0], format!("Grasping {what}."));
        }
        if has("shake") {
            return self.task("shake_hands", [0.0; 3], "Nice to meet you.".to_string());
        }
        if has("pour") || has("water") {
            return self.task("serve_water", [0.0; 3], "Serving water.".to_string());
        }
        if yes || no {
            return DialogReply::say("Please answer just 'yes' or 'no'.");
        }
        DialogReply::say(format!(
            "Sorry, I did not understand '{}'; {HELP}.",
            utterance.trim()
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::taskdb::TaskId;
    use proptest::prelude::*;

    fn dm() -> DialogManager {
        DialogManager::new(TaskDb::builtin().expect("builtin"))
    }

    fn task_of(r: &DialogReply) -> Option<(TaskId, [f64; 3])> {
        match r.output {
            Some(DialogOutput::Command(MmiAction::Task { task, params })) => Some((task, params)),
            _ => None,
        }
    }

    #[test]
    fn get_the_cup_fetches_the_cup() {
        let mut d = dm();
        let r = d.hear("Get the cup, please!");
        let db = TaskDb::builtin().expect("builtin");
        assert_eq!(
            task_of(&r),
            Some((db.find("fetch_cup").expect("task"), [1.0, 10.0, 0.0]))
        );
        assert_eq!(r.text, "OK, I will get the cup.");
    }

    #[test]
    fn stop_and_moves_and_turns() {
        let mut d = dm();
        assert_eq!(
            d.hear("STOP").output,
            Some(DialogOutput::Command(MmiAction::Stop))
        );
        let r = d.hear("move left 10 cm");
        assert_eq!(task_of(&r).map(|t| t.1), Some([0.0, 0.1, 0.0]));
        let r = d.hear("turn the hand down");
        assert_eq!(task_of(&r).map(|t| t.1), Some([90.0, 0.0, 0.0]));
        assert!(d.hear("move").output.is_none());
    }

    #[test]
    fn yes_and_no_answer_only_an_open_question() {
        let mut d = dm();
        assert_eq!(d.hear("yes").text, "There is nothing to confirm.");
        let text = d.ask(Question::ConfirmStop {
            running: TaskId(1),
            new: TaskId(2),
        });
        assert!(
            text.contains("Start right arm") && text.ends_with("(yes/no)"),
            "{text}"
        );
        assert_eq!(
            d.hear("yes").output,
            Some(DialogOutput::Answer(Answer::Yes))
        );
        assert!(d.pending().is_none());
        d.ask(Question::Exception {
            task: TaskId(1),
            code: None,
        });
        assert_eq!(d.hear("no").output, Some(DialogOutput::Answer(Answer::No)));
    }

    #[test]
    fn nonsense_gets_help_and_no_command() {
        let mut d = dm();
        let r = d.hear("sing a song");
        assert!(r.output.is_none());
        assert!(
            r.text
                .starts_with("Sorry, I did not understand 'sing a song'")
        );
    }

    proptest! {
        #[test]
        fn any_text_gets_a_reply(s in "\\PC{0,80}") {
            let r = dm().hear(&s);
            prop_assert!(!r.text.is_empty());
        }
    }
}

//! Binding a layout to a running system: signal patterns become a flat table of signals, each
//! with the index it has in its edge (or parameter list), so the sampler never looks a name up
//! while it runs.

use std::collections::HashMap;

use mca_admin::Path;
use serde::Serialize;

use crate::layout::{Kind, Layout, Widget};

/// What the running system reports about its modules (the live [`crate::Live`] or a fake).
pub trait Schema {
    /// Element names of one edge, in edge order.
    fn elements(&self, module: &str, edge: &str) -> Result<Vec<String>, String>;
    /// Parameter names of a module, in the order the module lists them.
    fn params(&self, module: &str) -> Result<Vec<String>, String>;
}

/// A blackboard field a signal can show.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum BoardField {
    Version,
    AgeMs,
    Size,
}

/// Where one signal's value comes from.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "from", rename_all = "snake_case")]
pub enum Source {
    Element {
        module: String,
        edge: String,
        index: usize,
    },
    Param {
        module: String,
        index: usize,
    },
    Board {
        board: String,
        field: BoardField,
    },
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Signal {
    /// The full name, e.g. `intention.sensor_out.p_happy`.
    pub name: String,
    /// The element or parameter name alone (legends).
    pub short: String,
    #[serde(skip)]
    pub source: Source,
}

/// One contact slot of a heat map: signal indices of x, y (cells), pressure (0-1), valid.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ContactSlot {
    pub x: usize,
    pub y: usize,
    pub pressure: Option<usize>,
    pub valid: usize,
}

/// A widget's bindings as signal indices; `error` says what could not be bound.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct Bound {
    pub signals: Vec<usize>,
    pub seq: Option<usize>,
    /// Slider, button: the parameter's current value.
    pub param: Option<usize>,
    pub frame: Vec<usize>,
    pub contacts: Vec<ContactSlot>,
    pub error: Option<String>,
}

/// The signal table of a layout on one running system.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct Resolved {
    pub signals: Vec<Signal>,
    pub widgets: Vec<Bound>,
}

impl Resolved {
    /// Messages for every widget that could not be bound fully, with the layout line.
    pub fn problems(&self, layout: &Layout) -> Vec<String> {
        self.widgets
            .iter()
            .enumerate()
            .filter_map(|(i, b)| {
                b.error.as_ref().map(|e| {
                    let w = &layout.widgets[i];
                    let title = if w.title.is_empty() {
                        format!("{:?}", w.kind).to_lowercase()
                    } else {
                        w.title.clone()
                    };
                    format!(
                        "{}:{}: widget '{title}': {e}",
                        layout.origin, layout.lines[i]
                    )
                })
            })
            .collect()
    }
}

/// `*` matches any run of characters (at most one star; checked when the layout is read).
fn glob(pattern: &str, name: &str) -> bool {
    match pattern.split_once('*') {
        None => pattern == name,
        Some((a, b)) => name.len() >= a.len() + b.len() && name.starts_with(a) && name.ends_with(b),
    }
}

struct Builder<'a, S: Schema> {
    schema: &'a S,
    signals: Vec<Signal>,
    by_name: HashMap<String, usize>,
    /// Element lists and parameter lists asked for once per resolution.
    elements: HashMap<(String, String), Result<Vec<String>, String>>,
    params: HashMap<String, Result<Vec<String>, String>>,
}

impl<S: Schema> Builder<'_, S> {
    fn add(&mut self, name: String, short: String, source: Source) -> usize {
        if let Some(&i) = self.by_name.get(&name) {
            return i;
        }
        self.signals.push(Signal {
            name: name.clone(),
            short,
            source,
        });
        self.by_name.insert(name, self.signals.len() - 1);
        self.signals.len() - 1
    }

    fn elements(&mut self, module: &str, edge: &str) -> Result<Vec<String>, String> {
        let key = (module.to_string(), edge.to_string());
        if !self.elements.contains_key(&key) {
            let got = self.schema.elements(module, edge);
            self.elements.insert(key.clone(), got);
        }
        self.elements[&key].clone()
    }

    fn param_names(&mut self, module: &str) -> Result<Vec<String>, String> {
        if !self.params.contains_key(module) {
            let got = self.schema.params(module);
            self.params.insert(module.to_string(), got);
        }
        self.params[module].clone()
    }

    /// Every signal a pattern names, in edge order.
    fn pattern(&mut self, pattern: &str) -> Result<Vec<usize>, String> {
        if let Some(b) = pattern.strip_prefix("bb:") {
            let (board, field) = b
                .rsplit_once('.')
                .ok_or_else(|| format!("'{pattern}' is not bb:BOARD.FIELD"))?;
            let field = match field {
                "version" => BoardField::Version,
                "age_ms" => BoardField::AgeMs,
                "size" => BoardField::Size,
                f => return Err(format!("unknown blackboard field '{f}'")),
            };
            let source = Source::Board {
                board: board.to_string(),
                field,
            };
            return Ok(vec![self.add(pattern.to_string(), b.to_string(), source)]);
        }
        let path = Path::parse(pattern)?;
        if let Some(param) = &path.param {
            let names = self.param_names(&path.module)?;
            let index = names.iter().position(|n| n == param).ok_or_else(|| {
                let near = mca_core::near_names(param, names.iter().map(String::as_str));
                format!(
                    "no parameter '{param}' in module '{}'{}",
                    path.module,
                    hint(&near, &names)
                )
            })?;
            let source = Source::Param {
                module: path.module.clone(),
                index,
            };
            return Ok(vec![self.add(pattern.to_string(), param.clone(), source)]);
        }
        let edge = path.edge.clone().unwrap_or_default();
        let names = self.elements(&path.module, &edge)?;
        let want = path.element.clone().unwrap_or_else(|| "*".into());
        let mut out = Vec::new();
        for (index, n) in names.iter().enumerate() {
            if glob(&want, n) {
                let source = Source::Element {
                    module: path.module.clone(),
                    edge: edge.clone(),
                    index,
                };
                out.push(self.add(format!("{}.{edge}.{n}", path.module), n.clone(), source));
            }
        }
        if out.is_empty() {
            let near = mca_core::near_names(&want, names.iter().map(String::as_str));
            return Err(format!(
                "no element '{want}' in {}.{edge}{}",
                path.module,
                hint(&near, &names)
            ));
        }
        Ok(out)
    }

    fn widget(&mut self, w: &Widget) -> Bound {
        let mut b = Bound::default();
        let mut errors = Vec::new();
        for p in &w.signals {
            match self.pattern(p) {
                Ok(s) => b.signals.extend(s),
                Err(e) => errors.push(e),
            }
        }
        if let Some(s) = &w.seq {
            match self.pattern(s) {
                Ok(s) => b.seq = s.first().copied(),
                Err(e) => errors.push(e),
            }
        }
        if let (Kind::Slider | Kind::Button, Some(p)) = (w.kind, &w.param) {
            match self.pattern(p) {
                Ok(s) => b.param = s.first().copied(),
                Err(e) => errors.push(e),
            }
        }
        if let Some(f) = &w.frame {
            match self.pattern(f) {
                Ok(s) if s.len() == (w.rows * w.cols) as usize => b.frame = s,
                Ok(s) => errors.push(format!(
                    "'{f}' has {} elements, not rows x cols = {}",
                    s.len(),
                    w.rows * w.cols
                )),
                Err(e) => errors.push(e),
            }
        }
        if let Some(c) = &w.contacts {
            match self.contacts(c) {
                Ok(slots) => b.contacts = slots,
                Err(e) => errors.push(e),
            }
        }
        if !errors.is_empty() {
            b.error = Some(errors.join("; "));
        }
        b
    }

    /// The slots `x{i} y{i} [pressure{i}] valid{i}` of a contacts edge, i = 0, 1, ...
    fn contacts(&mut self, edge_path: &str) -> Result<Vec<ContactSlot>, String> {
        let path = Path::parse(edge_path)?;
        let (Some(edge), None) = (&path.edge, &path.element) else {
            return Err(format!("contacts '{edge_path}' is not MODULE.EDGE"));
        };
        let names = self.elements(&path.module, edge)?;
        let mut slots = Vec::new();
        for i in 0.. {
            let find = |n: &str| names.iter().position(|x| *x == format!("{n}{i}"));
            let (Some(x), Some(y), Some(v)) = (find("x"), find("y"), find("valid")) else {
                break;
            };
            let p = find("pressure");
            let mut sig = |index: usize| {
                let n = &names[index];
                let source = Source::Element {
                    module: path.module.clone(),
                    edge: edge.clone(),
                    index,
                };
                self.add(format!("{}.{edge}.{n}", path.module), n.clone(), source)
            };
            slots.push(ContactSlot {
                x: sig(x),
                y: sig(y),
                pressure: p.map(&mut sig),
                valid: sig(v),
            });
        }
        if slots.is_empty() {
            return Err(format!(
                "{edge_path} has no contact slots (x0, y0, valid0, ...)"
            ));
        }
        Ok(slots)
    }
}

fn hint(near: &[String], all: &[String]) -> String {
    if !near.is_empty() {
        format!(" (did you mean {}?)", near.join(" or "))
    } else if all.len() <= 12 {
        format!(" (there are: {})", all.join(", "))
    } else {
        String::new()
    }
}

/// Binds every widget of a layout. A widget whose patterns do not all bind keeps what did bind
/// and says why in `error`; the others are unaffected.
pub fn resolve(layout: &Layout, schema: &impl Schema) -> Resolved {
    let mut b = Builder {
        schema,
        signals: Vec::new(),
        by_name: HashMap::new(),
        elements: HashMap::new(),
        params: HashMap::new(),
    };
    let widgets = layout.widgets.iter().map(|w| b.widget(w)).collect();
    Resolved {
        signals: b.signals,
        widgets,
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// A system of two modules for tests: `m` with sensor_out a_x a_y b and contacts slots, `d`.
    pub struct Fake;

    impl Schema for Fake {
        fn elements(&self, module: &str, edge: &str) -> Result<Vec<String>, String> {
            match (module, edge) {
                ("m", "sensor_out") => Ok(["a_x", "a_y", "b"].map(String::from).to_vec()),
                ("m", "control_out") => {
                    Ok(["x0", "y0", "pressure0", "valid0", "x1", "y1", "valid1"]
                        .map(String::from)
                        .to_vec())
                }
                ("m", _) => Ok(vec![]),
                (m, _) => Err(format!("no module '{m}' in the running system")),
            }
        }
        fn params(&self, module: &str) -> Result<Vec<String>, String> {
            match module {
                "m" => Ok(vec!["gain".into(), "rate".into()]),
                m => Err(format!("no module '{m}' in the running system")),
            }
        }
    }

    fn layout(widgets: &str) -> Layout {
        match Layout::parse(widgets, "t.toml") {
            Ok(l) => l,
            Err(e) => panic!("{e}"),
        }
    }

    #[test]
    fn patterns_expand_in_edge_order_and_share_signals() {
        let l = layout(
            "[[widget]]\nkind = \"plot\"\nsignals = [\"m.sensor_out.a_*\", \"m.sensor_out.b\"]\n\
             [[widget]]\nkind = \"bars\"\nsignals = [\"m.sensor_out\"]\n\
             [[widget]]\nkind = \"slider\"\nparam = \"m.rate\"\nmin = 0\nmax = 1\n",
        );
        let r = resolve(&l, &Fake);
        let names: Vec<&str> = r.signals.iter().map(|s| s.name.as_str()).collect();
        assert_eq!(
            names,
            [
                "m.sensor_out.a_x",
                "m.sensor_out.a_y",
                "m.sensor_out.b",
                "m.rate"
            ]
        );
        assert_eq!(r.widgets[0].signals, [0, 1, 2]);
        assert_eq!(r.widgets[1].signals, [0, 1, 2]);
        assert_eq!(r.widgets[2].param, Some(3));
        assert_eq!(
            r.signals[3].source,
            Source::Param {
                module: "m".into(),
                index: 1
            }
        );
        assert!(r.widgets.iter().all(|w| w.error.is_none()));
    }

    #[test]
    fn contacts_take_every_complete_slot() {
        let l = layout(
            "[[widget]]\nkind = \"heatmap\"\nframe = \"m.sensor_out.*\"\nrows = 1\ncols = 3\ncontacts = \"m.control_out\"\n",
        );
        let r = resolve(&l, &Fake);
        let w = &r.widgets[0];
        assert_eq!(w.frame.len(), 3);
        assert_eq!(w.contacts.len(), 2);
        assert!(w.contacts[0].pressure.is_some() && w.contacts[1].pressure.is_none());
        assert_eq!(w.error, None);
    }

    #[test]
    fn what_does_not_bind_is_reported_with_near_names_and_line() {
        let l = layout(
            "[[widget]]\nkind = \"numeric\"\nsignals = [\"m.sensor_out.bb\"]\n\n\
             [[widget]]\ntitle = \"T\"\nkind = \"numeric\"\nsignals = [\"q.sensor_out.x\", \"m.sensor_out.b\", \"m.gian\"]\n",
        );
        let r = resolve(&l, &Fake);
        assert_eq!(
            r.widgets[0].error.as_deref(),
            Some("no element 'bb' in m.sensor_out (did you mean b?)")
        );
        // The part that binds still shows.
        assert_eq!(r.widgets[1].signals.len(), 1);
        let p = r.problems(&l);
        assert_eq!(
            p[1],
            "t.toml:5: widget 'T': no module 'q' in the running system; no parameter 'gian' in module 'm' (did you mean gain?)"
        );
    }

    proptest::proptest! {
        /// A star pattern built from a name's own prefix and suffix always matches it.
        #[test]
        fn glob_matches_its_own_split(name in "[a-z_0-9]{0,12}", cut in 0usize..13, tail in 0usize..13) {
            let cut = cut.min(name.len());
            let tail = tail.min(name.len() - cut);
            let pattern = format!("{}*{}", &name[..cut], &name[name.len() - tail..]);
            proptest::prop_assert!(glob(&pattern, &name));
            proptest::prop_assert!(glob(&name, &name));
        }
    }

    #[test]
    fn glob_matches() {
        assert!(glob("p_*", "p_happy"));
        assert!(glob("*_x", "a_x"));
        assert!(glob("*", ""));
        assert!(!glob("ab*ba", "aba"));
        assert!(glob("cell*", "cell191"));
        assert!(!glob("cell", "cell1"));
    }
}

//! Typed, documented module parameters with defaults and ranges.

use std::collections::BTreeMap;
use std::fmt;

/// The type of a parameter.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ParamKind {
    F64,
    I64,
    Bool,
    Str,
}

impl fmt::Display for ParamKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            ParamKind::F64 => "float",
            ParamKind::I64 => "integer",
            ParamKind::Bool => "bool",
            ParamKind::Str => "string",
        })
    }
}

/// A parameter value.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(untagged)]
pub enum ParamValue {
    Bool(bool),
    I64(i64),
    F64(f64),
    Str(String),
}

impl ParamValue {
    pub fn kind(&self) -> ParamKind {
        match self {
            ParamValue::F64(_) => ParamKind::F64,
            ParamValue::I64(_) => ParamKind::I64,
            ParamValue::Bool(_) => ParamKind::Bool,
            ParamValue::Str(_) => ParamKind::Str,
        }
    }

    /// Parses text (from the command line) as a value of `kind`.
    pub fn parse(kind: ParamKind, text: &str) -> Result<ParamValue, String> {
        let t = text.trim();
        match kind {
            ParamKind::F64 => t
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .map(ParamValue::F64)
                .ok_or_else(|| format!("'{text}' is not a finite number")),
            ParamKind::I64 => t
                .parse::<i64>()
                .map(ParamValue::I64)
                .map_err(|_| format!("'{text}' is not an integer")),
            ParamKind::Bool => match t {
                "true" | "on" | "1" | "yes" => Ok(ParamValue::Bool(true)),
                "false" | "off" | "0" | "no" => Ok(ParamValue::Bool(false)),
                _ => Err(format!("'{text}' is not a bool (true/false)")),
            },
            ParamKind::Str => Ok(ParamValue::Str(text.to_string())),
        }
    }
}

impl fmt::Display for ParamValue {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ParamValue::F64(v) => write!(f, "{v}"),
            ParamValue::I64(v) => write!(f, "{v}"),
            ParamValue::Bool(v) => write!(f, "{v}"),
            ParamValue::Str(v) => write!(f, "{v:?}"),
        }
    }
}

/// Declaration of one parameter of a module type.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ParamSpec {
    pub name: String,
    pub kind: ParamKind,
    pub default: ParamValue,
    pub doc: String,
    /// Inclusive bounds for numbers.
    pub min: Option<f64>,
    pub max: Option<f64>,
    /// False for parameters that shape the interface (edge widths) and so are fixed at start.
    pub runtime: bool,
}

impl ParamSpec {
    fn new(name: &str, default: ParamValue, doc: &str) -> ParamSpec {
        ParamSpec {
            name: name.to_string(),
            kind: default.kind(),
            default,
            doc: doc.to_string(),
            min: None,
            max: None,
            runtime: true,
        }
    }
    pub fn f64(name: &str, default: f64, doc: &str) -> ParamSpec {
        ParamSpec::new(name, ParamValue::F64(default), doc)
    }
    pub fn i64(name: &str, default: i64, doc: &str) -> ParamSpec {
        ParamSpec::new(name, ParamValue::I64(default), doc)
    }
    pub fn bool(name: &str, default: bool, doc: &str) -> ParamSpec {
        ParamSpec::new(name, ParamValue::Bool(default), doc)
    }
    pub fn str(name: &str, default: &str, doc: &str) -> ParamSpec {
        ParamSpec::new(name, ParamValue::Str(default.to_string()), doc)
    }
    /// Inclusive numeric range.
    pub fn range(mut self, min: f64, max: f64) -> ParamSpec {
        self.min = Some(min);
        self.max = Some(max);
        self
    }
    /// Marks the parameter as fixed once the part runs.
    pub fn startup_only(mut self) -> ParamSpec {
        self.runtime = false;
        self
    }

    /// Checks a value against type and range; integers are accepted for float parameters.
    pub fn check(&self, value: ParamValue) -> Result<ParamValue, ParamError> {
        let value = match (self.kind, value) {
            (ParamKind::F64, ParamValue::I64(i)) => ParamValue::F64(i as f64),
            (_, v) => v,
        };
        if value.kind() != self.kind {
            return Err(ParamError::WrongType {
                name: self.name.clone(),
                expected: self.kind,
                got: value.kind(),
            });
        }
        let number = match value {
            ParamValue::F64(v) => Some(v),
            ParamValue::I64(v) => Some(v as f64),
            _ => None,
        };
        if let Some(v) = number {
            let below = self.min.is_some_and(|m| v < m);
            let above = self.max.is_some_and(|m| v > m);
            if below || above || v.is_nan() {
                return Err(ParamError::OutOfRange {
                    name: self.name.clone(),
                    value: v,
                    min: self.min.unwrap_or(f64::NEG_INFINITY),
                    max: self.max.unwrap_or(f64::INFINITY),
                });
            }
        }
        Ok(value)
    }
}

/// A parameter could not be read or set.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ParamError {
    /// No parameter of that name.
    #[error("unknown parameter '{name}'{}", suggest(.known))]
    Unknown { name: String, known: Vec<String> },
    /// The value has another type than the parameter.
    #[error("parameter '{name}' is a {expected}, got a {got}")]
    WrongType {
        name: String,
        expected: ParamKind,
        got: ParamKind,
    },
    /// A number outside the declared range.
    #[error("parameter '{name}' = {value} is outside [{min}, {max}]")]
    OutOfRange {
        name: String,
        value: f64,
        min: f64,
        max: f64,
    },
    /// The parameter shapes the module's interface and cannot change while the part runs.
    #[error("parameter '{name}' is fixed at start-up")]
    StartupOnly { name: String },
}

fn suggest(known: &[String]) -> String {
    if known.is_empty() {
        " (this module has no parameters)".to_string()
    } else {
        format!(" (known: {})", known.join(", "))
    }
}

/// The current values of a module instance's parameters, all present and checked.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ParamSet {
    specs: Vec<ParamSpec>,
    values: BTreeMap<String, ParamValue>,
}

impl ParamSet {
    /// Every parameter at its default.
    pub fn defaults(specs: &[ParamSpec]) -> ParamSet {
        ParamSet {
            specs: specs.to_vec(),
            values: specs
                .iter()
                .map(|s| (s.name.clone(), s.default.clone()))
                .collect(),
        }
    }

    fn spec(&self, name: &str) -> Result<&ParamSpec, ParamError> {
        self.specs
            .iter()
            .find(|s| s.name == name)
            .ok_or_else(|| ParamError::Unknown {
                name: name.to_string(),
                known: self.specs.iter().map(|s| s.name.clone()).collect(),
            })
    }

    /// Sets a value from config (start-up parameters allowed).
    pub fn set(&mut self, name: &str, value: ParamValue) -> Result<(), ParamError> {
        let checked = self.spec(name)?.check(value)?;
        self.values.insert(name.to_string(), checked);
        Ok(())
    }

    /// Sets a value at run time: refuses start-up-only parameters.
    pub fn set_runtime(&mut self, name: &str, value: ParamValue) -> Result<ParamValue, ParamError> {
        let spec = self.spec(name)?;
        if !spec.runtime {
            return Err(ParamError::StartupOnly {
                name: name.to_string(),
            });
        }
        let checked = spec.check(value)?;
        self.values.insert(name.to_string(), checked.clone());
        Ok(checked)
    }

    /// Parses text as the parameter's type and sets it at run time.
    pub fn set_text(&mut self, name: &str, text: &str) -> Result<ParamValue, ParamError> {
        let kind = self.spec(name)?.kind;
        let value = ParamValue::parse(kind, text).map_err(|_| ParamError::WrongType {
            name: name.to_string(),
            expected: kind,
            got: ParamKind::Str,
        })?;
        self.set_runtime(name, value)
    }

    pub fn get(&self, name: &str) -> Result<&ParamValue, ParamError> {
        self.spec(name)?;
        self.values.get(name).ok_or_else(|| ParamError::Unknown {
            name: name.to_string(),
            known: vec![],
        })
    }

    pub fn f64(&self, name: &str) -> Result<f64, ParamError> {
        match self.get(name)? {
            ParamValue::F64(v) => Ok(*v),
            ParamValue::I64(v) => Ok(*v as f64),
            other => Err(self.type_error(name, ParamKind::F64, other)),
        }
    }
    pub fn i64(&self, name: &str) -> Result<i64, ParamError> {
        match self.get(name)? {
            ParamValue::I64(v) => Ok(*v),
            other => Err(self.type_error(name, ParamKind::I64, other)),
        }
    }
    pub fn bool(&self, name: &str) -> Result<bool, ParamError> {
        match self.get(name)? {
            ParamValue::Bool(v) => Ok(*v),
            other => Err(self.type_error(name, ParamKind::Bool, other)),
        }
    }
    pub fn str(&self, name: &str) -> Result<&str, ParamError> {
        match self.get(name)? {
            ParamValue::Str(v) => Ok(v),
            other => Err(self.type_error(name, ParamKind::Str, other)),
        }
    }

    fn type_error(&self, name: &str, expected: ParamKind, got: &ParamValue) -> ParamError {
        ParamError::WrongType {
            name: name.to_string(),
            expected,
            got: got.kind(),
        }
    }

    /// The declarations, in declaration order.
    pub fn specs(&self) -> &[ParamSpec] {
        &self.specs
    }

    /// (name, value) in declaration order.
    pub fn iter(&self) -> impl Iterator<Item = (&ParamSpec, &ParamValue)> {
        self.specs
            .iter()
            .filter_map(|s| self.values.get(&s.name).map(|v| (s, v)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn set() -> ParamSet {
        ParamSet::defaults(&[
            ParamSpec::f64("kp", 1.0, "gain").range(0.0, 10.0),
            ParamSpec::i64("n", 3, "count").startup_only(),
            ParamSpec::bool("on", true, "switch"),
        ])
    }

    #[test]
    fn range_and_type_are_checked() {
        let mut p = set();
        assert_eq!(p.f64("kp"), Ok(1.0));
        assert!(matches!(
            p.set_runtime("kp", ParamValue::F64(11.0)),
            Err(ParamError::OutOfRange { .. })
        ));
        assert!(matches!(
            p.set_runtime("kp", ParamValue::Bool(true)),
            Err(ParamError::WrongType { .. })
        ));
        assert_eq!(
            p.set_runtime("kp", ParamValue::I64(2)),
            Ok(ParamValue::F64(2.0))
        );
        assert_eq!(p.f64("kp"), Ok(2.0));
    }

    #[test]
    fn startup_only_is_refused_at_run_time() {
        let mut p = set();
        assert!(matches!(
            p.set_runtime("n", ParamValue::I64(4)),
            Err(ParamError::StartupOnly { .. })
        ));
        assert!(p.set("n", ParamValue::I64(4)).is_ok());
    }

    #[test]
    fn unknown_names_list_known_ones() {
        let mut p = set();
        let e = p.set_text("kq", "1").unwrap_err();
        assert_eq!(e.to_string(), "unknown parameter 'kq' (known: kp, n, on)");
    }

    #[test]
    fn text_is_parsed_by_kind() {
        let mut p = set();
        assert_eq!(p.set_text("on", "off"), Ok(ParamValue::Bool(false)));
        assert!(p.set_text("kp", "nan").is_err());
        assert!(p.set_text("kp", "abc").is_err());
    }
}

//! Paths the admin tool accepts: `MODULE`, `MODULE.EDGE`, `MODULE.EDGE.ELEMENT`, `MODULE.PARAM`.

use mca_core::EdgeKind;

/// A parsed admin path.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Path {
    pub module: String,
    /// An edge name, when the second part is one of the four edges.
    pub edge: Option<String>,
    pub element: Option<String>,
    /// The second part when it is not an edge: a parameter name (for `set`).
    pub param: Option<String>,
}

impl Path {
    pub fn parse(text: &str) -> Result<Path, String> {
        let mut it = text.splitn(3, '.');
        let module = it
            .next()
            .filter(|m| !m.is_empty())
            .ok_or_else(|| format!("empty path '{text}'"))?
            .to_string();
        let second = it.next();
        let third = it.next();
        match second {
            None => Ok(Path {
                module,
                edge: None,
                element: None,
                param: None,
            }),
            Some(s) if EdgeKind::parse(s).is_some() => Ok(Path {
                module,
                edge: Some(s.to_string()),
                element: third.map(str::to_string),
                param: None,
            }),
            Some(s) if third.is_none() && !s.is_empty() => Ok(Path {
                module,
                edge: None,
                element: None,
                param: Some(s.to_string()),
            }),
            Some(s) => Err(format!(
                "'{text}': '{s}' is not an edge (control_in, control_out, sensor_in, sensor_out)"
            )),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn forms() {
        assert_eq!(Path::parse("pid").unwrap().module, "pid");
        let p = Path::parse("pid.sensor_in.position").unwrap();
        assert_eq!(
            (p.edge.as_deref(), p.element.as_deref()),
            (Some("sensor_in"), Some("position"))
        );
        assert_eq!(Path::parse("pid.kp").unwrap().param.as_deref(), Some("kp"));
        assert!(Path::parse("pid.kp.x").is_err());
        assert!(Path::parse("").is_err());
    }
}

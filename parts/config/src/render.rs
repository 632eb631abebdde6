//! Drawing a system: an indented text tree, Graphviz dot and mermaid with parts and groups as
//! clusters, and JSON for scripts.

use std::collections::BTreeMap;
use std::fmt::Write;

use serde::Serialize;

use crate::duration::format_duration;
use crate::graph::{Connection, GroupId, ModuleId, System, Trigger};

/// Output formats of `mca graph`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    Text,
    Dot,
    Json,
    Mermaid,
}

impl Format {
    pub fn parse(s: &str) -> Option<Format> {
        match s {
            "text" => Some(Format::Text),
            "dot" => Some(Format::Dot),
            "json" => Some(Format::Json),
            "mermaid" => Some(Format::Mermaid),
            _ => None,
        }
    }
}

/// Renders the whole system.
pub fn render(sys: &System, format: Format) -> String {
    render_live(sys, format, &BTreeMap::new())
}

/// Renders the system with a live state per part (`running pid 42`, `not running`), as the
/// admin tool shows it. Parts missing from `states` are drawn without one.
pub fn render_live(sys: &System, format: Format, states: &BTreeMap<String, String>) -> String {
    let state = |p: &str| states.get(p).map(|s| format!(" [{s}]")).unwrap_or_default();
    match format {
        Format::Text => text(sys, &state),
        Format::Dot => dot(sys, &state),
        Format::Json => {
            let mut j = json(sys);
            for p in &mut j.parts {
                p.state = states.get(&p.name).cloned();
            }
            serde_json::to_string_pretty(&j).unwrap_or_default()
        }
        Format::Mermaid => mermaid(sys, &state),
    }
}

fn trigger(t: Trigger) -> String {
    match t {
        Trigger::Periodic(d) => format_duration(d),
        Trigger::Input => "input".into(),
    }
}

fn elements(sys: &System, c: &Connection) -> String {
    let f = sys.modules[c.from_module].interface.edge(c.from_kind);
    let t = sys.modules[c.to_module].interface.edge(c.to_kind);
    c.pairs
        .iter()
        .map(|&(a, b)| {
            let an = f.elements.get(a).map_or("?", |e| e.name.as_str());
            let bn = t.elements.get(b).map_or("?", |e| e.name.as_str());
            if an == bn {
                an.to_string()
            } else {
                format!("{an}->{bn}")
            }
        })
        .collect::<Vec<_>>()
        .join(", ")
}

fn qualified(sys: &System, m: ModuleId) -> String {
    let mut s: Vec<&str> = sys
        .group_path(sys.modules[m].group)
        .iter()
        .map(|g| sys.groups[*g].name.as_str())
        .collect();
    s.push(&sys.modules[m].name);
    s.join("/")
}

fn text(sys: &System, state: &dyn Fn(&str) -> String) -> String {
    let mut out = String::new();
    let _ = writeln!(out, "system {}", sys.name);
    for (pi, p) in sys.parts.iter().enumerate() {
        let host = p
            .host
            .as_deref()
            .map(|h| format!(" on {h}"))
            .unwrap_or_default();
        let _ = writeln!(
            out,
            "  part {}{host} (restart {}){}",
            p.name,
            p.restart.as_str(),
            state(&p.name)
        );
        for t in &p.threads {
            let _ = writeln!(out, "    thread {} cycle {}", t.name, trigger(t.trigger));
            for &m in &t.sense_order {
                let mi = &sys.modules[m];
                let _ = writeln!(out, "      module {} : {}", qualified(sys, m), mi.type_name);
                for kind in mca_core::EdgeKind::ALL {
                    let e = mi.interface.edge(kind);
                    if e.width() > 0 {
                        let names: Vec<&str> = e.names().collect();
                        let _ = writeln!(out, "        {kind} [{}]", names.join(", "));
                    }
                }
            }
        }
        let _ = pi;
    }
    if !sys.blackboards.is_empty() {
        let _ = writeln!(out, "  blackboards");
        for b in &sys.blackboards {
            let readers: Vec<String> = b
                .readers
                .iter()
                .map(|(m, p)| format!("{}.{p}", sys.modules[*m].name))
                .collect();
            let _ = writeln!(
                out,
                "    {} ({} bytes): {}.{} -> [{}]",
                b.name,
                b.size,
                sys.modules[b.writer.0].name,
                b.writer.1,
                readers.join(", ")
            );
        }
    }
    let _ = writeln!(out, "  edges");
    for c in &sys.connections {
        let cross = if sys.is_cross_part(c) {
            " (between parts)"
        } else {
            ""
        };
        let delay = if c.delay { " (delayed)" } else { "" };
        let _ = writeln!(
            out,
            "    {}.{} -> {}.{} [{}]{cross}{delay}",
            sys.modules[c.from_module].name,
            c.from_kind,
            sys.modules[c.to_module].name,
            c.to_kind,
            elements(sys, c)
        );
    }
    out
}

fn id(s: &str) -> String {
    s.chars()
        .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
        .collect()
}

/// Children of a group (or of the top level when `None`) within one part.
fn nested(sys: &System, part: usize, parent: Option<GroupId>) -> (Vec<GroupId>, Vec<ModuleId>) {
    let mods: Vec<ModuleId> = (0..sys.modules.len())
        .filter(|&m| sys.modules[m].part == part && sys.modules[m].group == parent)
        .collect();
    let groups: Vec<GroupId> = (0..sys.groups.len())
        .filter(|&g| sys.groups[g].parent == parent && has_module_in(sys, part, g))
        .collect();
    (groups, mods)
}

fn has_module_in(sys: &System, part: usize, g: GroupId) -> bool {
    sys.modules
        .iter()
        .any(|m| m.part == part && sys.group_path(m.group).contains(&g))
}

fn dot(sys: &System, state: &dyn Fn(&str) -> String) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "digraph \"{}\" {{\n  compound=true;\n  node [shape=box, fontname=\"Helvetica\"];",
        sys.name
    );
    for (pi, p) in sys.parts.iter().enumerate() {
        let cycles: Vec<String> = p
            .threads
            .iter()
            .map(|t| format!("{} {}", t.name, trigger(t.trigger)))
            .collect();
        let _ = writeln!(
            out,
            "  subgraph cluster_part_{} {{\n    label=\"part {} ({}){}\";\n    style=rounded;",
            id(&p.name),
            p.name,
            cycles.join(", "),
            state(&p.name)
        );
        dot_level(sys, pi, None, 2, &mut out);
        let _ = writeln!(out, "  }}");
    }
    for c in &sys.connections {
        let color = if c.from_kind == mca_core::EdgeKind::SensorOut {
            "blue"
        } else {
            "red"
        };
        let style = if sys.is_cross_part(c) {
            ", style=bold"
        } else {
            ""
        };
        let _ = writeln!(
            out,
            "  {} -> {} [label=\"{}\", color={color}{style}];",
            id(&sys.modules[c.from_module].name),
            id(&sys.modules[c.to_module].name),
            elements(sys, c)
        );
    }
    for b in &sys.blackboards {
        let _ = writeln!(
            out,
            "  bb_{} [shape=cylinder, label=\"blackboard {}\\n{} bytes\"];",
            id(&b.name),
            b.name,
            b.size
        );
        let _ = writeln!(
            out,
            "  {} -> bb_{} [style=dashed, label=\"{}\"];",
            id(&sys.modules[b.writer.0].name),
            id(&b.name),
            b.writer.1
        );
        for (m, p) in &b.readers {
            let _ = writeln!(
                out,
                "  bb_{} -> {} [style=dashed, label=\"{p}\"];",
                id(&b.name),
                id(&sys.modules[*m].name)
            );
        }
    }
    let _ = writeln!(out, "}}");
    out
}

fn dot_level(sys: &System, part: usize, parent: Option<GroupId>, depth: usize, out: &mut String) {
    let pad = "  ".repeat(depth);
    let (groups, mods) = nested(sys, part, parent);
    for m in mods {
        let mi = &sys.modules[m];
        let _ = writeln!(
            out,
            "{pad}{} [label=\"{}\\n{}\"];",
            id(&mi.name),
            mi.name,
            mi.type_name
        );
    }
    for g in groups {
        let _ = writeln!(
            out,
            "{pad}subgraph cluster_group_{}_{} {{\n{pad}  label=\"group {}\";\n{pad}  style=dashed;",
            id(&sys.parts[part].name),
            id(&sys.groups[g].name),
            sys.groups[g].name
        );
        dot_level(sys, part, Some(g), depth + 1, out);
        let _ = writeln!(out, "{pad}}}");
    }
}

fn mermaid(sys: &System, state: &dyn Fn(&str) -> String) -> String {
    let mut out = String::from("flowchart BT\n");
    for (pi, p) in sys.parts.iter().enumerate() {
        let _ = writeln!(
            out,
            "  subgraph part_{}[\"part {}{}\"]",
            id(&p.name),
            p.name,
            state(&p.name)
        );
        mermaid_level(sys, pi, None, 2, &mut out);
        let _ = writeln!(out, "  end");
    }
    for c in &sys.connections {
        let arrow = if sys.is_cross_part(c) { "==>" } else { "-->" };
        let _ = writeln!(
            out,
            "  {} {arrow}|\"{}\"| {}",
            id(&sys.modules[c.from_module].name),
            elements(sys, c),
            id(&sys.modules[c.to_module].name)
        );
    }
    for b in &sys.blackboards {
        let _ = writeln!(out, "  bb_{}[(\"blackboard {}\")]", id(&b.name), b.name);
        let _ = writeln!(
            out,
            "  {} -.->|{}| bb_{}",
            id(&sys.modules[b.writer.0].name),
            b.writer.1,
            id(&b.name)
        );
        for (m, p) in &b.readers {
            let _ = writeln!(
                out,
                "  bb_{} -.->|{p}| {}",
                id(&b.name),
                id(&sys.modules[*m].name)
            );
        }
    }
    out
}

fn mermaid_level(
    sys: &System,
    part: usize,
    parent: Option<GroupId>,
    depth: usize,
    out: &mut String,
) {
    let pad = "  ".repeat(depth);
    let (groups, mods) = nested(sys, part, parent);
    for m in mods {
        let mi = &sys.modules[m];
        let _ = writeln!(
            out,
            "{pad}{}[\"{}<br/>{}\"]",
            id(&mi.name),
            mi.name,
            mi.type_name
        );
    }
    for g in groups {
        let _ = writeln!(
            out,
            "{pad}subgraph group_{}_{}[\"group {}\"]",
            id(&sys.parts[part].name),
            id(&sys.groups[g].name),
            sys.groups[g].name
        );
        mermaid_level(sys, part, Some(g), depth + 1, out);
        let _ = writeln!(out, "{pad}end");
    }
}

#[derive(Serialize)]
pub struct JsonSystem {
    pub name: String,
    pub parts: Vec<JsonPart>,
    pub groups: Vec<JsonGroup>,
    pub modules: Vec<JsonModule>,
    pub edges: Vec<JsonEdge>,
    pub blackboards: Vec<JsonBlackboard>,
}
#[derive(Serialize)]
pub struct JsonBlackboard {
    pub name: String,
    pub size: usize,
    pub writer: String,
    pub readers: Vec<String>,
}
#[derive(Serialize)]
pub struct JsonPart {
    pub name: String,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub state: Option<String>,
    pub host: Option<String>,
    pub restart: String,
    pub threads: Vec<JsonThread>,
}
#[derive(Serialize)]
pub struct JsonThread {
    pub name: String,
    pub cycle: String,
    pub modules: Vec<String>,
}
#[derive(Serialize)]
pub struct JsonGroup {
    pub name: String,
    pub parent: Option<String>,
}
#[derive(Serialize)]
pub struct JsonModule {
    pub name: String,
    pub path: String,
    #[serde(rename = "type")]
    pub type_name: String,
    pub part: String,
    pub thread: String,
    pub group: Option<String>,
    pub interface: mca_core::Interface,
    pub params: serde_json::Map<String, serde_json::Value>,
}
#[derive(Serialize)]
pub struct JsonEdge {
    pub from: String,
    pub to: String,
    pub elements: Vec<(String, String)>,
    pub cross_part: bool,
    pub delay: bool,
    pub stale_after_ms: f64,
}

/// The JSON view of a system (also what the admin tool's live graph builds on).
pub fn json(sys: &System) -> JsonSystem {
    JsonSystem {
        name: sys.name.clone(),
        parts: sys
            .parts
            .iter()
            .map(|p| JsonPart {
                name: p.name.clone(),
                state: None,
                host: p.host.clone(),
                restart: p.restart.as_str().into(),
                threads: p
                    .threads
                    .iter()
                    .map(|t| JsonThread {
                        name: t.name.clone(),
                        cycle: trigger(t.trigger),
                        modules: t
                            .modules
                            .iter()
                            .map(|m| sys.modules[*m].name.clone())
                            .collect(),
                    })
                    .collect(),
            })
            .collect(),
        groups: sys
            .groups
            .iter()
            .map(|g| JsonGroup {
                name: g.name.clone(),
                parent: g.parent.map(|p| sys.groups[p].name.clone()),
            })
            .collect(),
        modules: sys
            .modules
            .iter()
            .enumerate()
            .map(|(i, m)| JsonModule {
                name: m.name.clone(),
                path: qualified(sys, i),
                type_name: m.type_name.clone(),
                part: sys.parts[m.part].name.clone(),
                thread: sys.parts[m.part].threads[m.thread].name.clone(),
                group: m.group.map(|g| sys.groups[g].name.clone()),
                interface: m.interface.clone(),
                params: m
                    .params
                    .iter()
                    .map(|(s, v)| (s.name.clone(), serde_json::to_value(v).unwrap_or_default()))
                    .collect(),
            })
            .collect(),
        blackboards: sys
            .blackboards
            .iter()
            .map(|b| JsonBlackboard {
                name: b.name.clone(),
                size: b.size,
                writer: format!("{}.{}", sys.modules[b.writer.0].name, b.writer.1),
                readers: b
                    .readers
                    .iter()
                    .map(|(m, p)| format!("{}.{p}", sys.modules[*m].name))
                    .collect(),
            })
            .collect(),
        edges: sys
            .connections
            .iter()
            .map(|c| {
                let f = sys.modules[c.from_module].interface.edge(c.from_kind);
                let t = sys.modules[c.to_module].interface.edge(c.to_kind);
                JsonEdge {
                    from: format!("{}.{}", sys.modules[c.from_module].name, c.from_kind),
                    to: format!("{}.{}", sys.modules[c.to_module].name, c.to_kind),
                    elements: c
                        .pairs
                        .iter()
                        .map(|&(a, b)| {
                            (
                                f.elements
                                    .get(a)
                                    .map(|e| e.name.clone())
                                    .unwrap_or_default(),
                                t.elements
                                    .get(b)
                                    .map(|e| e.name.clone())
                                    .unwrap_or_default(),
                            )
                        })
                        .collect(),
                    cross_part: sys.is_cross_part(c),
                    delay: c.delay,
                    stale_after_ms: c.stale_after.as_secs_f64() * 1e3,
                }
            })
            .collect(),
    }
}

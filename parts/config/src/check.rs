//! Stage two: cross-checks the raw files into a [`System`], collecting every error with its line.

use std::collections::{BTreeMap, HashMap};
use std::time::Duration;

use mca_core::{EdgeKind, ParamSet, ParamValue, Registry, RegistryError, near_names};
use toml::Spanned;

use crate::duration::parse_duration;
use crate::error::{ConfigError, ConfigErrorKind, ConfigErrors, Loc};
use crate::graph::*;
use crate::raw::{OneOrMany, RawEdge, RawGroup, RawHost, RawModule, RawPart};
use crate::source::{Parsed, Source};

/// Default stale timeout in producer cycles.
const STALE_CYCLES: u32 = 3;
/// Floor of the default stale timeout: a fast producer on a loaded, non-real-time host misses a
/// few ms now and then; a config that needs faster detection sets `stale_after` per edge.
const STALE_MIN: Duration = Duration::from_millis(10);
/// Stale timeout for producers without a period (input-triggered threads).
const STALE_UNTIMED: Duration = Duration::from_secs(1);
/// Bound on group nesting when resolving exposed elements (guards against cycles).
const MAX_GROUP_DEPTH: usize = 32;

struct Checker<'a> {
    registry: &'a Registry,
    errors: Vec<ConfigError>,
}

/// Position list of an endpoint: each position holds the element(s) it stands for.
type Positions = Vec<Vec<ElemRef>>;

impl Checker<'_> {
    fn err(&mut self, loc: Loc, kind: ConfigErrorKind) {
        self.errors.push(ConfigError {
            loc: Some(loc),
            kind,
        });
    }
    fn invalid(&mut self, loc: Loc, msg: impl Into<String>) {
        self.err(loc, ConfigErrorKind::Invalid(msg.into()));
    }
}

struct Named<'f, T> {
    name: String,
    value: &'f T,
    src: &'f Source,
    loc: Loc,
}

/// Gathers one kind of named table from every file, reporting duplicates.
fn gather<'f, T>(
    ck: &mut Checker<'_>,
    files: &'f [Parsed],
    what: &'static str,
    pick: impl Fn(&'f Parsed) -> &'f BTreeMap<Spanned<String>, Spanned<T>>,
    seen: &mut HashMap<String, Loc>,
) -> Vec<Named<'f, T>> {
    let mut out: Vec<Named<'f, T>> = Vec::new();
    for f in files {
        for (k, v) in pick(f) {
            let loc = f.source.loc(k.span().start);
            let name = k.get_ref().clone();
            if let Some(first) = seen.get(&name) {
                ck.err(
                    loc,
                    ConfigErrorKind::Duplicate {
                        what,
                        name,
                        first: first.to_string(),
                    },
                );
                continue;
            }
            if name.is_empty() || name.contains(['.', '/', ' ']) {
                ck.invalid(
                    loc.clone(),
                    format!(
                        "{what} name '{name}' must be non-empty and contain no '.', '/' or spaces"
                    ),
                );
            }
            seen.insert(name.clone(), loc.clone());
            out.push(Named {
                name,
                value: v.get_ref(),
                src: &f.source,
                loc,
            });
        }
    }
    out.sort_by(|a, b| {
        (a.loc.file.as_path(), a.loc.line, a.loc.column).cmp(&(
            b.loc.file.as_path(),
            b.loc.line,
            b.loc.column,
        ))
    });
    out
}

/// Checks parsed files into a system. Every problem found is reported, not only the first.
pub fn check(files: &[Parsed], registry: &Registry) -> Result<System, ConfigErrors> {
    let mut ck = Checker {
        registry,
        errors: Vec::new(),
    };

    // System header: exactly one.
    let mut system: Option<(String, String)> = None;
    for f in files {
        if let Some(s) = &f.raw.system {
            if system.is_some() {
                ck.invalid(f.source.loc(s.span().start), "a second [system] table");
            } else {
                let s = s.get_ref();
                system = Some((s.name.get_ref().clone(), s.description.clone()));
            }
        }
    }
    let (name, description) = match system {
        Some(s) => s,
        None => {
            let loc = files.first().map(|f| f.source.loc(0));
            ck.errors.push(ConfigError {
                loc,
                kind: ConfigErrorKind::Invalid("no [system] table with a name".into()),
            });
            (String::new(), String::new())
        }
    };

    let mut seen = HashMap::new();
    let raw_hosts = gather(&mut ck, files, "host", |f| &f.raw.hosts, &mut seen);
    let hosts = check_hosts(&mut ck, &raw_hosts);
    let mut seen = HashMap::new();
    let raw_parts = gather(&mut ck, files, "part", |f| &f.raw.parts, &mut seen);
    let mut parts: Vec<Part> = Vec::new();
    let mut part_errors: Vec<Option<ErrorPolicy>> = Vec::new();
    for p in &raw_parts {
        let (part, policy) = check_part(&mut ck, p, &hosts);
        parts.push(part);
        part_errors.push(policy);
    }

    // Groups and modules share one namespace: both appear in edge paths.
    let mut seen = HashMap::new();
    let raw_groups = gather(
        &mut ck,
        files,
        "group or module",
        |f| &f.raw.groups,
        &mut seen,
    );
    let raw_modules = gather(
        &mut ck,
        files,
        "group or module",
        |f| &f.raw.modules,
        &mut seen,
    );

    let mut groups: Vec<Group> = raw_groups
        .iter()
        .map(|g| Group {
            name: g.name.clone(),
            description: g.value.description.clone(),
            parent: None,
            exposed: Vec::new(),
        })
        .collect();
    let group_names: Vec<String> = groups.iter().map(|g| g.name.clone()).collect();
    for (i, g) in raw_groups.iter().enumerate() {
        if let Some(p) = &g.value.parent {
            match group_names.iter().position(|n| n == p.get_ref()) {
                Some(j) => groups[i].parent = Some(j),
                None => ck.err(
                    g.src.loc(p.span().start),
                    unknown("group", p.get_ref(), &group_names),
                ),
            }
        }
    }
    for i in 0..groups.len() {
        let mut seen_ids = vec![i];
        let mut g = groups[i].parent;
        while let Some(j) = g {
            if seen_ids.contains(&j) {
                ck.invalid(
                    raw_groups[i].loc.clone(),
                    format!("group '{}' is its own ancestor", groups[i].name),
                );
                groups[i].parent = None;
                break;
            }
            seen_ids.push(j);
            g = groups[j].parent;
        }
    }

    let mut modules: Vec<ModuleInst> = Vec::new();
    for m in &raw_modules {
        if let Some(inst) = check_module(&mut ck, m, &parts, &part_errors, &group_names) {
            modules.push(inst);
        }
    }

    let mut sys = System {
        name,
        description,
        hosts,
        parts,
        groups,
        modules,
        connections: Vec::new(),
        blackboards: Vec::new(),
    };

    // Exposed group elements, resolved now that modules exist.
    for (gi, g) in raw_groups.iter().enumerate() {
        let exposed = check_exposed(&mut ck, &sys, &raw_groups, gi, g.value, g.src);
        sys.groups[gi].exposed = exposed;
    }

    for f in files {
        for e in &f.raw.edges {
            check_edge(&mut ck, &mut sys, &raw_groups, e.get_ref(), &f.source);
        }
    }
    check_single_driver(&mut ck, &sys);
    let mut seen = HashMap::new();
    let raw_boards = gather(
        &mut ck,
        files,
        "blackboard",
        |f| &f.raw.blackboards,
        &mut seen,
    );
    check_blackboards(&mut ck, &mut sys, &raw_boards);
    order_threads(&mut ck, &mut sys);

    if ck.errors.is_empty() {
        Ok(sys)
    } else {
        Err(ConfigErrors(ck.errors))
    }
}

fn unknown(what: &'static str, name: &str, known: &[String]) -> ConfigErrorKind {
    ConfigErrorKind::Unknown {
        what,
        name: name.to_string(),
        near: near_names(name, known.iter().map(String::as_str)),
    }
}

fn duration_at(ck: &mut Checker<'_>, src: &Source, s: &Spanned<String>) -> Option<Duration> {
    match parse_duration(s.get_ref()) {
        Ok(d) => Some(d),
        Err(e) => {
            ck.invalid(src.loc(s.span().start), e);
            None
        }
    }
}

/// Hosts with their bridge addresses and TLS files. Plain TCP is allowed on loopback only, and
/// TLS is all or nothing: a bridge with certificates cannot talk to one without.
fn check_hosts(ck: &mut Checker<'_>, raw: &[Named<'_, RawHost>]) -> Vec<Host> {
    let mut hosts = Vec::new();
    for h in raw {
        let v = h.value;
        let at = |s: &Spanned<String>| h.src.loc(s.span().start);
        // Up to a second: longer only burns CPU, and a typo such as "2s" for "2ms" should not
        // pass as a setting.
        let hot = match v.hot.as_ref() {
            None => Host::DEFAULT_HOT,
            Some(s) => match duration_at(ck, h.src, s) {
                Some(d) if d <= Duration::from_secs(1) => d,
                Some(_) => {
                    ck.invalid(
                        at(s),
                        format!(
                            "host '{}': hot = '{}' is over 1s (the bridge polls this long after a frame)",
                            h.name,
                            s.get_ref()
                        ),
                    );
                    Host::DEFAULT_HOT
                }
                None => Host::DEFAULT_HOT,
            },
        };
        for a in [Some(&v.address), v.listen.as_ref()].into_iter().flatten() {
            if a.get_ref()
                .rsplit_once(':')
                .is_none_or(|(host, port)| host.is_empty() || port.parse::<u16>().is_err())
            {
                ck.invalid(
                    at(a),
                    format!(
                        "host '{}': address '{}' is not HOST:PORT",
                        h.name,
                        a.get_ref()
                    ),
                );
            }
        }
        let dir = h
            .src
            .path
            .parent()
            .map(std::path::Path::to_path_buf)
            .unwrap_or_default();
        let tls = match (&v.ca, &v.cert, &v.key) {
            (Some(ca), Some(cert), Some(key)) => Some(HostTls {
                ca: dir.join(ca.get_ref()),
                cert: dir.join(cert.get_ref()),
                key: dir.join(key.get_ref()),
            }),
            (None, None, None) => None,
            _ => {
                ck.invalid(
                    h.loc.clone(),
                    format!("host '{}': give all of ca, cert and key, or none", h.name),
                );
                None
            }
        };
        let host = Host {
            name: h.name.clone(),
            address: v.address.get_ref().clone(),
            listen: v.listen.as_ref().unwrap_or(&v.address).get_ref().clone(),
            tls,
            hot,
        };
        if host.tls.is_none() && !host.listens_on_loopback() {
            ck.invalid(
                h.loc.clone(),
                format!("host '{}' listens on '{}', off loopback: its bridge needs mutual TLS (ca, cert, key)", h.name, host.listen),
            );
        }
        hosts.push(host);
    }
    if let Some(with) = hosts.iter().find(|h| h.tls.is_some())
        && let Some(i) = hosts.iter().position(|h| h.tls.is_none())
    {
        ck.invalid(
            raw[i].loc.clone(),
            format!(
                "host '{}' has no TLS files but host '{}' has: give every host ca, cert and key",
                hosts[i].name, with.name
            ),
        );
    }
    hosts
}

fn check_part(
    ck: &mut Checker<'_>,
    p: &Named<'_, RawPart>,
    hosts: &[Host],
) -> (Part, Option<ErrorPolicy>) {
    let raw = p.value;
    let src = p.src;
    if let Some(h) = &raw.host {
        let names: Vec<String> = hosts.iter().map(|h| h.name.clone()).collect();
        if !names.contains(h.get_ref()) {
            ck.err(
                src.loc(h.span().start),
                unknown("host", h.get_ref(), &names),
            );
        }
    }
    let restart = match &raw.restart {
        None => RestartPolicy::Never,
        Some(r) => RestartPolicy::parse(r.get_ref()).unwrap_or_else(|| {
            ck.invalid(
                src.loc(r.span().start),
                format!(
                    "restart '{}' must be never, on-failure or always",
                    r.get_ref()
                ),
            );
            RestartPolicy::Never
        }),
    };
    let backoff = raw
        .backoff
        .as_ref()
        .and_then(|b| duration_at(ck, src, b))
        .unwrap_or(Duration::from_millis(200));
    let policy = raw.on_error.as_ref().and_then(|s| error_policy(ck, src, s));
    let mut threads = Vec::new();
    if raw.threads.is_empty() {
        ck.invalid(
            p.loc.clone(),
            format!(
                "part '{}' has no threads (add [parts.{}.threads.main] with a cycle)",
                p.name, p.name
            ),
        );
    }
    for (tname, t) in &raw.threads {
        let tloc = src.loc(tname.span().start);
        let t = t.get_ref();
        let trigger = match &t.cycle {
            None => {
                ck.invalid(
                    tloc.clone(),
                    format!(
                        "thread '{}' of part '{}' has no cycle time",
                        tname.get_ref(),
                        p.name
                    ),
                );
                Trigger::Input
            }
            Some(c) if c.get_ref() == "input" => Trigger::Input,
            Some(c) => match duration_at(ck, src, c) {
                Some(d) if d.is_zero() => {
                    ck.invalid(src.loc(c.span().start), "cycle time must be above zero");
                    Trigger::Input
                }
                Some(d) => Trigger::Periodic(d),
                None => Trigger::Input,
            },
        };
        let priority = t.priority.as_ref().and_then(|pr| {
            let v = *pr.get_ref();
            if (1..=99).contains(&v) {
                Some(v as i32)
            } else {
                ck.invalid(
                    src.loc(pr.span().start),
                    format!("priority {v} must be 1-99 (SCHED_FIFO)"),
                );
                None
            }
        });
        let cpu = t.cpu.as_ref().and_then(|c| {
            let v = *c.get_ref();
            if (0..1024).contains(&v) {
                Some(v as usize)
            } else {
                ck.invalid(
                    src.loc(c.span().start),
                    format!("cpu {v} is not a CPU number"),
                );
                None
            }
        });
        let spin = t
            .spin
            .as_ref()
            .and_then(|s| duration_at(ck, src, s))
            .unwrap_or(Duration::from_micros(50));
        let phase = match (&trigger, t.phase.as_ref()) {
            (Trigger::Periodic(period), None) => default_phase(*period),
            (Trigger::Periodic(period), Some(p)) => match duration_at(ck, src, p) {
                Some(d) if d >= *period => {
                    ck.invalid(
                        src.loc(p.span().start),
                        format!(
                            "phase {} must be shorter than the cycle ({})",
                            p.get_ref(),
                            t.cycle.as_ref().map_or("", |c| c.get_ref().as_str())
                        ),
                    );
                    Duration::ZERO
                }
                Some(d) => d,
                None => Duration::ZERO,
            },
            (Trigger::Input, Some(p)) => {
                ck.invalid(
                    src.loc(p.span().start),
                    "phase applies to a periodic thread; an \"input\" thread has no deadlines",
                );
                Duration::ZERO
            }
            (Trigger::Input, None) => Duration::ZERO,
        };
        threads.push(Thread {
            name: tname.get_ref().clone(),
            trigger,
            priority,
            cpu,
            spin,
            phase,
            modules: Vec::new(),
            sense_order: Vec::new(),
            control_order: Vec::new(),
        });
    }
    (
        Part {
            name: p.name.clone(),
            description: raw.description.clone(),
            host: raw.host.as_ref().map(|h| h.get_ref().clone()),
            restart,
            max_restarts: raw.max_restarts.unwrap_or(5),
            backoff,
            threads,
            loc: p.loc.clone(),
        },
        policy,
    )
}

fn error_policy(ck: &mut Checker<'_>, src: &Source, s: &Spanned<String>) -> Option<ErrorPolicy> {
    let p = ErrorPolicy::parse(s.get_ref());
    if p.is_none() {
        ck.invalid(
            src.loc(s.span().start),
            format!(
                "on_error '{}' must be ignore, skip-cycle or stop-part",
                s.get_ref()
            ),
        );
    }
    p
}

fn toml_to_param(v: &toml::Value) -> Option<ParamValue> {
    match v {
        toml::Value::Boolean(b) => Some(ParamValue::Bool(*b)),
        toml::Value::Integer(i) => Some(ParamValue::I64(*i)),
        toml::Value::Float(f) => Some(ParamValue::F64(*f)),
        toml::Value::String(s) => Some(ParamValue::Str(s.clone())),
        _ => None,
    }
}

fn check_module(
    ck: &mut Checker<'_>,
    m: &Named<'_, RawModule>,
    parts: &[Part],
    part_errors: &[Option<ErrorPolicy>],
    group_names: &[String],
) -> Option<ModuleInst> {
    let raw = m.value;
    let src = m.src;
    let part_names: Vec<String> = parts.iter().map(|p| p.name.clone()).collect();
    let part = match part_names.iter().position(|n| n == raw.part.get_ref()) {
        Some(p) => Some(p),
        None => {
            ck.err(
                src.loc(raw.part.span().start),
                unknown("part", raw.part.get_ref(), &part_names),
            );
            None
        }
    };
    let thread = part.and_then(|p| {
        let threads = &parts[p].threads;
        match &raw.thread {
            Some(t) => {
                let names: Vec<String> = threads.iter().map(|t| t.name.clone()).collect();
                let found = names.iter().position(|n| n == t.get_ref());
                if found.is_none() {
                    ck.err(src.loc(t.span().start), unknown("thread", t.get_ref(), &names));
                }
                found
            }
            None if threads.len() == 1 => Some(0),
            None if threads.is_empty() => None,
            None => {
                ck.invalid(m.loc.clone(), format!("module '{}': part '{}' has several threads; name one with thread = \"...\"", m.name, parts[p].name));
                None
            }
        }
    });
    let group = raw.group.as_ref().and_then(|g| {
        let found = group_names.iter().position(|n| n == g.get_ref());
        if found.is_none() {
            ck.err(
                src.loc(g.span().start),
                unknown("group", g.get_ref(), group_names),
            );
        }
        found
    });
    let on_error = raw
        .on_error
        .as_ref()
        .and_then(|s| error_policy(ck, src, s))
        .or_else(|| part.and_then(|p| part_errors.get(p).copied().flatten()))
        .unwrap_or(ErrorPolicy::SkipCycle);

    let desc = match ck.registry.get(raw.type_name.get_ref()) {
        Ok(d) => d,
        Err(RegistryError::Unknown { name, near }) => {
            ck.err(
                src.loc(raw.type_name.span().start),
                ConfigErrorKind::Unknown {
                    what: "module type",
                    name,
                    near,
                },
            );
            return None;
        }
        Err(e) => {
            ck.invalid(src.loc(raw.type_name.span().start), e.to_string());
            return None;
        }
    };
    let mut params = ParamSet::defaults(&desc.params);
    let mut params_ok = true;
    for (k, v) in &raw.params {
        let loc = src.loc(k.span().start);
        let Some(value) = toml_to_param(v.get_ref()) else {
            ck.invalid(
                loc,
                format!(
                    "parameter '{}' must be a number, bool or string",
                    k.get_ref()
                ),
            );
            params_ok = false;
            continue;
        };
        if let Err(e) = params.set(k.get_ref(), value) {
            ck.invalid(loc, format!("module '{}': {e}", m.name));
            params_ok = false;
        }
    }
    if !params_ok {
        return None;
    }
    let (interface, passes) = match ck.registry.build(raw.type_name.get_ref(), &params) {
        Ok(module) => (module.interface(), module.passes()),
        Err(e) => {
            ck.invalid(m.loc.clone(), format!("module '{}': {e}", m.name));
            return None;
        }
    };
    // An output of a pass the runtime never calls would never be written: a module bug, told
    // here rather than seen as an input that is stale for ever.
    for (runs, kind, pass) in [
        (passes.sense(), EdgeKind::SensorOut, "sense"),
        (passes.control(), EdgeKind::ControlOut, "control"),
    ] {
        if !runs && interface.edge(kind).width() > 0 {
            ck.invalid(
                m.loc.clone(),
                format!(
                    "module '{}': type '{}' leaves out the {pass} pass but declares a {kind} edge",
                    m.name, desc.type_name
                ),
            );
        }
    }
    for kind in EdgeKind::ALL {
        let edge = interface.edge(kind);
        // A set, not a scan of the elements before: edges of thousands of elements (a tactile
        // frame, a 64 KiB benchmark sample) made the scan take half a second per load.
        let mut seen = std::collections::HashSet::with_capacity(edge.elements.len());
        for e in &edge.elements {
            if !seen.insert(e.name.as_str()) {
                ck.invalid(
                    m.loc.clone(),
                    format!(
                        "module type '{}' declares element '{}' twice in {kind}",
                        desc.type_name, e.name
                    ),
                );
            }
        }
    }
    let (part, thread) = (part?, thread?);
    let inst = ModuleInst {
        name: m.name.clone(),
        type_name: raw.type_name.get_ref().clone(),
        description: raw.description.clone(),
        part,
        thread,
        group,
        params,
        interface,
        on_error,
        loc: m.loc.clone(),
    };
    Some(inst)
}

/// Resolves `NAME.KIND[.ELEMENT]` to positions. Outputs resolve to one element per position.
fn resolve(
    sys: &System,
    raw_groups: &[Named<'_, RawGroup>],
    path: &str,
    depth: usize,
) -> Result<(EdgeKind, Positions), ConfigErrorKind> {
    let mut it = path.splitn(3, '.');
    let (Some(name), Some(kind_s)) = (it.next(), it.next()) else {
        return Err(ConfigErrorKind::Invalid(format!(
            "'{path}' is not an edge path (write MODULE.EDGE or MODULE.EDGE.ELEMENT, EDGE one of control_in, control_out, sensor_in, sensor_out)"
        )));
    };
    let element = it.next();
    let Some(kind) = EdgeKind::parse(kind_s) else {
        let kinds: Vec<String> = EdgeKind::ALL
            .iter()
            .map(|k| k.as_str().to_string())
            .collect();
        return Err(unknown("edge", kind_s, &kinds));
    };
    if let Some(m) = sys.module_by_name(name) {
        let edge = sys.modules[m].interface.edge(kind);
        let one = |i| {
            vec![ElemRef {
                module: m,
                kind,
                element: i,
            }]
        };
        return match element {
            None => Ok((kind, (0..edge.width()).map(one).collect())),
            Some(e) => match edge.index_of(e) {
                Some(i) => Ok((kind, vec![one(i)])),
                None => {
                    let names: Vec<String> = edge.names().map(str::to_string).collect();
                    Err(unknown(
                        "element",
                        &format!("{name}.{kind_s}.{e}"),
                        &names
                            .iter()
                            .map(|n| format!("{name}.{kind_s}.{n}"))
                            .collect::<Vec<_>>(),
                    ))
                }
            },
        };
    }
    if let Some(gi) = raw_groups.iter().position(|g| g.name == name) {
        if depth > MAX_GROUP_DEPTH {
            return Err(ConfigErrorKind::Invalid(format!(
                "groups nested deeper than {MAX_GROUP_DEPTH} resolving '{path}'"
            )));
        }
        let g = raw_groups[gi].value;
        let table = g.exposed(kind);
        let resolve_el = |el: &str, targets: &OneOrMany| -> Result<Vec<ElemRef>, ConfigErrorKind> {
            let mut refs = Vec::new();
            for t in targets.items() {
                let (k, pos) = resolve(sys, raw_groups, t, depth + 1)?;
                if k != kind {
                    return Err(ConfigErrorKind::Invalid(format!(
                        "group '{name}' exposes {kind}.{el} as '{t}', which is a {k}"
                    )));
                }
                for p in pos {
                    refs.extend(p);
                }
            }
            if kind.is_output() && refs.len() != 1 {
                return Err(ConfigErrorKind::Invalid(format!(
                    "group output '{name}.{kind}.{el}' must name exactly one child element"
                )));
            }
            Ok(refs)
        };
        return match element {
            None => {
                let mut all = Vec::new();
                for (el, t) in table {
                    all.push(resolve_el(el, t.get_ref())?);
                }
                Ok((kind, all))
            }
            Some(e) => match table.get(e) {
                Some(t) => Ok((kind, vec![resolve_el(e, t.get_ref())?])),
                None => {
                    let names: Vec<String> = table
                        .keys()
                        .map(|n| format!("{name}.{kind_s}.{n}"))
                        .collect();
                    Err(unknown("element", &format!("{name}.{kind_s}.{e}"), &names))
                }
            },
        };
    }
    let mut known: Vec<String> = sys.modules.iter().map(|m| m.name.clone()).collect();
    known.extend(raw_groups.iter().map(|g| g.name.clone()));
    Err(unknown("module or group", name, &known))
}

/// The element names of a whole edge path (`MODULE.EDGE` or `GROUP.EDGE`), in the order
/// [`resolve`] lists its positions: a module's in its type's order, a group's exposed names in
/// their table's (sorted) order.
fn edge_names(sys: &System, raw_groups: &[Named<'_, RawGroup>], path: &str) -> Vec<String> {
    let mut it = path.splitn(3, '.');
    let (Some(name), Some(kind)) = (it.next(), it.next().and_then(EdgeKind::parse)) else {
        return Vec::new();
    };
    if let Some(m) = sys.module_by_name(name) {
        return sys.modules[m]
            .interface
            .edge(kind)
            .names()
            .map(str::to_string)
            .collect();
    }
    let Some(g) = raw_groups.iter().find(|g| g.name == name) else {
        return Vec::new();
    };
    g.value.exposed(kind).keys().cloned().collect()
}

fn check_exposed(
    ck: &mut Checker<'_>,
    sys: &System,
    raw_groups: &[Named<'_, RawGroup>],
    gi: usize,
    g: &RawGroup,
    src: &Source,
) -> Vec<Exposed> {
    let mut out = Vec::new();
    let name = &raw_groups[gi].name;
    for kind in EdgeKind::ALL {
        let table = g.exposed(kind);
        for (el, t) in table {
            match resolve(
                sys,
                raw_groups,
                &format!("{name}.{}.{el}", kind.as_str()),
                0,
            ) {
                Ok((_, pos)) => out.push(Exposed {
                    kind,
                    element: el.clone(),
                    targets: pos.into_iter().flatten().collect(),
                }),
                Err(e) => ck.err(src.loc(t.span().start), e),
            }
        }
    }
    out
}

fn check_edge(
    ck: &mut Checker<'_>,
    sys: &mut System,
    raw_groups: &[Named<'_, RawGroup>],
    e: &RawEdge,
    src: &Source,
) {
    let from_loc = src.loc(e.from.span().start);
    let to_loc = src.loc(e.to.span().start);
    let from = resolve(sys, raw_groups, e.from.get_ref(), 0);
    let to = resolve(sys, raw_groups, e.to.get_ref(), 0);
    let (from, to) = match (from, to) {
        (Ok(f), Ok(t)) => (f, t),
        (f, t) => {
            if let Err(k) = f {
                ck.err(from_loc, k);
            }
            if let Err(k) = t {
                ck.err(to_loc, k);
            }
            return;
        }
    };
    let (fk, fpos) = from;
    let (tk, mut tpos) = to;
    if e.by_name {
        if e.from.get_ref().split('.').count() != 2 || e.to.get_ref().split('.').count() != 2 {
            ck.invalid(
                from_loc,
                "by_name needs whole edges on both sides (MODULE.EDGE, no element)".to_string(),
            );
            return;
        }
        // The names of both whole edges, in the order `resolve` gave their positions, and a
        // map of the consumer's: one pass over each side, not a search of the consumer edge per
        // producer element (quadratic in the width).
        let from_names = edge_names(sys, raw_groups, e.from.get_ref());
        let to_names = edge_names(sys, raw_groups, e.to.get_ref());
        let consumer: HashMap<&str, &Vec<ElemRef>> = to_names
            .iter()
            .map(String::as_str)
            .zip(tpos.iter())
            .collect();
        let mut matched = Vec::with_capacity(fpos.len());
        for name in &from_names {
            match consumer.get(name.as_str()) {
                Some(p) => matched.push((*p).clone()),
                None => {
                    // The message (with near names) is the one a path to that element gets.
                    let path = format!("{}.{name}", e.to.get_ref());
                    if let Err(k) = resolve(sys, raw_groups, &path, 0) {
                        ck.err(to_loc.clone(), k);
                    }
                    return;
                }
            }
        }
        tpos = matched;
    }
    if !fk.is_output() {
        ck.invalid(
            from_loc,
            format!(
                "'from' must be an output edge (control_out or sensor_out), '{}' is a {fk}",
                e.from.get_ref()
            ),
        );
        return;
    }
    if fk.matching_input() != Some(tk) {
        ck.invalid(
            to_loc,
            format!(
                "a {fk} can only feed a {}, '{}' is a {tk}",
                fk.matching_input().map_or("?", EdgeKind::as_str),
                e.to.get_ref()
            ),
        );
        return;
    }
    if fpos.len() != tpos.len() {
        ck.invalid(
            to_loc,
            format!(
                "width mismatch: '{}' has {} elements, '{}' has {}",
                e.from.get_ref(),
                fpos.len(),
                e.to.get_ref(),
                tpos.len()
            ),
        );
        return;
    }
    if fpos.is_empty() {
        ck.invalid(from_loc, format!("'{}' has no elements", e.from.get_ref()));
        return;
    }
    let stale_override = e.stale_after.as_ref().and_then(|s| duration_at(ck, src, s));
    let text = format!("{} -> {}", e.from.get_ref(), e.to.get_ref());
    // Group the element pairs by (producer module, consumer module): one connection each.
    let mut by_pair: BTreeMap<(ModuleId, ModuleId), Vec<(usize, usize)>> = BTreeMap::new();
    for (f, t) in fpos.iter().zip(&tpos) {
        let Some(src_el) = f.first() else { continue };
        for dst in t {
            by_pair
                .entry((src_el.module, dst.module))
                .or_default()
                .push((src_el.element, dst.element));
        }
    }
    for ((fm, tm), pairs) in by_pair {
        let producer = &sys.modules[fm];
        let period = sys.parts[producer.part].threads[producer.thread]
            .trigger
            .period();
        let stale_after = stale_override
            .unwrap_or_else(|| period.map_or(STALE_UNTIMED, |p| (p * STALE_CYCLES).max(STALE_MIN)));
        let gone_after = period.map_or(stale_after, |p| (p * STALE_CYCLES).min(stale_after));
        sys.connections.push(Connection {
            from_module: fm,
            from_kind: fk,
            to_module: tm,
            to_kind: tk,
            pairs,
            delay: e.delay,
            stale_after,
            gone_after,
            text: text.clone(),
            loc: from_loc.clone(),
        });
    }
}

fn check_blackboards(
    ck: &mut Checker<'_>,
    sys: &mut System,
    raw: &[Named<'_, crate::raw::RawBlackboard>],
) {
    let mut bound: HashMap<(ModuleId, String, bool), String> = HashMap::new();
    for b in raw {
        let mut port = |ck: &mut Checker<'_>,
                        s: &Spanned<String>,
                        writes: bool|
         -> Option<(ModuleId, String, usize)> {
            let loc = b.src.loc(s.span().start);
            let Some((m, p)) = s.get_ref().split_once('.') else {
                ck.invalid(loc, format!("'{}' is not MODULE.PORT", s.get_ref()));
                return None;
            };
            let Some(mid) = sys.module_by_name(m) else {
                let known: Vec<String> = sys.modules.iter().map(|m| m.name.clone()).collect();
                ck.err(loc, unknown("module", m, &known));
                return None;
            };
            let iface = &sys.modules[mid].interface;
            let ports = if writes { &iface.writes } else { &iface.reads };
            let Some(decl) = ports.iter().find(|x| x.port == p) else {
                let names: Vec<String> = ports.iter().map(|x| x.port.clone()).collect();
                let what = if writes {
                    "blackboard writer port"
                } else {
                    "blackboard reader port"
                };
                ck.err(
                    loc,
                    unknown(
                        what,
                        &format!("{m}.{p}"),
                        &names.iter().map(|n| format!("{m}.{n}")).collect::<Vec<_>>(),
                    ),
                );
                return None;
            };
            if let Some(other) = bound.insert((mid, p.to_string(), writes), b.name.clone()) {
                ck.invalid(
                    loc,
                    format!("port {m}.{p} is bound to blackboard '{other}' already"),
                );
                return None;
            }
            Some((mid, p.to_string(), decl.size))
        };
        let writer = port(ck, &b.value.writer, true);
        let readers: Vec<(ModuleId, String)> = b
            .value
            .readers
            .iter()
            .filter_map(|r| port(ck, r, false).map(|(m, p, _)| (m, p)))
            .collect();
        if let Some((wm, wp, size)) = writer {
            if size == 0 {
                ck.invalid(
                    b.loc.clone(),
                    format!("blackboard '{}': the writer declares size 0", b.name),
                );
            }
            sys.blackboards.push(crate::graph::Blackboard {
                name: b.name.clone(),
                description: b.value.description.clone(),
                size,
                writer: (wm, wp),
                readers,
            });
        }
    }
}

fn check_single_driver(ck: &mut Checker<'_>, sys: &System) {
    let mut drivers: HashMap<ElemRef, &Connection> = HashMap::new();
    for c in &sys.connections {
        for &(_, t) in &c.pairs {
            let key = ElemRef {
                module: c.to_module,
                kind: c.to_kind,
                element: t,
            };
            if let Some(first) = drivers.insert(key, c) {
                let m = &sys.modules[c.to_module];
                let el = &m.interface.edge(c.to_kind).elements[t].name;
                ck.invalid(
                    c.loc.clone(),
                    format!(
                        "{}.{}.{el} is driven twice (also by '{}' at {})",
                        m.name, c.to_kind, first.text, first.loc
                    ),
                );
            }
        }
    }
}

fn order_threads(ck: &mut Checker<'_>, sys: &mut System) {
    for (mi, m) in sys.modules.iter().enumerate() {
        if let Some(t) = sys
            .parts
            .get_mut(m.part)
            .and_then(|p| p.threads.get_mut(m.thread))
        {
            t.modules.push(mi);
        }
    }
    for pi in 0..sys.parts.len() {
        for ti in 0..sys.parts[pi].threads.len() {
            let members = sys.parts[pi].threads[ti].modules.clone();
            let sense = topo(ck, sys, &members, EdgeKind::SensorOut);
            let control = topo(ck, sys, &members, EdgeKind::ControlOut);
            let t = &mut sys.parts[pi].threads[ti];
            t.sense_order = sense;
            t.control_order = control;
        }
    }
}

/// Orders a thread's modules so producers of `family` edges come before consumers; a loop
/// without `delay` is an error.
fn topo(
    ck: &mut Checker<'_>,
    sys: &System,
    members: &[ModuleId],
    family: EdgeKind,
) -> Vec<ModuleId> {
    let inside = |m: ModuleId| members.contains(&m);
    let links: Vec<&Connection> = sys
        .connections
        .iter()
        .filter(|c| {
            c.from_kind == family
                && !c.delay
                && inside(c.from_module)
                && inside(c.to_module)
                && c.from_module != c.to_module
        })
        .collect();
    let mut indeg: HashMap<ModuleId, usize> = members.iter().map(|&m| (m, 0)).collect();
    for c in &links {
        *indeg.entry(c.to_module).or_default() += 1;
    }
    let mut order = Vec::new();
    let mut done = vec![false; sys.modules.len()];
    while order.len() < members.len() {
        let next = members
            .iter()
            .copied()
            .find(|m| !done[*m] && indeg.get(m) == Some(&0));
        let Some(m) = next else {
            let rest: Vec<&str> = members
                .iter()
                .filter(|m| !done[**m])
                .map(|m| sys.modules[*m].name.as_str())
                .collect();
            let loc = links
                .iter()
                .find(|c| !done[c.from_module])
                .map(|c| c.loc.clone());
            let msg = format!(
                "a loop of {} edges inside one thread with no delay, through {} (mark one edge with delay = true)",
                family.as_str(),
                rest.join(", ")
            );
            match loc {
                Some(l) => ck.invalid(l, msg),
                None => ck.errors.push(ConfigError {
                    loc: None,
                    kind: ConfigErrorKind::Invalid(msg),
                }),
            }
            // Keep a usable order for the remaining modules.
            order.extend(members.iter().copied().filter(|m| !done[*m]));
            break;
        };
        done[m] = true;
        order.push(m);
        for c in links.iter().filter(|c| c.from_module == m) {
            if let Some(d) = indeg.get_mut(&c.to_module) {
                *d = d.saturating_sub(1);
            }
        }
    }
    order
}

//! Stage-two checks against the demo module types: each documented error, with its line.

use mca_core::Registry;

use crate::{ConfigErrors, load_str};

fn registry() -> Registry {
    let mut r = Registry::new();
    mca_demo_modules::register(&mut r).unwrap();
    r
}

const BASE: &str = r#"[system]
name = "t"
[parts.a.threads.main]
cycle = "1ms"
[parts.b.threads.main]
cycle = "10ms"
[modules.plant]
type = "demo.plant"
part = "a"
[modules.pid]
type = "demo.pid"
part = "b"
"#;

fn errors(extra: &str) -> ConfigErrors {
    load_str("t.toml", &format!("{BASE}{extra}"), &registry())
        .expect_err("config should be refused")
}

fn line_of(text: &str, needle: &str) -> usize {
    format!("{BASE}{text}")
        .lines()
        .position(|l| l.contains(needle))
        .map(|i| i + 1)
        .unwrap_or(0)
}

#[test]
fn a_valid_system_resolves_edges_and_orders() {
    let extra = "[[edges]]\nfrom = \"plant.sensor_out\"\nto = \"pid.sensor_in\"\n[[edges]]\nfrom = \"pid.control_out.force\"\nto = \"plant.control_in.force\"\n";
    let sys = load_str("t.toml", &format!("{BASE}{extra}"), &registry()).unwrap();
    assert_eq!(sys.modules.len(), 2);
    assert_eq!(sys.connections.len(), 2);
    assert_eq!(sys.connections[0].pairs, vec![(0, 0), (1, 1)]);
    assert!(sys.is_cross_part(&sys.connections[0]));
    // Default stale timeout: three producer cycles, at least 10 ms (the plant runs at 1 ms).
    assert_eq!(sys.connections[0].stale_after.as_millis(), 10);
    // The controller runs at 10 ms: three cycles.
    assert_eq!(sys.connections[1].stale_after.as_millis(), 30);
    // A producer that is gone is stale after three of its cycles, whatever the floor.
    assert_eq!(sys.connections[0].gone_after.as_millis(), 3);
    assert_eq!(sys.connections[1].gone_after.as_millis(), 30);
}

#[test]
fn unknown_module_type_names_line_and_suggests() {
    let extra = "[modules.x]\ntype = \"demo.plnt\"\npart = \"a\"\n";
    let e = errors(extra);
    let msg = e.to_string();
    assert!(
        msg.contains(&format!("t.toml:{}:", line_of(extra, "demo.plnt"))),
        "{msg}"
    );
    assert!(
        msg.contains("unknown module type 'demo.plnt' (did you mean demo.plant?)"),
        "{msg}"
    );
}

#[test]
fn unknown_edge_and_element() {
    let extra = "[[edges]]\nfrom = \"plant.sensor_outt\"\nto = \"pid.sensor_in\"\n[[edges]]\nfrom = \"plant.sensor_out.positon\"\nto = \"pid.sensor_in.position\"\n";
    let msg = errors(extra).to_string();
    assert!(
        msg.contains("unknown edge 'sensor_outt' (did you mean sensor_out?)"),
        "{msg}"
    );
    assert!(
        msg.contains(
            "unknown element 'plant.sensor_out.positon' (did you mean plant.sensor_out.position?)"
        ),
        "{msg}"
    );
    assert!(
        msg.contains(&format!("t.toml:{}:", line_of(extra, "positon"))),
        "{msg}"
    );
}

#[test]
fn width_mismatch() {
    let extra = "[[edges]]\nfrom = \"plant.sensor_out\"\nto = \"pid.control_in\"\n";
    let msg = errors(extra).to_string();
    assert!(
        msg.contains("a sensor_out can only feed a sensor_in"),
        "{msg}"
    );
    let extra = "[[edges]]\nfrom = \"plant.sensor_out.position\"\nto = \"pid.sensor_in\"\n";
    let msg = errors(extra).to_string();
    assert!(
        msg.contains(
            "width mismatch: 'plant.sensor_out.position' has 1 elements, 'pid.sensor_in' has 2"
        ),
        "{msg}"
    );
}

#[test]
fn duplicate_names() {
    let msg = errors("[modules.plant]\ntype = \"demo.plant\"\npart = \"a\"\n").to_string();
    // TOML itself refuses a table defined twice in one file, with the line.
    assert!(msg.contains("t.toml:"), "{msg}");
    let msg = errors("[groups.pid]\n").to_string();
    assert!(msg.contains("duplicate group or module 'pid'"), "{msg}");
}

#[test]
fn part_or_thread_without_cycle_time() {
    let msg = errors("[parts.c]\n").to_string();
    assert!(msg.contains("part 'c' has no threads"), "{msg}");
    let msg = errors("[parts.c.threads.t]\npriority = 10\n").to_string();
    assert!(
        msg.contains("thread 't' of part 'c' has no cycle time"),
        "{msg}"
    );
    let msg = errors("[parts.c.threads.t]\ncycle = \"fast\"\n").to_string();
    assert!(msg.contains("'fast' is not a duration"), "{msg}");
}

#[test]
fn loop_inside_one_thread_needs_a_delay() {
    let text = r#"[system]
name = "t"
[parts.a.threads.main]
cycle = "1ms"
[modules.p1]
type = "bench.echo"
part = "a"
[modules.p2]
type = "bench.echo"
part = "a"
[modules.q]
type = "bench.ping"
part = "a"
[[edges]]
from = "q.control_out"
to = "p1.control_in"
"#;
    let r = registry();
    assert!(load_str("t.toml", text, &r).is_ok());
    // ping <-> echo in one thread: sensor edge echo -> ping and control edge ping -> echo are
    // different passes, so no loop. A sensor loop between two plants would be one.
    let looped = format!(
        "{text}[[edges]]\nfrom = \"p1.sensor_out\"\nto = \"q.sensor_in\"\n[[edges]]\nfrom = \"q.control_out\"\nto = \"p2.control_in\"\n"
    );
    assert!(load_str("t.toml", &looped, &r).is_ok());
    let pid_loop = r#"[system]
name = "t"
[parts.a.threads.main]
cycle = "1ms"
[modules.c1]
type = "demo.supervisor"
part = "a"
[modules.c2]
type = "demo.supervisor"
part = "a"
[[edges]]
from = "c1.sensor_out"
to = "c2.sensor_in"
[[edges]]
from = "c2.sensor_out"
to = "c1.sensor_in"
"#;
    let msg = load_str("t.toml", pid_loop, &r).unwrap_err().to_string();
    assert!(
        msg.contains("a loop of sensor_out edges inside one thread with no delay"),
        "{msg}"
    );
    let fixed = pid_loop.replacen(
        "to = \"c1.sensor_in\"",
        "to = \"c1.sensor_in\"\ndelay = true",
        1,
    );
    let sys = load_str("t.toml", &fixed, &r).unwrap();
    assert_eq!(sys.parts[0].threads[0].sense_order, vec![0, 1]);
}

#[test]
fn input_driven_twice() {
    let msg = errors("[modules.plant2]\ntype = \"demo.plant\"\npart = \"a\"\n[[edges]]\nfrom = \"plant.sensor_out\"\nto = \"pid.sensor_in\"\n[[edges]]\nfrom = \"plant2.sensor_out\"\nto = \"pid.sensor_in\"\n").to_string();
    assert!(
        msg.contains("pid.sensor_in.position is driven twice"),
        "{msg}"
    );
}

#[test]
fn unknown_fields_and_bad_params() {
    let msg = errors("[modules.x]\ntype = \"demo.plant\"\npart = \"a\"\nspeed = 3\n").to_string();
    assert!(msg.contains("unknown field `speed`"), "{msg}");
    let msg = load_str(
        "t.toml",
        &BASE.replace("part = \"b\"", "part = \"b\"\nparams = { kp = -1.0 }"),
        &registry(),
    )
    .unwrap_err()
    .to_string();
    assert!(
        msg.contains("parameter 'kp' = -1 is outside [0, 10000]"),
        "{msg}"
    );
    let msg = load_str(
        "t.toml",
        &BASE.replace("part = \"b\"", "part = \"b\"\nparams = { kq = 1.0 }"),
        &registry(),
    )
    .unwrap_err()
    .to_string();
    assert!(msg.contains("unknown parameter 'kq'"), "{msg}");
}

#[test]
fn groups_expose_child_elements() {
    let extra = "[groups.axis]\n[groups.axis.sensor_out]\nposition = \"plant.sensor_out.position\"\n[groups.axis.control_in]\nforce = \"plant.control_in.force\"\n[[edges]]\nfrom = \"axis.sensor_out.position\"\nto = \"pid.sensor_in.position\"\n[[edges]]\nfrom = \"pid.control_out\"\nto = \"axis.control_in\"\n";
    let sys = load_str("t.toml", &format!("{BASE}{extra}"), &registry()).unwrap();
    assert_eq!(sys.connections.len(), 2);
    assert_eq!(
        sys.connections[1].to_module,
        sys.module_by_name("plant").unwrap()
    );
    let bad = extra.replace(
        "plant.sensor_out.position\"\n[groups",
        "plant.sensor_out.nothing\"\n[groups",
    );
    let msg = errors(&bad).to_string();
    assert!(
        msg.contains("unknown element 'plant.sensor_out.nothing'"),
        "{msg}"
    );
}

#[test]
fn every_error_is_reported_not_only_the_first() {
    let e = errors(
        "[modules.x]\ntype = \"nope\"\npart = \"a\"\n[modules.y]\ntype = \"demo.pid\"\npart = \"zz\"\n",
    );
    assert_eq!(e.0.len(), 2, "{e}");
}

#[test]
fn by_name_matches_elements_of_the_same_name() {
    let extra = "[modules.sup]\ntype = \"demo.supervisor\"\npart = \"b\"\n[[edges]]\nfrom = \"plant.sensor_out\"\nto = \"pid.sensor_in\"\nby_name = true\n";
    let sys = load_str("t.toml", &format!("{BASE}{extra}"), &registry()).unwrap();
    assert_eq!(sys.connections[0].pairs, vec![(0, 0), (1, 1)]);
    // The supervisor reads only `position`: a plant velocity has nowhere to go.
    let extra = "[modules.sup]\ntype = \"demo.supervisor\"\npart = \"b\"\n[[edges]]\nfrom = \"plant.sensor_out\"\nto = \"sup.sensor_in\"\nby_name = true\n";
    let msg = errors(extra).to_string();
    assert!(msg.contains("sup.sensor_in.velocity"), "{msg}");
    let extra =
        "[[edges]]\nfrom = \"plant.sensor_out.position\"\nto = \"pid.sensor_in\"\nby_name = true\n";
    let msg = errors(extra).to_string();
    assert!(msg.contains("by_name needs whole edges"), "{msg}");
}

/// A module type whose sensor output names one element twice.
struct Twice;

impl mca_core::Module for Twice {
    fn interface(&self) -> mca_core::Interface {
        mca_core::Interface::new().sensor_out(mca_core::EdgeSpec::new(["x", "y", "x"]))
    }
}

#[test]
fn a_module_type_that_names_an_element_twice_is_refused() {
    let mut r = registry();
    r.register(mca_core::ModuleDescriptor {
        type_name: "test.twice",
        doc: "declares sensor_out element x twice",
        params: vec![],
        build: |_| Ok(Box::new(Twice)),
    })
    .unwrap();
    let extra = "[modules.t]\ntype = \"test.twice\"\npart = \"a\"\n";
    let e = load_str("t.toml", &format!("{BASE}{extra}"), &r).expect_err("refused");
    let text = e.to_string();
    assert!(
        text.contains("declares element 'x' twice in sensor_out"),
        "{text}"
    );
    assert!(
        text.contains(&format!("t.toml:{}", line_of(extra, "[modules.t]"))),
        "{text}"
    );
}

/// A module type that leaves out one pass: `passes` as given, and the edges of `iface`.
struct LeavesOut(mca_core::Passes, fn() -> mca_core::Interface);

impl mca_core::Module for LeavesOut {
    fn interface(&self) -> mca_core::Interface {
        (self.1)()
    }
    fn passes(&self) -> mca_core::Passes {
        self.0
    }
}

#[test]
fn a_module_type_without_the_pass_that_writes_an_output_is_refused() {
    use mca_core::{EdgeSpec, Interface, ModuleDescriptor, Passes};
    let mut r = registry();
    let types = [
        ModuleDescriptor {
            type_name: "test.control_only",
            doc: "leaves out sense, declares a sensor output",
            params: vec![],
            build: |_| {
                Ok(Box::new(LeavesOut(Passes::Control, || {
                    Interface::new().sensor_out(EdgeSpec::new(["x"]))
                })))
            },
        },
        ModuleDescriptor {
            type_name: "test.sense_only",
            doc: "leaves out control, declares a control output",
            params: vec![],
            build: |_| {
                Ok(Box::new(LeavesOut(Passes::Sense, || {
                    Interface::new().control_out(EdgeSpec::new(["u"]))
                })))
            },
        },
        ModuleDescriptor {
            type_name: "test.fine",
            doc: "leaves out control, has only inputs and a sensor output",
            params: vec![],
            build: |_| {
                Ok(Box::new(LeavesOut(Passes::Sense, || {
                    Interface::new()
                        .control_in(EdgeSpec::new(["c"]))
                        .sensor_out(EdgeSpec::new(["x"]))
                })))
            },
        },
    ];
    for d in types {
        r.register(d).unwrap();
    }
    let extra = "[modules.c]\ntype = \"test.control_only\"\npart = \"a\"\n[modules.s]\ntype = \"test.sense_only\"\npart = \"a\"\n";
    let text = load_str("t.toml", &format!("{BASE}{extra}"), &r)
        .expect_err("refused")
        .to_string();
    for (m, ty, pass, kind) in [
        ("c", "test.control_only", "sense", "sensor_out"),
        ("s", "test.sense_only", "control", "control_out"),
    ] {
        let at = format!("t.toml:{}:", line_of(extra, &format!("[modules.{m}]")));
        let what = format!(
            "module '{m}': type '{ty}' leaves out the {pass} pass but declares a {kind} edge"
        );
        assert!(
            text.lines()
                .any(|l| l.starts_with(&at) && l.ends_with(&what)),
            "{at} {what} in {text}"
        );
    }
    let extra = "[modules.f]\ntype = \"test.fine\"\npart = \"a\"\n";
    assert!(load_str("t.toml", &format!("{BASE}{extra}"), &r).is_ok());
}

#[test]
fn a_wide_edge_of_distinct_names_is_accepted() {
    // 65 536 elements: the benchmark's 512 KiB sample. Its names are all distinct and accepted.
    let extra = "[modules.w]\ntype = \"bench.echo\"\npart = \"a\"\nparams = { width = 65536 }\n";
    let sys = load_str("t.toml", &format!("{BASE}{extra}"), &registry()).expect("valid");
    assert!(sys.modules.iter().any(|m| m.name == "w"));
}

#[test]
fn by_name_over_wide_edges_pairs_every_element_with_its_namesake() {
    // 8192 producer elements into a 16 384-element consumer: every d_i lands on the consumer's
    // d_i, and the consumer's upper half has no producer.
    let extra = "[modules.w]\ntype = \"bench.ping\"\npart = \"a\"\nparams = { width = 8192 }\n\
        [modules.e]\ntype = \"bench.echo\"\npart = \"b\"\nparams = { width = 16384 }\n\
        [[edges]]\nfrom = \"w.control_out\"\nto = \"e.control_in\"\nby_name = true\n";
    let sys = load_str("t.toml", &format!("{BASE}{extra}"), &registry()).expect("valid");
    let pairs = &sys.connections[0].pairs;
    assert_eq!(pairs.len(), 8192);
    assert!(
        pairs
            .iter()
            .enumerate()
            .all(|(i, &(f, t))| f == i && t == i)
    );
    // The other way round the consumer lacks d_8192 and up: refused, naming the first missing one.
    let extra = "[modules.w]\ntype = \"bench.ping\"\npart = \"a\"\nparams = { width = 16384 }\n\
        [modules.e]\ntype = \"bench.echo\"\npart = \"b\"\nparams = { width = 8192 }\n\
        [[edges]]\nfrom = \"w.control_out\"\nto = \"e.control_in\"\nby_name = true\n";
    let msg = errors(extra).to_string();
    assert!(msg.contains("e.control_in.d8192"), "{msg}");
}

#[test]
fn by_name_from_a_group_uses_the_names_the_group_exposes() {
    // The group shows the plant's position as `position` and its velocity as `speed`; the
    // supervisor reads `position` only, so only a by_name edge from the group's own names fits.
    let extra = "[groups.axis]\n[groups.axis.sensor_out]\nposition = \"plant.sensor_out.position\"\n\
        [modules.sup]\ntype = \"demo.supervisor\"\npart = \"b\"\n\
        [[edges]]\nfrom = \"axis.sensor_out\"\nto = \"sup.sensor_in\"\nby_name = true\n";
    let sys = load_str("t.toml", &format!("{BASE}{extra}"), &registry()).expect("valid");
    assert_eq!(sys.connections[0].pairs, vec![(0, 0)]);
    let extra = "[groups.axis]\n[groups.axis.sensor_out]\nx = \"plant.sensor_out.position\"\n\
        [modules.sup]\ntype = \"demo.supervisor\"\npart = \"b\"\n\
        [[edges]]\nfrom = \"axis.sensor_out\"\nto = \"sup.sensor_in\"\nby_name = true\n";
    let msg = errors(extra).to_string();
    assert!(msg.contains("sup.sensor_in.x"), "{msg}");
}

#[test]
fn a_hosts_bridge_polling_time_is_read_bounded_and_defaults_to_2ms() {
    let hosts = "[hosts.r]\naddress = \"127.0.0.1:7001\"\nhot = \"0s\"\n\
                 [hosts.o]\naddress = \"127.0.0.1:7002\"\n";
    let sys = load_str("t.toml", &format!("{BASE}{hosts}"), &registry()).expect("valid");
    let hot = |n: &str| sys.hosts.iter().find(|h| h.name == n).map(|h| h.hot);
    assert_eq!(hot("r"), Some(std::time::Duration::ZERO));
    assert_eq!(hot("o"), Some(crate::Host::DEFAULT_HOT));
    for (bad, says) in [("\"5s\"", "hot = '5s' is over 1s"), ("\"fast\"", "fast")] {
        let extra = format!("[hosts.r]\naddress = \"127.0.0.1:7001\"\nhot = {bad}\n");
        let msg = errors(&extra).to_string();
        assert!(
            msg.contains(&format!("t.toml:{}:", line_of(&extra, "hot ="))),
            "{msg}"
        );
        assert!(msg.contains(says), "{msg}");
    }
}

#[test]
fn a_threads_phase_is_read_checked_against_its_cycle_and_defaults_off_the_tick() {
    let ok = "[parts.c.threads.t]\ncycle = \"1ms\"\nphase = \"250us\"\n\
              [parts.c.threads.u]\ncycle = \"100us\"\n\
              [parts.c.threads.v]\ncycle = \"input\"\n\
              [modules.x]\ntype = \"demo.plant\"\npart = \"c\"\nthread = \"t\"\n";
    let sys = load_str("t.toml", &format!("{BASE}{ok}"), &registry()).expect("valid");
    let phase = |p: &str, t: &str| {
        let part = sys.parts.iter().find(|x| x.name == p).expect("part");
        part.threads.iter().find(|x| x.name == t).map(|x| x.phase)
    };
    let us = std::time::Duration::from_micros;
    assert_eq!(phase("c", "t"), Some(us(250)));
    // Unset: half a millisecond, or half the cycle when that is shorter.
    assert_eq!(phase("a", "main"), Some(us(500)));
    assert_eq!(phase("b", "main"), Some(us(500)));
    assert_eq!(phase("c", "u"), Some(us(50)));
    assert_eq!(phase("c", "v"), Some(us(0)));
    for (thread, says) in [
        (
            "cycle = \"1ms\"\nphase = \"1ms\"\n",
            "phase 1ms must be shorter than the cycle (1ms)",
        ),
        (
            "cycle = \"input\"\nphase = \"1ms\"\n",
            "phase applies to a periodic thread",
        ),
        (
            "cycle = \"1ms\"\nphase = \"soon\"\n",
            "'soon' is not a duration",
        ),
    ] {
        let extra = format!("[parts.c.threads.t]\n{thread}");
        let msg = errors(&extra).to_string();
        assert!(
            msg.contains(&format!("t.toml:{}:", line_of(&extra, "phase ="))),
            "{msg}"
        );
        assert!(msg.contains(says), "{msg}");
    }
}

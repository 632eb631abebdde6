//! Scenario tests of the engine: the behaviours 5.8 and 5.9 describe.

use super::*;
use crate::pdfi::{PdfiRow, PdfiSeries};
use crate::replay::{self, MmiCommand, SupervisorEvent};

fn tables() -> Tables {
    match Tables::default_tables() {
        Ok(t) => t,
        Err(e) => panic!("embedded tables: {e}"),
    }
}

/// A PDFI with `mass` split over `peaks` (intention, share) and the rest spread evenly.
fn pdfi(peaks: &[(usize, f64)]) -> Vec<f64> {
    let n = 6;
    let top: f64 = peaks.iter().map(|p| p.1).sum();
    let rest = (1.0 - top) / (n - peaks.len()) as f64;
    let mut p = vec![rest; n];
    for (j, v) in peaks {
        p[*j] = *v;
    }
    p
}

fn series(parts: &[(f64, Vec<f64>)]) -> PdfiSeries {
    let t = tables();
    let mut rows = Vec::new();
    let mut now = 0.0;
    let mut n = 0u32;
    for (dur, p) in parts {
        let end = now + dur;
        while now < end - 1e-9 {
            rows.push(PdfiRow {
                t: now,
                p: p.clone(),
            });
            n += 1;
            now = f64::from(n) * 0.1;
        }
    }
    PdfiSeries {
        intentions: t.intentions.clone(),
        rows,
    }
}

fn events(rows: &[replay::RunRow]) -> Vec<(f64, SupervisorEvent)> {
    rows.iter()
        .flat_map(|r| {
            r.events
                .iter()
                .map(move |e| ((r.t * 10.0).round() / 10.0, e.clone()))
        })
        .collect()
}

const SHAKE_I: usize = 4;
const SHAKE_A: usize = 5;
const POUR_I: usize = 0;
const PUT_I: usize = 1;

#[test]
fn eq_5_19_by_hand() {
    // phi = 0.5, H = 0.2, E = 0.5, V = 1, risk = 0.5, seq = 1:
    // 0.25 * 0.8 + 0.25 * 0.5 + 0.25 * 0.5 + 0.25 = 0.7
    assert!((tendency(0.5, 0.2, 0.5, 1.0, 0.5, 1.0) - 0.7).abs() < 1e-12);
    assert_eq!(tendency(0.9, 0.0, 1.0, 1.0, 0.0, 1.0), 1.0);
    assert_eq!(tendency(0.1, 1.0, 0.0, 0.0, 1.0, 0.0), 0.0);
}

#[test]
fn cases_1a_1b_2_3() {
    let mut e = ProactiveEngine::new(tables());
    e.step(0.0, &[1.0 / 6.0; 6], &[]);
    assert_eq!(e.case(), Case::NoIntention);
    assert!(e.tendencies().iter().all(|t| *t == 0.0));
    // four intentions well above two: |Γ| = 4 > PE_MAX = 3
    let mut e = ProactiveEngine::new(tables());
    e.step(0.0, &[0.24, 0.24, 0.24, 0.24, 0.02, 0.02], &[]);
    assert_eq!(e.case(), Case::TooMany);
    assert!(e.tendencies().iter().all(|t| *t == 0.0));
    let mut e = ProactiveEngine::new(tables());
    e.step(0.0, &pdfi(&[(2, 0.9)]), &[]);
    assert_eq!(e.case(), Case::Unique);
    // the column of give_object_to_robot in Table 5.1
    assert_eq!(e.tendencies(), &[0.0, 0.0, 0.5, 0.5, 0.0, 0.0, 0.0, 0.0]);
    let mut e = ProactiveEngine::new(tables());
    e.step(0.0, &pdfi(&[(POUR_I, 0.45), (PUT_I, 0.45)]), &[]);
    assert_eq!(e.case(), Case::Proactive);
    // only Γ_A = {serve_water, place_pot} get a tendency
    let t = e.tendencies();
    assert!(
        t[0] > 0.0 && t[1] > 0.0 && t[2..].iter().all(|v| *v == 0.0),
        "{t:?}"
    );
}

#[test]
fn proactive_tendency_by_hand_at_start() {
    // Fresh engine, Γ = {i1, i2} with equal a-posteriori 0.45: p(a1) = p(a2) = 0.45 (posterior
    // equals the filtered PDFI under the uniform base), H1 = 0 (each action selects one
    // intention), H2 = 0.45 lg 6 (uniform p(I|â)), H = 0.45 lg 6 / (2 lg 6) = 0.225,
    // E = 0.5, V = 1, risk = 1, seq = 0, phi = 0.1:
    // t = 0.05 * 0.775 + 0.25 * 0.5 + 0 + 0 = 0.16375
    let mut e = ProactiveEngine::new(tables());
    e.step(0.0, &pdfi(&[(POUR_I, 0.45), (PUT_I, 0.45)]), &[]);
    let post = e.posterior()[0];
    let h = post / 2.0;
    let expected = 0.05 * (1.0 - h) + 0.125;
    assert!(
        (e.tendencies()[0] - expected).abs() < 1e-9,
        "{} vs {expected}",
        e.tendencies()[0]
    );
    assert!((post - 0.45).abs() < 1e-3);
}

#[test]
fn dominant_intention_executes_its_action() {
    let t = tables();
    let rows = replay::run(&t, &series(&[(10.0, pdfi(&[(SHAKE_I, 0.9)]))]), &[]);
    let ev = events(&rows);
    assert_eq!(
        ev.first().map(|e| e.1.clone()),
        Some(SupervisorEvent::Started {
            action: SHAKE_A,
            proactive: false
        })
    );
    assert!(
        ev.iter()
            .any(|e| e.1 == SupervisorEvent::Done { action: SHAKE_A })
    );
    assert!(rows.iter().all(|r| !r.pe_flag));
}

#[test]
fn ambiguity_starts_a_proactive_action_that_is_replaced_when_the_pdfi_changes() {
    let t = tables();
    let s = series(&[
        (2.0, pdfi(&[(POUR_I, 0.45), (PUT_I, 0.45)])),
        (4.0, pdfi(&[(POUR_I, 0.05), (PUT_I, 0.9)])),
    ]);
    let rows = replay::run(&t, &s, &[]);
    let ev = events(&rows);
    let first = ev.first().map(|e| e.1.clone());
    let Some(SupervisorEvent::Started {
        action,
        proactive: true,
    }) = first
    else {
        panic!("expected a proactive start first, got {ev:?}");
    };
    assert!(action == 0 || action == 1);
    if action == 0 {
        // serve_water was the guess; the PDFI now says put_down_pot: replaced while PE was on
        assert!(
            ev.iter()
                .any(|e| e.1 == SupervisorEvent::Replaced { old: 0, new: 1 }),
            "{ev:?}"
        );
    }
    assert!(rows.iter().take(20).any(|r| r.pe_flag));
}

#[test]
fn proactive_guess_is_replaced_by_the_other_action() {
    // Force the guess: the ambiguous phase favours put_down_pot slightly, so the entropy
    // criterion (which prefers the less probable action) picks serve_water, then the PDFI
    // moves clearly to put_down_pot.
    let t = tables();
    let s = series(&[
        (2.0, pdfi(&[(POUR_I, 0.43), (PUT_I, 0.47)])),
        (3.0, pdfi(&[(POUR_I, 0.05), (PUT_I, 0.9)])),
    ]);
    let rows = replay::run(&t, &s, &[]);
    let ev = events(&rows);
    assert_eq!(
        ev.first().map(|e| e.1.clone()),
        Some(SupervisorEvent::Started {
            action: 0,
            proactive: true
        }),
        "{ev:?}"
    );
    assert!(
        ev.iter()
            .any(|e| e.1 == SupervisorEvent::Replaced { old: 0, new: 1 }),
        "{ev:?}"
    );
}

#[test]
fn a_clearly_started_task_is_not_preempted() {
    let t = tables();
    // shake_hands (4 s) starts from a clear intention; after 1 s the person clearly wants
    // something else, but the finite task runs to its end.
    let s = series(&[(1.5, pdfi(&[(SHAKE_I, 0.9)])), (8.0, pdfi(&[(2, 0.9)]))]);
    let rows = replay::run(&t, &s, &[]);
    let ev = events(&rows);
    assert!(
        !ev.iter()
            .any(|e| matches!(e.1, SupervisorEvent::Replaced { .. })),
        "{ev:?}"
    );
    let done = ev
        .iter()
        .find(|e| e.1 == SupervisorEvent::Done { action: SHAKE_A })
        .map(|e| e.0);
    let start = ev
        .iter()
        .find(|e| {
            matches!(
                e.1,
                SupervisorEvent::Started {
                    action: SHAKE_A,
                    ..
                }
            )
        })
        .map(|e| e.0);
    let (Some(done), Some(start)) = (done, start) else {
        panic!("{ev:?}")
    };
    assert!(
        (done - start - t.durations_s[SHAKE_A]).abs() < 0.15,
        "{ev:?}"
    );
}

#[test]
fn a_finite_mmi_task_is_never_preempted() {
    let t = tables();
    // An explicit serve_water (8 s) at t = 0 while the PDFI is ambiguous (PE_Flag on) and then
    // clearly for other actions: it still runs to its end.
    let s = series(&[
        (3.0, pdfi(&[(SHAKE_I, 0.45), (2, 0.45)])),
        (7.0, pdfi(&[(SHAKE_I, 0.9)])),
    ]);
    let rows = replay::run(&t, &s, &[MmiCommand { t: 0.0, action: 0 }]);
    assert!(rows.iter().any(|r| r.pe_flag));
    for r in rows.iter().filter(|r| r.t < 7.95) {
        assert_eq!(r.executing, Some(0), "at {}", r.t);
    }
    let ev = events(&rows);
    assert!(
        ev.iter()
            .any(|e| e.1 == SupervisorEvent::Done { action: 0 }),
        "{ev:?}"
    );
}

#[test]
fn finished_action_is_not_repeated_within_the_block_time() {
    let mut e = ProactiveEngine::new(tables());
    let p = pdfi(&[(SHAKE_I, 0.9)]);
    let mut t = 0.0;
    let mut s = e.step(t, &p, &[]);
    assert_eq!(s.action, Some(SHAKE_A));
    let id = s.instance;
    e.step(0.1, &p, &[Signal::Started(id)]);
    t = 1.0;
    s = e.step(t, &p, &[Signal::Done(id)]);
    assert!(
        e.accumulated().iter().all(|l| *l <= 1.0),
        "reservoirs were reset"
    );
    let block = e.tables().params.finished_block_time_s;
    while t < 1.0 + block - 0.15 {
        t += 0.1;
        s = e.step(t, &p, &[]);
        assert_eq!(s.action, None, "repeated at {t}");
        assert!(e.is_blocked(SHAKE_A, t));
    }
    // the tendency rises again meanwhile and re-triggers the action once the block ends
    assert!(e.accumulated()[SHAKE_A] > 1.0);
    for _ in 0..3 {
        t += 0.1;
        s = e.step(t, &p, &[]);
    }
    assert_eq!(s.action, Some(SHAKE_A));
    assert!(s.instance > id);
}

#[test]
fn human_aborts_lower_phi_and_successes_raise_it() {
    let mut e = ProactiveEngine::new(tables());
    let p = pdfi(&[(SHAKE_I, 0.9)]);
    let mut t = 0.0;
    let run_once = |e: &mut ProactiveEngine, ok: bool, t: &mut f64| {
        let mut s = e.step(*t, &p, &[]);
        while s.action.is_none() {
            *t += 0.1;
            s = e.step(*t, &p, &[]);
        }
        *t += 0.1;
        e.step(*t, &p, &[Signal::Started(s.instance)]);
        *t += 0.1;
        let end = if ok {
            Signal::Done(s.instance)
        } else {
            Signal::Aborted(s.instance)
        };
        e.step(*t, &p, &[end]);
    };
    let phi0 = e.phi();
    let cutoff0 = e.cutoff_hz();
    for _ in 0..4 {
        run_once(&mut e, true, &mut t);
    }
    let phi_ok = e.phi();
    assert!(phi_ok > phi0 && e.cutoff_hz() > cutoff0);
    for _ in 0..3 {
        run_once(&mut e, false, &mut t);
    }
    assert!(e.phi() < phi_ok, "{} !< {phi_ok}", e.phi());
    assert_eq!(e.outcomes(), (4, 3));
    let p = e.tables().params.clone();
    assert!(e.phi() >= p.phi_min && e.phi() <= p.phi_max);
}

#[test]
fn signal_for_another_instance_is_ignored() {
    // Regression for the bug of 5.9.4: the `finished` of the previous action must not end or
    // block the current one.
    let mut e = ProactiveEngine::new(tables());
    let p = pdfi(&[(SHAKE_I, 0.9)]);
    let s = e.step(0.0, &p, &[]);
    e.step(0.1, &p, &[Signal::Started(s.instance)]);
    e.step(
        0.2,
        &p,
        &[Signal::Done(s.instance + 7), Signal::Aborted(999)],
    );
    assert_eq!(e.ignored_signals(), 2);
    assert_eq!(e.executing(), Some(s.instance));
    assert!(!e.is_blocked(SHAKE_A, 0.3));
    assert_eq!(e.step(0.3, &p, &[]).action, Some(SHAKE_A));
    // a second done for an already closed instance is ignored too
    e.step(0.4, &p, &[Signal::Done(s.instance)]);
    e.step(0.5, &p, &[Signal::Done(s.instance)]);
    assert_eq!(e.outcomes(), (1, 0));
}

#[test]
fn start_of_an_action_updates_the_inhibitory_gain() {
    let mut e = ProactiveEngine::new(tables());
    // give_object_to_robot -> take_object_vertical (a3) starts; Table 5.3 row a3 energizes a2, a5
    let p = pdfi(&[(2, 0.9)]);
    let s = e.step(0.0, &p, &[]);
    assert_eq!(s.action, Some(2));
    e.step(0.1, &p, &[Signal::Started(s.instance)]);
    let ig = e.inhibitory_gains();
    assert!((ig[1] - 1.0 / 3.0).abs() < 1e-12 && (ig[4] - 1.0 / 3.0).abs() < 1e-12);
    assert_eq!(ig[0], 0.0);
}

//! DP-ECBS against serial ECBS and the exact solver (docs/design.md section 3): one thread
//! equals serial ECBS exactly; with 1, 2, 3 and 8 threads every solution is valid and
//! within `w * OPT`; and a stress test of many short 8-thread runs on 2 cores, each
//! ended by an expansion cap (a hang, deadlock or lost node would fail or never end).

use dp_ecbs::{Distribution, DpConfig, DpEcbs};
use ecbs_serial::{Ecbs, EcbsConfig};
use mapf_core::validate::validate;
use mapf_core::{Budget, Grid, Instance, Outcome, SolveReport, Solver, Status};
use proptest::prelude::*;
use std::sync::Arc;
use test_support::reference::ExactSolver;
use test_support::tiny::{generated, tiny_generated};

fn dp(threads: usize, distribution: Distribution, seed: u64, w: f64) -> DpEcbs {
    DpEcbs::new(DpConfig {
        ecbs: EcbsConfig { w, ..EcbsConfig::default() },
        threads,
        distribution,
        seed,
        ..DpConfig::default()
    })
}

/// Checks a report: a solution is valid and within its own bound.
fn check_report(inst: &Instance, r: &SolveReport, w: f64) {
    if let Outcome::Solved(sol) = &r.outcome {
        let v = validate(inst, sol);
        assert!(v.is_empty(), "{}: invalid solution: {:?}", inst.name, &v[..v.len().min(3)]);
        let (soc, lb) = (r.stats.soc.unwrap(), r.stats.lb.unwrap());
        assert!(soc as f64 <= w * lb as f64 + 1e-9, "{}: soc {soc} > {w} * lb {lb}", inst.name);
    }
}

#[test]
fn one_thread_equals_serial_ecbs() {
    let (mut compared, mut with_root_conflicts) = (0, 0);
    for seed in 0..12 {
        let Some(inst) = generated(12, 12, 0.2, 12 + seed as usize, seed) else { continue };
        let budget = Budget::unlimited().with_expansions(3_000);
        let serial = Ecbs::new(EcbsConfig::default()).solve(&inst, &budget);
        for d in Distribution::ALL {
            let r = dp(1, d, seed, 2.0).solve(&inst, &budget);
            check_report(&inst, &r, 2.0);
            assert_eq!(r.outcome.status(), serial.outcome.status(), "{}", inst.name);
            assert_eq!(r.stats.soc, serial.stats.soc, "{}", inst.name);
            assert_eq!(r.stats.lb, serial.stats.lb, "{}", inst.name);
            assert_eq!(r.stats.hl_expanded, serial.stats.hl_expanded, "{}", inst.name);
            assert_eq!(r.stats.hl_generated, serial.stats.hl_generated, "{}", inst.name);
            assert_eq!(r.stats.ll_expanded, serial.stats.ll_expanded, "{}", inst.name);
            assert_eq!(r.stats.root_conflicts, serial.stats.root_conflicts, "{}", inst.name);
            assert!(r.stats.phase_ms.root.is_some(), "{}: the root's time is reported", inst.name);
            assert_eq!(r.outcome.solution(), serial.outcome.solution(), "{}", inst.name);
        }
        compared += 1;
        with_root_conflicts += usize::from(serial.stats.root_conflicts > 0);
    }
    assert!(compared >= 10, "too few instances generated: {compared}");
    assert!(with_root_conflicts > 0, "no root had a conflict: the root_conflicts check compared zeros");
}

#[test]
fn parallel_runs_solve_and_stay_in_bound() {
    for seed in 0..6 {
        let inst = generated(16, 16, 0.15, 40, seed).expect("instance");
        for threads in [2, 3, 8] {
            for d in Distribution::ALL {
                let r = dp(threads, d, seed, 1.5).solve(&inst, &Budget::unlimited().with_expansions(20_000));
                assert_eq!(r.outcome.status(), Status::Solved, "{} threads={threads} {d:?}", inst.name);
                check_report(&inst, &r, 1.5);
                assert_eq!(r.stats.per_thread.len(), threads);
                assert!(r.stats.phase_ms.root.is_some(), "{}: the root's time is reported", inst.name);
                let sum: u64 = r.stats.per_thread.iter().map(|t| t.expanded).sum();
                assert_eq!(sum, r.stats.hl_expanded);
                let sent: u64 = r.stats.per_thread.iter().map(|t| t.sent).sum();
                let received: u64 = r.stats.per_thread.iter().map(|t| t.received).sum();
                assert!(received <= sent, "received {received} > sent {sent}");
                if d.is_portfolio() {
                    // one root copy to each helper, and nothing else crosses
                    assert_eq!(r.stats.per_thread[0].sent, threads as u64 - 1, "{}", inst.name);
                    assert_eq!(sent, threads as u64 - 1, "{}", inst.name);
                    assert!(r.stats.per_thread[1..].iter().all(|t| t.received <= 1), "{}", inst.name);
                }
            }
        }
    }
}

#[test]
fn unreachable_goal_is_infeasible_at_any_thread_count() {
    let grid = Arc::new(Grid::from_ascii("..@..\n..@.."));
    let inst = Instance::from_coords("walled", "w.map", grid, &[(0, 0), (4, 1)], &[(4, 0), (3, 1)]).unwrap();
    for threads in [1, 2, 8] {
        let r = dp(threads, Distribution::Deterministic, 0, 2.0).solve(&inst, &Budget::unlimited());
        assert_eq!(r.outcome.status(), Status::Infeasible);
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 120, ..ProptestConfig::default() })]

    #[test]
    fn within_w_of_optimal_at_every_thread_count(inst in tiny_generated(), wi in 0usize..3, rule in 0usize..Distribution::ALL.len()) {
        let w = [1.0, 1.5, 2.0][wi];
        let exact = ExactSolver::new().solve(&inst, &Budget::unlimited());
        for threads in [1, 2, 3, 8] {
            let d = Distribution::ALL[rule];
            let cap = if matches!(exact.outcome, Outcome::Infeasible(_)) { 300 } else { 5_000 };
            let r = dp(threads, d, 7, w).solve(&inst, &Budget::unlimited().with_expansions(cap));
            check_report(&inst, &r, w);
            // A thread may start one expansion after another reached the cap.
            prop_assert!(r.stats.hl_expanded <= cap + threads as u64);
            match (&exact.outcome, &r.outcome) {
                (Outcome::Infeasible(_), Outcome::Solved(_)) => prop_assert!(false, "solved an infeasible instance"),
                (Outcome::Solved(_), Outcome::Solved(_)) => {
                    let (opt, soc, lb) = (exact.stats.soc.unwrap(), r.stats.soc.unwrap(), r.stats.lb.unwrap());
                    prop_assert!(lb <= opt, "lb {} > opt {}", lb, opt);
                    prop_assert!(soc as f64 <= w * opt as f64 + 1e-9, "soc {} > {} * opt {}", soc, w, opt);
                    if w == 1.0 {
                        prop_assert_eq!(soc, opt);
                    }
                }
                (Outcome::Solved(_), Outcome::Infeasible(why)) => prop_assert!(false, "solvable but said infeasible: {}", why),
                _ => {}
            }
        }
    }
}

/// Many short runs with 8 threads on the 2-core machine, each ended by an expansion cap.
/// The test ending at all is the no-hang check; each outcome is checked too.
#[test]
fn stress_many_short_eight_thread_runs() {
    let mut runs = 0;
    let mut solved = 0;
    for seed in 0..150u64 {
        let side = 8 + (seed % 9) as u32;
        let agents = 4 + (seed % 23) as usize;
        let Some(inst) = generated(side, side, 0.2, agents, seed) else { continue };
        let cap = 1 + seed % 200;
        let d = Distribution::ALL[seed as usize % Distribution::ALL.len()];
        let r = dp(8, d, seed, 1.0 + (seed % 5) as f64 * 0.25).solve(&inst, &Budget::unlimited().with_expansions(cap));
        check_report(&inst, &r, 1.0 + (seed % 5) as f64 * 0.25);
        assert!(r.stats.hl_expanded <= cap + 8, "{}: {} expansions over cap {cap}", inst.name, r.stats.hl_expanded);
        match r.outcome.status() {
            Status::Solved => solved += 1,
            Status::ResourceLimit => {}
            other => panic!("{}: unexpected {other}", inst.name),
        }
        runs += 1;
    }
    assert!(runs >= 140 && solved >= 20, "runs {runs}, solved {solved}");
}

//! PB-ECBS on random tiny instances against the exact solver (docs/design.md sections 1, 2 and 4): every solution valid, `LB <= OPT`, `SOC <= w * OPT`,
//! `SOC <= w * LB`, no solution of an infeasible instance and no `Infeasible` verdict on
//! a solvable one, for w in {1.0, 1.2, 2.0} and 1, 2 and 3 threads, which must all give
//! the same result, with the safe-first root and with the focal root. The bypass phase is
//! forced on (`alpha = 1`, small batches) so that tiny instances exercise it (the focal
//! root's runs count how often it ran: a safe-first root leaves few conflicts on tiny
//! maps). Expansion caps only, never the clock.

use ecbs_serial::EcbsConfig;
use mapf_core::validate::validate;
use mapf_core::{Budget, Cell, Limit, Outcome, SolveReport, Solver};
use pb_ecbs::{PbConfig, PbEcbs};
use proptest::prelude::*;
use proptest::test_runner::{Config, TestRunner};
use test_support::reference::ExactSolver;
use test_support::tiny::{Case, cases};

/// High-level expansion cap of every PB-ECBS run on a solvable instance, and the
/// smaller one on an infeasible instance (the precheck proves these infeasible before
/// the search; the cap bounds a run that it would not).
const CAP: u64 = 5_000;
const SMALL_CAP: u64 = 500;
const CASES: u32 = 500;
/// The largest share of w = 2 runs on solvable instances allowed to hit [`CAP`] (CBS
/// splitting is exponential on a few 3-agent shuffles; see ecbs-serial's properties).
const MAX_CAPPED_SHARE: f64 = 0.03;

fn pb(w: f64, threads: usize, batch: usize, root_safe: u64) -> PbEcbs {
    PbEcbs::new(PbConfig {
        ecbs: EcbsConfig { w, ..PbConfig::default().ecbs },
        threads,
        alpha: 1,
        windows: Some(3),
        batch,
        root_safe,
        ..PbConfig::default()
    })
}

/// What identifies a run's result.
/// What two runs must agree on: status, SOC, LB, expansions and the paths.
type RunKey = (Option<mapf_core::Status>, Option<u64>, Option<u64>, u64, Option<Vec<Vec<Cell>>>);

fn key(r: &SolveReport) -> RunKey {
    (r.stats.status, r.stats.soc, r.stats.lb, r.stats.hl_expanded, r.outcome.solution().map(|s| s.paths.clone()))
}

#[derive(Debug, Default)]
struct Tally {
    solvable_w2_runs: u64,
    solvable_w2_capped: u64,
    phase_runs: u64,
    adopted: u64,
}

fn check_case(case: &Case, tally: &mut Tally) -> Result<(), TestCaseError> {
    let inst = case.instance();
    let exact = ExactSolver.solve(&inst, &Budget::unlimited());
    let opt = match &exact.outcome {
        Outcome::Solved(_) => exact.stats.soc,
        Outcome::Infeasible(_) => None,
        other => return Err(TestCaseError::fail(format!("exact solver: {other:?}"))),
    };
    let budget = Budget::unlimited().with_expansions(if opt.is_some() { CAP } else { SMALL_CAP });
    for w in [1.0, 1.2, 2.0] {
        for (batch, root_safe) in [1, 3].into_iter().flat_map(|b| [0, pb_ecbs::DEFAULT_ROOT_SAFE].map(|r| (b, r))) {
            let mut solver = pb(w, 1, batch, root_safe);
            let r = solver.solve(&inst, &budget);
            let c = r.stats.pb.clone().unwrap_or_default();
            if root_safe == 0 {
                tally.phase_runs += u64::from(c.phases > 0);
                tally.adopted += c.accepted;
            }
            for threads in [2, 3] {
                let other = pb(w, threads, batch, root_safe).solve(&inst, &budget);
                prop_assert_eq!(
                    key(&other),
                    key(&r),
                    "w {} batch {} root_safe {}: {} threads differ from 1",
                    w,
                    batch,
                    root_safe,
                    threads
                );
            }
            let tag = format!("w {w} batch {batch} root_safe {root_safe}");
            match (&r.outcome, opt) {
                (Outcome::Solved(sol), Some(opt)) => {
                    let v = validate(&inst, sol);
                    prop_assert!(v.is_empty(), "{}: invalid: {:?}", tag, v);
                    let soc = sol.soc(&inst.goals).expect("valid paths end on their goals");
                    let lb = r.stats.lb.expect("a solved run reports LB");
                    prop_assert_eq!(r.stats.soc, Some(soc));
                    prop_assert!(lb <= opt, "{}: LB {} > OPT {}", tag, lb, opt);
                    prop_assert!(soc as f64 <= w * lb as f64 + 1e-9, "{}: SOC {} > w * LB {}", tag, soc, lb);
                    prop_assert!(soc as f64 <= w * opt as f64 + 1e-9, "{}: SOC {} > w * OPT {}", tag, soc, opt);
                }
                (Outcome::Solved(_), None) => prop_assert!(false, "{}: solved an infeasible instance", tag),
                (Outcome::Infeasible(why), Some(opt)) => {
                    prop_assert!(false, "{}: 'infeasible' ({}) but OPT = {}", tag, why, opt)
                }
                // The cap: counted below for w = 2 (bounded share), allowed for w < 2.
                (Outcome::ResourceLimit(Limit::Expansions), _) | (Outcome::Infeasible(_), None) => {}
                (other, _) => prop_assert!(false, "{}: unexpected outcome {:?}", tag, other),
            }
            if w == 2.0 && opt.is_some() {
                tally.solvable_w2_runs += 1;
                tally.solvable_w2_capped += u64::from(r.outcome.solution().is_none());
            }
        }
    }
    Ok(())
}

#[test]
fn tiny_instances_against_the_exact_solver() {
    let mut runner = TestRunner::new(Config { cases: CASES, failure_persistence: None, ..Config::default() });
    let tally = std::cell::RefCell::new(Tally::default());
    runner.run(&cases(1..=5, 0.8, 1..=3, false), |case| check_case(&case, &mut tally.borrow_mut())).unwrap();
    let t = tally.into_inner();
    eprintln!("{t:?}");
    // Infeasible instances are proved before the search now (docs/design.md 1.4) and so
    // never reach the phase: only the solvable ones count here.
    assert!(t.phase_runs > CASES as u64 / 2, "the bypass phase should run often: {t:?}");
    assert!(t.adopted > 0, "the bypass phase should adopt paths: {t:?}");
    let share = t.solvable_w2_capped as f64 / t.solvable_w2_runs.max(1) as f64;
    assert!(share <= MAX_CAPPED_SHARE, "too many w = 2 runs hit the cap: {t:?}");
}

//! EECBS's high level (docs/design.md section 2.9) against the exact solver, in each of
//! its three forms: serial `eecbs`, `dp-eecbs` (the portfolio) on 2 and 3 threads and
//! `pb-eecbs` on 2 threads (its parallel phase on every node), and in the mixed
//! portfolio beside ECBS's high level, for w in {1, 1.1, 1.5, 2}. On random tiny maps every plan is valid with `LB <= OPT`, `SOC <= w * LB` and
//! `SOC <= w * OPT`; no instance the exact solver solves ends `Infeasible`, and none it
//! proves infeasible gets a plan. On larger grids (no exact solver) every plan is valid
//! and within `w * LB`, and serial EECBS repeats exactly. Expansion caps only, never the
//! clock.

use dp_ecbs::Distribution;
use mapf_core::{Budget, Instance, Outcome, SolveReport};
use mapf_solvers::{Algo, SolverSpec};
use proptest::test_runner::{TestCaseError, TestRunner};
use std::cell::RefCell;
use test_support::reference::MAX_AGENTS;
use test_support::tiny::cases;

/// High-level expansions of a run on a solvable (or unknown) instance, and on one the
/// exact solver proved infeasible (no solver of the family proves that by search alone
/// on these maps, so it runs into the cap).
const CAP: u64 = 5_000;
const SMALL_CAP: u64 = 500;
const WS: [f64; 4] = [1.0, 1.1, 1.5, 2.0];
/// The largest share of runs on solvable tiny instances allowed to hit [`CAP`] (CBS-style
/// splitting is exponential on a few 3-agent shuffles; see ecbs-serial's properties).
const MAX_CAPPED_SHARE: f64 = 0.05;

/// The solvers checked, by name and specification.
fn solvers(w: f64) -> Vec<(String, SolverSpec)> {
    let spec = |algo, threads: Option<usize>| SolverSpec {
        algo,
        w,
        threads,
        alpha: (algo == Algo::PbEecbs).then_some(1),
        ..SolverSpec::default()
    };
    vec![
        ("eecbs".into(), spec(Algo::Eecbs, None)),
        ("dp-eecbs t2".into(), spec(Algo::DpEecbs, Some(2))),
        ("dp-eecbs t3".into(), spec(Algo::DpEecbs, Some(3))),
        ("pb-eecbs t2".into(), spec(Algo::PbEecbs, Some(2))),
        // ECBS and EECBS racing on one root: thread 1 runs EES, and in the second
        // thread 1 runs ECBS's FOCAL and thread 2 EES in a seeded order
        (
            "dp-ecbs mixed t2".into(),
            SolverSpec { distribution: Some(Distribution::Mixed), ..spec(Algo::DpEcbs, Some(2)) },
        ),
        (
            "dp-eecbs mixed t3".into(),
            SolverSpec { distribution: Some(Distribution::Mixed), ..spec(Algo::DpEecbs, Some(3)) },
        ),
    ]
}

fn fail<T>(msg: String) -> Result<T, TestCaseError> {
    Err(TestCaseError::fail(msg))
}

/// What the properties saw, printed at the end.
#[derive(Debug, Default)]
struct Tally {
    cases: u64,
    exact_solved: u64,
    runs: u64,
    solved: u64,
    /// Runs on solvable instances, and those that hit the cap.
    solvable_runs: u64,
    capped: u64,
}

fn solve(spec: &SolverSpec, inst: &Instance, cap: u64) -> SolveReport {
    let mut solver = spec.build().expect("a valid spec");
    let report = solver.solve(inst, &Budget::unlimited().with_expansions(cap));
    assert_eq!(report.stats.solver, spec.algo.name(), "the stats name the EECBS form");
    report
}

/// Checks one report against the optimum `opt` (`None`: infeasible; the run's own LB
/// where there is no exact solver), and that the stats' SOC is the plan's.
fn check(inst: &Instance, what: &str, w: f64, r: &SolveReport, opt: Option<u64>) -> Result<(), TestCaseError> {
    test_support::check_against_optimum(inst, w, &r.outcome, r.stats.lb, opt)
        .or_else(|e| fail(format!("{what} w {w}: {e}")))?;
    match r.outcome.solution() {
        Some(sol) if sol.soc(&inst.goals) != r.stats.soc => {
            fail(format!("{what} w {w}: the stats' SOC is not the plan's"))
        }
        _ => Ok(()),
    }
}

fn runner(cases: u32) -> TestRunner {
    test_support::fresh_runner(cases)
}

/// Random tiny maps, 1-3 agents anywhere (some infeasible), against the exact solver.
#[test]
fn eecbs_keeps_the_bounds_against_the_exact_solver() {
    let tally = RefCell::new(Tally::default());
    let result = runner(400).run(&cases(2..=5, 0.8, 1..=MAX_AGENTS, false), |case| {
        let inst = case.instance();
        let opt = test_support::optimum(&inst).or_else(fail)?;
        let mut t = tally.borrow_mut();
        (t.cases, t.exact_solved) = (t.cases + 1, t.exact_solved + u64::from(opt.is_some()));
        for w in WS {
            let cap = if opt.is_some() { CAP } else { SMALL_CAP };
            for (what, spec) in solvers(w) {
                let r = solve(&spec, &inst, cap);
                check(&inst, &what, w, &r, opt)?;
                t.runs += 1;
                t.solved += u64::from(r.outcome.solution().is_some());
                if opt.is_some() {
                    t.solvable_runs += 1;
                    t.capped += u64::from(matches!(r.outcome, Outcome::ResourceLimit(_)));
                }
            }
        }
        Ok(())
    });
    let t = tally.into_inner();
    test_support::settle("eecbs against the exact solver", &t, result);
    assert!(t.exact_solved * 2 >= t.cases, "mostly solvable cases: {t:?}");
    let share = t.capped as f64 / t.solvable_runs.max(1) as f64;
    assert!(share <= MAX_CAPPED_SHARE, "{} of {} runs hit the cap: {t:?}", t.capped, t.solvable_runs);
}

/// 6x6 to 8x8 grids with up to 10 agents: every plan valid and within `w * LB`, and a
/// serial run repeats exactly.
#[test]
fn eecbs_keeps_plans_valid_and_bounded_with_more_agents() {
    let tally = RefCell::new(Tally::default());
    let result = runner(80).run(&cases(6..=8, 0.8, 2..=10, true), |case| {
        let inst = case.instance();
        let mut t = tally.borrow_mut();
        t.cases += 1;
        for w in [1.1, 2.0] {
            for (what, spec) in solvers(w) {
                let r = solve(&spec, &inst, CAP);
                if what == "eecbs" {
                    let again = solve(&spec, &inst, CAP);
                    if r.outcome.solution() != again.outcome.solution()
                        || r.stats.hl_expanded != again.stats.hl_expanded
                    {
                        return fail(format!("w {w}: two serial EECBS runs differ"));
                    }
                }
                check(&inst, &what, w, &r, r.stats.lb)?;
                t.runs += 1;
                t.solved += u64::from(r.outcome.solution().is_some());
            }
        }
        Ok(())
    });
    let t = tally.into_inner();
    test_support::settle("eecbs with more agents", &t, result);
    assert!(t.solved * 10 >= t.runs * 9, "most runs solve: {t:?}");
}

//! Property tests of serial ECBS (docs/design.md sections 1 and 2): on random
//! tiny grids against the exact reference solver (validity, `LB <= OPT`,
//! `SOC <= w * OPT`, `SOC <= w * LB`, `w = 1` is optimal, no solution of an infeasible
//! instance and no `Infeasible` for a solvable one, w = 2 solves what is solvable (as a
//! rate, see below), determinism), and on small grids with more agents (validity, the bound,
//! determinism). Every run has an expansion cap, so nothing depends on the clock.
//!
//! "w = 2 solves every solvable tiny instance within the cap" does not hold for ECBS: on
//! about 0.1-0.6% of random solvable instances (3 agents that must shuffle around each
//! other in a few cells) the high-level tree needs more than 20 000 expansions, for some
//! more than 200 000 (CBS-style splitting is exponential there; the exact joint search
//! is not). So the random property bounds the *rate* of such runs and prints each one in
//! full, and [`w2_solves_the_known_hard_tiny_instances`] (ignored) keeps the strict check
//! on the instances found so far. [`bypass_keeps_soc_within_w_times_lb`] pins instances
//! on which ECBS with bypass returned SOC > w * LB.
//! [`improving_keeps_plans_valid_bounded_and_never_worse`] checks the improvement after
//! the search (`improve::Improving`) on ECBS's plans.

use ecbs_serial::ecbs::DEFAULT_LL_EFFORT_CAP;
use ecbs_serial::{ConflictChoice, Ecbs, EcbsConfig};
use mapf_core::validate::validate;
use mapf_core::{Budget, Instance, Limit, Outcome, SolveReport, Solver};
use proptest::test_runner::{Config, FileFailurePersistence, RngSeed, TestCaseError, TestRunner};
use std::cell::RefCell;
use std::sync::Arc;
use test_support::reference::{ExactSolver, MAX_AGENTS};
use test_support::tiny::{Case, cases};

/// High-level expansion cap of every ECBS run on a solvable (or unknown) instance.
const CAP: u64 = 20_000;
/// The cap on instances the exact solver proved infeasible (ECBS cannot prove it and
/// runs into the cap, so a smaller one keeps the suite fast and still shows that it
/// returns no solution) and on the known hard instances.
const SMALL_CAP: u64 = 2_000;
/// Proptest cases of the tiny-grid and the larger-grid properties.
const TINY_CASES: u32 = 400;
const LARGE_CASES: u32 = 150;
/// The largest share of w = 2 runs on solvable tiny instances allowed to hit [`CAP`].
const MAX_W2_CAPPED_SHARE: f64 = 0.02;

/// The ECBS configurations checked against the exact solver.
fn configs() -> Vec<EcbsConfig> {
    let mut out = Vec::new();
    for w in [1.0, 1.2, 2.0] {
        for bypass in [true, false] {
            for ll_effort_cap in [None, Some(DEFAULT_LL_EFFORT_CAP), Some(1)] {
                out.push(EcbsConfig { w, bypass, ll_effort_cap, ..EcbsConfig::default() });
            }
        }
        // Other split orders (DP-ECBS's portfolio threads use them): the bound and LB
        // must not depend on which conflict a node is split on.
        for choice in [ConflictChoice::Seeded { seed: 5, first: 0 }, ConflictChoice::Busiest] {
            out.push(EcbsConfig { w, choice, ..EcbsConfig::default() });
        }
        // Other low-level FOCAL orders (PB-ECBS's default is 33; 1 is greedy by h): the
        // bound and LB must not depend on the order inside FOCAL.
        for ll_greed in [1, 2, 33] {
            out.push(EcbsConfig { w, ll_greed, ..EcbsConfig::default() });
        }
    }
    out
}

fn fail(msg: String) -> Result<(), TestCaseError> {
    Err(TestCaseError::fail(msg))
}

/// Runs ECBS twice with `config` and checks that both runs agree (status, SOC, LB,
/// expansions, generated nodes and the paths themselves); returns the first.
fn run_twice(inst: &Instance, config: &EcbsConfig, cap: u64) -> Result<SolveReport, TestCaseError> {
    let budget = Budget::unlimited().with_expansions(cap);
    let first = Ecbs::new(config.clone()).solve(inst, &budget);
    if first.stats.hl_expanded > cap {
        fail(format!("{config:?}: {} expansions beyond the cap {cap}", first.stats.hl_expanded))?;
    }
    if first.stats.hl_expanded == cap {
        // Stopped by the cap: the expansions equal the cap by construction, and repeating
        // the most expensive runs would double the suite's time for little information.
        return Ok(first);
    }
    let second = Ecbs::new(config.clone()).solve(inst, &budget);
    let key = |r: &SolveReport| (r.stats.status, r.stats.soc, r.stats.lb, r.stats.hl_expanded, r.stats.hl_generated);
    if key(&first) != key(&second) || first.outcome.solution() != second.outcome.solution() {
        fail(format!("{config:?}: two runs differ: {:?} vs {:?}", key(&first), key(&second)))?;
    }
    Ok(first)
}

/// Checks a solved report on its own: a valid plan, the reported SOC, `LB <= SOC` and
/// `SOC <= w * LB`. Returns `(soc, lb)`.
fn check_solved(inst: &Instance, config: &EcbsConfig, r: &SolveReport) -> Result<Option<(u64, u64)>, TestCaseError> {
    let Some(sol) = r.outcome.solution() else { return Ok(None) };
    let violations = validate(inst, sol);
    if !violations.is_empty() {
        let shown: Vec<String> = violations.iter().map(ToString::to_string).collect();
        fail(format!("{config:?}: invalid solution: {}; paths {:?}", shown.join("; "), sol.paths))?;
    }
    let soc = sol.soc(&inst.goals).expect("valid paths end at their goals");
    let Some(lb) = r.stats.lb else { return fail(format!("{config:?}: solved without a lower bound")).map(|_| None) };
    if r.stats.soc != Some(soc) {
        fail(format!("{config:?}: stats.soc {:?} but the paths cost {soc}", r.stats.soc))?;
    }
    if lb > soc || soc as f64 > config.w * lb as f64 + 1e-9 {
        let paths: Vec<Vec<(u32, u32)>> =
            sol.paths.iter().map(|p| p.iter().map(|&c| inst.grid.coords(c)).collect()).collect();
        fail(format!("{config:?}: SOC {soc} and LB {lb} break LB <= SOC <= w * LB; paths {paths:?}"))?;
    }
    Ok(Some((soc, lb)))
}

/// `e` with the optimum appended to its message.
fn with_opt(e: TestCaseError, opt: Option<u64>) -> TestCaseError {
    match e {
        TestCaseError::Fail(reason) => TestCaseError::fail(format!("{} (exact solver: OPT {opt:?})", reason.message())),
        other => other,
    }
}

/// What the tiny-grid property saw, for the summary line.
#[derive(Debug, Default)]
struct Tally {
    cases: u64,
    exact_solved: u64,
    exact_infeasible: u64,
    /// Solved instances whose optimum exceeds the sum of the agents' distances.
    interacting: u64,
    /// Runs on exactly-infeasible instances that ended `Infeasible` / at the cap.
    ecbs_infeasible: u64,
    ecbs_capped_on_infeasible: u64,
    /// Runs with w < 2 on solvable instances that hit the cap.
    capped_on_solvable_below_w2: u64,
    /// Runs with w = 2 on solvable instances, and those that hit the cap.
    w2_runs_on_solvable: u64,
    w2_capped_on_solvable: u64,
    runs: u64,
    /// The instances (with OPT and the configurations) where a w = 2 run hit the cap.
    w2_capped: Vec<String>,
}

/// Compares every configuration of ECBS with the exact solver on one instance.
fn check_tiny(case: &Case, tally: &RefCell<Tally>) -> Result<(), TestCaseError> {
    let inst = case.instance();
    let exact = ExactSolver.solve(&inst, &Budget::unlimited());
    let opt = match &exact.outcome {
        Outcome::Solved(sol) => {
            if !validate(&inst, sol).is_empty() || exact.stats.soc != sol.soc(&inst.goals) {
                return fail(format!("the exact solver's plan is invalid: {:?}", sol.paths));
            }
            exact.stats.soc
        }
        Outcome::Infeasible(_) => None,
        other => return fail(format!("the exact solver did not finish: {other:?}")),
    };
    {
        let mut t = tally.borrow_mut();
        t.cases += 1;
        match opt {
            Some(o) => {
                t.exact_solved += 1;
                let dists: u64 = (0..inst.num_agents()).map(|a| bfs_distance(&inst, a)).sum();
                t.interacting += u64::from(o > dists);
            }
            None => t.exact_infeasible += 1,
        }
    }
    let mut w2_capped = Vec::new();
    for config in configs() {
        let r = run_twice(&inst, &config, if opt.is_some() { CAP } else { SMALL_CAP })?;
        let solved = check_solved(&inst, &config, &r).map_err(|e| with_opt(e, opt))?;
        let mut t = tally.borrow_mut();
        t.runs += 1;
        if opt.is_some() && config.w >= 2.0 {
            t.w2_runs_on_solvable += 1;
        }
        match (opt, solved, &r.outcome) {
            (Some(opt), Some((soc, lb)), _) => {
                if lb > opt {
                    fail(format!("{config:?}: LB {lb} exceeds OPT {opt}"))?;
                }
                if soc as f64 > config.w * opt as f64 + 1e-9 {
                    fail(format!("{config:?}: SOC {soc} exceeds w * OPT = {} * {opt}", config.w))?;
                }
                if config.w == 1.0 && soc != opt {
                    fail(format!("{config:?}: w = 1 gives SOC {soc}, OPT is {opt}"))?;
                }
            }
            (None, Some((soc, _)), _) => fail(format!("{config:?}: solved (SOC {soc}) an infeasible instance"))?,
            (Some(opt), None, Outcome::Infeasible(why)) => {
                fail(format!("{config:?}: says infeasible ({why}) but OPT is {opt}"))?
            }
            (Some(_), None, Outcome::ResourceLimit(Limit::Expansions)) if config.w >= 2.0 => {
                t.w2_capped_on_solvable += 1;
                w2_capped.push(format!(
                    "{:?}/{}",
                    config.ll_effort_cap,
                    if config.bypass { "bypass" } else { "split" }
                ));
            }
            (Some(_), None, Outcome::ResourceLimit(Limit::Expansions)) => t.capped_on_solvable_below_w2 += 1,
            (None, None, Outcome::Infeasible(_)) => t.ecbs_infeasible += 1,
            (None, None, Outcome::ResourceLimit(Limit::Expansions)) => t.ecbs_capped_on_infeasible += 1,
            (_, None, other) => fail(format!("{config:?}: unexpected outcome {other:?}"))?,
        }
    }
    if !w2_capped.is_empty() {
        let line = format!("{case:?}  OPT {:?}; w = 2 capped with ll_effort_cap/bypass: {w2_capped:?}", opt);
        tally.borrow_mut().w2_capped.push(line);
    }
    Ok(())
}

/// Shortest distance of agent `a` alone, by BFS (for the tally only).
fn bfs_distance(inst: &Instance, a: usize) -> u64 {
    let grid = &inst.grid;
    let mut dist = vec![u64::MAX; grid.num_cells()];
    let mut queue = std::collections::VecDeque::from([inst.starts[a]]);
    dist[inst.starts[a].idx()] = 0;
    while let Some(c) = queue.pop_front() {
        for n in grid.neighbors(c) {
            if dist[n.idx()] == u64::MAX {
                dist[n.idx()] = dist[c.idx()] + 1;
                queue.push_back(n);
            }
        }
    }
    dist[inst.goals[a].idx()]
}

/// A runner that replays and records failing cases in `tests/proptest-regressions/`
/// (proptest's default location finder looks for a `lib.rs` next to the test file).
fn runner(cases: u32) -> TestRunner {
    runner_with(cases, RngSeed::Random)
}

/// [`runner`] with the case generator's seed given.
fn runner_with(cases: u32, rng_seed: RngSeed) -> TestRunner {
    let regressions = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/proptest-regressions/properties.txt");
    TestRunner::new(Config {
        cases,
        source_file: Some(file!()),
        failure_persistence: Some(Box::new(FileFailurePersistence::Direct(regressions))),
        // Each case runs dozens of searches: a shorter shrink keeps a failing run short.
        max_shrink_iters: 200,
        rng_seed,
        ..Config::default()
    })
}

/// Tiny grids (2x2 to 5x5), 1-3 agents anywhere on free cells: ECBS against OPT.
#[test]
fn ecbs_matches_the_exact_solver_on_tiny_grids() {
    let tally = RefCell::new(Tally::default());
    let result = runner(TINY_CASES).run(&cases(2..=5, 0.8, 1..=MAX_AGENTS, false), |case| check_tiny(&case, &tally));
    let t = tally.into_inner();
    eprintln!("tiny grids: {t:#?}");
    if let Err(e) = result {
        panic!("{e}");
    }
    assert!(t.exact_solved >= 100 && t.interacting >= 10, "the strategy should produce interesting cases: {t:?}");
    let share = t.w2_capped_on_solvable as f64 / t.w2_runs_on_solvable.max(1) as f64;
    assert!(
        share <= MAX_W2_CAPPED_SHARE,
        "{} of {} w = 2 runs on solvable instances hit the cap of {CAP}: {:#?}",
        t.w2_capped_on_solvable,
        t.w2_runs_on_solvable,
        t.w2_capped
    );
}

/// Solvable tiny instances that the random property found and on which some w = 2
/// configuration needs more than [`CAP`] expansions today (OPT from the exact solver).
fn known_hard() -> Vec<(Case, u64)> {
    let case = Case::from_rows;
    vec![
        // ll_effort_cap = 1 needs > 1 000 000 expansions; the default cap needs 12.
        (case(&[".....", ".@...", ".@@.."], &[((0, 2), (4, 0)), ((3, 1), (2, 0)), ((3, 0), (0, 0))]), 19),
        // Every w = 2 configuration needs about 50 000 (cap 1: > 1 000 000).
        (case(&[".....", ".@.@."], &[((3, 0), (2, 1)), ((0, 0), (2, 0)), ((0, 1), (4, 1))]), 25),
        // Every w = 2 configuration needs > 200 000 except ll_effort_cap = 1 with bypass.
        (case(&[".....", ".@@..", ".@.@@", "....@"], &[((3, 3), (3, 0)), ((4, 0), (0, 0)), ((1, 0), (2, 2))]), 43),
        // Every w = 2 configuration needs > 200 000.
        (case(&["....@", ".@@..", ".@@..", "..@.."], &[((3, 2), (1, 3)), ((4, 2), (3, 0)), ((2, 0), (1, 0))]), 24),
        // Without bypass: > 200 000; with bypass and ll_effort_cap = 1: about 20 700.
        (case(&[".@..@", "....."], &[((3, 1), (2, 1)), ((2, 0), (0, 0)), ((0, 0), (1, 1))]), 19),
        // w = 1 solves it within the cap; every w = 2 configuration needs more.
        (case(&["..", ".@", "..", ".."], &[((1, 0), (0, 2)), ((0, 2), (0, 1)), ((0, 1), (1, 0))]), 19),
    ]
}

/// The known hard instances keep every bound at w = 2 whenever they are solved (within
/// the small cap, to keep this fast), and the exact solver still finds the recorded
/// optimum.
#[test]
fn the_known_hard_tiny_instances_keep_the_bounds() {
    for (case, opt) in known_hard() {
        let inst = case.instance();
        let exact = ExactSolver.solve(&inst, &Budget::unlimited());
        assert_eq!(exact.stats.soc, Some(opt), "{case:?}");
        for config in configs().into_iter().filter(|c| c.w >= 2.0) {
            let r = Ecbs::new(config.clone()).solve(&inst, &Budget::unlimited().with_expansions(SMALL_CAP));
            let checked = check_solved(&inst, &config, &r).unwrap_or_else(|e| panic!("{case:?}{e}"));
            if let Some((soc, lb)) = checked {
                assert!(lb <= opt && soc <= 2 * opt, "{case:?}{config:?}: SOC {soc} LB {lb} OPT {opt}");
            } else {
                assert!(matches!(r.outcome, Outcome::ResourceLimit(Limit::Expansions)), "{case:?}{:?}", r.outcome);
            }
        }
    }
}

/// The strict form of "w = 2 solves every solvable tiny instance within the cap", on the
/// instances where it fails today. Run with `cargo test -p ecbs-serial --test properties
/// -- --ignored` after changing the high level.
#[test]
#[ignore = "ECBS at w = 2 needs more than 20 000 expansions on these solvable tiny instances"]
fn w2_solves_the_known_hard_tiny_instances() {
    let mut failures = Vec::new();
    for (case, opt) in known_hard() {
        let inst = case.instance();
        for config in configs().into_iter().filter(|c| c.w >= 2.0) {
            let r = Ecbs::new(config.clone()).solve(&inst, &Budget::unlimited().with_expansions(CAP));
            if r.outcome.solution().is_none() {
                failures.push(format!("{case:?}  OPT {opt}: {config:?} -> {:?}", r.outcome));
            }
        }
    }
    assert!(failures.is_empty(), "{} runs failed:\n{}", failures.len(), failures.join("\n"));
}

/// What the larger-grid property saw.
#[derive(Debug, Default)]
struct LargeTally {
    cases: u64,
    solved: u64,
    infeasible: u64,
    capped: u64,
}

/// The configurations run on the larger grids.
fn large_configs() -> Vec<EcbsConfig> {
    vec![
        EcbsConfig { w: 1.2, bypass: true, ll_effort_cap: Some(DEFAULT_LL_EFFORT_CAP), ..EcbsConfig::default() },
        EcbsConfig { w: 1.5, bypass: true, ll_effort_cap: Some(1), ..EcbsConfig::default() },
        EcbsConfig { w: 2.0, bypass: true, ll_effort_cap: Some(DEFAULT_LL_EFFORT_CAP), ..EcbsConfig::default() },
        EcbsConfig { w: 2.0, bypass: false, ll_effort_cap: None, ..EcbsConfig::default() },
        EcbsConfig { w: 1.5, choice: ConflictChoice::Seeded { seed: 3, first: 4 }, ..EcbsConfig::default() },
        EcbsConfig { w: 2.0, ll_greed: 33, ..EcbsConfig::default() },
        EcbsConfig { w: 1.2, ll_greed: 1, ..EcbsConfig::default() },
    ]
}

/// 6x6 to 8x8 grids, up to 8 agents in the largest component: validity, the bound and
/// determinism (no exact solver at this size).
#[test]
fn ecbs_is_valid_bounded_and_deterministic_with_more_agents() {
    let tally = RefCell::new(LargeTally::default());
    let result = runner(LARGE_CASES).run(&cases(6..=8, 0.8, 2..=8, true), |case| {
        let inst = case.instance();
        tally.borrow_mut().cases += 1;
        for config in large_configs() {
            let r = run_twice(&inst, &config, CAP)?;
            check_solved(&inst, &config, &r)?;
            let mut t = tally.borrow_mut();
            match r.outcome {
                Outcome::Solved(_) => t.solved += 1,
                Outcome::Infeasible(_) => t.infeasible += 1,
                Outcome::ResourceLimit(Limit::Expansions) => t.capped += 1,
                other => return fail(format!("{config:?}: unexpected outcome {other:?}")),
            }
        }
        Ok(())
    });
    let t = tally.into_inner();
    eprintln!("larger grids (runs): {t:?}");
    if let Err(e) = result {
        panic!("{e}");
    }
    assert!(t.solved * 10 >= t.cases * large_configs().len() as u64 * 9, "most runs should solve: {t:?}");
}

/// Found by the properties above: with w = 1.2 and bypass, ECBS returns SOC > w * LB.
/// In the first instance the root adopts agent 2's path of cost 7 while its lower bound
/// stays 5; the child that replans agent 0 inherits that path, so its cost (16) exceeds
/// w times its lower bound (13). FOCAL is then empty, the loop pops that child from OPEN,
/// and it is conflict-free: SOC 16 > 1.2 * 13. Both plans happen to be optimal (OPT = 16
/// and 15 by the exact solver, the first with its cell limit raised for the check), but
/// the certificate SOC <= w * LB is broken.
#[test]
fn bypass_keeps_soc_within_w_times_lb() {
    let case = Case::from_rows;
    let cases = [
        (
            case(
                &["@@@@...", "@@@@...", ".@.@...", "......@", "......@", "@......"],
                &[((5, 1), (1, 3)), ((2, 4), (2, 3)), ((0, 3), (4, 2))],
            ),
            Some(DEFAULT_LL_EFFORT_CAP),
        ),
        (case(&["..", "..", ".@", "..", ".@"], &[((0, 3), (0, 0)), ((0, 1), (1, 3)), ((0, 0), (0, 3))]), None),
    ];
    let mut failures = Vec::new();
    for (case, ll_effort_cap) in cases {
        let inst = case.instance();
        let config = EcbsConfig { w: 1.2, bypass: true, ll_effort_cap, ..EcbsConfig::default() };
        let r = Ecbs::new(config.clone()).solve(&inst, &Budget::unlimited().with_expansions(CAP));
        assert!(r.outcome.solution().is_some(), "{:?}", r.outcome);
        if let Err(e) = check_solved(&inst, &config, &r) {
            failures.push(format!("{case:?}{e}"));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// What the improvement property saw.
#[derive(Debug, Default)]
struct ImproveTally {
    solved: u64,
    /// Runs whose SOC the improvement lowered, and those it brought to OPT.
    lowered: u64,
    to_opt: u64,
}

/// `improve::Improving` around ECBS with w = 2 (a fixed number of replanning attempts,
/// no clock), on one thread and on three (groups replanned in parallel rounds): on tiny
/// grids against the exact solver and on the larger grids, every improved plan is
/// valid, never costs more than ECBS's own, keeps `SOC <= w * LB` with ECBS's LB, costs
/// at least OPT, and two runs agree.
#[test]
fn improving_keeps_plans_valid_bounded_and_never_worse() {
    use improve::{ImproveConfig, Improving};
    let config =
        EcbsConfig { w: 2.0, bypass: true, ll_effort_cap: Some(DEFAULT_LL_EFFORT_CAP), ..EcbsConfig::default() };
    let improving = |threads: usize| Improving {
        inner: Ecbs::new(config.clone()),
        config: ImproveConfig {
            time: std::time::Duration::ZERO,
            max_tries: Some(200),
            threads,
            ..ImproveConfig::default()
        },
    };
    let tally = RefCell::new(ImproveTally::default());
    let check = |case: Case, exact: bool| -> Result<(), TestCaseError> {
        let inst = case.instance();
        let budget = Budget::unlimited().with_expansions(CAP);
        let plain = Ecbs::new(config.clone()).solve(&inst, &budget);
        let opt = exact.then(|| ExactSolver.solve(&inst, &Budget::unlimited()).stats.soc).flatten();
        for threads in [1, 3] {
            let first = improving(threads).solve(&inst, &budget);
            let second = improving(threads).solve(&inst, &budget);
            if first.outcome.solution() != second.outcome.solution() {
                return fail(format!("two improved runs on {threads} threads differ"));
            }
            let (Some(before), Some(_)) = (plain.stats.soc, check_solved(&inst, &config, &first)?) else {
                if first.outcome.solution().is_some() || first.stats.status != plain.stats.status {
                    return fail(format!(
                        "ECBS ended {:?}, the improved run {:?}",
                        plain.stats.status, first.stats.status
                    ));
                }
                return Ok(());
            };
            let soc = first.stats.soc.expect("checked above");
            if soc > before || first.stats.lb != plain.stats.lb {
                return fail(format!(
                    "{threads} threads: SOC {before} -> {soc}, LB {:?} -> {:?}",
                    plain.stats.lb, first.stats.lb
                ));
            }
            let figures = first.stats.improve.as_ref().expect("an improved run reports what it did");
            if figures.soc_before != before || figures.tried > 200 {
                return fail(format!("figures {figures:?} after ECBS's SOC {before}"));
            }
            if let Some(opt) = opt
                && soc < opt
            {
                return fail(format!("{threads} threads: SOC {soc} below OPT {opt}"));
            }
            if threads == 1 {
                let mut t = tally.borrow_mut();
                t.solved += 1;
                t.lowered += u64::from(soc < before);
                t.to_opt += u64::from(opt.is_some_and(|opt| soc == opt && before > opt));
            }
        }
        Ok(())
    };
    // The last assertion counts over fixed cases: on random ones it failed once in four
    // full test runs on 2026-12-16. Random cases check the rest, without the count.
    let tiny = runner_with(TINY_CASES / 4, RngSeed::Fixed(11))
        .run(&cases(2..=5, 0.8, 1..=MAX_AGENTS, false), |case| check(case, true));
    let large = runner_with(LARGE_CASES / 2, RngSeed::Fixed(12))
        .run(&cases(6..=8, 0.8, 2..=12, true), |case| check(case, false));
    let t = std::mem::take(&mut *tally.borrow_mut());
    eprintln!("improving: {t:?}");
    let tiny_random = runner(TINY_CASES / 8).run(&cases(2..=5, 0.8, 1..=MAX_AGENTS, false), |case| check(case, true));
    let large_random = runner(LARGE_CASES / 4).run(&cases(6..=8, 0.8, 2..=12, true), |case| check(case, false));
    for r in [tiny, large, tiny_random, large_random] {
        if let Err(e) = r {
            panic!("{e}");
        }
    }
    // ECBS at w = 2 leaves room on a good share of these plans: the check must be able
    // to see the improvement work.
    assert!(t.lowered * 20 >= t.solved && t.to_opt > 0, "the improvement should lower some plans: {t:?}");
}

/// A step that, before the first expansion, seeds the expander's CATs with a table of
/// the node's paths without agent 0's (as PB-ECBS seeds them with its phase's table, which
/// lacks the last round's picks).
struct SeedOnce(bool);

impl ecbs_serial::BeforeExpand for SeedOnce {
    fn before_expand(
        &mut self,
        node: &mut ecbs_serial::HlNode,
        _: u64,
        ex: &mut ecbs_serial::Expander,
        _: &Budget,
    ) -> Result<(), mapf_core::Stop> {
        if !std::mem::replace(&mut self.0, true) {
            let mut cat = lowlevel::SyncedCat::new(ex.problem.instance.grid.num_cells());
            cat.sync(&node.paths, Some(0), Arc::ptr_eq);
            ex.seed_cats(&cat);
        }
        Ok(())
    }
}

/// An expander that plans both children of a split at once (`rayon::join` on a 2-thread
/// pool, as PB-ECBS uses it) runs the same search as the serial one: the same plan, the
/// same high-level expansions and bypasses, for every configuration on the larger grids.
/// So does one whose CATs were seeded with a table that differs from the node's
/// ([`SeedOnce`]), serial or with both children at once.
#[test]
fn children_planned_in_parallel_give_the_serial_search() {
    use ecbs_serial::ecbs::run_with;
    use ecbs_serial::{Expander, HighLevel, NoHook, Problem};
    use mapf_core::Stats;
    let pool = rayon::ThreadPoolBuilder::new().num_threads(2).build().expect("a pool");
    let run = |inst: &Instance, config: &EcbsConfig, parallel: bool, seeded: bool| {
        let problem = Arc::new(Problem::new(inst.clone(), config.w).with_greed(config.ll_greed));
        let mut ex = Expander::new(problem, config.bypass, config.ll_effort_cap);
        ex.choice = config.choice;
        if parallel {
            ex.plan_children_with(|a, b| {
                rayon::join(a, b);
            });
        }
        let mut stats = Stats::default();
        let budget = Budget::unlimited().with_expansions(CAP);
        let outcome = if seeded {
            pool.install(|| run_with(&mut ex, HighLevel::Focal, &budget, &mut stats, &mut SeedOnce(false)))
        } else {
            pool.install(|| run_with(&mut ex, HighLevel::Focal, &budget, &mut stats, &mut NoHook))
        };
        // With the children planned at once, every split runs both searches (after the
        // root's one per agent), also when the first child is adopted by bypass.
        let both = ex.counters.ll_searches == inst.num_agents() as u64 + 2 * ex.counters.expanded;
        ((outcome.solution().cloned(), outcome.status(), ex.counters.expanded, ex.counters.bypasses), both)
    };
    let seen = RefCell::new((0u32, 0u64));
    let result = runner(LARGE_CASES / 3).run(&cases(6..=8, 0.8, 2..=10, true), |case| {
        let inst = case.instance();
        for config in large_configs() {
            let (serial, _) = run(&inst, &config, false, false);
            let (parallel, both_ran) = run(&inst, &config, true, false);
            if serial != parallel || !both_ran {
                return fail(format!("{config:?}: serial {serial:?}, parallel children {parallel:?} ({both_ran})"));
            }
            for parallel in [false, true] {
                let (seeded, _) = run(&inst, &config, parallel, true);
                if seeded != serial {
                    return fail(format!("{config:?}: serial {serial:?}, seeded (parallel {parallel}) {seeded:?}"));
                }
            }
            let mut s = seen.borrow_mut();
            s.0 += 1;
            s.1 += serial.3;
        }
        Ok(())
    });
    if let Err(e) = result {
        panic!("{e}");
    }
    let (compared, bypassed) = seen.into_inner();
    assert!(compared > 0 && bypassed > 0, "{compared} runs compared, {bypassed} bypasses");
}

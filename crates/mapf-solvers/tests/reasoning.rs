//! Target, corridor and rectangle reasoning (docs/design.md sections 2.6 to 2.8) against
//! the exact solver, in every solver of the ECBS family: on small maps built to hold
//! corridors, dead-end pockets and goals in the way, on random tiny maps, and (rectangle
//! reasoning) on small open grids with agents crossing perpendicular lanes, every plan of
//! serial ECBS, DP-ECBS and PB-ECBS with `--target-reasoning on`, `--corridor-reasoning
//! on`, `--rectangle-reasoning on` or several is valid with `LB <= OPT`, `SOC <= w * LB`
//! and `SOC <= w * OPT` for w in {1, 1.5, 2}; no instance the exact solver solves ends
//! `Infeasible`, and none it proves infeasible gets a plan. The runs count their splits
//! (`stats.target_splits`, `stats.corridor_splits`, `stats.rectangle_splits`), so the
//! test fails if a reasoning never fires. On larger grids with up to 10 agents (no exact
//! solver) every plan is valid and within `w * LB`. Hand-built instances show what each
//! split is for: a goal in a corridor, two agents crossing a long corridor with a bay,
//! and two agents crossing an open room at right angles. Expansion caps only, never the
//! clock.

use ecbs_serial::ecbs::{EcbsConfig, run};
use ecbs_serial::{HlHeuristic, Problem, Reasoning, shell};
use mapf_core::{Budget, Instance, Limit, Outcome, Solver, Stats};
use mapf_solvers::{Algo, SolverSpec};
use proptest::prelude::*;
use proptest::test_runner::{TestCaseError, TestRunner};
use std::cell::RefCell;
use std::sync::Arc;
use test_support::reference::ExactSolver;
use test_support::tiny::{Case, Endpoints, cases};

/// High-level expansions of a run on a solvable (or unknown) instance, and on one the
/// exact solver proved infeasible.
const CAP: u64 = 20_000;
const SMALL_CAP: u64 = 1_000;
const WS: [f64; 3] = [1.0, 1.5, 2.0];
/// The largest share of serial runs on solvable instances allowed to hit [`CAP`] (ECBS's
/// splitting is exponential on a few 3-agent shuffles, more of them on these corridor
/// maps: see ecbs-serial's properties), and of those that hit it with the reasoning on
/// but not off. The cases are drawn afresh on every run, so the shares are samples: on
/// the built maps about 4-6% of the runs hit the cap with the reasoning and without it,
/// and 1-2% with it only. The limits sit about three standard deviations above those
/// rates at 120 runs, far below what a reasoning that made searches explode would give.
const MAX_CAPPED_SHARE: f64 = 0.10;
const MAX_LOST_SHARE: f64 = 0.05;

/// Maps of at most 25 free cells with corridors (chains of cells with two neighbours),
/// dead-end pockets and narrow doors, where an agent's goal often lies on another's way.
const MAPS: &[&[&str]] = &[
    // two rooms joined by a corridor of two cells
    &["...@@", "...@@", "@.@@@", "@.@@@", "@...."],
    // a long corridor with one side pocket
    &["........", "@@@.@@@@"],
    // a dead-end pocket off a small room
    &["....", "....", "@.@@", "@.@@", "@.@@"],
    // a ring around a block, with a tail
    &["....", ".@@.", ".@@.", "....", "@@.@", "@@.@"],
    // a door in a wall
    &["..@..", "..@..", ".....", "..@..", "..@.."],
    // a snake
    &[".@...", ".@.@.", "...@.", "@@@@.", "....."],
    // a corridor with a bay in the middle
    &["@@.@@", ".....", "@@.@@", "@@.@@", "@...."],
    // two rooms joined by a corridor of four cells
    &["..@@@@..", "........", "..@@@@.."],
    // a ring of corridors, one with a bay
    &[".@@@.", ".....", ".@.@.", ".@@@.", "....."],
];

/// One of [`MAPS`] with 2 or 3 agents on distinct random starts and goals.
fn built_cases() -> impl Strategy<Value = Case> {
    (0..MAPS.len(), 2usize..=3)
        .prop_flat_map(|(m, k)| {
            let rows = MAPS[m];
            let free: Vec<(u32, u32)> = rows
                .iter()
                .enumerate()
                .flat_map(|(y, r)| r.chars().enumerate().filter(|c| c.1 == '.').map(move |(x, _)| (x as u32, y as u32)))
                .collect();
            (Just(m), Just(k), Just(free.clone()).prop_shuffle(), Just(free).prop_shuffle())
        })
        .prop_map(|(m, k, s, g)| {
            let agents: Vec<_> = (0..k).map(|i| (s[i], g[i])).collect();
            Case::from_rows(MAPS[m], &agents)
        })
}

/// What the property saw, printed at the end.
#[derive(Debug, Default)]
struct Tally {
    cases: u64,
    exact_solved: u64,
    exact_infeasible: u64,
    /// Serial runs with reasoning on, on solvable instances, and those that hit the cap.
    serial_runs: u64,
    serial_capped: u64,
    /// Runs that hit the cap with the reasoning off, those that hit it only with the
    /// reasoning on (lost), and only with it off (won).
    off_capped: u64,
    lost: u64,
    won: u64,
    /// Target and corridor splits over all serial runs with reasoning on, and the runs
    /// with one.
    target_splits: u64,
    runs_with_target_splits: u64,
    corridor_splits: u64,
    runs_with_corridor_splits: u64,
    /// DP-ECBS and PB-ECBS runs with reasoning on, on instances the exact solver solved,
    /// those of them solved, and the splits of all parallel runs (`stats.target_splits`,
    /// `stats.corridor_splits`).
    parallel_runs: u64,
    parallel_solved: u64,
    dp_target_splits: u64,
    pb_target_splits: u64,
    dp_corridor_splits: u64,
    pb_corridor_splits: u64,
    /// Rectangle splits of the serial runs, the runs with one, and the parallel runs'.
    rectangle_splits: u64,
    runs_with_rectangle_splits: u64,
    dp_rectangle_splits: u64,
    pb_rectangle_splits: u64,
    /// Checks that failed (the property stops at the first, so this stays 0 on a pass).
    false_results: u64,
}

fn fail<T>(msg: String) -> Result<T, TestCaseError> {
    Err(TestCaseError::fail(msg))
}

const OFF: Reasoning = Reasoning { target: false, corridor: false, rectangle: false, target_guard: false };
const TARGET: Reasoning = Reasoning { target: true, ..OFF };
const GUARDED: Reasoning = Reasoning { target: true, target_guard: true, ..OFF };
const CORRIDOR: Reasoning = Reasoning { corridor: true, ..OFF };
const BOTH: Reasoning = Reasoning { target: true, corridor: true, ..OFF };
const RECTANGLE: Reasoning = Reasoning { rectangle: true, ..OFF };
const ALL: Reasoning = Reasoning::ALL;

/// Serial ECBS with `reasoning`, through the shell's own expander: the outcome and its
/// stats (with the splits each reasoning made).
fn serial(inst: &Instance, w: f64, reasoning: Reasoning, cap: u64) -> (Outcome, Stats) {
    let budget = Budget::unlimited().with_expansions(cap);
    let mut stats = Stats::default();
    if let Some(o) = shell::precheck(inst, w, &budget) {
        return (o, stats);
    }
    let config = EcbsConfig { w, reasoning, ..EcbsConfig::default() };
    let mut ex = shell::expander(Arc::new(Problem::new(inst.clone(), w)), &config);
    let outcome = run(&mut ex, &budget, &mut stats);
    shell::add_counters(&mut stats, &ex);
    assert_eq!(stats.target_splits, ex.counters.target_splits, "the stats count the splits");
    assert_eq!(stats.corridor_splits, ex.counters.corridor_splits, "the stats count the splits");
    assert_eq!(stats.rectangle_splits, ex.counters.rectangle_splits, "the stats count the splits");
    assert!(reasoning.rectangle || stats.rectangle_splits == 0, "rectangle splits with the reasoning off");
    assert!(reasoning.target || stats.target_splits == 0, "target splits with the reasoning off");
    assert!(reasoning.corridor || stats.corridor_splits == 0, "corridor splits with the reasoning off");
    (outcome, stats)
}

/// `algo` on 2 threads with `reasoning` (PB-ECBS's parallel phase on every node).
fn parallel(algo: Algo, w: f64, reasoning: Reasoning) -> SolverSpec {
    SolverSpec {
        algo,
        w,
        threads: Some(2),
        target_reasoning: Some(reasoning.target),
        corridor_reasoning: Some(reasoning.corridor),
        rectangle_reasoning: Some(reasoning.rectangle),
        target_guard: Some(reasoning.target_guard),
        alpha: (algo == Algo::PbEcbs).then_some(1),
        ..SolverSpec::default()
    }
}

/// Checks one outcome against the exact optimum `opt` (`None`: infeasible).
fn check(
    inst: &Instance,
    what: &str,
    w: f64,
    outcome: &Outcome,
    lb: Option<u64>,
    opt: Option<u64>,
) -> Result<(), TestCaseError> {
    test_support::check_against_optimum(inst, w, outcome, lb, opt).or_else(|e| fail(format!("{what} w {w}: {e}")))
}

/// Every solver with `reasoning` against the exact solver on one instance.
fn check_case(case: &Case, reasoning: Reasoning, tally: &RefCell<Tally>) -> Result<(), TestCaseError> {
    let inst = case.instance();
    let opt = test_support::optimum(&inst).or_else(fail)?;
    let cap = if opt.is_some() { CAP } else { SMALL_CAP };
    {
        let mut t = tally.borrow_mut();
        t.cases += 1;
        t.exact_solved += u64::from(opt.is_some());
        t.exact_infeasible += u64::from(opt.is_none());
    }
    for w in WS {
        let (outcome, stats) = serial(&inst, w, reasoning, cap);
        check(&inst, "ecbs", w, &outcome, stats.lb, opt)?;
        let capped = matches!(outcome, Outcome::ResourceLimit(_));
        let off_capped = opt.is_some() && matches!(serial(&inst, w, OFF, cap).0, Outcome::ResourceLimit(_));
        for algo in [Algo::DpEcbs, Algo::PbEcbs] {
            let spec = parallel(algo, w, reasoning);
            let r = spec.build().expect("a valid spec").solve(&inst, &Budget::unlimited().with_expansions(cap));
            check(&inst, algo.name(), w, &r.outcome, r.stats.lb, opt)?;
            let mut t = tally.borrow_mut();
            if opt.is_some() {
                t.parallel_runs += 1;
                t.parallel_solved += u64::from(r.outcome.solution().is_some());
            }
            match algo {
                Algo::DpEcbs => {
                    t.dp_target_splits += r.stats.target_splits;
                    t.dp_corridor_splits += r.stats.corridor_splits;
                    t.dp_rectangle_splits += r.stats.rectangle_splits;
                }
                _ => {
                    t.pb_target_splits += r.stats.target_splits;
                    t.pb_corridor_splits += r.stats.corridor_splits;
                    t.pb_rectangle_splits += r.stats.rectangle_splits;
                }
            }
        }
        let mut t = tally.borrow_mut();
        t.target_splits += stats.target_splits;
        t.runs_with_target_splits += u64::from(stats.target_splits > 0);
        t.corridor_splits += stats.corridor_splits;
        t.runs_with_corridor_splits += u64::from(stats.corridor_splits > 0);
        t.rectangle_splits += stats.rectangle_splits;
        t.runs_with_rectangle_splits += u64::from(stats.rectangle_splits > 0);
        if opt.is_some() {
            t.serial_runs += 1;
            t.serial_capped += u64::from(capped);
            t.off_capped += u64::from(off_capped);
            t.lost += u64::from(capped && !off_capped);
            t.won += u64::from(off_capped && !capped);
        }
    }
    Ok(())
}

fn runner(cases: u32) -> TestRunner {
    test_support::fresh_runner(cases)
}

/// Runs [`check_case`] with `reasoning` on the cases `runner` draws from `strategy`, and asks each
/// solver for at least `min_splits.0` target splits when target reasoning is on,
/// `min_splits.1` corridor splits when corridor reasoning is and `min_splits.2` rectangle
/// splits when rectangle reasoning is.
fn check_all(
    name: &str,
    strategy: impl Strategy<Value = Case>,
    mut runner: TestRunner,
    reasoning: Reasoning,
    min_splits: (u64, u64, u64),
) {
    let tally = RefCell::new(Tally::default());
    let result = runner.run(&strategy, |case| check_case(&case, reasoning, &tally));
    let mut t = tally.into_inner();
    t.false_results = u64::from(result.is_err());
    test_support::settle(&format!("{reasoning:?}, {name}"), &t, result);
    assert!(t.exact_solved * 2 >= t.cases, "mostly solvable cases: {t:?}");
    let target = [("ecbs", t.target_splits), ("dp-ecbs", t.dp_target_splits), ("pb-ecbs", t.pb_target_splits)];
    let corridor = [("ecbs", t.corridor_splits), ("dp-ecbs", t.dp_corridor_splits), ("pb-ecbs", t.pb_corridor_splits)];
    let rectangle =
        [("ecbs", t.rectangle_splits), ("dp-ecbs", t.dp_rectangle_splits), ("pb-ecbs", t.pb_rectangle_splits)];
    let wanted = [
        (reasoning.target, "target", target, min_splits.0),
        (reasoning.corridor, "corridor", corridor, min_splits.1),
        (reasoning.rectangle, "rectangle", rectangle, min_splits.2),
    ];
    for (on, what, splits, min) in wanted {
        for (solver, n) in splits.into_iter().filter(|_| on) {
            assert!(n >= min, "{what} reasoning fired {n} times in {solver}: {t:?}");
        }
    }
    let unsolved = (t.parallel_runs - t.parallel_solved) as f64 / t.parallel_runs.max(1) as f64;
    assert!(
        unsolved <= MAX_CAPPED_SHARE,
        "{} of {} parallel runs on solvable instances unsolved: {t:?}",
        t.parallel_runs - t.parallel_solved,
        t.parallel_runs
    );
    let share = t.serial_capped as f64 / t.serial_runs.max(1) as f64;
    assert!(share <= MAX_CAPPED_SHARE, "{} of {} runs hit the cap: {t:?}", t.serial_capped, t.serial_runs);
    let lost = t.lost as f64 / t.serial_runs.max(1) as f64;
    assert!(lost <= MAX_LOST_SHARE, "{} of {} runs hit the cap only with the reasoning: {t:?}", t.lost, t.serial_runs);
}

/// Maps with corridors, pockets and goals in the way.
#[test]
fn target_reasoning_keeps_the_bounds_on_corridor_maps() {
    check_all("built maps", built_cases(), runner(200), TARGET, (100, 0, 0));
}

/// Random tiny maps, 1-3 agents anywhere (some infeasible).
#[test]
fn target_reasoning_keeps_the_bounds_on_random_tiny_maps() {
    check_all("random tiny maps", cases(2..=5, 0.8, 1..=3, false), runner(200), TARGET, (10, 0, 0));
}

/// The target split with its guard of the goal (every other agent kept off it), on the
/// maps with corridors and pockets and on random tiny maps.
#[test]
fn the_guarded_target_split_keeps_the_bounds() {
    check_all("built maps", built_cases(), runner(150), GUARDED, (50, 0, 0));
    check_all("random tiny maps", cases(2..=5, 0.8, 1..=3, false), runner(100), GUARDED, (5, 0, 0));
}

/// Corridor reasoning alone on the maps with corridors.
#[test]
fn corridor_reasoning_keeps_the_bounds_on_corridor_maps() {
    check_all("built maps", built_cases(), runner(200), CORRIDOR, (0, 20, 0));
}

/// Both reasonings on the maps with corridors and on random tiny maps.
#[test]
fn target_and_corridor_reasoning_keep_the_bounds() {
    check_all("built maps", built_cases(), runner(150), BOTH, (50, 20, 0));
    // corridors are rare on random tiny maps: the split fires in a few runs, or none
    check_all("random tiny maps", cases(2..=5, 0.8, 1..=3, false), runner(100), BOTH, (10, 0, 0));
}

/// DP-ECBS's default portfolio on 2 and 3 threads (no reasoning flag given: the odd
/// threads split with all three reasonings, thread 0 with none) on the maps with
/// corridors: every plan valid and within the bounds against the exact optimum, no
/// solvable case `Infeasible`, the helpers' splits fire, and a single thread (serial
/// ECBS's search) makes none.
#[test]
fn the_portfolio_helpers_reasoning_keeps_the_bounds() {
    #[derive(Debug, Default)]
    struct Tally {
        runs: u64,
        solved: u64,
        reasoning_splits: u64,
        one_thread_reasoning_splits: u64,
    }
    let split_count = |s: &Stats| s.target_splits + s.corridor_splits + s.rectangle_splits;
    let tally = RefCell::new(Tally::default());
    let result = runner(120).run(&built_cases(), |case| {
        let inst = case.instance();
        let opt = test_support::optimum(&inst).or_else(fail)?;
        let cap = if opt.is_some() { CAP } else { SMALL_CAP };
        for w in WS {
            for threads in [1, 2, 3] {
                let spec = SolverSpec { algo: Algo::DpEcbs, w, threads: Some(threads), ..SolverSpec::default() };
                let r = spec.build().expect("a valid spec").solve(&inst, &Budget::unlimited().with_expansions(cap));
                check(&inst, &format!("dp-ecbs, {threads} threads"), w, &r.outcome, r.stats.lb, opt)?;
                let mut t = tally.borrow_mut();
                if threads == 1 {
                    t.one_thread_reasoning_splits += split_count(&r.stats);
                } else {
                    t.runs += 1;
                    t.solved += u64::from(r.outcome.solution().is_some());
                    t.reasoning_splits += split_count(&r.stats);
                }
            }
        }
        Ok(())
    });
    let t = tally.into_inner();
    test_support::settle("the portfolio's reasoning helpers, built maps", &t, result);
    assert!(t.solved * 10 >= t.runs * 7, "the portfolio solves most runs: {t:?}");
    assert!(t.reasoning_splits >= 50, "the helpers' reasoning fired {} times: {t:?}", t.reasoning_splits);
    assert_eq!(t.one_thread_reasoning_splits, 0, "one thread is serial ECBS's plain split: {t:?}");
}

/// Serial ECBS on `inst` with the reasoning off and with `reasoning`, each plan checked
/// against its own LB: the stats of both. With the reasoning on it must solve; off, it
/// may hit [`CAP`] with `w = 1`.
fn off_and_on(inst: &Instance, w: f64, reasoning: Reasoning) -> (Stats, Stats) {
    let (off, off_stats) = serial(inst, w, OFF, CAP);
    let (on, on_stats) = serial(inst, w, reasoning, CAP);
    let lb = on_stats.lb.unwrap_or_else(|| panic!("w {w}: not solved with the reasoning: {on:?}"));
    check(inst, "on", w, &on, Some(lb), Some(lb)).unwrap();
    match off_stats.lb {
        Some(lb) => check(inst, "off", w, &off, Some(lb), Some(lb)).unwrap(),
        None => assert!(w == 1.0 && matches!(off, Outcome::ResourceLimit(Limit::Expansions)), "w {w}: {off:?}"),
    }
    (off_stats, on_stats)
}

/// Small open grids (4x4 to 5x5, a blocked cell or none) where agent 0 crosses from the
/// left column to the right and agent 1 from the top row to the bottom, both starting
/// `d` cells from the corner where their lanes cross (so that straight paths meet), the
/// whole mirrored at random and with a third agent anywhere half the time.
fn crossing_cases() -> impl Strategy<Value = Case> {
    (4u32..=5, any::<u64>()).prop_map(|(n, seed)| {
        let mut r = seed;
        let mut next = |m: u32| {
            r = r.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            ((r >> 33) % m as u64) as u32
        };
        let d = 1 + next(n - 2);
        let (y1, x1) = (d + next(n - 1 - d), d + next(n - d));
        let (fx, fy) = (next(2) == 1, next(2) == 1);
        let flip = |(x, y): (u32, u32)| (if fx { n - 1 - x } else { x }, if fy { n - 1 - y } else { y });
        let mut agents = vec![(flip((0, d)), flip((n - 1, y1))), (flip((d, 0)), flip((x1, n - 1)))];
        let mut rows: Vec<Vec<u8>> = vec![vec![b'.'; n as usize]; n as usize];
        let used = |c: (u32, u32), agents: &[Endpoints]| agents.iter().any(|&(s, g)| s == c || g == c);
        if next(2) == 1 {
            let c = (next(n), next(n));
            if !used(c, &agents) {
                rows[c.1 as usize][c.0 as usize] = b'@';
            }
        }
        if next(2) == 1 {
            let free = |c: (u32, u32)| rows[c.1 as usize][c.0 as usize] == b'.';
            let (s, g) = ((next(n), next(n)), (next(n), next(n)));
            if free(s) && free(g) && !used(s, &agents) && !used(g, &agents) && s != g {
                agents.push((s, g));
            }
        }
        let rows: Vec<String> = rows.into_iter().map(|r| String::from_utf8(r).unwrap()).collect();
        let rows: Vec<&str> = rows.iter().map(String::as_str).collect();
        Case::from_rows(&rows, &agents)
    })
}

/// Rectangle reasoning alone on crossing lanes, and with the other two on the maps with
/// corridors and random tiny maps.
#[test]
fn rectangle_reasoning_keeps_the_bounds() {
    check_all("crossing lanes", crossing_cases(), runner(60), RECTANGLE, (0, 0, 20));
    check_all("crossing lanes", crossing_cases(), runner(30), ALL, (0, 0, 5));
    // 40 cases fire the corridor split about 2-5 times and a fresh sample now and then
    // once: a fixed sample (the corridor tests above draw 200 fresh ones)
    check_all("built maps", built_cases(), test_support::seeded_runner(40, 7), ALL, (5, 2, 0));
}

/// Two agents cross an open 9x9 room at right angles, agent 0 from (0, 4) to (8, 7) and
/// agent 1 from (4, 0) to (7, 8): every shortest path of agent 0 crosses the rectangle
/// (4, 4)-(7, 7) from left to right, every one of agent 1 from top to bottom, both
/// four steps after their start, so every pair of them meets in it at the same time. With w = 1 the plain split tries the cells of the
/// rectangle one by one before either agent's bound rises; the rectangle split moves one
/// agent's crossing past the other's at once.
#[test]
fn crossing_an_open_room_takes_the_rectangle_split() {
    let rows = ["........."; 9];
    let case = Case::from_rows(&rows, &[((0, 4), (8, 7)), ((4, 0), (7, 8))]);
    let inst = case.instance();
    for w in WS {
        let (off_stats, on_stats) = off_and_on(&inst, w, RECTANGLE);
        let (n_off, n_on) = (off_stats.hl_expanded, on_stats.hl_expanded);
        eprintln!(
            "open room crossing, w {w}: {n_off} expansions off, {n_on} on ({} rectangle splits)",
            on_stats.rectangle_splits
        );
        assert!(n_on <= n_off, "w {w}: {n_on} expansions on, {n_off} off");
        if w == 1.0 {
            assert!(on_stats.rectangle_splits >= 1, "w {w}: no rectangle split");
            assert!(n_on * 10 <= n_off, "w {w}: {n_on} expansions on, {n_off} off");
        }
    }
}

/// The target split on the instance it is made for: agent 1's goal is in the middle of
/// the corridor agent 0 must cross, and agent 1 gets there first. Without the reasoning
/// the plain split repeats for the time steps agent 0 could pass at; with it, a split
/// closes the goal for agent 0 from then on and the other child delays agent 1. Both
/// solve within the bounds, and the reasoning needs no more expansions.
#[test]
fn a_goal_in_a_corridor_takes_the_target_split() {
    let case = Case::from_rows(&["@@@.@@@", "......."], &[((0, 1), (6, 1)), ((2, 1), (3, 1))]);
    let inst = case.instance();
    let opt = ExactSolver.solve(&inst, &Budget::unlimited()).stats.soc;
    for w in WS {
        let (off, off_stats) = serial(&inst, w, OFF, CAP);
        let (on, on_stats) = serial(&inst, w, TARGET, CAP);
        check(&inst, "ecbs off", w, &off, off_stats.lb, opt).unwrap();
        check(&inst, "ecbs on", w, &on, on_stats.lb, opt).unwrap();
        assert!(on_stats.target_splits >= 1, "w {w}: no target split");
        assert!(on_stats.soc.is_some() && off_stats.soc.is_some());
        assert!(on_stats.hl_expanded <= off_stats.hl_expanded, "w {w}: {on_stats:?} vs {off_stats:?}");
        eprintln!("corridor goal, w {w}: {} expansions off, {} on", off_stats.hl_expanded, on_stats.hl_expanded);
    }
}

/// What the larger-grid property saw.
#[derive(Debug, Default)]
struct LargeTally {
    runs: u64,
    solved: u64,
    /// Runs solved with the reasoning off (serial only, for comparison).
    off_solved: u64,
    serial_runs: u64,
    target_splits: u64,
    corridor_splits: u64,
    rectangle_splits: u64,
}

/// 6x6 to 8x8 grids with up to 10 agents (no exact solver at this size): every plan of
/// every solver with all three reasonings on is valid with `SOC <= w * LB`, the serial run
/// repeats exactly, and a run never ends `Infeasible` where the reasoning off solves.
#[test]
fn reasoning_keeps_plans_valid_and_bounded_with_more_agents() {
    let tally = RefCell::new(LargeTally::default());
    // a fixed sample: the share solved is checked against a threshold that fresh samples
    // of 40 straddle now and then (89% on one)
    let result = test_support::seeded_runner(40, 8).run(&cases(6..=8, 0.75, 2..=10, true), |case| {
        let inst = case.instance();
        for w in [1.2, 2.0] {
            let (outcome, stats) = serial(&inst, w, ALL, CAP);
            let (again, again_stats) = serial(&inst, w, ALL, CAP);
            if outcome.solution() != again.solution() || stats.hl_expanded != again_stats.hl_expanded {
                return fail(format!("w {w}: two serial runs differ"));
            }
            let (off, _) = serial(&inst, w, OFF, CAP);
            let mut runs = vec![("ecbs", outcome, stats.lb)];
            for algo in [Algo::DpEcbs, Algo::PbEcbs] {
                let spec = parallel(algo, w, ALL);
                let r = spec.build().expect("a valid spec").solve(&inst, &Budget::unlimited().with_expansions(CAP));
                runs.push((algo.name(), r.outcome, r.stats.lb));
            }
            for (what, outcome, lb) in &runs {
                if off.solution().is_some() && matches!(outcome, Outcome::Infeasible(_)) {
                    return fail(format!("{what} w {w}: Infeasible, but ECBS without the reasoning solves it"));
                }
                match outcome {
                    // no OPT at this size: the bound against the run's own LB
                    Outcome::Solved(_) => {
                        let Some(lb) = *lb else { return fail(format!("{what} w {w}: solved without a lower bound")) };
                        check(&inst, what, w, outcome, Some(lb), Some(lb))?
                    }
                    Outcome::Infeasible(_) | Outcome::ResourceLimit(Limit::Expansions) => {}
                    other => return fail(format!("{what} w {w}: unexpected outcome {other:?}")),
                }
                let mut t = tally.borrow_mut();
                t.runs += 1;
                t.solved += u64::from(outcome.solution().is_some());
            }
            let mut t = tally.borrow_mut();
            t.serial_runs += 1;
            t.off_solved += u64::from(off.solution().is_some());
            t.target_splits += stats.target_splits;
            t.corridor_splits += stats.corridor_splits;
            t.rectangle_splits += stats.rectangle_splits;
        }
        Ok(())
    });
    let t = tally.into_inner();
    test_support::settle("all three reasonings, larger grids", &t, result);
    assert!(t.solved * 10 >= t.runs * 9, "most runs solve: {t:?}");
    assert!(t.target_splits > 0, "target reasoning never fired: {t:?}");
    assert!(t.corridor_splits > 0, "corridor reasoning never fired: {t:?}");
    assert!(t.rectangle_splits > 0, "rectangle reasoning never fired: {t:?}");
}

/// Two agents cross a corridor one cell wide and 13 cells long between two rooms, each
/// to the other's side, with a bay near one end (and, the second time, without one).
/// Optimally one agent waits in the bay or a room while the other passes. The plain
/// split puts one vertex or edge constraint on each agent per time step they could meet
/// at, so with w = 1 the tree grows exponentially with the corridor's length (without
/// the bay it passes 20000 expansions); the corridor split sends one agent through
/// first in one split. Every plan is valid and within the bounds, and the reasoning
/// needs far fewer expansions with w = 1 and no more with w > 1, where FOCAL finds the
/// waiting plan at once.
#[test]
fn a_swap_in_a_long_corridor_takes_the_corridor_split() {
    let with_bay = ["..@@@@@@@@@@@@@..", ".................", "..@@.@@@@@@@@@@.."];
    let without = ["..@@@@@@@@@@@@@..", ".................", "..@@@@@@@@@@@@@.."];
    for rows in [with_bay, without] {
        let case = Case::from_rows(&rows, &[((0, 1), (16, 1)), ((16, 1), (0, 1))]);
        let inst = case.instance();
        for w in WS {
            let (off_stats, on_stats) = off_and_on(&inst, w, CORRIDOR);
            assert!(on_stats.corridor_splits >= 1, "w {w}: no corridor split");
            let (n_off, n_on) = (off_stats.hl_expanded, on_stats.hl_expanded);
            eprintln!("corridor swap {}, w {w}: {n_off} expansions off, {n_on} on", rows[2]);
            assert!(n_on <= n_off, "w {w}: {n_on} expansions on, {n_off} off");
            if w == 1.0 {
                assert!(n_on * 100 <= n_off, "w {w}: {n_on} expansions on, {n_off} off");
            }
        }
    }
}

/// Agent 1's goal is in the middle of the 13-cell corridor agent 0 must cross, and
/// agent 1 comes from the far side: optimally it waits in its room until agent 0 is
/// through. The plain split and the target split (which only speaks of agent 1 resting
/// on its goal) make one split per time step of that wait, and with w = 1 pass 20000
/// expansions; the corridor-target split says at once that agent 1 arrives after agent
/// 0 has left the corridor, or agent 0 keeps off its exit until it could go round.
#[test]
fn a_goal_inside_a_corridor_takes_the_corridor_target_split() {
    let rows = ["..@@@@@@@@@@@@@..", ".................", "..@@@@@@@@@@@@@.."];
    let case = Case::from_rows(&rows, &[((0, 1), (16, 1)), ((16, 1), (8, 1))]);
    let inst = case.instance();
    for w in WS {
        let runs = [OFF, TARGET, CORRIDOR, BOTH].map(|r| serial(&inst, w, r, CAP));
        for (r, (outcome, stats)) in [OFF, TARGET, CORRIDOR, BOTH].iter().zip(&runs) {
            match stats.lb {
                Some(lb) => check(&inst, "ecbs", w, outcome, Some(lb), Some(lb)).unwrap(),
                None => assert!(
                    !r.corridor && w == 1.0 && matches!(outcome, Outcome::ResourceLimit(Limit::Expansions)),
                    "w {w}, {r:?}: {outcome:?}"
                ),
            }
        }
        let n = runs.each_ref().map(|(_, s)| s.hl_expanded);
        eprintln!("goal inside a corridor, w {w}: expansions off, target, corridor, both: {n:?}");
        let [(_, off), (_, target), (_, corridor), (_, both)] = &runs;
        assert!(corridor.corridor_splits >= 1 && both.corridor_splits >= 1, "w {w}: no corridor split");
        assert!(corridor.hl_expanded <= off.hl_expanded && both.hl_expanded <= target.hl_expanded, "w {w}: {n:?}");
        if w == 1.0 {
            assert!(corridor.hl_expanded * 100 <= off.hl_expanded, "w {w}: {n:?}");
            assert!(both.hl_expanded * 100 <= target.hl_expanded, "w {w}: {n:?}");
        }
    }
}

/// A root of serial ECBS at w = 1 evaluated with a heuristic: its plain lower bound, the
/// bound with the heuristic, and the pair searches that took.
struct EvaluatedRoot {
    plain: u64,
    lb: u64,
    pair_searches: u64,
}

/// `inst`'s root evaluated with heuristic `h` (`None` when no root is built).
fn evaluated_root(inst: &Instance, h: HlHeuristic) -> Option<EvaluatedRoot> {
    let config = EcbsConfig { w: 1.0, heuristic: h, ..EcbsConfig::default() };
    let mut ex = shell::expander(Arc::new(Problem::new(inst.clone(), 1.0)), &config);
    let budget = Budget::unlimited();
    let mut root = ex.root(&budget).ok()?;
    let plain = root.lb;
    ex.evaluate_root(&mut root, &budget);
    Some(EvaluatedRoot { plain, lb: root.lb, pair_searches: ex.hl.counters.pair_searches })
}

/// The high-level heuristics (docs/design.md section 2.10), CG, WDG and WDG over every
/// pair, on the maps with corridors and on random tiny maps, against the exact solver:
/// every plan of serial ECBS, serial EECBS and DP-EECBS on 2 threads with
/// `--hl-heuristic cg`, `wdg` or `wdg-all` (the
/// reasonings on for every other case, as the pair searches always have them) is valid
/// with `LB <= OPT` and `SOC <= w * LB`, no solvable instance ends `Infeasible`, and the
/// root's lower bound with the heuristic, which is at least the plain one, is at most
/// OPT, and WDG over every pair's is at least WDG's. The test fails if the heuristics
/// never raise a root's bound above the plain one, or if WDG over every pair never
/// searches a pair that WDG leaves out.
#[test]
fn the_high_level_heuristics_keep_the_bounds() {
    #[derive(Debug, Default)]
    struct Tally {
        cases: u64,
        runs: u64,
        solved: u64,
        /// Roots whose bound the heuristic raised, per heuristic (cg, wdg, wdg-all),
        /// and the total it added.
        raised: [u64; 3],
        added: [u64; 3],
    }
    let tally = RefCell::new(Tally::default());
    let heuristics = [HlHeuristic::Cg, HlHeuristic::Wdg, HlHeuristic::WdgAll];
    let check_case = |case: Case| {
        let inst = case.instance();
        let opt = test_support::optimum(&inst).or_else(fail)?;
        let cap = if opt.is_some() { CAP } else { SMALL_CAP };
        let reasoning = if tally.borrow().cases % 2 == 0 { ALL } else { OFF };
        tally.borrow_mut().cases += 1;
        let mut root_lbs = [0u64; 3];
        for (i, h) in heuristics.into_iter().enumerate() {
            for w in WS {
                for (algo, threads) in [(Algo::Ecbs, 1), (Algo::Eecbs, 1), (Algo::DpEecbs, 2)] {
                    let spec = SolverSpec {
                        algo,
                        w,
                        threads: Some(threads),
                        hl_heuristic: Some(h),
                        target_reasoning: Some(reasoning.target),
                        corridor_reasoning: Some(reasoning.corridor),
                        rectangle_reasoning: Some(reasoning.rectangle),
                        ..SolverSpec::default()
                    };
                    let r = spec.build().expect("a valid spec").solve(&inst, &Budget::unlimited().with_expansions(cap));
                    check(&inst, &format!("{algo} --hl-heuristic {}", h.name()), w, &r.outcome, r.stats.lb, opt)?;
                    let mut t = tally.borrow_mut();
                    t.runs += 1;
                    t.solved += u64::from(r.outcome.solution().is_some());
                }
            }
            let Some(opt) = opt else { continue };
            if shell::precheck(&inst, 1.0, &Budget::unlimited()).is_some() {
                continue;
            }
            let Some(root) = evaluated_root(&inst, h) else { continue };
            let (plain, lb) = (root.plain, root.lb);
            if lb < plain || lb > opt {
                return fail(format!("{h:?}: root LB {lb} against plain {plain} and OPT {opt}"));
            }
            root_lbs[i] = lb;
            if h == HlHeuristic::WdgAll && lb < root_lbs[1] {
                return fail(format!("wdg-all's root LB {lb} below wdg's {}", root_lbs[1]));
            }
            let mut t = tally.borrow_mut();
            t.raised[i] += u64::from(lb > plain);
            t.added[i] += lb - plain;
        }
        Ok(())
    };
    let mut result = runner(30).run(&built_cases(), check_case);
    if result.is_ok() {
        result = runner(20).run(&cases(2..=5, 0.8, 1..=3, false), check_case);
    }
    let t = tally.into_inner();
    test_support::settle("high-level heuristics", &t, result);
    assert!(t.solved * 10 >= t.runs * 7, "most runs solved: {t:?}");
    assert!(t.raised.iter().all(|&n| n >= 3), "a heuristic that never raises a root: {t:?}");
}

/// WDG over every pair against WDG on the roots of a fixed sample of the same cases: its
/// bound is never lower, and it searches pairs that WDG leaves out (those without a
/// cardinal conflict). On these tiny roots those pairs never raise the bound; where they
/// do, deeper in larger trees, docs/experiment-results.md section 30 measures.
#[test]
fn wdg_over_every_pair_searches_more_pairs_and_bounds_no_lower() {
    #[derive(Debug, Default)]
    struct Tally {
        roots: u64,
        more_pairs: u64,
    }
    let tally = RefCell::new(Tally::default());
    let check_case = |case: Case| {
        let inst = case.instance();
        if shell::precheck(&inst, 1.0, &Budget::unlimited()).is_some() {
            return Ok(());
        }
        let mut roots = Vec::new();
        for h in [HlHeuristic::Wdg, HlHeuristic::WdgAll] {
            let Some(root) = evaluated_root(&inst, h) else { return Ok(()) };
            roots.push((root.lb, root.pair_searches));
        }
        let [(wdg, wdg_pairs), (all, all_pairs)] = roots[..] else { unreachable!() };
        if all < wdg || all_pairs < wdg_pairs {
            return fail(format!(
                "wdg-all: LB {all} and {all_pairs} pair searches against wdg's {wdg} and {wdg_pairs}"
            ));
        }
        let mut t = tally.borrow_mut();
        t.roots += 1;
        t.more_pairs += u64::from(all_pairs > wdg_pairs);
        Ok(())
    };
    let mut result = test_support::seeded_runner(300, 19).run(&built_cases(), check_case);
    if result.is_ok() {
        result = test_support::seeded_runner(300, 19).run(&cases(2..=6, 0.8, 1..=3, false), check_case);
    }
    let t = tally.into_inner();
    test_support::settle("wdg over every pair", &t, result);
    assert!(t.more_pairs >= 10, "wdg-all searches no pair that wdg leaves out: {t:?}");
}

/// Two agents that must pass each other in a corridor with one bay: the plain root
/// bound is the sum of their distances, and WDG's pair search finds how much the pass
/// costs, so its root bound is the optimum; CG adds 1 for the cardinal conflict.
#[test]
fn a_pass_in_a_corridor_raises_the_root_bound() {
    let rows = ["@@@.@@@", "......."];
    let case = Case::from_rows(&rows, &[((0, 1), (6, 1)), ((6, 1), (0, 1))]);
    let inst = case.instance();
    let opt = test_support::optimum(&inst).unwrap().expect("solvable");
    let mut bounds = Vec::new();
    for h in HlHeuristic::ALL {
        bounds.push(evaluated_root(&inst, h).expect("a root").lb);
    }
    assert_eq!(bounds[0], 12, "the sum of distances");
    assert_eq!(bounds[1], 13, "one cardinal conflict");
    assert_eq!(bounds[2], opt, "the pair's optimum: {bounds:?}");
    assert_eq!(bounds[3], opt, "wdg-all searches the same pair: {bounds:?}");
    assert!(opt > 13);
}

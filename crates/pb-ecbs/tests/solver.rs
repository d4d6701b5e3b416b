//! PB-ECBS as a solver (docs/design.md sections 1-4): with the phase off it is exactly
//! serial ECBS (the same loop); with it on, at 1 thread it is as valid and as bounded as
//! serial ECBS with bypass, every thread count gives the same result, budgets end runs
//! cleanly, and real MovingAI instances are solved (the vendored `data/benchmarks/`; a
//! missing file fails the test).
//! Expansion caps only, never the clock.

use ecbs_serial::{Ecbs, EcbsConfig};
use mapf_core::generate::{random_instance, random_map};
use mapf_core::movingai::load_instance;
use mapf_core::{Budget, Cell, Grid, Instance, Limit, Outcome, SolveReport, Solver, Status};
use pb_ecbs::{DEFAULT_GREED, PbConfig, PbEcbs, RootOrder};
use proptest::prelude::*;
use proptest::test_runner::{Config, TestRunner};
use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use test_support::{bench_path, check_solved, full_bench_path};

const CAP: u64 = 3_000;

fn config(w: f64, threads: usize) -> PbConfig {
    PbConfig { ecbs: EcbsConfig { w, ..PbConfig::default().ecbs }, threads, alpha: 1, batch: 4, ..PbConfig::default() }
}

/// What two runs must agree on: status, SOC, LB, expansions and the paths.
type RunKey = (Option<Status>, Option<u64>, Option<u64>, u64, Option<Vec<Vec<Cell>>>);

fn key(r: &SolveReport) -> RunKey {
    (r.stats.status, r.stats.soc, r.stats.lb, r.stats.hl_expanded, r.outcome.solution().map(|s| s.paths.clone()))
}

/// Random maps of 6x6 to 10x10 with 10-25% obstacles and 2 to 16 agents.
fn small_instances() -> impl Strategy<Value = Instance> {
    (6u32..=10, 6u32..=10, 0.1f64..0.25, 2usize..=16, any::<u64>()).prop_filter_map(
        "no room for the agents",
        |(w, h, ratio, k, seed)| {
            let grid = Arc::new(random_map(w, h, ratio, seed).ok()?);
            random_instance(grid, "small.map", k, seed).ok()
        },
    )
}

#[test]
fn phase_off_is_exactly_serial_ecbs() {
    let mut runner = TestRunner::new(Config { cases: 60, failure_persistence: None, ..Config::default() });
    // Runs on two threads whose searches outnumber serial ECBS's: the second child's
    // search ran beside a first child adopted by bypass.
    let wasted = std::cell::Cell::new(0u32);
    runner
        .run(&small_instances(), |inst| {
            let budget = Budget::unlimited().with_expansions(CAP);
            for (w, ll_greed) in [(1.0, 0), (1.5, 0), (1.5, DEFAULT_GREED)] {
                let ecbs = EcbsConfig { w, ll_greed, ..EcbsConfig::default() };
                let serial = Ecbs::new(ecbs.clone()).solve(&inst, &budget);
                for threads in [1, 2] {
                    let off = PbConfig {
                        ecbs: ecbs.clone(),
                        alpha: usize::MAX,
                        root_effort_cap: None,
                        root_batch: 1,
                        root_order: RootOrder::Index,
                        root_penalty: 0,
                        root_safe: 0,
                        ..config(w, threads)
                    };
                    let pb = PbEcbs::new(off).solve(&inst, &budget);
                    prop_assert_eq!(key(&pb), key(&serial), "w {}, greed {}, {} threads", w, ll_greed, threads);
                    // On two threads both children of a split are planned at once, also when
                    // the first is adopted by bypass and the serial search skips the second.
                    if threads == 1 {
                        prop_assert_eq!(pb.stats.ll_expanded, serial.stats.ll_expanded);
                    } else {
                        prop_assert!(pb.stats.ll_expanded >= serial.stats.ll_expanded);
                        prop_assert!(pb.stats.ll_searches >= serial.stats.ll_searches);
                        wasted.set(wasted.get() + u32::from(pb.stats.ll_searches > serial.stats.ll_searches));
                    }
                }
            }
            Ok(())
        })
        .unwrap();
    assert!(wasted.get() > 0, "the two children of a split were never planned at once");
}

/// The root order is wired through: with the phase off and a serial root, shortest
/// first gives valid, bounded plans, and on some instances other ones than index order.
#[test]
fn shortest_first_root_is_valid_and_differs_from_index_order() {
    let mut runner = TestRunner::new(Config { cases: 40, failure_persistence: None, ..Config::default() });
    let differs = std::cell::Cell::new(0u32);
    runner
        .run(&small_instances(), |inst| {
            let budget = Budget::unlimited().with_expansions(CAP);
            let run = |root_order| {
                let c = PbConfig { alpha: usize::MAX, root_batch: 1, root_order, ..config(1.5, 1) };
                PbEcbs::new(c).solve(&inst, &budget)
            };
            let (index, shortest) = (run(RootOrder::Index), run(RootOrder::Shortest));
            if shortest.outcome.solution().is_some() {
                check_solved(&inst, 1.5, &shortest).map_err(TestCaseError::fail)?;
            }
            differs.set(differs.get() + u32::from(key(&index) != key(&shortest)));
            Ok(())
        })
        .unwrap();
    assert!(differs.get() > 0, "the root order never changed a plan");
}

#[test]
fn one_thread_is_as_valid_and_bounded_as_serial_ecbs_and_threads_agree() {
    let mut runner = TestRunner::new(Config { cases: 80, failure_persistence: None, ..Config::default() });
    // (solved by both, only by PB-ECBS, only by serial ECBS, paths adopted by the phase)
    let tally = std::cell::Cell::new((0u64, 0u64, 0u64, 0u64));
    runner
        .run(&small_instances(), |inst| {
            let budget = Budget::unlimited().with_expansions(CAP);
            for w in [1.2, 2.0] {
                let serial = Ecbs::new(EcbsConfig { w, ..EcbsConfig::default() }).solve(&inst, &budget);
                let mut one = PbEcbs::new(config(w, 1));
                let r = one.solve(&inst, &budget);
                let (mut both, mut pb_only, mut serial_only, mut adopted) = tally.get();
                adopted += r.stats.pb.as_ref().map_or(0, |c| c.accepted);
                for threads in [2, 3] {
                    let other = PbEcbs::new(config(w, threads)).solve(&inst, &budget);
                    prop_assert_eq!(key(&other), key(&r), "w {}: {} threads differ from 1", w, threads);
                }
                match (serial.outcome.solution().is_some(), r.outcome.solution().is_some()) {
                    (true, true) => both += 1,
                    (false, true) => pb_only += 1,
                    (true, false) => serial_only += 1,
                    (false, false) => {}
                }
                tally.set((both, pb_only, serial_only, adopted));
                if serial.outcome.solution().is_some() {
                    check_solved(&inst, w, &serial).map_err(TestCaseError::fail)?;
                }
                if r.outcome.solution().is_some() {
                    check_solved(&inst, w, &r).map_err(|e| TestCaseError::fail(format!("w {w}: {e}")))?;
                }
                prop_assert!(
                    !matches!(r.outcome, Outcome::Infeasible(_)) || matches!(serial.outcome, Outcome::Infeasible(_)),
                    "PB-ECBS says infeasible, serial ECBS does not"
                );
            }
            Ok(())
        })
        .unwrap();
    let (both, pb_only, serial_only, adopted) = tally.get();
    eprintln!("solved by both {both}, only PB-ECBS {pb_only}, only serial {serial_only}; {adopted} paths adopted");
    assert!(adopted > 0);
    assert!(serial_only <= both / 20, "PB-ECBS fails where serial ECBS succeeds too often");
}

/// `min_yield`: with 0 every node with `>= alpha` conflicts runs the phase (the paper's
/// rule); with 1 the first phase that rejects a candidate is the last, and the nodes
/// after it skip the phase. Either way the plan is valid and bounded.
#[test]
fn phases_stop_once_they_stop_paying() {
    let mut runner = TestRunner::new(Config { cases: 60, failure_persistence: None, ..Config::default() });
    let seen = std::cell::Cell::new((0u64, 0u64));
    runner
        .run(&small_instances(), |inst| {
            let budget = Budget::unlimited().with_expansions(CAP);
            for min_yield in [0.0, 1.0] {
                let mut pb = PbEcbs::new(PbConfig { min_yield, ..config(2.0, 2) });
                let r = pb.solve(&inst, &budget);
                if r.outcome.solution().is_some() {
                    check_solved(&inst, 2.0, &r).map_err(|e| TestCaseError::fail(format!("{min_yield}: {e}")))?;
                }
                let Some(c) = &r.stats.pb else { continue };
                let (mut strict, mut skipped) = seen.get();
                if min_yield == 0.0 {
                    prop_assert_eq!(c.skipped, 0);
                } else if c.skipped > 0 {
                    // Skipping starts only after a phase that rejected a candidate.
                    prop_assert!(c.accepted < c.searches, "{:?}", c);
                    skipped += c.skipped;
                    strict += 1;
                }
                seen.set((strict, skipped));
            }
            Ok(())
        })
        .unwrap();
    let (runs, skipped) = seen.get();
    assert!(runs > 0 && skipped > 0, "no run skipped a phase ({runs} runs, {skipped} skips)");
}

/// The group repair, forced on every node whose search did not remove a conflict since
/// the node before (`repair_window = 1`), with groups of 1, 2 and 8: every plan is valid
/// and within the bound, the result is the same on 1 and 2 threads, and it solves what
/// the search without repair solves (or nearly: a repaired node leads the search
/// elsewhere). Some runs repair and adopt groups; the debug build also checks each
/// repair's conflict list against a recount.
#[test]
fn a_stalled_search_is_repaired_within_the_bound_on_every_thread_count() {
    let mut runner = TestRunner::new(Config { cases: 60, failure_persistence: None, ..Config::default() });
    // (runs that repaired, groups adopted, solved without repair only, solved with only)
    let seen = std::cell::Cell::new((0u64, 0u64, 0u64, 0u64));
    runner
        .run(&small_instances(), |inst| {
            let budget = Budget::unlimited().with_expansions(CAP);
            for (w, repair_group) in [(1.2, 2), (2.0, 1), (2.0, 8)] {
                let forced = |threads| PbConfig { repair_group, repair_window: 1, ..config(w, threads) };
                let one = PbEcbs::new(forced(1)).solve(&inst, &budget);
                let two = PbEcbs::new(forced(2)).solve(&inst, &budget);
                prop_assert_eq!(key(&two), key(&one), "w {}, group {}: 2 threads differ from 1", w, repair_group);
                let off = PbEcbs::new(PbConfig { repair_group: 0, ..config(w, 1) }).solve(&inst, &budget);
                prop_assert_eq!(off.stats.pb.as_ref().map_or(0, |c| c.repairs), 0);
                let (mut repaired, mut adopted, mut off_only, mut on_only) = seen.get();
                if let Some(c) = &one.stats.pb {
                    repaired += u64::from(c.repairs > 0);
                    adopted += c.repair_adopted;
                    prop_assert!(c.repair_adopted <= c.repair_groups, "{:?}", c);
                    prop_assert_eq!(c.repairs > 0, one.stats.phase_ms.repair.is_some());
                }
                match (off.outcome.solution().is_some(), one.outcome.solution().is_some()) {
                    (true, false) => off_only += 1,
                    (false, true) => on_only += 1,
                    _ => {}
                }
                seen.set((repaired, adopted, off_only, on_only));
                if one.outcome.solution().is_some() {
                    check_solved(&inst, w, &one).map_err(|e| TestCaseError::fail(format!("w {w}: {e}")))?;
                }
                prop_assert!(
                    !matches!(one.outcome, Outcome::Infeasible(_)) || matches!(off.outcome, Outcome::Infeasible(_)),
                    "infeasible with repair only"
                );
            }
            Ok(())
        })
        .unwrap();
    let (repaired, adopted, off_only, on_only) = seen.get();
    eprintln!(
        "{repaired} runs repaired, {adopted} groups adopted; solved without repair only {off_only}, with only {on_only}"
    );
    assert!(repaired > 0 && adopted > 0, "no repair ran or adopted a group");
    assert!(off_only <= 5, "the repair lost {off_only} instances the search alone solves");
}

/// On instances checked against the exact optimum: with the repair forced, `LB <= OPT`
/// and `SOC <= w * OPT` hold, and a solvable instance is never called infeasible.
#[test]
fn the_repaired_search_keeps_the_bound_against_the_optimum() {
    let mut runner = TestRunner::new(Config { cases: 40, failure_persistence: None, ..Config::default() });
    let tiny = test_support::tiny::cases(3..=5, 0.8, 2..=3, false);
    let repaired = std::cell::Cell::new(0u64);
    runner
        .run(&tiny, |case| {
            let inst = case.instance();
            let opt = test_support::optimum(&inst).map_err(TestCaseError::fail)?;
            for w in [1.0, 1.1, 1.5] {
                let forced = PbConfig { repair_group: 4, repair_window: 1, ..config(w, 2) };
                let r = PbEcbs::new(forced).solve(&inst, &Budget::unlimited().with_expansions(CAP));
                repaired.set(repaired.get() + r.stats.pb.as_ref().map_or(0, |c| c.repairs));
                test_support::check_against_optimum(&inst, w, &r.outcome, r.stats.lb, opt)
                    .map_err(|e| TestCaseError::fail(format!("w {w}: {e}")))?;
            }
            Ok(())
        })
        .unwrap();
    assert!(repaired.get() > 0, "no run repaired");
}

#[test]
fn budgets_end_runs_cleanly() {
    let grid = Arc::new(Grid::from_ascii("......\n.@@@@.\n......"));
    let inst = Instance::from_coords("ring", "ring.map", grid, &[(0, 0), (5, 0), (0, 2)], &[(5, 2), (0, 2), (5, 0)])
        .expect("valid");
    let flag = Arc::new(AtomicBool::new(true));
    let r = PbEcbs::new(config(2.0, 2)).solve(&inst, &Budget::unlimited().with_cancel(flag));
    assert!(matches!(r.outcome, Outcome::Interrupted), "{:?}", r.outcome);
    let r = PbEcbs::new(config(1.0, 2)).solve(&inst, &Budget::unlimited().with_expansions(0));
    assert!(matches!(r.outcome, Outcome::ResourceLimit(Limit::Expansions)), "{:?}", r.outcome);
    let r = PbEcbs::new(config(2.0, 2)).solve(&inst, &Budget::unlimited().with_expansions(1000));
    check_solved(&inst, 2.0, &r).unwrap();
    assert_eq!((r.stats.solver.as_str(), r.stats.threads), ("pb-ecbs", 2));
    let p = r.stats.phase_ms;
    for (phase, ms) in [("distances", p.distances), ("bypass", p.bypass), ("counting", p.counting)] {
        assert!(ms.is_some(), "phase_ms lacks {phase}: {p:?}");
    }
}

#[test]
fn unreachable_goal_is_infeasible() {
    let grid = Arc::new(Grid::from_ascii("..@.."));
    let inst = Instance::from_coords("cut", "cut.map", grid, &[(0, 0)], &[(4, 0)]).expect("valid");
    let r = PbEcbs::new(config(2.0, 2)).solve(&inst, &Budget::unlimited().with_expansions(100));
    assert!(matches!(r.outcome, Outcome::Infeasible(_)), "{:?}", r.outcome);
}

/// The first `k` agents of a MovingAI scenario with w = 2 at 1 and 2 threads: solved,
/// valid, within the bound, and the same result on both.
fn movingai(map: &str, scen: &str, k: usize) {
    let (m, s) = (bench_path(&format!("maps/{map}.map")), bench_path(&format!("scens/{scen}.scen")));
    solve_movingai(&m, &s, k);
}

fn solve_movingai(m: &Path, s: &Path, k: usize) {
    let inst = load_instance(m, s, k).unwrap_or_else(|e| panic!("{e}"));
    let budget = Budget::unlimited().with_expansions(CAP);
    let default = |threads| PbConfig { threads, ..PbConfig::default() };
    let mut solver = PbEcbs::new(default(1));
    let one = solver.solve(&inst, &budget);
    let (soc, lb) = check_solved(&inst, 2.0, &one).unwrap_or_else(|e| panic!("{}: {e}", inst.name));
    let two = PbEcbs::new(default(2)).solve(&inst, &budget);
    assert_eq!(key(&two), key(&one), "{}: 2 threads differ from 1", inst.name);
    let c = one.stats.pb.as_ref().expect("the search ran");
    eprintln!("{}: SOC {soc}, LB {lb}, {} HL expansions, {c:?}", inst.name, one.stats.hl_expanded);
}

#[test]
fn random_32_32_20_with_150_agents() {
    movingai("random-32-32-20", "random-32-32-20-random-1", 150);
}

#[test]
fn warehouse_10_20_10_2_1_with_200_agents() {
    movingai("warehouse-10-20-10-2-1", "warehouse-10-20-10-2-1-random-1", 200);
}

/// den312d is a game map, which the repository does not ship: this one runs with
/// `MAPF_BENCHMARKS` set to the full MovingAI set and `--ignored`.
#[test]
#[ignore = "needs the full MovingAI set: set MAPF_BENCHMARKS and pass --ignored"]
fn den312d_with_150_agents() {
    let (m, s) = (full_bench_path("maps/den312d.map"), full_bench_path("scens/den312d-random-1.scen"));
    solve_movingai(&m, &s, 150);
}

/// A focal root (`root_safe = 0`) whose searches mostly reach their backstop (a root
/// cap of 1: the plain backstop after 8 expansions without a goal) turns dense and plans its later agents
/// with the penalized backstop, and is group-repaired before its phase: the run still
/// solves within the bound, validates, and gives the same result on 1 and 2 threads;
/// with `root_penalty = 0` it never switches.
#[test]
fn a_dense_root_takes_the_penalized_backstop_and_still_solves() {
    let (m, s) = (bench_path("maps/random-32-32-20.map"), bench_path("scens/random-32-32-20-random-1.scen"));
    let inst = load_instance(&m, &s, 150).unwrap_or_else(|e| panic!("{e}"));
    let budget = Budget::unlimited().with_expansions(CAP);
    let dense = |threads, root_penalty| PbConfig {
        threads,
        root_effort_cap: Some(1),
        root_batch: 4,
        root_penalty,
        // the focal root's rule (a safe-first root would seldom run a focal search)
        root_safe: 0,
        ..PbConfig::default()
    };
    let one = PbEcbs::new(dense(1, pb_ecbs::DEFAULT_ROOT_PENALTY)).solve(&inst, &budget);
    check_solved(&inst, 2.0, &one).unwrap_or_else(|e| panic!("penalized root: {e}"));
    let c = one.stats.pb.as_ref().expect("the search ran");
    assert!(c.root_penalized > 0 && c.root_penalized < 150, "the root turned dense part way: {c:?}");
    assert!(c.repairs > 0 && c.repair_safe > 0 && c.repair_resolved > 0, "the dense root was not repaired: {c:?}");
    let two = PbEcbs::new(dense(2, pb_ecbs::DEFAULT_ROOT_PENALTY)).solve(&inst, &budget);
    assert_eq!(key(&two), key(&one), "2 threads differ from 1");
    assert_eq!(two.stats.pb.as_ref().map(|c| c.root_penalized), Some(c.root_penalized));
    let off = PbEcbs::new(dense(1, 0)).solve(&inst, &budget);
    check_solved(&inst, 2.0, &off).unwrap_or_else(|e| panic!("plain root: {e}"));
    assert_eq!(off.stats.pb.as_ref().map(|c| c.root_penalized), Some(0));
    assert_ne!(key(&off), key(&one), "the penalized backstop changed no path");
}

/// The safe-first root on a real map: most root searches are answered by the
/// safe-interval search, the root has fewer conflicts than the focal search's alone,
/// the run solves within the bound, and 1 and 2 threads give the same result (the
/// batches' searches read the table as the batches before left it, and the replanning
/// against the batch is serial).
#[test]
fn the_safe_first_root_leaves_fewer_conflicts_and_is_the_same_on_every_thread_count() {
    let (m, s) =
        (bench_path("maps/warehouse-10-20-10-2-1.map"), bench_path("scens/warehouse-10-20-10-2-1-random-1.scen"));
    let inst = load_instance(&m, &s, 200).unwrap_or_else(|e| panic!("{e}"));
    let budget = Budget::unlimited().with_expansions(CAP);
    let with = |threads, root_safe| PbConfig { threads, root_safe, ..PbConfig::default() };
    let one = PbEcbs::new(with(1, pb_ecbs::DEFAULT_ROOT_SAFE)).solve(&inst, &budget);
    check_solved(&inst, 2.0, &one).unwrap_or_else(|e| panic!("safe-first root: {e}"));
    let c = one.stats.pb.as_ref().expect("the search ran");
    assert!(c.root_safe >= 150, "few root paths from the safe-interval search: {c:?}");
    let two = PbEcbs::new(with(2, pb_ecbs::DEFAULT_ROOT_SAFE)).solve(&inst, &budget);
    assert_eq!(key(&two), key(&one), "2 threads differ from 1");
    assert_eq!(two.stats.root_conflicts, one.stats.root_conflicts);
    let off = PbEcbs::new(with(1, 0)).solve(&inst, &budget);
    check_solved(&inst, 2.0, &off).unwrap_or_else(|e| panic!("focal root: {e}"));
    assert_eq!(off.stats.pb.as_ref().map(|c| c.root_safe), Some(0));
    let (safe, focal) = (one.stats.root_conflicts, off.stats.root_conflicts);
    assert!(safe < focal, "the safe-first root left {safe} conflicts, the focal root {focal}");
}

/// The group repair on a real map, forced to look at every pop (`repair_window = 1`):
/// the run solves within the bound, repairs and keeps groups, and gives the same result
/// on 1 and 2 threads (its rounds do not depend on the thread count).
#[test]
fn a_forced_repair_on_a_movingai_instance_is_the_same_on_every_thread_count() {
    let (m, s) = (bench_path("maps/random-32-32-20.map"), bench_path("scens/random-32-32-20-random-1.scen"));
    let inst = load_instance(&m, &s, 250).unwrap_or_else(|e| panic!("{e}"));
    let budget = Budget::unlimited().with_expansions(CAP);
    let forced = |threads| PbConfig { threads, repair_window: 1, ..PbConfig::default() };
    let one = PbEcbs::new(forced(1)).solve(&inst, &budget);
    check_solved(&inst, 2.0, &one).unwrap_or_else(|e| panic!("{e}"));
    let c = one.stats.pb.as_ref().expect("the search ran");
    assert!(c.repairs > 0 && c.repair_adopted > 0 && c.repair_resolved > 0, "{c:?}");
    assert!(c.repair_safe > 0 && c.repair_safe_expanded >= c.repair_safe, "no safe-interval path: {c:?}");
    let two = PbEcbs::new(forced(2)).solve(&inst, &budget);
    assert_eq!(key(&two), key(&one), "2 threads differ from 1");
    assert_eq!(
        two.stats.pb.as_ref().map(|c| (c.repairs, c.repair_groups, c.repair_adopted, c.repair_safe)),
        Some((c.repairs, c.repair_groups, c.repair_adopted, c.repair_safe))
    );
}

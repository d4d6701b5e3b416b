//! The proofs of infeasibility (`mapf_core::feasibility`, docs/design.md section 1.4)
//! against exact answers, and the precheck that reports them before the search.
//!
//! - [`no_false_claims_against_the_exact_solver`]: random instances of up to 3 agents on
//!   up to 25 cells, on maps made to hold corridors, side pockets, trees, rings and open
//!   cells, each decided by `test_support::reference::ExactSolver`; every class alone
//!   and all together must never claim a solvable instance, all together must prove every
//!   infeasible one (the joint search is exact at this size), and each class must prove
//!   some (so the test cannot pass by claiming nothing; class D cannot apply to 3 agents).
//! - [`no_false_claims_against_joint_steps`]: the same with 2 to 5 agents on up to 10
//!   cells (beyond the exact solver's 3 agents, where dead-end corridors, full rings and
//!   rotations occur), decided by a breadth-first search over every joint step with the
//!   validator's rules, written here independently of the proofs' elementary moves.
//! - The precheck: ECBS reports the corridor swap infeasible without expanding a node,
//!   and still solves the swap through a side pocket.
//! - [`precheck_cost_on_a_generated_256x256_map`] and
//!   [`precheck_cost_on_shanghai_0_256`] (ignored; `cargo test --release -p ecbs-serial
//!   --test feasibility -- --ignored --nocapture`, the second with `MAPF_BENCHMARKS`):
//!   what the precheck costs with 3000 agents, reported, never timed as a pass or fail.
#![allow(clippy::print_stdout, reason = "the properties print their counts, the measurements their times")]

use ecbs_serial::shell::precheck;
use ecbs_serial::{Ecbs, EcbsConfig};
use mapf_core::feasibility::{JOINT_STATES, Proofs, prove_with};
use mapf_core::generate::random_agents;
use mapf_core::{Budget, Cell, Grid, Infeasibility, Instance, Outcome, Solver};
use proptest::prelude::*;
use proptest::test_runner::{Config, RngSeed, TestCaseError, TestRunner};
use std::cell::RefCell;
use std::collections::{HashSet, VecDeque};
use std::sync::Arc;
use std::time::Instant;
use test_support::check_solved;
use test_support::reference::ExactSolver;
use test_support::tiny::Case;

/// The classes tried one at a time, and all together (last).
const CLASSES: [(&str, Proofs); 6] = [
    ("A corridor", Proofs { corridor: true, ..Proofs::NONE }),
    ("B ring", Proofs { ring: true, ..Proofs::NONE }),
    ("C tree", Proofs { tree: true, ..Proofs::NONE }),
    ("D dead end", Proofs { dead_end: true, ..Proofs::NONE }),
    ("E joint search", Proofs { joint_states: JOINT_STATES, ..Proofs::NONE }),
    ("all", Proofs::ALL),
];

/// What a property saw.
#[derive(Debug, Default)]
struct Counts {
    instances: u64,
    infeasible: u64,
    /// Proofs by each class of [`CLASSES`].
    proofs: [u64; 6],
    false_claims: u64,
}

impl Counts {
    fn print(&self, what: &str) {
        let proofs: Vec<String> = CLASSES.iter().zip(self.proofs).map(|((n, _), p)| format!("{n}: {p}")).collect();
        println!(
            "{what}: {} instances, {} infeasible, proofs ({}), false claims: {}",
            self.instances,
            self.infeasible,
            proofs.join(", "),
            self.false_claims
        );
    }
}

/// Tries every class on `case`, whose answer is `solvable`; fails on a false claim.
fn judge(case: &Case, solvable: bool, counts: &RefCell<Counts>) -> Result<(), TestCaseError> {
    let inst = case.instance();
    let mut c = counts.borrow_mut();
    c.instances += 1;
    c.infeasible += u64::from(!solvable);
    for (i, (name, proofs)) in CLASSES.iter().enumerate() {
        if let Some(why) = prove_with(&inst, *proofs) {
            c.proofs[i] += 1;
            if solvable {
                c.false_claims += 1;
                return Err(TestCaseError::fail(format!("class {name} claims a solvable instance: {why}")));
            }
        }
    }
    Ok(())
}

/// A map of `w x h` cells with at most `cells` free: a random mask, with row `corridor`
/// (if any) forced free so that corridors with pockets above and below are common; its
/// agents drawn by `mapf_core::generate::random_agents` on its largest component.
fn maps(sizes: (u32, u32), cells: usize, agents: (usize, usize)) -> impl Strategy<Value = Case> {
    let shape = (1..=sizes.0, 1..=sizes.1, prop_oneof![Just(0.35), Just(0.55), Just(0.75), Just(0.95)]);
    let drawn = shape.prop_flat_map(move |(w, h, p)| {
        let mask = proptest::collection::vec(proptest::bool::weighted(p), (w * h) as usize);
        (Just((w, h)), mask, proptest::option::of(0..h), agents.0..=agents.1, any::<u64>())
    });
    drawn.prop_filter_map("too few cells", move |((width, height), mut free, corridor, k, seed)| {
        if let Some(r) = corridor {
            free[(r * width) as usize..((r + 1) * width) as usize].fill(true);
        }
        let grid = Grid::from_mask(width, height, &free);
        if grid.num_cells() > cells {
            return None;
        }
        let (s, g) = random_agents(&grid, k.min(grid.largest_component().len()), seed).ok()?;
        let starts = s.iter().map(|&c| grid.coords(c)).collect();
        let goals = g.iter().map(|&c| grid.coords(c)).collect();
        (s.len() >= 2).then_some(Case { width, height, free, starts, goals })
    })
}

fn runner(cases: u32, seed: u64) -> TestRunner {
    TestRunner::new(Config {
        cases,
        failure_persistence: None,
        rng_seed: RngSeed::Fixed(seed),
        max_shrink_iters: 500,
        ..Config::default()
    })
}

#[test]
fn no_false_claims_against_the_exact_solver() {
    let counts = RefCell::new(Counts::default());
    let unproved = RefCell::new(0u64);
    runner(3_000, 11)
        .run(&maps((5, 5), 25, (2, 3)), |case| {
            let inst = case.instance();
            let exact = ExactSolver.solve(&inst, &Budget::unlimited());
            let solvable = match &exact.outcome {
                Outcome::Solved(_) => check_solved(&inst, 1.0, &exact).map(|_| true).map_err(TestCaseError::fail)?,
                Outcome::Infeasible(_) => false,
                other => return Err(TestCaseError::fail(format!("the exact solver ended {:?}", other.status()))),
            };
            judge(&case, solvable, &counts)?;
            if !solvable && prove_with(&inst, Proofs::ALL).is_none() {
                *unproved.borrow_mut() += 1;
            }
            Ok(())
        })
        .unwrap();
    let c = counts.into_inner();
    c.print("against the exact solver");
    assert_eq!(c.false_claims, 0);
    assert!(c.infeasible > 0, "no infeasible instance was drawn: {c:?}");
    assert_eq!(*unproved.borrow(), 0, "infeasible instances the joint search did not prove: {c:?}");
    // Class D cannot apply with 3 agents or fewer: outside a dead end lie its opening and
    // at least two more cells, room for all of them. The next property checks it.
    for (i, (name, _)) in CLASSES.iter().enumerate().filter(|(_, (name, _))| !name.starts_with('D')) {
        assert!(c.proofs[i] > 0, "class {name} proved nothing: {c:?}");
    }
}

#[test]
fn no_false_claims_against_joint_steps() {
    let counts = RefCell::new(Counts::default());
    runner(1_500, 12)
        .run(&maps((4, 4), 10, (2, 5)), |case| {
            let inst = case.instance();
            match reachable_by_joint_steps(&inst, 5_000) {
                Some(solvable) => judge(&case, solvable, &counts),
                None => Ok(()),
            }
        })
        .unwrap();
    let c = counts.into_inner();
    c.print("against joint steps");
    assert_eq!(c.false_claims, 0);
    for (i, (name, _)) in CLASSES.iter().enumerate() {
        assert!(c.proofs[i] > 0, "class {name} proved nothing: {c:?}");
    }
}

/// Whether the goals are reachable from the starts by joint steps (each agent waits or
/// moves to a neighbour; no two agents on a cell; no two swap), over the whole map;
/// `None` when the map has more than `max_states` arrangements of the agents.
fn reachable_by_joint_steps(inst: &Instance, max_states: u64) -> Option<bool> {
    let (n, k) = (inst.grid.num_cells() as u64, inst.num_agents() as u64);
    (n - k + 1..=n).try_fold(1u64, |acc, f| acc.checked_mul(f).filter(|&p| p <= max_states))?;
    let mut seen = HashSet::from([inst.starts.clone()]);
    let mut queue = VecDeque::from([inst.starts.clone()]);
    while let Some(now) = queue.pop_front() {
        if now == inst.goals {
            return Some(true);
        }
        let mut next = Vec::with_capacity(now.len());
        joint_steps(&inst.grid, &now, &mut next, &mut |step| {
            if seen.insert(step.to_vec()) {
                queue.push_back(step.to_vec());
            }
        });
    }
    Some(false)
}

/// Calls `out` with every joint step from `now` (`next` holds the cells chosen so far).
fn joint_steps(grid: &Grid, now: &[Cell], next: &mut Vec<Cell>, out: &mut dyn FnMut(&[Cell])) {
    let i = next.len();
    if i == now.len() {
        out(next);
        return;
    }
    for to in std::iter::once(now[i]).chain(grid.neighbors(now[i])) {
        let taken = next.contains(&to);
        let swaps = (0..i).any(|j| next[j] == now[i] && now[j] == to && to != now[i]);
        if !taken && !swaps {
            next.push(to);
            joint_steps(grid, now, next, out);
            next.pop();
        }
    }
}

fn corridor(rows: &str, agents: &[test_support::tiny::Endpoints]) -> Instance {
    let grid = Arc::new(Grid::from_ascii(rows));
    let (s, g): (Vec<_>, Vec<_>) = agents.iter().copied().unzip();
    Instance::from_coords("corridor", "corridor.map", grid, &s, &g).unwrap()
}

#[test]
fn ecbs_reports_a_corridor_swap_infeasible_before_searching() {
    let budget = Budget::unlimited().with_expansions(1_000);
    let swap = corridor("......", &[((0, 0), (5, 0)), ((5, 0), (0, 0))]);
    let r = Ecbs::new(EcbsConfig::default()).solve(&swap, &budget);
    assert!(
        matches!(r.outcome, Outcome::Infeasible(Infeasibility::Corridor { agents: (0, 1), .. })),
        "{:?}",
        r.outcome
    );
    assert_eq!(r.stats.hl_expanded, 0);
    // A dead-end corridor off a small junction: the deepest agent never leaves.
    let dead_end =
        corridor("......\n@@@@.@", &[((0, 0), (1, 0)), ((1, 0), (0, 0)), ((5, 0), (5, 0)), ((4, 1), (4, 1))]);
    let r = Ecbs::new(EcbsConfig::default()).solve(&dead_end, &budget);
    assert!(matches!(r.outcome, Outcome::Infeasible(Infeasibility::DeadEnd { stuck: 0, .. })), "{:?}", r.outcome);
    assert_eq!(r.stats.hl_expanded, 0);
}

#[test]
fn a_swap_through_a_side_pocket_is_not_claimed_and_solves() {
    let pocket = corridor(".....\n@@.@@", &[((0, 0), (4, 0)), ((4, 0), (0, 0))]);
    assert_eq!(prove_with(&pocket, Proofs::ALL), None);
    let exact = ExactSolver.solve(&pocket, &Budget::unlimited());
    check_solved(&pocket, 1.0, &exact).unwrap();
    let r = Ecbs::new(EcbsConfig::default()).solve(&pocket, &Budget::unlimited().with_expansions(1_000));
    check_solved(&pocket, 2.0, &r).unwrap();
}

/// Times `precheck` on `inst`, and `feasibility::prove` inside it (medians of 21 runs,
/// after one to warm up); neither may claim anything. Prints them.
fn report_precheck_cost(inst: &Instance) {
    assert!(precheck(inst, 2.0, &Budget::unlimited()).is_none(), "the precheck claims {}", inst.name);
    let median_ms = |run: &dyn Fn() -> bool| {
        let mut ms: Vec<f64> = (0..21)
            .map(|_| {
                let t = Instant::now();
                assert!(run(), "a claim on {}", inst.name);
                t.elapsed().as_secs_f64() * 1e3
            })
            .collect();
        ms.sort_by(f64::total_cmp);
        (ms[10], ms[0], ms[20])
    };
    let (whole, whole_min, whole_max) = median_ms(&|| precheck(inst, 2.0, &Budget::unlimited()).is_none());
    let (proofs, proofs_min, proofs_max) = median_ms(&|| mapf_core::feasibility::prove(inst).is_none());
    println!(
        "{}: precheck median {whole:.2} ms (min {whole_min:.2}, max {whole_max:.2}), of which \
         feasibility::prove {proofs:.2} ms (min {proofs_min:.2}, max {proofs_max:.2})",
        inst.name
    );
}

#[test]
#[ignore = "a measurement: run in release with --nocapture"]
fn precheck_cost_on_a_generated_256x256_map() {
    // What `mapf gen random-map --width 256 --height 256 --agents 3000 --seed 1` writes.
    let grid = mapf_core::generate::random_map(256, 256, 0.2, 1).unwrap();
    let inst = mapf_core::generate::random_instance(Arc::new(grid), "random-256-256-20.map", 3000, 1).unwrap();
    report_precheck_cost(&inst);
}

#[test]
#[ignore = "a measurement on the full MovingAI set (MAPF_BENCHMARKS)"]
fn precheck_cost_on_shanghai_0_256() {
    let map = test_support::full_bench_path("maps/Shanghai_0_256.map");
    let grid = mapf_core::movingai::read_map(&map).unwrap();
    let inst = mapf_core::generate::random_instance(Arc::new(grid), "Shanghai_0_256.map", 3000, 1).unwrap();
    report_precheck_cost(&inst);
}

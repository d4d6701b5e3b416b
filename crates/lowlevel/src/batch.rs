//! Planning many agents at once, each against the agents planned before it: the root of
//! the parallel solvers (docs/design.md sections 3 and 4).

use crate::cat::Cat;
use crate::focal::{Failure, Found};
use rayon::prelude::*;

/// Plans the agents in `order` (a permutation of `0..n`) in consecutive batches of
/// `batch` (at least 1): every agent of a batch against the paths of all batches before
/// it, through `cat` (normally empty at the start; what it holds is avoided too), which
/// is frozen while the batch's searches run in parallel on the current rayon pool and
/// then takes the batch's paths. On success it ends holding every planned path, so a
/// caller can keep using the table; after a failure it holds some of the failing
/// batch's paths too and should be dropped. Agents of one batch do not see
/// each other. The batches depend on `order` and `batch` only, not on the thread count,
/// so neither does the result; `batch = 1` with `order = 0..n` is serial ECBS's root
/// (each agent sees every agent before it).
///
/// `plan(a, cat)` plans agent `a`; `after_batch(cat, paths_so_far)` runs after each
/// batch (a budget check) and may stop the run. The paths come back indexed by agent;
/// the first failure in `order` is returned.
///
/// # Panics
/// If `order` is not a permutation of `0..order.len()`.
pub fn plan_in_batches(
    order: &[usize],
    cat: &mut Cat,
    batch: usize,
    plan: impl Fn(usize, &Cat) -> Result<Found, Failure> + Sync,
    after_batch: impl FnMut(&Cat, &[Found]) -> Result<(), Failure>,
) -> Result<Vec<Found>, Failure> {
    plan_in_batches_settled(order, cat, batch, plan, |_, found, _| found, after_batch)
}

/// [`plan_in_batches`] with a serial step between a batch's searches and the table:
/// `settle(a, found, cat)` takes each of the batch's results in `order`, with `cat`
/// holding every path before it (the earlier batches' and this batch's before `a`), and
/// gives the path that is kept (the caller may plan the agent again against what the
/// batch planned before it). It must keep the path's bound and `lb` valid.
pub fn plan_in_batches_settled(
    order: &[usize],
    cat: &mut Cat,
    batch: usize,
    plan: impl Fn(usize, &Cat) -> Result<Found, Failure> + Sync,
    mut settle: impl FnMut(usize, Found, &Cat) -> Found,
    mut after_batch: impl FnMut(&Cat, &[Found]) -> Result<(), Failure>,
) -> Result<Vec<Found>, Failure> {
    let n = order.len();
    let mut seen = vec![false; n];
    for &a in order {
        assert!(a < n && !std::mem::replace(&mut seen[a], true), "the planning order is not a permutation (agent {a})");
    }
    let batch = batch.max(1);
    let mut out: Vec<Found> = Vec::with_capacity(n);
    for chunk in order.chunks(batch) {
        let frozen = &*cat;
        let found: Vec<Result<Found, Failure>> = chunk.par_iter().with_max_len(1).map(|&a| plan(a, frozen)).collect();
        for (&a, f) in chunk.iter().zip(found) {
            let f = settle(a, f?, cat);
            cat.add_path(&f.path);
            out.push(f);
        }
        after_batch(cat, &out)?;
    }
    // back from planning order to agent order
    let mut by_agent: Vec<(usize, Found)> = order.iter().copied().zip(out).collect();
    by_agent.sort_unstable_by_key(|&(a, _)| a);
    Ok(by_agent.into_iter().map(|(_, f)| f).collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{ConstraintSet, DistTable, FocalSearch, Query, build_all};
    use mapf_core::generate::{random_agents, random_map};
    use mapf_core::{Cell, Grid};
    use std::sync::Mutex;

    const AGENTS: usize = 30;

    /// A random 16x16 instance of 30 agents.
    struct Setup {
        grid: Grid,
        starts: Vec<Cell>,
        goals: Vec<Cell>,
        dist: Vec<DistTable>,
        /// The planning order.
        order: Vec<usize>,
    }

    impl Setup {
        fn new() -> Setup {
            let grid = random_map(16, 16, 0.2, 3).unwrap();
            let (starts, goals) = random_agents(&grid, AGENTS, 3).unwrap();
            let dist = build_all(&grid, &goals);
            Setup { grid, starts, goals, dist, order: (0..AGENTS).collect() }
        }

        fn plan(&self, search: &mut FocalSearch, a: usize, cat: &Cat) -> Result<Found, Failure> {
            let cons = ConstraintSet::new(self.goals[a], []);
            let (grid, dist, start, goal) = (&self.grid, &self.dist[a], self.starts[a], self.goals[a]);
            let q = Query {
                grid,
                dist,
                start,
                goal,
                constraints: &cons,
                cat,
                w: 2.0,
                budget: None,
                effort_cap: Some(512),
                backstop: None,
                backstop_penalty: 0,
                greed: 0,
            };
            search.search(&q)
        }

        /// Every agent planned with `batch`, on a pool of `threads`.
        fn plan_all(&self, batch: usize, threads: usize) -> Vec<Found> {
            let scratch: Vec<Mutex<FocalSearch>> = (0..threads).map(|_| Mutex::default()).collect();
            let plan = |a: usize, cat: &Cat| {
                let mut s = scratch[rayon::current_thread_index().unwrap_or(0) % threads].lock().unwrap();
                self.plan(&mut s, a, cat)
            };
            let mut batches = 0;
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            let mut table = Cat::new(self.grid.num_cells());
            let out = pool.install(|| {
                plan_in_batches(&self.order, &mut table, batch, plan, |cat, done| {
                    batches += 1;
                    assert_eq!(cat.len(), done.len(), "the CAT holds every path planned so far");
                    Ok(())
                })
            });
            assert_eq!(batches, AGENTS.div_ceil(batch.max(1)));
            assert_eq!(table.len(), AGENTS, "the table is left holding every path");
            let out = out.unwrap();
            for (a, f) in out.iter().enumerate() {
                assert_eq!((f.path[0], *f.path.last().unwrap()), (self.starts[a], self.goals[a]));
            }
            out
        }
    }

    #[test]
    fn batches_do_not_depend_on_the_thread_count() {
        let s = Setup::new();
        for batch in [1, 4, 32] {
            assert_eq!(s.plan_all(batch, 1), s.plan_all(batch, 3), "batch {batch}");
        }
    }

    #[test]
    fn batch_one_plans_each_agent_against_all_before_it() {
        let s = Setup::new();
        let mut search = FocalSearch::new();
        let mut cat = Cat::new(s.grid.num_cells());
        let mut serial = Vec::new();
        for a in 0..AGENTS {
            let f = s.plan(&mut search, a, &cat).unwrap();
            cat.add_path(&f.path);
            serial.push(f);
        }
        assert_eq!(s.plan_all(1, 2), serial);
        assert_ne!(s.plan_all(32, 2), serial, "one batch of all agents sees no one: some path differs");
    }

    /// `settle` sees each result in planning order with the CAT holding every path
    /// before it, this batch's included, and what it returns is what the table and the
    /// result hold: with batch 32 (one batch) and a settle that plans each agent again
    /// against that CAT, the result is the serial root's (batch 1).
    #[test]
    fn settle_replans_against_the_batch_before_it() {
        let s = Setup::new();
        let mut search = FocalSearch::new();
        let mut table = Cat::new(s.grid.num_cells());
        let mut seen = Vec::new();
        let never_stop = |_: &Cat, _: &[Found]| Ok(());
        let plan = |a: usize, cat: &Cat| s.plan(&mut FocalSearch::new(), a, cat);
        let settle = |a: usize, _: Found, cat: &Cat| {
            assert_eq!(cat.len(), seen.len(), "the CAT holds the paths before agent {a}");
            seen.push(a);
            s.plan(&mut search, a, cat).unwrap()
        };
        let settled = plan_in_batches_settled(&s.order, &mut table, AGENTS, plan, settle, never_stop).unwrap();
        assert_eq!(seen, s.order);
        assert_eq!(table.len(), AGENTS);
        assert_eq!(settled, s.plan_all(1, 2), "settled against the batch before it: the serial root");
    }

    #[test]
    #[should_panic(expected = "not a permutation")]
    fn an_order_that_is_not_a_permutation_is_refused_up_front() {
        let never = |_: usize, _: &Cat| -> Result<Found, Failure> { unreachable!("nothing is planned") };
        let _ = plan_in_batches(&[0, 2, 2], &mut Cat::new(4), 1, never, |_, _| Ok(()));
    }

    #[test]
    fn paths_come_back_by_agent_whatever_the_order() {
        let mut s = Setup::new();
        s.order = (0..AGENTS).rev().collect();
        let mut search = FocalSearch::new();
        let mut cat = Cat::new(s.grid.num_cells());
        let mut serial = vec![None; AGENTS];
        for &a in &s.order {
            let f = s.plan(&mut search, a, &cat).unwrap();
            cat.add_path(&f.path);
            serial[a] = Some(f);
        }
        let serial: Vec<Found> = serial.into_iter().map(Option::unwrap).collect();
        // plan_all checks that path a runs from start a to goal a
        assert_eq!(s.plan_all(1, 2), serial);
        assert_eq!(s.plan_all(4, 1), s.plan_all(4, 3));
        s.order = (0..AGENTS).collect();
        assert_ne!(s.plan_all(1, 2), serial, "the order changes who avoids whom: some path differs");
    }
}

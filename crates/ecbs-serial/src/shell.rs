//! What every solver of the ECBS family (serial ECBS, DP-ECBS, PB-ECBS) does around its
//! search in `Solver::solve`: the report's common stats, the checks that make a run
//! pointless ([`precheck`]), building the [`Problem`] (the distance tables, offered to
//! the step after the search), the work counters of the expanders, and the solution.

use crate::ecbs::EcbsConfig;
use crate::expand::{Expander, Problem};
use crate::node::HlNode;
use mapf_core::{Budget, HandoffSlot, Infeasibility, Instance, Limit, Outcome, Solution, SolveReport, Stats};
use std::sync::Arc;
use std::time::Instant;

/// One run of a solver of the ECBS family, around its search ([`Shell::solve`]).
#[derive(Debug)]
pub struct Shell<'a> {
    /// The solver's name (`Solver::name`).
    pub name: String,
    pub config: &'a EcbsConfig,
    /// The threads the run says it uses (`Stats::threads`).
    pub threads: usize,
    /// The solver's handoff, offered the run's distance tables.
    pub handoff: &'a mut HandoffSlot,
}

impl Shell<'_> {
    /// Runs `search` on `instance` within `budget` unless [`precheck`] decides the run
    /// first, and reports: `search` gets [`Tables`], which it builds the problem from
    /// (on the threads it chooses), and the stats to fill in; the shell fills in the
    /// name, agents, `w`, threads, status and runtime.
    pub fn solve(
        self,
        instance: &Instance,
        budget: &Budget,
        search: impl FnOnce(Tables<'_>, &mut Stats) -> Outcome,
    ) -> SolveReport {
        let started = Instant::now();
        let Shell { name, config, threads, handoff } = self;
        let mut stats = Stats { solver: name, agents: instance.num_agents(), w: config.w, threads, ..Stats::default() };
        handoff.clear();
        let outcome = match precheck(instance, config.w, budget) {
            Some(o) => o,
            None => {
                budget.progress(|p| p.phase(mapf_core::Phase::Distances));
                search(Tables { instance, config, handoff }, &mut stats)
            }
        };
        stats.status = Some(outcome.status());
        stats.runtime_ms = started.elapsed().as_secs_f64() * 1e3;
        SolveReport { outcome, stats }
    }
}

/// The distance tables of a run that passed [`precheck`], not built yet.
#[derive(Debug)]
pub struct Tables<'a> {
    instance: &'a Instance,
    config: &'a EcbsConfig,
    handoff: &'a mut HandoffSlot,
}

impl Tables<'_> {
    /// Builds the run's [`Problem`] (the distance tables, with rayon: on the pool the
    /// caller runs in), records the time as `phase_ms.distances`, and offers the tables
    /// to the solver's handoff.
    pub fn build(self, stats: &mut Stats) -> Arc<Problem> {
        let t = Instant::now();
        let problem = Problem::new(self.instance.clone(), self.config.w).with_greed(self.config.ll_greed);
        let problem = Arc::new(problem);
        stats.phase_ms.distances = Some(t.elapsed().as_secs_f64() * 1e3);
        self.handoff.offer(|| problem.handoff());
        problem
    }
}

/// Checks that make a run pointless: returns the outcome to report instead. An
/// unreachable goal or a proof of `mapf_core::feasibility` ends the run as infeasible; a
/// memory budget that the distance tables alone would fill ends it here, before they are
/// built.
pub fn precheck(instance: &Instance, w: f64, budget: &Budget) -> Option<Outcome> {
    if let Some(why) = Infeasibility::unreachable(instance).or_else(|| mapf_core::feasibility::prove(instance)) {
        return Some(Outcome::Infeasible(why));
    }
    debug_assert!(w >= 1.0 && w.is_finite(), "w is checked by the caller");
    if budget.max_memory_bytes.is_some_and(|cap| Problem::estimated_fixed_bytes(instance) >= cap) {
        return Some(Outcome::ResourceLimit(Limit::Memory));
    }
    None
}

/// An expander over `problem` with `config`'s bypass, effort cap, conflict choice and
/// reasoning.
pub fn expander(problem: Arc<Problem>, config: &EcbsConfig) -> Expander {
    let mut ex = Expander::new(problem, config.bypass, config.ll_effort_cap);
    ex.choice = config.choice;
    ex.reasoning = config.reasoning;
    ex.heuristic = config.heuristic;
    ex
}

/// Adds `ex`'s work (high-level and low-level) to `stats`.
pub fn add_counters(stats: &mut Stats, ex: &Expander) {
    let ll = ex.ll_counters();
    stats.ll_expanded += ll.expanded;
    stats.ll_generated += ll.generated;
    stats.ll_searches += ex.counters.ll_searches;
    stats.hl_expanded += ex.counters.expanded;
    stats.hl_generated += ex.counters.generated;
    stats.bypasses += ex.counters.bypasses;
    stats.target_splits += ex.counters.target_splits;
    stats.corridor_splits += ex.counters.corridor_splits;
    stats.rectangle_splits += ex.counters.rectangle_splits;
}

/// The solution of a conflict-free node, trimmed.
pub fn solution_of(node: &HlNode) -> Solution {
    Solution::new(node.paths.iter().map(|p| p.to_vec()).collect())
}

/// The outcome of popping conflict-free `node` when the lower bound was `lb`, with the
/// solution's fields of `stats` filled in.
pub fn solved(stats: &mut Stats, instance: &Instance, node: &HlNode, lb: u64) -> Outcome {
    let solution = solution_of(node);
    stats.soc = solution.soc(&instance.goals);
    stats.makespan = solution.makespan(&instance.goals);
    stats.lb = Some(lb);
    Outcome::Solved(solution)
}

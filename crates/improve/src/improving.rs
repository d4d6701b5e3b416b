//! [`Improving`]: any [`Solver`] followed by the improvement ([`improve`]) on its
//! solution, within the run's budget, reusing the search's distance tables when it
//! hands them over; and [`estimated_bytes`], what the improvement holds.

use crate::replan::{DEFAULT_GROUP, Limits, Neighbourhoods, Replanning, SEARCH_EXPANSIONS, Setting, cost, improve};
use crate::reserve::DENSE_STATES;
use crate::sipp::NODES_PER_EXPANSION;
use lowlevel::{DistTable, build_all, table_bytes};
use mapf_core::{Budget, Cell, Grid, ImproveFigures, Instance, Outcome, Solution, SolveReport, Solver};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// Distance tables built between two looks at the limits.
const TABLES_PER_CHECK: usize = 256;

/// An estimate of the bytes [`improve`] and the distance tables it needs hold on
/// `instance` from `solution` with `threads` threads: the tables, and per thread the
/// reservation table (its dense part, the hashed states past it, and the cell-major
/// slots of occupancy bits and next-step codes for paths up to twice the longest, at
/// most twice that after growing) and one search's states, nodes and buckets (at most
/// [`NODES_PER_EXPANSION`] nodes per expansion allowed, plus one expansion's).
pub fn estimated_bytes(instance: &Instance, solution: &Solution, threads: usize) -> u64 {
    let cells = instance.grid.num_cells() as u64;
    let tables = (table_bytes(instance.grid.num_cells()) * instance.num_agents()) as u64;
    let states: u64 = solution.paths.iter().map(|p| p.len() as u64).sum();
    let longest = solution.paths.iter().map(|p| p.len() as u64).max().unwrap_or(0);
    let window = 2 * longest + 16;
    let dense = 4 * (DENSE_STATES as u64).min(window * cells);
    // hashed states 16 bytes; slots 4 bits per (cell, t); per cell resting and until 12
    let reservations = dense + 16 * states + cells * window + 12 * cells;
    // A search's time limit is at most the plan's horizon plus the cells. Nodes take 24
    // bytes, their visited states 12 and bucket entries 4; one expansion makes at most
    // one node per safe interval of each neighbour.
    let nodes = NODES_PER_EXPANSION * SEARCH_EXPANSIONS + 4 * (window + cells);
    let search = 8 * cells + nodes * (24 + 12 + 4) + 24 * (window + cells);
    tables + threads.max(1) as u64 * (reservations + search)
}

/// Whether `dist` can be `instance`'s distance tables: one per agent, sized for its grid,
/// 0 at each goal. (A handoff comes from the solver of the same run; this guards against a
/// solver that hands over something else.)
fn fits(dist: &[DistTable], instance: &Instance) -> bool {
    let bytes = table_bytes(instance.grid.num_cells());
    dist.len() == instance.num_agents()
        && dist.iter().zip(&instance.goals).all(|(d, &g)| d.bytes() == bytes && d.get(g) == 0)
}

/// Distance tables for `goals`, built in parallel a chunk at a time; `None` if the
/// limits are reached first (a large map's tables take long enough to matter).
fn tables_within(grid: &Grid, goals: &[Cell], limits: &Limits) -> Option<Vec<DistTable>> {
    let mut out = Vec::with_capacity(goals.len());
    for chunk in goals.chunks(TABLES_PER_CHECK) {
        if limits.reached(0) {
            return None;
        }
        out.extend(build_all(grid, chunk));
    }
    Some(out)
}

/// Parameters of [`Improving`].
#[derive(Clone, Debug, PartialEq)]
pub struct ImproveConfig {
    /// The most time spent improving after the solution (never past the budget's
    /// deadline); zero: no time limit of its own (then `max_tries` should be set, else
    /// nothing is improved).
    pub time: Duration,
    /// The most replanning attempts (`None`: as many as `time` allows). With a limit and
    /// no deadline reached, runs repeat exactly.
    pub max_tries: Option<u64>,
    /// The most agents replanned together.
    pub group: usize,
    /// Threads (at least 1; on N > 1, rounds of `16 N` groups replanned at once). The
    /// result depends on it but not on the threads' timing.
    pub threads: usize,
    pub seed: u64,
    /// How the groups are picked.
    pub rule: Neighbourhoods,
}

impl ImproveConfig {
    /// Its group size, thread count, seed and rule.
    pub fn replanning(&self) -> Replanning {
        Replanning { group: self.group, threads: self.threads, seed: self.seed, rule: self.rule }
    }
}

impl Default for ImproveConfig {
    fn default() -> Self {
        ImproveConfig {
            time: Duration::from_secs(1),
            max_tries: None,
            group: DEFAULT_GROUP,
            threads: 1,
            seed: 0,
            rule: Neighbourhoods::default(),
        }
    }
}

/// A solver followed by [`improve`] on its solution, under the inner solver's name. The
/// search's LB is kept, so the reported `SOC <= w * LB` still holds; the stats'
/// `runtime_ms` includes the improvement, whose own time (distance tables included) is
/// `phase_ms.improve`. The improvement stops at its own time, the budget's deadline
/// and cancel flag, and is skipped (`stats.improve` stays `None`) when
/// [`estimated_bytes`] exceeds the budget's memory cap.
#[derive(Debug)]
pub struct Improving<S> {
    pub inner: S,
    pub config: ImproveConfig,
}

impl<S: Solver> Solver for Improving<S> {
    fn name(&self) -> String {
        self.inner.name()
    }

    fn solve(&mut self, instance: &Instance, budget: &Budget) -> SolveReport {
        let started = Instant::now();
        let improving = !(self.config.time.is_zero() && self.config.max_tries.is_none());
        // The search's distance tables, if it hands them over, save building them again.
        self.inner.keep_handoff(improving);
        let mut report = self.inner.solve(instance, budget);
        let handed = self.inner.take_handoff();
        self.inner.keep_handoff(false);
        let Outcome::Solved(solution) = &report.outcome else { return report };
        if !improving {
            return report;
        }
        // The search is over and its memory given back; the improvement needs distance
        // tables (the search's, or built again) and its own tables, which must fit the
        // same budget.
        if budget.max_memory_bytes.is_some_and(|cap| estimated_bytes(instance, solution, self.config.threads) > cap) {
            return report;
        }
        let t = Instant::now();
        // A zero time means: only the try limit (and the budget's own deadline); a time
        // too large for the clock, no limit of its own.
        let own = (!self.config.time.is_zero()).then(|| t.checked_add(self.config.time)).flatten();
        let deadline = match (own, budget.deadline) {
            (Some(a), Some(b)) => Some(a.min(b)),
            (a, b) => a.or(b),
        };
        let limits = Limits {
            budget: Budget {
                deadline,
                cancel: budget.cancel.clone(),
                resident: budget.resident.clone(),
                progress: budget.progress.clone(),
                ..Budget::default()
            },
            max_tries: self.config.max_tries,
        };
        // The tables count against the improvement's time when they are built here.
        let mut paths = solution.clone().trimmed(&instance.goals).paths;
        let handed = handed.map(|h| h.tables).filter(|d| fits(d, instance));
        let reused_tables = handed.is_some();
        let tables = match handed {
            Some(dist) => Some(dist),
            None => tables_within(&instance.grid, &instance.goals, &limits).map(Arc::new),
        };
        let mut figures = match tables {
            Some(dist) => {
                let setting =
                    Setting { grid: &instance.grid, dist: &dist, starts: &instance.starts, goals: &instance.goals };
                ImproveFigures { reused_tables, ..improve(setting, &mut paths, self.config.replanning(), &limits) }
            }
            None => ImproveFigures { soc_before: paths.iter().map(|p| cost(p)).sum(), ..ImproveFigures::default() },
        };
        // The trace on the solve's clock, from the search's plan on.
        let shift = (t - started).as_millis() as u64;
        let points = figures.trace.iter().map(|&(ms, soc)| (shift + ms, soc));
        figures.trace = std::iter::once((report.stats.runtime_ms as u64, figures.soc_before)).chain(points).collect();
        let improved = Solution::new(paths);
        let stats = &mut report.stats;
        stats.soc = improved.soc(&instance.goals);
        stats.makespan = improved.makespan(&instance.goals);
        stats.improve = Some(figures);
        stats.phase_ms.improve = Some(t.elapsed().as_secs_f64() * 1e3);
        stats.runtime_ms = started.elapsed().as_secs_f64() * 1e3;
        report.outcome = Outcome::Solved(improved);
        report
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mapf_core::{Handoff, Stats};

    /// A "solver" that returns a fixed plan.
    struct Fixed(Solution);

    impl Solver for Fixed {
        fn name(&self) -> String {
            "fixed".into()
        }

        fn solve(&mut self, instance: &Instance, _: &Budget) -> SolveReport {
            let stats = Stats { soc: self.0.soc(&instance.goals), lb: Some(4), ..Stats::default() };
            SolveReport { outcome: Outcome::Solved(self.0.clone()), stats }
        }
    }

    /// Two agents on a 4x3 map; agent 0 takes a detour (cost 6 for distance 3) and agent
    /// 1 waits twice (cost 3 for distance 1), none of it needed.
    fn setup() -> (Instance, Solution) {
        let grid = Arc::new(Grid::from_ascii("....\n....\n...."));
        let inst = Instance::from_coords("t", "t.map", grid, &[(0, 0), (0, 2)], &[(3, 0), (1, 2)]).unwrap();
        let c = |x, y| inst.grid.cell_at(x, y).unwrap();
        let detour = vec![c(0, 0), c(0, 1), c(1, 1), c(2, 1), c(3, 1), c(3, 1), c(3, 0)];
        let waits = vec![c(0, 2), c(0, 2), c(0, 2), c(1, 2)];
        (inst, Solution::new(vec![detour, waits]))
    }

    fn improving(sol: Solution, max_tries: Option<u64>) -> Improving<Fixed> {
        Improving { inner: Fixed(sol), config: ImproveConfig { time: Duration::ZERO, max_tries, ..Default::default() } }
    }

    #[test]
    fn replanning_removes_needless_detours_and_waits() {
        let (inst, sol) = setup();
        let r = improving(sol, Some(10)).solve(&inst, &Budget::unlimited());
        let Outcome::Solved(better) = &r.outcome else { panic!("{:?}", r.outcome) };
        assert!(mapf_core::validate::validate(&inst, better).is_empty());
        assert_eq!(r.stats.soc, Some(4), "both agents at their distance: {:?}", better.paths);
        assert_eq!(r.stats.lb, Some(4), "the LB is the search's");
        let figures = r.stats.improve.as_ref().unwrap();
        assert_eq!((figures.soc_before, figures.kept), (9, 2));
        assert!(r.stats.phase_ms.improve.is_some());
        // the SOC over time: the search's plan first, then only falls, ending at the
        // improved plan's, all within the solve's time
        let trace = &figures.trace;
        assert_eq!(trace.first().map(|p| p.1), Some(9), "{trace:?}");
        assert_eq!(trace.last().map(|p| p.1), Some(4), "{trace:?}");
        assert!(trace.windows(2).all(|w| w[0].0 <= w[1].0 && w[0].1 > w[1].1), "{trace:?}");
        assert!(trace.iter().all(|&(ms, _)| ms as f64 <= r.stats.runtime_ms + 1.0), "{trace:?}");
    }

    /// A fixed plan that hands over `tables` when asked to keep them, and logs the asks.
    struct Handing {
        plan: Solution,
        tables: Handoff,
        keep: bool,
        asks: Vec<bool>,
    }

    impl Solver for Handing {
        fn name(&self) -> String {
            "handing".into()
        }

        fn solve(&mut self, instance: &Instance, budget: &Budget) -> SolveReport {
            Fixed(self.plan.clone()).solve(instance, budget)
        }

        fn keep_handoff(&mut self, keep: bool) {
            self.keep = keep;
            self.asks.push(keep);
        }

        fn take_handoff(&mut self) -> Option<Handoff> {
            self.keep.then(|| self.tables.clone())
        }
    }

    #[test]
    fn the_searchs_tables_are_reused_when_they_fit() {
        let (inst, sol) = setup();
        let config = ImproveConfig { time: Duration::ZERO, max_tries: Some(10), ..Default::default() };
        let own = improving(sol.clone(), Some(10)).solve(&inst, &Budget::unlimited());
        assert!(!own.stats.improve.as_ref().unwrap().reused_tables, "Fixed hands nothing over");
        let handoff = |goals: &[Cell]| Handoff { tables: Arc::new(lowlevel::build_all(&inst.grid, goals)) };
        let good = handoff(&inst.goals);
        // the goals the other way round: tables of the right size but not these goals'
        let swapped = handoff(&[inst.goals[1], inst.goals[0]]);
        let short = handoff(&inst.goals[..1]);
        let none = handoff(&[]);
        for (tables, fits) in [(good, true), (swapped, false), (short, false), (none.clone(), false)] {
            let inner = Handing { plan: sol.clone(), tables, keep: false, asks: Vec::new() };
            let mut run = Improving { inner, config: config.clone() };
            let r = run.solve(&inst, &Budget::unlimited());
            let figures = r.stats.improve.as_ref().unwrap();
            assert_eq!(figures.reused_tables, fits);
            // the same improvement either way
            assert_eq!((r.stats.soc, figures.kept), (own.stats.soc, own.stats.improve.as_ref().unwrap().kept));
            assert_eq!(run.inner.asks, [true, false], "kept for the run only");
        }
        // no improvement asked for: nothing is kept
        let inner = Handing { plan: sol, tables: none, keep: false, asks: Vec::new() };
        let mut off = Improving { inner, config: ImproveConfig { time: Duration::ZERO, ..Default::default() } };
        off.solve(&inst, &Budget::unlimited());
        assert_eq!(off.inner.asks, [false, false]);
    }

    #[test]
    fn limits_are_kept() {
        let (inst, sol) = setup();
        // no time and no attempts: nothing runs
        let r = improving(sol.clone(), None).solve(&inst, &Budget::unlimited());
        assert_eq!((r.stats.soc, r.stats.improve.is_none()), (Some(9), true));
        // one attempt: the least delayed agent alone (agent 1, two waits)
        let r = improving(sol.clone(), Some(1)).solve(&inst, &Budget::unlimited());
        assert_eq!((r.stats.soc, r.stats.improve.as_ref().map(|f| f.tried)), (Some(7), Some(1)));
        // the rule before: the most delayed first (agent 0, a detour of 3)
        let mut toss = improving(sol.clone(), Some(1));
        toss.config.rule = Neighbourhoods::Toss;
        assert_eq!(toss.solve(&inst, &Budget::unlimited()).stats.soc, Some(6));
        // a deadline already past: no attempt, the plan as it was
        let past = Budget { deadline: Some(Instant::now()), ..Budget::default() };
        let r = improving(sol.clone(), Some(10)).solve(&inst, &past);
        assert_eq!((r.stats.soc, r.stats.improve.as_ref().map(|f| f.tried)), (Some(9), Some(0)));
        // a time too large for the clock: the attempt limit still holds
        let mut huge = improving(sol.clone(), Some(1));
        huge.config.time = Duration::MAX;
        assert_eq!(huge.solve(&inst, &Budget::unlimited()).stats.soc, Some(7));
        // a memory cap its tables would not fit under: skipped
        let r = improving(sol.clone(), Some(10)).solve(&inst, &Budget::unlimited().with_memory(1 << 20));
        assert!(r.stats.improve.is_none() && r.stats.soc == Some(9));
        assert!(estimated_bytes(&inst, &sol, 1) > 1 << 20);
        assert!(estimated_bytes(&inst, &sol, 2) > estimated_bytes(&inst, &sol, 1));
    }
}

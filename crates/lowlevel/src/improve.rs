//! Improving a valid plan after the search (large-neighbourhood replanning, in the
//! manner of MAPF-LNS, Li et al. 2021): take a few agents out, plan them again one after
//! another, each on a shortest path that collides with nobody left in the plan
//! ([`ShortestSafe`]), keep the new paths when their costs sum to less, and put the old
//! ones back otherwise. The plan stays valid after every step and its SOC never rises,
//! so a bound `SOC <= w * LB` proven by the search still holds.
//!
//! First every delayed agent is tried alone, most delayed first. Then, until the limits
//! or until many groups in a row lowered nothing ([`STALE_TRIES_PER_AGENT`]), groups: a
//! delayed agent, picked at random, with the agents standing on one of its shortest
//! paths when it would pass, planned in a random order.
//!
//! [`Improving`] wraps any [`Solver`] to run this on its solution within the budget.

use crate::dist::{DistTable, build_all, table_bytes};
use crate::reserve::{DENSE_STATES, Reservations, Safe, ShortestSafe};
use mapf_core::generate::below;
use mapf_core::{Budget, Cell, Grid, ImproveFigures, Instance, Outcome, Solution, SolveReport, Solver};
use rand_chacha::ChaCha8Rng;
use rand_core::SeedableRng;
use std::time::{Duration, Instant};

/// Expansions one replanning search may spend.
pub const SEARCH_EXPANSIONS: u64 = 20_000;

/// The default group size ([`ImproveConfig::group`]).
pub const DEFAULT_GROUP: usize = 8;

/// Distance tables built between two looks at the limits.
const TABLES_PER_CHECK: usize = 256;

/// The improvement ends early after `STALE_TRIES_PER_AGENT * agents + 1000` groups in a
/// row that lowered nothing.
pub const STALE_TRIES_PER_AGENT: u64 = 20;

/// When to stop improving (whichever comes first; at least one should be set).
#[derive(Clone, Debug, Default)]
pub struct Limits {
    /// Its deadline and cancel flag (Ctrl-C) are checked before every attempt.
    pub budget: Budget,
    /// Replanning attempts (single agents and groups alike).
    pub max_tries: Option<u64>,
}

impl Limits {
    fn reached(&self, tries: u64) -> bool {
        self.max_tries.is_some_and(|m| tries >= m) || self.budget.check_time().is_err()
    }
}

/// The instance data an improvement reads.
#[derive(Clone, Copy, Debug)]
pub struct Setting<'a> {
    pub grid: &'a Grid,
    pub dist: &'a [DistTable],
    pub starts: &'a [Cell],
    pub goals: &'a [Cell],
}

fn cost(path: &[Cell]) -> u64 {
    (path.len() - 1) as u64
}

/// Improves `paths`, a valid plan whose paths end on their final arrival (trimmed), in
/// place. `group` is the most agents replanned together (at least 1).
/// Returns what it did; `soc_before` is the plan's SOC as given.
pub fn improve(s: Setting<'_>, paths: &mut [Vec<Cell>], group: usize, seed: u64, limits: &Limits) -> ImproveFigures {
    let n = paths.len();
    // Room for paths up to twice the longest one in the dense part.
    let longest = paths.iter().map(|p| p.len()).max().unwrap_or(0);
    let mut table = Reservations::new(s.grid.num_cells(), 2 * longest + 16);
    for (a, p) in paths.iter().enumerate() {
        table.insert(a as u32, p);
    }
    let mut report = ImproveFigures { soc_before: paths.iter().map(|p| cost(p)).sum(), ..ImproveFigures::default() };
    let mut search = ShortestSafe::new();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let lb: Vec<u64> = (0..n).map(|a| s.dist[a].get(s.starts[a]) as u64).collect();
    let delayed = |paths: &[Vec<Cell>]| -> Vec<usize> { (0..n).filter(|&a| cost(&paths[a]) > lb[a]).collect() };

    let mut order = delayed(paths);
    order.sort_by_key(|&a| (std::cmp::Reverse(cost(&paths[a]) - lb[a]), a));
    for &a in &order {
        if limits.reached(report.tried) {
            break;
        }
        report.tried += 1;
        report.kept += replan(s, paths, &[a], &lb, &mut table, &mut search) as u64;
    }
    let mut members = Vec::with_capacity(group.max(1));
    // Groups tried since one was last kept: past `stale_after` the plan is taken as
    // settled and the improvement ends before its limits.
    let (mut stale, stale_after) = (0u64, STALE_TRIES_PER_AGENT * n as u64 + 1000);
    'groups: while group > 1 && stale < stale_after {
        let candidates = delayed(paths);
        if candidates.is_empty() {
            break;
        }
        // A batch of groups between two looks at who is delayed.
        for _ in 0..64 {
            if limits.reached(report.tried) {
                break 'groups;
            }
            let a = candidates[below(&mut rng, candidates.len())];
            members.clear();
            members.push(a);
            blockers(s, a, &table, &mut rng, group, &mut members);
            for i in (1..members.len()).rev() {
                members.swap(i, below(&mut rng, i + 1));
            }
            report.tried += 1;
            if replan(s, paths, &members, &lb, &mut table, &mut search) {
                report.kept += 1;
                stale = 0;
            } else {
                stale += 1;
            }
        }
    }
    report.expanded = search.expanded;
    report
}

/// Adds to `members` (up to `size`) the agents found on one of `a`'s shortest paths
/// from its start (a random one), at the times `a` would be there or one step later.
fn blockers(
    s: Setting<'_>,
    a: usize,
    table: &Reservations,
    rng: &mut ChaCha8Rng,
    size: usize,
    members: &mut Vec<usize>,
) {
    let (goal, dist) = (s.goals[a], &s.dist[a]);
    let (mut c, mut t) = (s.starts[a], 0u32);
    let mut closer = Vec::with_capacity(4);
    while members.len() < size {
        for dt in 0..2 {
            if let Some(x) = table.occupant(c, t + dt)
                && members.len() < size
                && !members.contains(&(x as usize))
            {
                members.push(x as usize);
            }
        }
        if c == goal {
            break;
        }
        let d = dist.get(c);
        closer.clear();
        closer.extend(s.grid.neighbors(c).filter(|&m| dist.get(m) < d));
        c = closer[below(rng, closer.len())];
        t += 1;
    }
}

/// Replans `members` in order against everyone else, keeps the new paths if their costs
/// sum to less than the old ones' and restores the old ones otherwise. Returns whether
/// it kept the new ones.
fn replan(
    s: Setting<'_>,
    paths: &mut [Vec<Cell>],
    members: &[usize],
    lb: &[u64],
    table: &mut Reservations,
    search: &mut ShortestSafe,
) -> bool {
    let old_sum: u64 = members.iter().map(|&a| cost(&paths[a])).sum();
    for &a in members {
        table.remove(a as u32, &paths[a]);
    }
    let mut fresh: Vec<Vec<Cell>> = Vec::with_capacity(members.len());
    let (mut spent, mut rest_lb) = (0u64, members.iter().map(|&a| lb[a]).sum::<u64>());
    let mut ok = true;
    for &a in members {
        rest_lb -= lb[a];
        // The most this agent may cost for the group to come out cheaper.
        let Some(room) = old_sum.checked_sub(1 + spent + rest_lb) else {
            ok = false;
            break;
        };
        let room = room.min(u32::MAX as u64) as u32;
        match search.search(s.grid, &s.dist[a], (s.starts[a], s.goals[a]), table, room, SEARCH_EXPANSIONS) {
            Safe::Path(p) => {
                spent += cost(&p);
                table.insert(a as u32, &p);
                fresh.push(p);
            }
            Safe::NoPath | Safe::GaveUp => {
                ok = false;
                break;
            }
        }
    }
    if ok {
        for (&a, p) in members.iter().zip(fresh) {
            paths[a] = p;
        }
        return true;
    }
    for (&a, p) in members.iter().zip(&fresh) {
        table.remove(a as u32, p);
    }
    for &a in members {
        table.insert(a as u32, &paths[a]);
    }
    false
}

/// An estimate of the bytes [`improve`] and the distance tables it needs hold on
/// `instance` from `solution`: the tables, the reservation table (its dense part, the
/// hashed states past it, and the occupancy bits for paths up to twice the longest),
/// and one search's visited stamps, nodes and buckets.
pub fn estimated_bytes(instance: &Instance, solution: &Solution) -> u64 {
    let cells = instance.grid.num_cells() as u64;
    let tables = (table_bytes(instance.grid.num_cells()) * instance.num_agents()) as u64;
    let states: u64 = solution.paths.iter().map(|p| p.len() as u64).sum();
    let longest = solution.paths.iter().map(|p| p.len() as u64).max().unwrap_or(0);
    let window = 2 * longest + 16;
    let dense = 4 * (DENSE_STATES as u64).min(window * cells);
    let reservations = dense + 16 * states + cells * window / 8 + 8 * cells;
    // A search's time limit is at most the plan's horizon plus the cells.
    let stamps = 4 * (DENSE_STATES as u64).min((window + cells) * cells);
    let search = stamps + 5 * SEARCH_EXPANSIONS * 12 + 24 * (window + cells);
    tables + reservations + search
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
    pub seed: u64,
}

impl Default for ImproveConfig {
    fn default() -> Self {
        ImproveConfig { time: Duration::from_secs(1), max_tries: None, group: DEFAULT_GROUP, seed: 0 }
    }
}

/// A solver followed by [`improve`] on its solution, under the inner solver's name. The
/// search's LB is kept, so the reported `SOC <= w * LB` still holds; the stats'
/// `runtime_ms` includes the improvement, whose own time (distance tables included) is
/// `phase_ms["improve"]`. The improvement stops at its own time, the budget's deadline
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
        let mut report = self.inner.solve(instance, budget);
        let Outcome::Solved(solution) = &report.outcome else { return report };
        if self.config.time.is_zero() && self.config.max_tries.is_none() {
            return report;
        }
        // The search is over and its memory given back; the improvement needs distance
        // tables again and its own tables, which must fit the same budget.
        if budget.max_memory_bytes.is_some_and(|cap| estimated_bytes(instance, solution) > cap) {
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
            budget: Budget { deadline, cancel: budget.cancel.clone(), ..Budget::default() },
            max_tries: self.config.max_tries,
        };
        // The tables count against the improvement's time.
        let mut paths = solution.clone().trimmed(&instance.goals).paths;
        let figures = match tables_within(&instance.grid, &instance.goals, &limits) {
            Some(dist) => {
                let setting =
                    Setting { grid: &instance.grid, dist: &dist, starts: &instance.starts, goals: &instance.goals };
                improve(setting, &mut paths, self.config.group, self.config.seed, &limits)
            }
            None => ImproveFigures { soc_before: paths.iter().map(|p| cost(p)).sum(), ..ImproveFigures::default() },
        };
        let improved = Solution::new(paths);
        let stats = &mut report.stats;
        stats.soc = improved.soc(&instance.goals);
        stats.makespan = improved.makespan(&instance.goals);
        stats.improve = Some(figures);
        stats.phase_ms.insert("improve".into(), t.elapsed().as_secs_f64() * 1e3);
        stats.runtime_ms = started.elapsed().as_secs_f64() * 1e3;
        report.outcome = Outcome::Solved(improved);
        report
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mapf_core::Stats;
    use std::sync::Arc;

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
        assert!(r.stats.phase_ms.contains_key("improve"));
    }

    #[test]
    fn limits_are_kept() {
        let (inst, sol) = setup();
        // no time and no attempts: nothing runs
        let r = improving(sol.clone(), None).solve(&inst, &Budget::unlimited());
        assert_eq!((r.stats.soc, r.stats.improve.is_none()), (Some(9), true));
        // one attempt: the most delayed agent alone
        let r = improving(sol.clone(), Some(1)).solve(&inst, &Budget::unlimited());
        assert_eq!((r.stats.soc, r.stats.improve.as_ref().map(|f| f.tried)), (Some(6), Some(1)));
        // a deadline already past: no attempt, the plan as it was
        let past = Budget { deadline: Some(Instant::now()), ..Budget::default() };
        let r = improving(sol.clone(), Some(10)).solve(&inst, &past);
        assert_eq!((r.stats.soc, r.stats.improve.as_ref().map(|f| f.tried)), (Some(9), Some(0)));
        // a time too large for the clock: the attempt limit still holds
        let mut huge = improving(sol.clone(), Some(1));
        huge.config.time = Duration::MAX;
        assert_eq!(huge.solve(&inst, &Budget::unlimited()).stats.soc, Some(6));
        // a memory cap its tables would not fit under: skipped
        let r = improving(sol.clone(), Some(10)).solve(&inst, &Budget::unlimited().with_memory(1 << 20));
        assert!(r.stats.improve.is_none() && r.stats.soc == Some(9));
        assert!(estimated_bytes(&inst, &sol) > 1 << 20);
    }
}

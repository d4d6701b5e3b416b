//! Improving a valid plan after the search (large-neighbourhood replanning, in the
//! manner of MAPF-LNS, Li et al. 2021): take a few agents out, plan them again one after
//! another, each on a shortest path that collides with nobody left in the plan
//! (safe-interval search, [`Sipp`]), keep the new paths when their costs sum to less, and put the old
//! ones back otherwise. The plan stays valid after every step and its SOC never rises,
//! so a bound `SOC <= w * LB` proven by the search still holds.
//!
//! First every delayed agent is tried alone, most delayed first. Then, until the limits
//! or until many groups in a row lowered nothing ([`STALE_TRIES_PER_AGENT`]), groups: a
//! delayed agent, picked at random, with (by a coin toss) the agents standing on one of
//! its shortest paths when it would pass, planned in a random order, or the agents that
//! cross its goal after it could be there, planned after it.
//!
//! On more than one thread the groups are replanned in rounds (see [`Round`]): disjoint
//! groups in parallel against the plan as the round began, committed in order.
//!
//! [`Improving`] wraps any [`Solver`] to run this on its solution within the budget.

use crate::dist::{DistTable, build_all, table_bytes};
use crate::per_thread::PerThread;
use crate::reserve::{DENSE_STATES, Reservations, Safe};
use crate::sipp::{NODES_PER_EXPANSION, Sipp};
use mapf_core::generate::below;
use mapf_core::{Budget, Cell, Grid, ImproveFigures, Instance, Outcome, Solution, SolveReport, Solver};
use rand_chacha::ChaCha8Rng;
use rand_core::SeedableRng;
use rayon::prelude::*;
use std::sync::Arc;
use std::time::{Duration, Instant};

/// Expansions (safe intervals) one replanning search may spend. Measured with
/// `improvebench` on PB-ECBS's plan for 4000 warehouse agents, 12 s on 2 threads: 5000,
/// 10,000, 20,000 and 40,000 end at SOC / LB 1.0237, 1.0230, 1.0217 and 1.0216 (cheaper
/// paths for single agents mostly need long searches), 80,000 no better.
pub const SEARCH_EXPANSIONS: u64 = 40_000;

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
        self.room(tries) == 0
    }

    /// How many more attempts may start after `tries` (none once the time is up).
    fn room(&self, tries: u64) -> usize {
        if self.budget.check_time().is_err() {
            return 0;
        }
        self.max_tries.map_or(usize::MAX, |m| m.saturating_sub(tries).min(usize::MAX as u64) as usize)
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

/// How [`improve`] replans.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Replanning {
    /// The most agents replanned together (at least 1).
    pub group: usize,
    /// Threads (at least 1): on N > 1, rounds of `16 N` groups replanned at once (see
    /// [`Round`]).
    pub threads: usize,
    pub seed: u64,
}

/// Improves `paths`, a valid plan whose paths end on their final arrival (trimmed), in
/// place. Returns what it did; `soc_before` is the plan's SOC as given.
///
/// The plan depends on `how` and the limits, not on how the threads are scheduled:
/// with a limit on attempts, runs with the same `how` repeat exactly. (`expanded` may
/// vary a little: a failing search's time limit depends on the longest path its
/// thread's table has held.) If the OS refuses the threads, it runs on one.
pub fn improve(s: Setting<'_>, paths: &mut [Vec<Cell>], how: Replanning, limits: &Limits) -> ImproveFigures {
    let threads = how.threads.max(1);
    if threads > 1
        && let Ok(pool) =
            rayon::ThreadPoolBuilder::new().num_threads(threads).thread_name(|i| format!("improve-{i}")).build()
    {
        return pool.install(|| improve_with(s, paths, Replanning { threads, ..how }, limits));
    }
    // One thread (or the OS refused more): the same rounds, one group each.
    improve_with(s, paths, Replanning { threads: 1, ..how }, limits)
}

fn improve_with(s: Setting<'_>, paths: &mut [Vec<Cell>], how: Replanning, limits: &Limits) -> ImproveFigures {
    let Replanning { group, threads, seed } = how;
    let n = paths.len();
    // Room for paths up to twice the longest one in the dense part.
    let longest = paths.iter().map(|p| p.len()).max().unwrap_or(0);
    let mut table = Reservations::new(s.grid.num_cells(), 2 * longest + 16);
    for (a, p) in paths.iter().enumerate() {
        table.insert(a as u32, p);
    }
    let mut report = ImproveFigures {
        soc_before: paths.iter().map(|p| cost(p)).sum(),
        threads: threads as u64,
        ..ImproveFigures::default()
    };
    let lb: Vec<u64> = (0..n).map(|a| s.dist[a].get(s.starts[a]) as u64).collect();
    let mut round = Round::new(table, threads);
    let per_round = round.size();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let delayed = |paths: &[Vec<Cell>]| -> Vec<usize> { (0..n).filter(|&a| cost(&paths[a]) > lb[a]).collect() };

    let mut order = delayed(paths);
    order.sort_by_key(|&a| (std::cmp::Reverse(cost(&paths[a]) - lb[a]), a));
    for chunk in order.chunks(per_round) {
        let room = limits.room(report.tried);
        if room == 0 {
            break;
        }
        round.groups.clear();
        round.groups.extend(chunk.iter().take(room).map(|&a| vec![a]));
        report.tried += round.groups.len() as u64;
        for fate in round.run(s, paths, &lb) {
            tally(&mut report, fate);
        }
    }
    // Groups tried since one was last kept: past `stale_after` the plan is taken as
    // settled and the improvement ends before its limits.
    let (mut stale, stale_after) = (0u64, STALE_TRIES_PER_AGENT * n as u64 + 1000);
    let mut taken: Vec<usize> = Vec::with_capacity(per_round * group);
    'groups: while group > 1 && stale < stale_after {
        let candidates = delayed(paths);
        if candidates.is_empty() {
            break;
        }
        // A batch of groups between two looks at who is delayed.
        let mut batch = 0;
        while batch < 64 {
            let room = limits.room(report.tried).min(per_round);
            if room == 0 {
                break 'groups;
            }
            // Groups of one round share no agent.
            round.groups.clear();
            taken.clear();
            for _ in 0..room {
                let a = candidates[below(&mut rng, candidates.len())];
                if taken.contains(&a) {
                    continue;
                }
                let mut members = vec![a];
                let table = round.table();
                // The agent first, then those who pass its goal after it could be there.
                let first = if below(&mut rng, 2) == 0 && passers(s, a, table, group, &taken, &mut members) {
                    1
                } else {
                    members.truncate(1);
                    blockers(s, a, table, &mut rng, group, &taken, &mut members);
                    0
                };
                for i in (first + 1..members.len()).rev() {
                    members.swap(i, first + below(&mut rng, i + 1 - first));
                }
                taken.extend_from_slice(&members);
                round.groups.push(members);
            }
            batch += room;
            report.tried += round.groups.len() as u64;
            for fate in round.run(s, paths, &lb) {
                tally(&mut report, fate);
                if fate == Fate::Kept {
                    stale = 0;
                } else {
                    stale += 1;
                }
            }
        }
    }
    report.expanded = round.workers.iter_mut().map(|w| w.search.expanded).sum();
    report
}

/// Adds to `members` (up to `size`) the agents found on one of `a`'s shortest paths
/// from its start (a random one), at the times `a` would be there or one step later,
/// leaving out those in `taken`.
fn blockers(
    s: Setting<'_>,
    a: usize,
    table: &Reservations,
    rng: &mut ChaCha8Rng,
    size: usize,
    taken: &[usize],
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
                && !taken.contains(&(x as usize))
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

/// Adds to `members` (up to `size`) the agents other than `a` that stand on `a`'s goal
/// at or after the time `a` could first be there, the latest first, leaving out those
/// in `taken`.
/// Returns whether it found any.
fn passers(
    s: Setting<'_>,
    a: usize,
    table: &Reservations,
    size: usize,
    taken: &[usize],
    members: &mut Vec<usize>,
) -> bool {
    let goal = s.goals[a];
    let Some(last) = table.last_pass(goal) else { return false };
    // The latest first: only with those out of the way can `a` arrive any earlier.
    for t in (s.dist[a].get(s.starts[a])..=last).rev() {
        if members.len() >= size {
            break;
        }
        if let Some(x) = table.occupant(goal, t).map(|x| x as usize)
            && !members.contains(&x)
            && !taken.contains(&x)
        {
            members.push(x);
        }
    }
    members.len() > 1
}

/// One thread's scratch: its own copy of the plan's reservation table and a search.
struct Worker {
    table: Reservations,
    search: Sipp,
}

/// Groups replanned at once, in the manner of PB-ECBS's parallel bypass: the round's
/// groups are replanned in parallel, each against a copy of the table as it was when
/// the round began (one copy per thread, given back as it was after each group), and
/// then committed one after another, in order. A group's new paths avoid everyone's old
/// paths but not the new paths of the groups before it in the round, so each is checked
/// against the table as the earlier commits left it ([`Reservations::admits`]); a group
/// whose check fails keeps its old paths (which the earlier groups planned around).
/// Every copy then takes the same commits, so all are equal again when the next round
/// begins, and what a round keeps does not depend on which thread planned which group.
struct Round {
    /// One per thread; the first one's table is the plan's between rounds.
    workers: PerThread<Worker>,
    /// The groups of the next round, pairwise disjoint, at most [`Round::size`].
    groups: Vec<Vec<usize>>,
}

/// What became of one replanning attempt.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Fate {
    Kept,
    /// No cheaper paths found (within the searches' limits).
    NotCheaper,
    /// Cheaper, but colliding with a group committed before it in the same round.
    Clashed,
}

fn tally(report: &mut ImproveFigures, fate: Fate) {
    match fate {
        Fate::Kept => report.kept += 1,
        Fate::Clashed => report.clashed += 1,
        Fate::NotCheaper => {}
    }
}

/// Groups per thread in a round with more than one thread: enough that one slow group
/// does not leave the other threads idle for long. On PB-ECBS's plan for 4000 warehouse
/// agents (12 s, 2 threads, two runs each): 4 a thread made 607-682 attempts a second
/// and ended at SOC/LB 1.0203-1.0207, 16 700-808 and 1.0197-1.0203 (76 clashes against
/// 27), 32 776-837 and 1.0199-1.0201 (233 clashes).
const GROUPS_PER_THREAD: usize = 16;

impl Round {
    fn new(table: Reservations, threads: usize) -> Round {
        let workers = PerThread::new(threads, || Worker { table: table.clone(), search: Sipp::new() });
        Round { workers, groups: Vec::new() }
    }

    /// The most groups in one round: one on one thread (each group then sees the
    /// commits of all before it, as a plain serial loop would).
    fn size(&self) -> usize {
        match self.workers.len() {
            1 => 1,
            n => n * GROUPS_PER_THREAD,
        }
    }

    /// The plan's table as it is between rounds.
    fn table(&mut self) -> &Reservations {
        &self.workers.first_mut().table
    }

    /// Replans the groups, commits those that came out cheaper and still fit, and tells
    /// what became of each.
    fn run(&mut self, s: Setting<'_>, paths: &mut [Vec<Cell>], lb: &[u64]) -> Vec<Fate> {
        let Round { workers, groups } = self;
        if workers.len() == 1 {
            // The only copy: a cheaper group stays in it as planned (nothing can clash).
            let w = workers.first_mut();
            let mut fates = Vec::with_capacity(groups.len());
            for g in groups.iter() {
                let fate = match replan(s, paths, g, lb, w, true) {
                    Some(fresh) => {
                        for (&a, p) in g.iter().zip(fresh) {
                            paths[a] = p;
                        }
                        Fate::Kept
                    }
                    None => Fate::NotCheaper,
                };
                fates.push(fate);
            }
            return fates;
        }
        let shared: &[Vec<Cell>] = paths;
        let fresh: Vec<Option<Vec<Vec<Cell>>>> =
            groups.par_iter().with_max_len(1).map(|g| replan(s, shared, g, lb, &mut workers.mine(), false)).collect();
        let mut kept = Vec::with_capacity(groups.len());
        for (members, fresh) in groups.iter().zip(fresh) {
            let Some(fresh) = fresh else {
                kept.push(Fate::NotCheaper);
                continue;
            };
            let ok = commit(&mut workers.first_mut().table, paths, members, &fresh);
            if ok {
                for w in workers.iter_mut().skip(1) {
                    swap_in(&mut w.table, paths, members, &fresh);
                }
                for (&a, p) in members.iter().zip(fresh) {
                    paths[a] = p;
                }
            }
            kept.push(if ok { Fate::Kept } else { Fate::Clashed });
        }
        kept
    }
}

/// Replaces `members`' paths in `table` by `fresh` if each fits there; otherwise leaves
/// the table as it was. Returns whether it replaced them.
fn commit(table: &mut Reservations, paths: &[Vec<Cell>], members: &[usize], fresh: &[Vec<Cell>]) -> bool {
    for &a in members {
        table.remove(a as u32, &paths[a]);
    }
    // The members were planned around each other: each needs checking only against
    // the table and those before it.
    let mut fits = 0;
    for (&a, p) in members.iter().zip(fresh) {
        if !table.admits(p) {
            break;
        }
        table.insert(a as u32, p);
        fits += 1;
    }
    if fits == members.len() {
        return true;
    }
    for (&a, p) in members.iter().zip(fresh).take(fits) {
        table.remove(a as u32, p);
    }
    for &a in members {
        table.insert(a as u32, &paths[a]);
    }
    false
}

/// Replaces `members`' paths in `table` by `fresh`, known to fit.
fn swap_in(table: &mut Reservations, paths: &[Vec<Cell>], members: &[usize], fresh: &[Vec<Cell>]) {
    for &a in members {
        table.remove(a as u32, &paths[a]);
    }
    for (&a, p) in members.iter().zip(fresh) {
        table.insert(a as u32, p);
    }
}

/// Replans `members` in order against everyone else in the worker's table. Returns the
/// new paths if their costs sum to less than the old ones'. The table is left as it was,
/// except that with `keep` it holds the new paths when they are returned.
fn replan(
    s: Setting<'_>,
    paths: &[Vec<Cell>],
    members: &[usize],
    lb: &[u64],
    worker: &mut Worker,
    keep: bool,
) -> Option<Vec<Vec<Cell>>> {
    let Worker { table, search } = worker;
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
    if ok && keep {
        return Some(fresh);
    }
    for (&a, p) in members.iter().zip(&fresh) {
        table.remove(a as u32, p);
    }
    for &a in members {
        table.insert(a as u32, &paths[a]);
    }
    ok.then_some(fresh)
}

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
}

impl ImproveConfig {
    /// Its group size, thread count and seed.
    pub fn replanning(&self) -> Replanning {
        Replanning { group: self.group, threads: self.threads, seed: self.seed }
    }
}

impl Default for ImproveConfig {
    fn default() -> Self {
        ImproveConfig { time: Duration::from_secs(1), max_tries: None, group: DEFAULT_GROUP, threads: 1, seed: 0 }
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
            budget: Budget { deadline, cancel: budget.cancel.clone(), ..Budget::default() },
            max_tries: self.config.max_tries,
        };
        // The tables count against the improvement's time when they are built here.
        let mut paths = solution.clone().trimmed(&instance.goals).paths;
        let handed = handed.and_then(|h| h.downcast::<Vec<DistTable>>().ok()).filter(|d| fits(d, instance));
        let reused_tables = handed.is_some();
        let tables = match handed {
            Some(dist) => Some(dist),
            None => tables_within(&instance.grid, &instance.goals, &limits).map(Arc::new),
        };
        let figures = match tables {
            Some(dist) => {
                let setting =
                    Setting { grid: &instance.grid, dist: &dist, starts: &instance.starts, goals: &instance.goals };
                ImproveFigures { reused_tables, ..improve(setting, &mut paths, self.config.replanning(), &limits) }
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
        assert!(r.stats.phase_ms.contains_key("improve"));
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
        let good: Handoff = Arc::new(crate::build_all(&inst.grid, &inst.goals));
        // the goals the other way round: tables of the right size but not these goals'
        let swapped: Handoff = Arc::new(crate::build_all(&inst.grid, &[inst.goals[1], inst.goals[0]]));
        let short: Handoff = Arc::new(crate::build_all(&inst.grid, &inst.goals[..1]));
        let other: Handoff = Arc::new(String::from("not tables"));
        for (tables, fits) in [(good, true), (swapped, false), (short, false), (other, false)] {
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
        let inner = Handing { plan: sol, tables: Arc::new(()), keep: false, asks: Vec::new() };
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
        assert!(estimated_bytes(&inst, &sol, 1) > 1 << 20);
        assert!(estimated_bytes(&inst, &sol, 2) > estimated_bytes(&inst, &sol, 1));
    }

    /// A valid plan on a random `side` x `side` map: agents planned one after another
    /// with the space-time A* (`astar`; those that find no path within a generous limit are left
    /// out), each after waiting a random while at its start so that there is something to
    /// improve.
    fn random_plan(side: u32, agents: usize, seed: u64) -> (Instance, Vec<Vec<Cell>>) {
        use mapf_core::generate::{random_agents, random_map};
        let grid = random_map(side, side, 0.2, seed).unwrap();
        let (starts, goals) = random_agents(&grid, agents, seed).unwrap();
        let dist = crate::build_all(&grid, &goals);
        let mut table = Reservations::new(grid.num_cells(), 64);
        let mut search = crate::astar::ShortestSafe::new();
        let (mut s, mut g, mut paths) = (Vec::new(), Vec::new(), Vec::new());
        for a in 0..agents {
            let Safe::Path(p) = search.search(&grid, &dist[a], (starts[a], goals[a]), &table, 400, 1_000_000) else {
                continue;
            };
            let wait = (a as u64 * 7 + seed) % 5;
            let mut delayed = vec![p[0]; wait as usize];
            delayed.extend_from_slice(&p);
            if !table.admits(&delayed) {
                delayed = p;
            }
            table.insert(paths.len() as u32, &delayed);
            s.push(starts[a]);
            g.push(goals[a]);
            paths.push(delayed);
        }
        let inst = Instance::new("t", "t.map", Arc::new(grid), s, g).unwrap();
        (inst, paths)
    }

    #[test]
    fn passers_of_a_goal_come_latest_first() {
        // Agent 0 waits at (0,0) until agents 1 and 2 have crossed its goal (2,0), at
        // t = 2 and t = 3, and arrives at t = 5 (distance 2).
        let grid = Arc::new(Grid::from_ascii(".....\n....."));
        let c = |x, y| grid.cell_at(x, y).unwrap();
        let plan = [
            vec![c(0, 0), c(0, 0), c(0, 0), c(0, 0), c(1, 0), c(2, 0)],
            vec![c(4, 0), c(3, 0), c(2, 0), c(1, 0), c(1, 1)],
            vec![c(4, 1), c(3, 1), c(3, 0), c(2, 0), c(2, 1)],
        ];
        let starts: Vec<Cell> = plan.iter().map(|p| p[0]).collect();
        let goals: Vec<Cell> = plan.iter().map(|p| *p.last().unwrap()).collect();
        let inst = Instance::new("t", "t.map", grid.clone(), starts, goals).unwrap();
        assert!(mapf_core::validate::validate(&inst, &Solution::new(plan.to_vec())).is_empty());
        let mut table = Reservations::new(grid.num_cells(), 8);
        for (a, p) in plan.iter().enumerate() {
            table.insert(a as u32, p);
        }
        let dist = crate::build_all(&grid, &inst.goals);
        let s = Setting { grid: &grid, dist: &dist, starts: &inst.starts, goals: &inst.goals };
        let found = |size: usize, taken: &[usize]| {
            let mut members = vec![0];
            let any = passers(s, 0, &table, size, taken, &mut members);
            (any, members)
        };
        assert_eq!(found(8, &[]), (true, vec![0, 2, 1]));
        assert_eq!(found(2, &[]), (true, vec![0, 2]));
        assert_eq!(found(8, &[2]), (true, vec![0, 1]), "a member of another group of the round");
        assert_eq!(found(8, &[1, 2]), (false, vec![0]));
        let mut members = vec![1];
        assert!(!passers(s, 1, &table, 8, &[], &mut members), "nobody crosses (1,1)");
    }

    #[test]
    fn parallel_rounds_keep_plans_valid_and_repeat_exactly() {
        let mut clashes = 0;
        for seed in 0..6 {
            let (inst, plan) = random_plan(14, 50, seed);
            let n = inst.num_agents();
            // Every agent's start is free at t = 0 in the plan (the plan is valid).
            assert!(mapf_core::validate::validate(&inst, &Solution::new(plan.clone())).is_empty());
            let before: u64 = plan.iter().map(|p| cost(p)).sum();
            let dist = crate::build_all(&inst.grid, &inst.goals);
            let setting = Setting { grid: &inst.grid, dist: &dist, starts: &inst.starts, goals: &inst.goals };
            let limits = Limits { max_tries: Some(300), ..Limits::default() };
            for threads in [1, 2, 3] {
                let run = || {
                    let mut paths = plan.clone();
                    let figures = improve(setting, &mut paths, Replanning { group: 4, threads, seed }, &limits);
                    (paths, figures)
                };
                let (paths, figures) = run();
                let (again, _) = run();
                assert_eq!(paths, again, "seed {seed}, {threads} threads: two runs differ");
                let violations = mapf_core::validate::validate(&inst, &Solution::new(paths.clone()));
                assert!(violations.is_empty(), "seed {seed}, {threads} threads: {violations:?}");
                let after: u64 = paths.iter().map(|p| cost(p)).sum();
                assert!(after < before, "seed {seed}, {threads} threads, {n} agents: SOC {before} -> {after}");
                assert_eq!((figures.soc_before, figures.threads), (before, threads as u64));
                assert!(figures.tried <= 300 && figures.kept + figures.clashed <= figures.tried);
                if threads == 1 {
                    assert_eq!(figures.clashed, 0, "one thread plans every group against the last commit");
                }
                clashes += figures.clashed;
            }
        }
        // Groups of one round meet often enough on these maps for the commit check to
        // have refused some: the test sees it work.
        assert!(clashes > 0, "no group clashed with another of its round");
    }
}

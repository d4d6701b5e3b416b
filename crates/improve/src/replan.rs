//! The replanning loop of the improvement after the search (large-neighbourhood
//! replanning, in the manner of MAPF-LNS, Li et al. 2021): take a few agents out, plan
//! them again one after another, each on a shortest path that collides with nobody left
//! in the plan (safe-interval search, [`Sipp`](crate::sipp::Sipp)), keep the new paths
//! when their costs sum to less, and put the old ones back otherwise. The plan stays
//! valid after every step and its SOC never rises, so a bound `SOC <= w * LB` proven by
//! the search still holds.
//!
//! With the rule [`Neighbourhoods::Adaptive`], the agents held at their goals come
//! first: each delayed agent that someone crosses the goal of after it could be there,
//! the most delayed first, with the latest crossers and the agent that rests last near
//! its goal (`held_at_goals`). Then every delayed agent is tried alone (the least delayed first with the rule
//! [`Neighbourhoods::Adaptive`], the most delayed first with [`Neighbourhoods::Toss`]).
//! Then, until the limits or until many groups in a row lowered nothing
//! ([`STALE_TRIES_PER_AGENT`]), groups round a delayed agent picked at random: by the
//! adaptive choice (`adapt`) among MAPF-LNS's neighbourhoods ([`Generator`]), or by a
//! coin toss between the agents standing on one of its shortest paths when it would
//! pass and the agents that cross its goal after it could be there. A group is planned
//! in a random order (the crossers of a goal after its agent).
//!
//! On more than one thread the groups are replanned in rounds (the `round` module):
//! disjoint groups in parallel against the plan as the round began, committed in order.

use crate::adapt::Choice;
use crate::neighbours::{self, Generator, Pool, blockers, held_at_goal, passers};
use crate::reserve::Reservations;
use crate::round::{Fate, Round, tally};
use lowlevel::DistTable;
use mapf_core::generate::below;
use mapf_core::stats::TRACE_EVERY_MS;
use mapf_core::{Budget, Cell, GeneratorFigures, Grid, ImproveFigures};
use rand_chacha::ChaCha8Rng;
use rand_core::SeedableRng;
use serde::{Deserialize, Serialize};
use std::time::Instant;

/// Expansions (safe intervals) one replanning search may spend: cheaper paths for single
/// agents mostly need long searches.
// Measured on PB-ECBS's plan for 4000 warehouse agents, 12 s on 2 threads: 5000,
// 10,000, 20,000 and 40,000 end at SOC / LB 1.0237, 1.0230, 1.0217 and 1.0216, 80,000
// no better.
pub const SEARCH_EXPANSIONS: u64 = 40_000;

/// The default group size ([`ImproveConfig::group`](crate::ImproveConfig::group)).
pub const DEFAULT_GROUP: usize = 8;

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
    pub(crate) fn reached(&self, tries: u64) -> bool {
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

pub(crate) fn cost(path: &[Cell]) -> u64 {
    (path.len() - 1) as u64
}

/// How [`improve`] replans.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Replanning {
    /// The most agents replanned together (at least 1).
    pub group: usize,
    /// Threads (at least 1): on N > 1, rounds of `16 N` groups replanned at once (the
    /// `round` module).
    pub threads: usize,
    pub seed: u64,
    /// How the groups are picked.
    pub rule: Neighbourhoods,
}

/// How the replanning loop picks its groups ([`Replanning::rule`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Neighbourhoods {
    /// A coin toss between the agents in a delayed agent's way and those that cross its
    /// goal ([`Generator::Blockers`], [`Generator::Passers`]), after the single agents
    /// most delayed first.
    Toss,
    /// MAPF-LNS's adaptive choice (ALNS) among every [`Generator`], by the SOC each
    /// one's groups removed, after a pass over the agents held at their goals by late
    /// crossers and the single agents least delayed first.
    #[default]
    Adaptive,
}

impl Neighbourhoods {
    pub const ALL: [Neighbourhoods; 2] = [Neighbourhoods::Toss, Neighbourhoods::Adaptive];

    /// The name on command lines, in experiment files and records (as serde writes it).
    pub fn name(self) -> &'static str {
        match self {
            Neighbourhoods::Toss => "toss",
            Neighbourhoods::Adaptive => "adaptive",
        }
    }

    pub fn parse(s: &str) -> Option<Neighbourhoods> {
        Neighbourhoods::ALL.into_iter().find(|r| r.name() == s)
    }
}

/// The reaction factor of the adaptive choice's weights (`adapt`): how far a weight
/// moves towards each new gain.
pub const REACTION: f64 = 0.05;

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
        && mapf_core::resident::room_for_threads(threads)
        && let Ok(pool) =
            rayon::ThreadPoolBuilder::new().num_threads(threads).thread_name(|i| format!("improve-{i}")).build()
    {
        return pool.install(|| improve_with(s, paths, Replanning { threads, ..how }, limits));
    }
    // One thread (or the OS refused more): the same rounds, one group each.
    improve_with(s, paths, Replanning { threads: 1, ..how }, limits)
}

fn improve_with(s: Setting<'_>, paths: &mut [Vec<Cell>], how: Replanning, limits: &Limits) -> ImproveFigures {
    let Replanning { group, threads, seed, .. } = how;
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
    report.sum_dist = lb.iter().sum();
    let mut round = Round::new(table, threads);
    let per_round = round.size();
    let mut trace = Trace { start: Instant::now(), last_ms: 0, last_soc: report.soc_before };
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let delayed = |paths: &[Vec<Cell>]| -> Vec<usize> { (0..n).filter(|&a| cost(&paths[a]) > lb[a]).collect() };

    let mut order = delayed(paths);
    order.sort_by_key(|&a| (std::cmp::Reverse(cost(&paths[a]) - lb[a]), a));
    let held = if how.rule == Neighbourhoods::Adaptive && group > 1 {
        held_at_goals(s, paths, &order, &lb, group, &mut round, &mut report, &mut trace, limits)
    } else {
        None
    };
    if how.rule == Neighbourhoods::Adaptive {
        // The least delayed first: their searches are the cheapest (a search explores
        // every state below its limit), so the SOC falls soonest.
        order.reverse();
    }
    for chunk in order.chunks(per_round) {
        let room = limits.room(report.tried);
        if room == 0 {
            break;
        }
        round.groups.clear();
        round.groups.extend(chunk.iter().take(room).map(|&a| vec![a]));
        play(&mut round, s, paths, &lb, &mut report, &mut trace, &limits.budget);
    }
    // Groups tried since one was last kept: past `stale_after` the plan is taken as
    // settled and the improvement ends before its limits.
    let (mut stale, stale_after) = (0u64, STALE_TRIES_PER_AGENT * n as u64 + 1000);
    let mut taken: Vec<usize> = Vec::with_capacity(per_round * group);
    let mut choice = Choice::new(REACTION);
    // Per group of a round: its generator and its members' old costs summed.
    let mut arms: Vec<(usize, u64)> = Vec::with_capacity(per_round);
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
            arms.clear();
            for _ in 0..room {
                let a = candidates[below(&mut rng, candidates.len())];
                if taken.contains(&a) {
                    continue;
                }
                let mut members = vec![a];
                let table = round.table();
                let first = match how.rule {
                    Neighbourhoods::Toss => {
                        // The agent first, then those who pass its goal after it could be there.
                        if below(&mut rng, 2) == 0 && passers(s, a, table, group, &taken, &mut members) {
                            1
                        } else {
                            members.truncate(1);
                            blockers(s, a, table, &mut rng, group, &taken, &mut members);
                            0
                        }
                    }
                    Neighbourhoods::Adaptive => {
                        let arm = choice.pick(&mut rng);
                        let pool = Pool { s, table, paths, delayed: &candidates, taken: &taken };
                        let first = neighbours::collect(Generator::ALL[arm], &pool, &mut rng, group, &mut members);
                        arms.push((arm, members.iter().map(|&m| cost(&paths[m])).sum()));
                        first
                    }
                };
                for i in (first + 1..members.len()).rev() {
                    members.swap(i, first + below(&mut rng, i + 1 - first));
                }
                taken.extend_from_slice(&members);
                round.groups.push(members);
            }
            batch += room;
            let fates = play(&mut round, s, paths, &lb, &mut report, &mut trace, &limits.budget);
            for (i, &fate) in fates.iter().enumerate() {
                if fate == Fate::Kept {
                    stale = 0;
                } else {
                    stale += 1;
                }
                if let Some(&(arm, old)) = arms.get(i) {
                    let members = &round.groups[i];
                    let kept = fate == Fate::Kept;
                    let gain = if kept { old - members.iter().map(|&m| cost(&paths[m])).sum::<u64>() } else { 0 };
                    choice.settle(arm, members.len(), kept, gain);
                }
            }
        }
    }
    if how.rule == Neighbourhoods::Adaptive {
        report.generators = held.into_iter().chain(choice.figures()).collect();
    }
    report.expanded = round.expanded();
    trace.note(&mut report.trace, paths, &limits.budget, true);
    report
}

/// Replans the round's groups and commits them (`Round::run`), counts the attempts and
/// their fates in `report`, and notes the SOC in its trace; returns the fates.
fn play(
    round: &mut Round,
    s: Setting<'_>,
    paths: &mut [Vec<Cell>],
    lb: &[u64],
    report: &mut ImproveFigures,
    trace: &mut Trace,
    budget: &Budget,
) -> Vec<Fate> {
    report.tried += round.groups.len() as u64;
    let fates = round.run(s, paths, lb);
    for &fate in &fates {
        tally(report, fate);
    }
    trace.note(&mut report.trace, paths, budget, false);
    fates
}

/// The name of [`held_at_goals`]'s figures in [`ImproveFigures::generators`].
pub const HELD_AT_GOALS: &str = "held-at-goal";

/// The pass over the agents held back at their goals, before the single agents: each
/// delayed agent that someone crosses the goal of after it could first be there, the
/// most delayed first, is replanned with the latest of those crossers ([`passers`]),
/// itself first, so that it may rest on its goal earlier and they go round it.
///
/// An agent whose goal lies where others pass may wait hundreds of steps for the last
/// of them, most often one late agent that could have taken the other lane; picked at
/// random among thousands of delayed agents, such a group comes up rarely, and single
/// agents replanned alone cannot move it. Each agent is tried once, in rounds of
/// disjoint groups as elsewhere; returns the pass's figures (`None` when it tried
/// nothing).
#[allow(clippy::too_many_arguments)]
fn held_at_goals(
    s: Setting<'_>,
    paths: &mut [Vec<Cell>],
    by_delay: &[usize],
    lb: &[u64],
    group: usize,
    round: &mut Round,
    report: &mut ImproveFigures,
    trace: &mut Trace,
    limits: &Limits,
) -> Option<GeneratorFigures> {
    let per_round = round.size();
    let mut figures = GeneratorFigures { name: HELD_AT_GOALS.to_string(), ..GeneratorFigures::default() };
    let mut taken: Vec<usize> = Vec::with_capacity(per_round * group);
    let mut next = 0;
    while next < by_delay.len() {
        let room = limits.room(report.tried).min(per_round);
        if room == 0 {
            break;
        }
        round.groups.clear();
        taken.clear();
        while next < by_delay.len() && round.groups.len() < room {
            let a = by_delay[next];
            next += 1;
            if taken.contains(&a) || cost(&paths[a]) <= lb[a] {
                continue;
            }
            let mut members = vec![a];
            if held_at_goal(s, a, round.table(), group, &taken, &mut members) {
                taken.extend_from_slice(&members);
                round.groups.push(members);
            }
        }
        if round.groups.is_empty() {
            break;
        }
        let before: Vec<u64> = round.groups.iter().map(|g| g.iter().map(|&m| cost(&paths[m])).sum()).collect();
        figures.tried += round.groups.len() as u64;
        let fates = play(round, s, paths, lb, report, trace, &limits.budget);
        for (i, &fate) in fates.iter().enumerate() {
            if fate == Fate::Kept {
                figures.kept += 1;
                figures.gain += before[i] - round.groups[i].iter().map(|&m| cost(&paths[m])).sum::<u64>();
            }
        }
    }
    (figures.tried > 0).then_some(figures)
}

/// The points of [`ImproveFigures::trace`], in ms since the improvement began (the
/// wrapper, [`crate::Improving`], shifts them to the solve's clock).
struct Trace {
    start: Instant,
    last_ms: u64,
    last_soc: u64,
}

impl Trace {
    /// A point when [`TRACE_EVERY_MS`] have passed since the last one and the SOC has
    /// fallen since, or at the `end` when it has fallen at all. The SOC also goes to the
    /// budget's [`mapf_core::Progress`].
    fn note(&mut self, points: &mut Vec<(u64, u64)>, paths: &[Vec<Cell>], budget: &Budget, end: bool) {
        let ms = self.start.elapsed().as_millis() as u64;
        if !end && ms - self.last_ms < TRACE_EVERY_MS {
            return;
        }
        let soc: u64 = paths.iter().map(|p| cost(p)).sum();
        budget.progress(|p| p.improve(soc));
        if soc < self.last_soc {
            points.push((ms, soc));
            (self.last_ms, self.last_soc) = (ms, soc);
        }
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::reserve::Safe;
    use mapf_core::{Instance, Solution};
    use std::sync::Arc;

    /// A valid plan on a random `side` x `side` map: agents planned one after another
    /// with the space-time A* (`astar`; those that find no path within a generous limit are left
    /// out), each after waiting a random while at its start so that there is something to
    /// improve.
    pub(crate) fn random_plan(side: u32, agents: usize, seed: u64) -> (Instance, Vec<Vec<Cell>>) {
        use mapf_core::generate::{random_agents, random_map};
        let grid = random_map(side, side, 0.2, seed).unwrap();
        let (starts, goals) = random_agents(&grid, agents, seed).unwrap();
        let dist = lowlevel::build_all(&grid, &goals);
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
    fn parallel_rounds_keep_plans_valid_and_repeat_exactly() {
        let (mut clashes, mut moves) = (0, 0);
        for seed in 0..6 {
            let (inst, plan) = random_plan(14, 50, seed);
            let n = inst.num_agents();
            // Every agent's start is free at t = 0 in the plan (the plan is valid).
            assert!(mapf_core::validate::validate(&inst, &Solution::new(plan.clone())).is_empty());
            let before: u64 = plan.iter().map(|p| cost(p)).sum();
            let dist = lowlevel::build_all(&inst.grid, &inst.goals);
            let setting = Setting { grid: &inst.grid, dist: &dist, starts: &inst.starts, goals: &inst.goals };
            let limits = Limits { max_tries: Some(300), ..Limits::default() };
            for (threads, rule) in [1, 2, 3].into_iter().flat_map(|t| Neighbourhoods::ALL.map(|r| (t, r))) {
                let run = || {
                    let mut paths = plan.clone();
                    let figures = improve(setting, &mut paths, Replanning { group: 4, threads, seed, rule }, &limits);
                    (paths, figures)
                };
                let (paths, figures) = run();
                let (again, _) = run();
                assert_eq!(paths, again, "seed {seed}, {threads} threads, {rule:?}: two runs differ");
                let violations = mapf_core::validate::validate(&inst, &Solution::new(paths.clone()));
                assert!(violations.is_empty(), "seed {seed}, {threads} threads, {rule:?}: {violations:?}");
                let after: u64 = paths.iter().map(|p| cost(p)).sum();
                assert!(after < before, "seed {seed}, {threads} threads, {n} agents: SOC {before} -> {after}");
                assert_eq!((figures.soc_before, figures.threads), (before, threads as u64));
                assert!(figures.tried <= 300 && figures.kept + figures.clashed + figures.moved <= figures.tried);
                if threads == 1 {
                    assert_eq!(figures.clashed, 0, "one thread plans every group against the last commit");
                }
                clashes += figures.clashed;
                moves += figures.moved;
            }
        }
        // Groups that come back at their old cost are committed as sideways moves (and
        // the plans above stay valid and repeat with them).
        assert!(moves > 0, "no sideways move");
        // Groups of one round meet often enough on these maps for the commit check to
        // have refused some: the test sees it work.
        assert!(clashes > 0, "no group clashed with another of its round");
    }

    #[test]
    fn the_first_attempt_lets_the_most_held_agent_rest_before_its_late_crosser() {
        // On a corridor of two lanes agent 1 waits 20 steps at (7,0), then crosses (3,0)
        // at t = 24 on its way to (0,0); agent 0, one step from its goal (3,0), waits below
        // it until then. Alone, agent 1 would go at once (SOC 7 + 5 after two attempts);
        // the held agent's group, agent 0 first and agent 1 round it on the other lane,
        // gives 1 + 9 in one.
        let grid = Arc::new(Grid::from_ascii("........\n........"));
        let c = |x, y| grid.cell_at(x, y).unwrap();
        let mut crosser = vec![c(7, 0); 21];
        crosser.extend((0..7).rev().map(|x| c(x, 0)));
        let mut held = vec![c(3, 1); 25];
        held.push(c(3, 0));
        let plan = vec![held, crosser];
        let starts: Vec<Cell> = plan.iter().map(|p| p[0]).collect();
        let goals: Vec<Cell> = plan.iter().map(|p| *p.last().unwrap()).collect();
        let inst = Instance::new("t", "t.map", grid.clone(), starts, goals).unwrap();
        assert!(mapf_core::validate::validate(&inst, &Solution::new(plan.clone())).is_empty());
        assert_eq!(plan.iter().map(|p| cost(p)).sum::<u64>(), 25 + 27);
        let dist = lowlevel::build_all(&grid, &inst.goals);
        let setting = Setting { grid: &grid, dist: &dist, starts: &inst.starts, goals: &inst.goals };
        for threads in [1, 2] {
            let mut paths = plan.clone();
            let how = Replanning { group: 8, threads, seed: 1, rule: Neighbourhoods::Adaptive };
            let figures = improve(setting, &mut paths, how, &Limits { max_tries: Some(1), ..Limits::default() });
            assert!(mapf_core::validate::validate(&inst, &Solution::new(paths.clone())).is_empty());
            assert_eq!((cost(&paths[0]), cost(&paths[1])), (1, 9), "{threads} threads");
            let pass = &figures.generators[0];
            assert_eq!((pass.name.as_str(), pass.tried, pass.kept, pass.gain), (HELD_AT_GOALS, 1, 1, 42));
        }
    }

    #[test]
    fn every_commit_keeps_the_plan_valid_and_never_raises_the_soc() {
        // On one thread a run limited to k attempts is the first k attempts of a longer
        // one, so the plans after 0, 3, 6, ... attempts are the plans after each commit
        // in turn: each must be valid, and the SOC may only fall.
        for seed in 0..4 {
            let (inst, plan) = random_plan(12, 36, seed + 10);
            let dist = lowlevel::build_all(&inst.grid, &inst.goals);
            let setting = Setting { grid: &inst.grid, dist: &dist, starts: &inst.starts, goals: &inst.goals };
            for (rule, threads, group) in [
                (Neighbourhoods::Adaptive, 1, 8),
                (Neighbourhoods::Adaptive, 1, 24),
                (Neighbourhoods::Adaptive, 2, 16),
                (Neighbourhoods::Toss, 1, 8),
            ] {
                let how = Replanning { group, threads, seed, rule };
                let mut last = plan.iter().map(|p| cost(p)).sum::<u64>();
                let start = last;
                for tries in (0..=240).step_by(3) {
                    let mut paths = plan.clone();
                    let limits = Limits { max_tries: Some(tries), ..Limits::default() };
                    let figures = improve(setting, &mut paths, how, &limits);
                    let violations = mapf_core::validate::validate(&inst, &Solution::new(paths.clone()));
                    assert!(violations.is_empty(), "seed {seed}, {how:?}, {tries} tries: {violations:?}");
                    let soc: u64 = paths.iter().map(|p| cost(p)).sum();
                    assert!(soc <= start, "seed {seed}, {how:?}, {tries} tries: {start} -> {soc}");
                    if threads == 1 {
                        assert!(soc <= last, "seed {seed}, {how:?}: {last} -> {soc} at {tries} tries");
                    }
                    assert_eq!(
                        figures.sum_dist,
                        (0..inst.num_agents()).map(|a| dist[a].get(inst.starts[a]) as u64).sum::<u64>()
                    );
                    if rule == Neighbourhoods::Adaptive && figures.tried > 0 {
                        let groups: u64 = figures.generators.iter().map(|g| g.tried).sum();
                        let kept: u64 = figures.generators.iter().map(|g| g.kept).sum();
                        assert!(groups <= figures.tried && kept <= figures.kept, "{figures:?}");
                    }
                    last = soc;
                }
                assert!(last < start, "seed {seed}, {how:?}: nothing improved");
            }
        }
    }
}

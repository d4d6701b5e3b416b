//! Group repair of a stalled search's conflicts, after MAPF-LNS2 (Li, Chen, Harabor,
//! Stuckey, Koenig, "MAPF-LNS2: fast repairing for multi-agent path finding via large
//! neighborhood search", AAAI 2022). PB-ECBS runs it on the popped node when its high
//! level has stopped removing conflicts (`docs/pb-ecbs.md`, "Group repair").
//!
//! The bypass replans one agent of a conflict against everybody else, and adopts the
//! new path only if that agent's conflicts fall; a split resolves one conflict per
//! node. Where agents queue through the same one-cell passage, or pass goals where
//! others already rest, no single agent does better alone and the search stalls. A
//! repair step takes a *group* instead: an agent of a random conflict and the agents
//! reached from it through conflicts (breadth first, up to `group` of them), takes all
//! their paths out of the conflict-avoidance table, and replans them one after the
//! other in a random order, each against everybody else's paths and the group members
//! replanned before it. The new paths are adopted together when the
//! conflicting pairs that involve the group fall and the bypass's bounds hold (each
//! path `<= floor(w * lbs[a])`, the node `<= floor(w * LB_min)`); otherwise the old
//! paths go back. So every adoption strictly lowers the node's conflict count.
//!
//! Groups are replanned [`ROUND`] at a time in parallel, in the manner of the bypass
//! rounds: each against its thread's copy of the table as the round began, then
//! committed one after the other against the paths as the earlier commits left them
//! (see `Repair::run`).
//!
//! A member is first planned by safe-interval search (`improve::Sipp`) on a reservation
//! table of everybody else's paths: the shortest path that collides with nobody, within
//! the agent's bound, if one is found within [`SAFE_EXPANSIONS`] intervals and keeps the
//! node's constraints on the agent. A safe interval stands for every wait on a cell
//! between two visits, where a space-time search makes a state per timestep; in a
//! crowd, going round a conflict means waiting, and the space-time search floods.
//! Failing that, the member is planned by the focal search under the node's
//! constraints for it, in the penalized order from its first expansion
//! (`lowlevel::Query::backstop_penalty`: weighted A* on `g + 2h + p * conflicts` over
//! the nodes within the bound), which takes a conflict when going round it would cost
//! more than about `p` steps: the conflict-first order would widen over every
//! conflict-free state of the bound. Both keep the agent's constraints within its
//! bound, so the node's `lbs` stay valid and `SOC <= w * LB` holds.
//!
//! The node's paths still conflict, so the tables hold them with
//! `Reservations::insert_crossing`, where a state two agents share stays taken until
//! both have left.

use crate::bypass::{Effort, Worker, query};
use ecbs_serial::conflict::{Conflict, conflicts_of};
use ecbs_serial::{HlNode, Problem, SharedPath};
use improve::{Reservations, Safe, Sipp};
use lowlevel::{Cat, ConstraintSet, Failure, PerThread, threshold_of};
use mapf_core::generate::below;
use mapf_core::{Budget, Cell, Stop};
use rand_chacha::ChaCha8Rng;
use rand_core::SeedableRng;
use rayon::prelude::*;
use std::collections::VecDeque;
use std::sync::Arc;

/// A repair ends after this many groups in a row of its second stage (safe paths or the
/// penalized search) were not adopted.
pub const PATIENCE: u64 = 100;

/// A repair's first stage (safe paths only) ends after this many groups in a row were
/// not adopted.
pub const SAFE_PATIENCE: u64 = 16;

/// Groups replanned at once, in parallel, in one round (independent of the thread count,
/// so that every thread count gives the same run).
pub const ROUND: usize = 8;

/// The most safe intervals a repair's safe-interval search expands before it gives the
/// agent up: the agent then keeps its path in the repair's first stage, and is planned by
/// the penalized search in the second.
pub const SAFE_EXPANSIONS: u64 = 1 << 17;

/// A repair with safe paths only (a dense root's, before its phase) stops once its last
/// [`YIELD_ROUNDS`] rounds expanded more than this many safe intervals per conflict they
/// removed: where conflict-free paths are rare (a warehouse's aisles) the phase's
/// searches remove conflicts for less.
pub const YIELD_INTERVALS: u64 = 100_000;

/// The rounds over which [`YIELD_INTERVALS`] is judged.
pub const YIELD_ROUNDS: usize = 8;

/// One thread's safe-interval scratch: the node's paths as the current round began, in a
/// reservation table, and the search.
#[derive(Debug)]
struct Safety {
    table: Reservations,
    sipp: Sipp,
    /// What its searches did since the repair began ([`RepairFigures::safe`] and
    /// [`RepairFigures::safe_expanded`]).
    figures: RepairFigures,
}

/// What the repairs of a run did.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RepairFigures {
    /// Groups replanned, and how many of them were adopted.
    pub tried: u64,
    pub adopted: u64,
    /// Searches the safe-interval search answered, and the intervals it expanded.
    pub safe: u64,
    pub safe_expanded: u64,
}

/// Group repair's scratch, kept for the run.
#[derive(Debug)]
pub struct Repair {
    problem: Arc<Problem>,
    group: usize,
    /// The node's paths as the commits leave them.
    cat: Cat,
    /// Each thread's copy of the table: the node's paths as the current round began.
    /// The searches run on the phase's per-thread scratch (`bypass::Worker`).
    cats: PerThread<Cat>,
    /// Each thread's reservation table of the same paths, with its safe-interval search.
    safe: PerThread<Safety>,
    rng: ChaCha8Rng,
    /// `partners[a]`: the agents in conflict with `a` (rebuilt from the node's list).
    partners: Vec<Vec<u32>>,
    /// `mark[a]`: 1 + the index of `a`'s group in the current round, or 0.
    mark: Vec<u32>,
    /// Totals over every repair of the run.
    pub figures: RepairFigures,
}

/// A reservation table of `paths` (which may conflict) for a map of `cells` cells.
fn table_of(cells: usize, paths: &[SharedPath]) -> Reservations {
    let longest = paths.iter().map(|p| p.len()).max().unwrap_or(1);
    let mut table = Reservations::new(cells, longest + 1);
    for (a, path) in paths.iter().enumerate() {
        table.insert_crossing(a as u32, path);
    }
    table
}

impl Repair {
    /// The scratch for `problem`, with a table per thread of the pool it will run in.
    pub fn new(problem: Arc<Problem>, group: usize, threads: usize, seed: u64) -> Repair {
        let n = problem.agents();
        let cells = problem.instance.grid.num_cells();
        Repair {
            group: group.max(1),
            cat: Cat::new(cells),
            cats: PerThread::new(threads, || Cat::new(cells)),
            safe: PerThread::new(threads, || Safety {
                table: Reservations::new(cells, 1),
                sipp: Sipp::new(),
                figures: RepairFigures::default(),
            }),
            rng: ChaCha8Rng::seed_from_u64(seed),
            partners: vec![Vec::new(); n],
            mark: vec![0; n],
            figures: RepairFigures::default(),
            problem,
        }
    }

    /// Bytes held by the scratch: the tables.
    pub fn bytes(&self) -> u64 {
        let copies: usize = self.cats.each().map(|c| c.bytes()).sum();
        let tables: usize = self.safe.each().map(|s| s.table.bytes()).sum();
        (self.cat.bytes() + copies + tables) as u64
    }

    /// Repairs `node` in two stages, until it is conflict-free or the budget says stop;
    /// adds what it did to [`Repair::figures`]. The first stage plans members by safe
    /// paths only and ends after [`SAFE_PATIENCE`] groups in a row were not adopted; the
    /// second, with `effort` only, plans a member without a safe path by the penalized
    /// search (`effort`: the penalized order from the first expansion) and ends after
    /// [`PATIENCE`]. The node
    /// stays valid either way: its paths, cost and conflicts agree (a stop inside a
    /// round adopts nothing of it). The node's conflicts go to the budget's progress
    /// after each round that kept a group, with the search's `expanded` count.
    ///
    /// A round picks up to [`ROUND`] groups with disjoint agents and replans them in
    /// parallel, each on a pool thread (its search on `workers`, the phase's scratch)
    /// against that thread's copy of the table as the round found it; then, in pick order, each group's new paths are put in and its
    /// conflicts counted exactly against the paths as the groups committed before it
    /// left them, and kept if they are fewer than before (and the bounds hold), else
    /// taken out again. The copies then take the kept groups' paths.
    pub(crate) fn run(
        &mut self,
        node: &mut HlNode,
        lb_min: u64,
        workers: &PerThread<Worker>,
        effort: Option<Effort>,
        expanded: u64,
        budget: &Budget,
    ) -> Result<(), Stop> {
        self.cat.clear();
        for path in &node.paths {
            self.cat.add_path(path);
        }
        for mut copy in self.cats.each() {
            copy.clone_from(&self.cat);
        }
        self.rebuild_tables(node);
        // Safe paths alone first; the penalized search, far costlier in a crowd, then
        // comes in for the conflicts they leave. Safe paths alone must pay their way.
        let mut out = self.rounds(node, lb_min, workers, None, effort.is_none(), expanded, budget);
        if out.is_ok() && !node.conflicts.is_empty() && effort.is_some() {
            out = self.rounds(node, lb_min, workers, effort, false, expanded, budget);
        }
        self.gather_figures();
        out
    }

    /// One stage of [`Repair::run`], on the tables as the stage before left them (equal
    /// to the node's paths): rounds until the node is conflict-free, the stage's
    /// patience ran out, or the budget says stop, and with `gated` also when the rounds
    /// stop paying ([`YIELD_INTERVALS`]). Without `effort` (the first stage), a member
    /// the safe-interval search does not plan keeps its path ([`plan_group`]).
    #[allow(clippy::too_many_arguments)]
    fn rounds(
        &mut self,
        node: &mut HlNode,
        lb_min: u64,
        workers: &PerThread<Worker>,
        effort: Option<Effort>,
        gated: bool,
        expanded: u64,
        budget: &Budget,
    ) -> Result<(), Stop> {
        let threshold = threshold_of(self.problem.w, lb_min);
        let mut misses = 0u64;
        // per round: (safe intervals expanded, conflicts removed)
        let mut recent: VecDeque<(u64, u64)> = VecDeque::new();
        let intervals = |safe: &PerThread<Safety>| safe.each().map(|s| s.figures.safe_expanded).sum::<u64>();
        loop {
            let patience = if effort.is_none() { SAFE_PATIENCE } else { PATIENCE };
            if node.conflicts.is_empty() || misses >= patience {
                return Ok(());
            }
            if gated && !still_pays(&recent) {
                return Ok(());
            }
            let (spent_before, conflicts_before) = (intervals(&self.safe), node.conflicts.len() as u64);
            budget.check_time()?;
            let groups = self.pick_round(node);
            let (p, cats, safe, shared) = (&*self.problem, &self.cats, &self.safe, &*node);
            let planned: Vec<Result<Option<Vec<Vec<Cell>>>, Stop>> = groups
                .par_iter()
                .with_max_len(1)
                .map(|members| {
                    let on = (&mut *workers.mine(), &mut *cats.mine(), &mut *safe.mine());
                    plan_group(on, p, shared, members, effort, budget)
                })
                .collect();
            if let Some(Err(s)) = planned.iter().find(|r| r.is_err()) {
                self.clear_marks(&groups);
                return Err(*s);
            }
            let mut kept: Vec<(u32, SharedPath, SharedPath)> = Vec::new();
            for (g, (members, paths)) in groups.iter().zip(planned).enumerate() {
                self.figures.tried += 1;
                let adopted = match paths {
                    Ok(Some(paths)) => self.commit(node, g as u32 + 1, members, paths, threshold, &mut kept),
                    _ => false,
                };
                if adopted {
                    self.figures.adopted += 1;
                    misses = 0;
                } else {
                    misses += 1;
                }
            }
            self.clear_marks(&groups);
            if !kept.is_empty() {
                for mut copy in self.cats.each() {
                    for (_, old, new) in &kept {
                        copy.remove_path(old);
                        copy.add_path(new);
                    }
                }
                budget.progress(|q| q.search(expanded, node.conflicts.len(), lb_min));
            }
            for mut s in self.safe.each() {
                for (a, old, new) in &kept {
                    s.table.remove(*a, old);
                    s.table.insert_crossing(*a, new);
                }
            }
            if recent.len() == YIELD_ROUNDS {
                recent.pop_front();
            }
            let removed = conflicts_before.saturating_sub(node.conflicts.len() as u64);
            recent.push_back((intervals(&self.safe) - spent_before, removed));
        }
    }

    /// Adds what the threads' safe-interval searches did to [`Repair::figures`].
    fn gather_figures(&mut self) {
        for mut s in self.safe.each() {
            self.figures.safe += std::mem::take(&mut s.figures.safe);
            self.figures.safe_expanded += std::mem::take(&mut s.figures.safe_expanded);
        }
    }

    /// Every thread's reservation table, made afresh from the node's paths (at the start
    /// of a repair; the rounds keep them equal to the node's paths).
    fn rebuild_tables(&mut self, node: &HlNode) {
        let table = table_of(self.problem.instance.grid.num_cells(), &node.paths);
        for mut s in self.safe.each() {
            s.table.clone_from(&table);
        }
    }

    fn clear_marks(&mut self, groups: &[Vec<u32>]) {
        for &a in groups.iter().flatten() {
            self.mark[a as usize] = 0;
        }
    }

    /// Puts group `gid`'s new paths into `node` and keeps them if the group's conflicting
    /// pairs fall and the node stays within `threshold`; records what it kept.
    fn commit(
        &mut self,
        node: &mut HlNode,
        gid: u32,
        members: &[u32],
        paths: Vec<Vec<Cell>>,
        threshold: u64,
        kept: &mut Vec<(u32, SharedPath, SharedPath)>,
    ) -> bool {
        let cost_of = |path: &[Cell]| path.len() as u64 - 1;
        let old_cost: u64 = members.iter().map(|&a| cost_of(&node.paths[a as usize])).sum();
        let new_cost: u64 = paths.iter().map(|path| cost_of(path)).sum();
        let cost = node.cost - old_cost + new_cost;
        if cost > threshold {
            return false;
        }
        let mark = &self.mark;
        let old_pairs =
            node.conflicts.iter().filter(|c| mark[c.a as usize] == gid || mark[c.b as usize] == gid).count();
        let old: Vec<SharedPath> = members.iter().map(|&a| node.paths[a as usize].clone()).collect();
        for (&a, path) in members.iter().zip(paths) {
            // a member the first stage left as it was keeps its shared path
            if *path == *node.paths[a as usize] {
                continue;
            }
            self.cat.remove_path(&node.paths[a as usize]);
            self.cat.add_path(&path);
            node.paths[a as usize] = path.into();
        }
        let new_conflicts = self.group_conflicts(node, gid, members);
        if new_conflicts.len() < old_pairs {
            let mark = &self.mark;
            node.conflicts.retain(|c| mark[c.a as usize] != gid && mark[c.b as usize] != gid);
            node.conflicts.extend(new_conflicts);
            node.cost = cost;
            let changed = members.iter().zip(old).filter(|(a, o)| !Arc::ptr_eq(o, &node.paths[**a as usize]));
            kept.extend(changed.map(|(&a, o)| (a, o, node.paths[a as usize].clone())));
            true
        } else {
            for (&a, path) in members.iter().zip(old) {
                if Arc::ptr_eq(&path, &node.paths[a as usize]) {
                    continue;
                }
                self.cat.remove_path(&node.paths[a as usize]);
                self.cat.add_path(&path);
                node.paths[a as usize] = path;
            }
            false
        }
    }

    /// Up to [`ROUND`] groups with disjoint agents, each an agent of a random conflict
    /// (among those with a free agent) and the free agents reached from it through
    /// conflicts, breadth first, up to `group` of them, in a random order (marked in
    /// `mark` with their group's index + 1).
    fn pick_round(&mut self, node: &HlNode) -> Vec<Vec<u32>> {
        for c in &node.conflicts {
            self.partners[c.a as usize].clear();
            self.partners[c.b as usize].clear();
        }
        for c in &node.conflicts {
            self.partners[c.a as usize].push(c.b);
            self.partners[c.b as usize].push(c.a);
        }
        let mut groups: Vec<Vec<u32>> = Vec::new();
        // a few draws per group: a draw whose agents are taken is skipped
        for _ in 0..4 * ROUND {
            if groups.len() >= ROUND {
                break;
            }
            let c = node.conflicts[below(&mut self.rng, node.conflicts.len())];
            let seed = if below(&mut self.rng, 2) == 0 { c.a } else { c.b };
            if self.mark[seed as usize] != 0 {
                continue;
            }
            let gid = groups.len() as u32 + 1;
            let mut members = vec![seed];
            self.mark[seed as usize] = gid;
            let mut queue = VecDeque::from([seed]);
            while let Some(a) = queue.pop_front() {
                if members.len() >= self.group {
                    break;
                }
                let k = self.partners[a as usize].len();
                let off = if k > 0 { below(&mut self.rng, k) } else { 0 };
                for i in 0..k {
                    let b = self.partners[a as usize][(off + i) % k];
                    if members.len() < self.group && self.mark[b as usize] == 0 {
                        self.mark[b as usize] = gid;
                        members.push(b);
                        queue.push_back(b);
                    }
                }
            }
            for i in (1..members.len()).rev() {
                members.swap(i, below(&mut self.rng, i + 1));
            }
            groups.push(members);
        }
        groups
    }

    /// The conflicts (one per pair, the earliest) that involve a member of group `gid`,
    /// with the group's new paths in `node` and in the table.
    fn group_conflicts(&mut self, node: &HlNode, gid: u32, members: &[u32]) -> Vec<Conflict> {
        let mut out: Vec<Conflict> = Vec::new();
        for &a in members {
            let path = &node.paths[a as usize];
            self.cat.remove_path(path);
            for c in conflicts_of(a, path, &node.paths, &self.cat) {
                let other = if c.a == a { c.b } else { c.a };
                // a pair inside the group is seen from both sides: keep it once
                if self.mark[other as usize] == gid && other < a {
                    continue;
                }
                out.push(c);
            }
            self.cat.add_path(path);
        }
        out
    }
}

/// Whether a gated stage goes on after rounds that each expanded `recent[i].0` safe
/// intervals and removed `recent[i].1` conflicts: until [`YIELD_ROUNDS`] rounds are in,
/// and then while they cost at most [`YIELD_INTERVALS`] per conflict removed.
fn still_pays(recent: &VecDeque<(u64, u64)>) -> bool {
    if recent.len() < YIELD_ROUNDS {
        return true;
    }
    let (spent, removed) = recent.iter().fold((0, 0), |(s, r), &(a, b)| (s + a, r + b));
    spent <= YIELD_INTERVALS * removed
}

/// Replans `members` one after the other in their order, each against `cat` and `safe`'s
/// table (the node's paths as the round found them, with the members replanned before
/// it): first by the safe-interval search, for a path that collides with nobody in the
/// table and keeps the node's constraints on the agent, within its own bound
/// `floor(w * lbs[a])` and [`SAFE_EXPANSIONS`]; failing that by the penalized focal
/// search on `worker` with `effort`, or, without `effort`, the member keeps its path.
/// Gives their new paths, or `None` when a search finds none within the bound or no
/// member has a new one. `cat` and the table are given back as they were.
fn plan_group(
    (worker, cat, safe): (&mut Worker, &mut Cat, &mut Safety),
    p: &Problem,
    node: &HlNode,
    members: &[u32],
    effort: Option<Effort>,
    budget: &Budget,
) -> Result<Option<Vec<Vec<Cell>>>, Stop> {
    let Worker { search, cons } = worker;
    let mut changed = false;
    for &a in members {
        cat.remove_path(&node.paths[a as usize]);
        safe.table.remove(a, &node.paths[a as usize]);
    }
    let mut paths: Vec<Vec<Cell>> = Vec::with_capacity(members.len());
    let mut outcome = Ok(true);
    for &a in members {
        let a = a as usize;
        let bound = threshold_of(p.w, node.lbs[a] as u64);
        cons.reset(p.instance.goals[a], node.constraints_of(a as u32));
        let found = match (safe_path(safe, p, a, cons, bound), effort) {
            (Some(path), _) => Ok(path),
            (None, None) => Ok(node.paths[a].to_vec()),
            (None, Some(effort)) => match search.search(&query(p, a, cons, cat, effort, budget)) {
                Ok(found) if found.cost as u64 <= bound => Ok(found.path),
                Ok(_) | Err(Failure::NoPath) => Err(None),
                Err(Failure::Stopped(s)) => Err(Some(s)),
            },
        };
        match found {
            Ok(path) => {
                changed |= *path != *node.paths[a];
                cat.add_path(&path);
                safe.table.insert_crossing(a as u32, &path);
                paths.push(path);
            }
            Err(stop) => {
                outcome = stop.map_or(Ok(false), Err);
                break;
            }
        }
    }
    for (&a, path) in members.iter().zip(&paths) {
        cat.remove_path(path);
        safe.table.remove(a, path);
    }
    for &a in members {
        cat.add_path(&node.paths[a as usize]);
        safe.table.insert_crossing(a, &node.paths[a as usize]);
    }
    outcome.map(|all| (all && changed).then_some(paths))
}

/// The shortest path of agent `a` that collides with nobody in `safe`'s table and
/// arrives by `bound`, if the safe-interval search finds it within [`SAFE_EXPANSIONS`]
/// and it keeps the agent's constraints `cons`.
fn safe_path(safe: &mut Safety, p: &Problem, a: usize, cons: &ConstraintSet, bound: u64) -> Option<Vec<Cell>> {
    let limit = u32::try_from(bound).unwrap_or(u32::MAX);
    let ends = (p.instance.starts[a], p.instance.goals[a]);
    let (grid, table) = (&p.instance.grid, &safe.table);
    let before = safe.sipp.expanded;
    let found = safe.sipp.search(grid, &p.dist[a], ends, table, limit, SAFE_EXPANSIONS);
    safe.figures.safe_expanded += safe.sipp.expanded - before;
    match found {
        Safe::Path(path) if cons.admits(&path) => {
            safe.figures.safe += 1;
            Some(path)
        }
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_gated_stage_stops_once_its_rounds_cost_too_much_per_conflict() {
        let rounds = |each: (u64, u64), n: usize| -> VecDeque<(u64, u64)> { std::iter::repeat_n(each, n).collect() };
        let costly = (YIELD_INTERVALS * 10 + 1, 10);
        assert!(still_pays(&rounds(costly, YIELD_ROUNDS - 1)), "judged only on a full window");
        assert!(!still_pays(&rounds(costly, YIELD_ROUNDS)));
        assert!(still_pays(&rounds((YIELD_INTERVALS * 10, 10), YIELD_ROUNDS)), "at the limit");
        assert!(!still_pays(&rounds((1, 0), YIELD_ROUNDS)), "rounds that removed nothing");
        let mut mixed = rounds(costly, YIELD_ROUNDS - 1);
        mixed.push_back((0, 1000));
        assert!(still_pays(&mixed), "one round that removed many pays for the window");
    }
}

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
//! A repair search is the focal search under the node's own constraints for the agent,
//! in the penalized order from its first expansion (`lowlevel::Query::backstop_penalty`:
//! weighted A* on `g + 2h + p * conflicts` over the nodes within the bound), which
//! takes a conflict when going round it would cost more than about `p` steps: in a
//! crowd the conflict-first order widens over every conflict-free state of the bound.
//! Any order within the bound keeps the node's `lbs` valid, so `SOC <= w * LB` holds.

use crate::bypass::{Effort, Worker, query};
use ecbs_serial::conflict::{Conflict, conflicts_of};
use ecbs_serial::{HlNode, Problem, SharedPath};
use lowlevel::{Cat, Failure, PerThread, threshold_of};
use mapf_core::generate::below;
use mapf_core::{Budget, Cell, Stop};
use rand_chacha::ChaCha8Rng;
use rand_core::SeedableRng;
use rayon::prelude::*;
use std::collections::VecDeque;
use std::sync::Arc;

/// A repair ends after this many groups in a row were not adopted.
pub const PATIENCE: u64 = 100;

/// Groups replanned at once, in parallel, in one round (independent of the thread count,
/// so that every thread count gives the same run).
pub const ROUND: usize = 8;

/// What the repairs of a run did.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RepairFigures {
    /// Groups replanned, and how many of them were adopted.
    pub tried: u64,
    pub adopted: u64,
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
    rng: ChaCha8Rng,
    /// `partners[a]`: the agents in conflict with `a` (rebuilt from the node's list).
    partners: Vec<Vec<u32>>,
    /// `mark[a]`: 1 + the index of `a`'s group in the current round, or 0.
    mark: Vec<u32>,
    /// Totals over every repair of the run.
    pub figures: RepairFigures,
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
        (self.cat.bytes() + copies) as u64
    }

    /// Repairs `node` until it is conflict-free, [`PATIENCE`] groups in a row were not
    /// adopted, or the budget says stop; adds what it did to [`Repair::figures`]. The
    /// node stays valid either way: its paths, cost and conflicts agree (a stop inside a
    /// round adopts nothing of it).
    /// `effort` is the repair searches' (the penalized order from the first expansion);
    /// the node's conflicts go to the budget's progress after each round that kept a
    /// group, with the search's `expanded` count.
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
        effort: Effort,
        expanded: u64,
        budget: &Budget,
    ) -> Result<(), Stop> {
        let threshold = threshold_of(self.problem.w, lb_min);
        self.cat.clear();
        for path in &node.paths {
            self.cat.add_path(path);
        }
        for mut copy in self.cats.each() {
            copy.clone_from(&self.cat);
        }
        let mut misses = 0u64;
        loop {
            if node.conflicts.is_empty() || misses >= PATIENCE {
                return Ok(());
            }
            budget.check_time()?;
            let groups = self.pick_round(node);
            let (p, cats, shared) = (&*self.problem, &self.cats, &*node);
            let planned: Vec<Result<Option<Vec<Vec<Cell>>>, Stop>> = groups
                .par_iter()
                .with_max_len(1)
                .map(|members| plan_group(&mut workers.mine(), &mut cats.mine(), p, shared, members, effort, budget))
                .collect();
            if let Some(Err(s)) = planned.iter().find(|r| r.is_err()) {
                self.clear_marks(&groups);
                return Err(*s);
            }
            let mut kept: Vec<(SharedPath, SharedPath)> = Vec::new();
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
                    for (old, new) in &kept {
                        copy.remove_path(old);
                        copy.add_path(new);
                    }
                }
                budget.progress(|q| q.search(expanded, node.conflicts.len(), lb_min));
            }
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
        kept: &mut Vec<(SharedPath, SharedPath)>,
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
            kept.extend(members.iter().zip(old).map(|(&a, o)| (o, node.paths[a as usize].clone())));
            true
        } else {
            for (&a, path) in members.iter().zip(old) {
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

/// Replans `members` one after the other in their order on `worker`, each against `cat`
/// (the node's paths as the round found them, with the members replanned before it):
/// their new paths, or `None` when a search finds none within the agent's own bound
/// `floor(w * lbs[a])`. `cat` is given back as it was.
fn plan_group(
    worker: &mut Worker,
    cat: &mut Cat,
    p: &Problem,
    node: &HlNode,
    members: &[u32],
    effort: Effort,
    budget: &Budget,
) -> Result<Option<Vec<Vec<Cell>>>, Stop> {
    let Worker { search, cons } = worker;
    for &a in members {
        cat.remove_path(&node.paths[a as usize]);
    }
    let mut paths: Vec<Vec<Cell>> = Vec::with_capacity(members.len());
    let mut outcome = Ok(true);
    for &a in members {
        let a = a as usize;
        cons.reset(p.instance.goals[a], node.constraints_of(a as u32));
        let q = query(p, a, cons, cat, effort, budget);
        match search.search(&q) {
            Ok(found) if found.cost as u64 <= threshold_of(p.w, node.lbs[a] as u64) => {
                cat.add_path(&found.path);
                paths.push(found.path);
            }
            Ok(_) | Err(Failure::NoPath) => {
                outcome = Ok(false);
                break;
            }
            Err(Failure::Stopped(s)) => {
                outcome = Err(s);
                break;
            }
        }
    }
    for path in &paths {
        cat.remove_path(path);
    }
    for &a in members {
        cat.add_path(&node.paths[a as usize]);
    }
    outcome.map(|all| all.then_some(paths))
}

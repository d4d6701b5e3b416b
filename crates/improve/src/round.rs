//! Groups replanned at once ([`Round`]), in the manner of PB-ECBS's parallel bypass, and
//! the replanning of one group against a reservation table ([`replan`]).

use crate::replan::{SEARCH_EXPANSIONS, Setting, cost};
use crate::reserve::{Reservations, Safe};
use crate::sipp::Sipp;
use lowlevel::PerThread;
use mapf_core::{Cell, ImproveFigures};
use rayon::prelude::*;

/// One thread's scratch: its own copy of the plan's reservation table and a search.
pub(crate) struct Worker {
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
pub(crate) struct Round {
    /// One per thread; the first one's table is the plan's between rounds.
    workers: PerThread<Worker>,
    /// The groups of the next round, pairwise disjoint, at most [`Round::size`].
    pub(crate) groups: Vec<Vec<usize>>,
}

/// What became of one replanning attempt.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Fate {
    /// Cheaper, and committed.
    Kept,
    /// A group at the same cost, committed: a sideways move, which lets the next groups
    /// start from other paths.
    Moved,
    /// No cheaper paths found (within the searches' limits).
    NotCheaper,
    /// Cheaper, but colliding with a group committed before it in the same round.
    Clashed,
}

pub(crate) fn tally(report: &mut ImproveFigures, fate: Fate) {
    match fate {
        Fate::Kept => report.kept += 1,
        Fate::Moved => report.moved += 1,
        Fate::Clashed => report.clashed += 1,
        Fate::NotCheaper => {}
    }
}

/// Groups per thread in a round with more than one thread: enough that one slow group
/// does not leave the other threads idle for long.
// On PB-ECBS's plan for 4000 warehouse agents (12 s, 2 threads, two runs each): 4 a
// thread made 607-682 attempts a second and ended at SOC/LB 1.0203-1.0207, 16 700-808
// and 1.0197-1.0203 (76 clashes against 27), 32 776-837 and 1.0199-1.0201 (233 clashes).
const GROUPS_PER_THREAD: usize = 16;

impl Round {
    pub(crate) fn new(table: Reservations, threads: usize) -> Round {
        let workers = PerThread::new(threads, || Worker { table: table.clone(), search: Sipp::new() });
        Round { workers, groups: Vec::new() }
    }

    /// The most groups in one round: one on one thread (each group then sees the
    /// commits of all before it, as a plain serial loop would).
    pub(crate) fn size(&self) -> usize {
        match self.workers.len() {
            1 => 1,
            n => n * GROUPS_PER_THREAD,
        }
    }

    /// Expansions of every thread's searches so far.
    pub(crate) fn expanded(&mut self) -> u64 {
        self.workers.iter_mut().map(|w| w.search.expanded).sum()
    }

    /// The plan's table as it is between rounds.
    pub(crate) fn table(&mut self) -> &Reservations {
        &self.workers.first_mut().table
    }

    /// Replans the groups, commits those that came out cheaper and still fit, and tells
    /// what became of each.
    pub(crate) fn run(&mut self, s: Setting<'_>, paths: &mut [Vec<Cell>], lb: &[u64]) -> Vec<Fate> {
        let Round { workers, groups } = self;
        if workers.len() == 1 {
            // The only copy: a cheaper group stays in it as planned (nothing can clash).
            let w = workers.first_mut();
            let mut fates = Vec::with_capacity(groups.len());
            for g in groups.iter() {
                let fate = match replan(s, paths, g, lb, w, true) {
                    Some(fresh) => {
                        let fate = gain(paths, g, &fresh);
                        for (&a, p) in g.iter().zip(fresh) {
                            paths[a] = p;
                        }
                        fate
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
            let fate = gain(paths, members, &fresh);
            // the same paths back: nothing to commit
            if fate == Fate::NotCheaper {
                kept.push(fate);
                continue;
            }
            let ok = commit(&mut workers.first_mut().table, paths, members, &fresh);
            if ok {
                for w in workers.iter_mut().skip(1) {
                    swap_in(&mut w.table, paths, members, &fresh);
                }
                for (&a, p) in members.iter().zip(fresh) {
                    paths[a] = p;
                }
            }
            kept.push(if ok { fate } else { Fate::Clashed });
        }
        kept
    }
}

/// What committing `fresh` for `members` does: [`Fate::Kept`] if it is cheaper than their
/// paths, [`Fate::Moved`] at the same cost, and [`Fate::NotCheaper`] if the paths are
/// the old ones (nothing to commit).
fn gain(paths: &[Vec<Cell>], members: &[usize], fresh: &[Vec<Cell>]) -> Fate {
    let old: u64 = members.iter().map(|&a| cost(&paths[a])).sum();
    let new: u64 = fresh.iter().map(|p| cost(p)).sum();
    debug_assert!(new <= old, "a group is replanned within its old cost");
    if new < old {
        Fate::Kept
    } else if members.iter().zip(fresh).all(|(&a, p)| paths[a] == *p) {
        Fate::NotCheaper
    } else {
        Fate::Moved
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
/// new paths if their costs sum to less than the old ones', or, for a group of more
/// than one, to as much (a sideways move). The table is left as it was, except that
/// with `keep` it holds the new paths when they are returned.
fn replan(
    s: Setting<'_>,
    paths: &[Vec<Cell>],
    members: &[usize],
    lb: &[u64],
    worker: &mut Worker,
    keep: bool,
) -> Option<Vec<Vec<Cell>>> {
    let Worker { table, search } = worker;
    // What the new paths must sum to less than: a group may come back at its old cost
    // (a sideways move, [`Fate::Moved`]: the next groups start from other paths), a
    // single agent only cheaper (it is tried alone once, where a move would not pay).
    let old_sum: u64 = members.iter().map(|&a| cost(&paths[a])).sum();
    let ceiling = old_sum + u64::from(members.len() > 1);
    for &a in members {
        table.remove(a as u32, &paths[a]);
    }
    let mut fresh: Vec<Vec<Cell>> = Vec::with_capacity(members.len());
    let (mut spent, mut rest_lb) = (0u64, members.iter().map(|&a| lb[a]).sum::<u64>());
    let mut ok = true;
    for &a in members {
        rest_lb -= lb[a];
        // The most this agent may cost for the group to come in under its ceiling.
        let Some(room) = ceiling.checked_sub(1 + spent + rest_lb) else {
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

//! Proofs that an instance has no solution although every goal lies in its start's
//! connected component (docs/design.md section 1.4, which states each argument in full):
//! the pebble-motion view of MAPF (Kornhauser, Miller and Spirakis 1984; Auletta et al.
//! 1999 for trees) applied to our rules, and a complete search for small parts.
//!
//! # The rules, seen as moves of pebbles
//!
//! A solution exists exactly when the configuration with every agent on its goal can be
//! reached from the starts by joint steps in which every agent waits or moves to a
//! neighbour, no two agents end on one cell and no two swap along an edge (once there,
//! everyone waits; a target conflict is a vertex conflict with a resting agent, so it
//! adds no rule). Agents of different components never meet, so each component (a
//! *part*) is decided alone, and the instance is infeasible when one part is.
//!
//! One joint step is a set of moves `u -> v`; every cell is entered by at most one agent,
//! so the moves form disjoint chains, each ending on a cell that was empty, and cycles
//! of length 3 or more (length 2 is a swap; on a grid a cycle has at least 4 cells), all
//! of whose cells are occupied. A chain can be played one move at a time from its head,
//! each move into an empty cell; a cycle is a *rotation*, which the validator accepts
//! because following is allowed. So the configurations reachable by joint steps are
//! exactly those reachable by single moves into empty cells and rotations of fully
//! occupied cycles. Where a part has no cycle, these are the pebble-motion moves.
//!
//! # What is proved ([`Proofs`] switches each class on or off)
//!
//! - A, `corridor`: a part with no branch and no cycle (a path). No move lets an agent
//!   pass another, so the order of the agents along the path never changes; the instance
//!   is infeasible iff the goals' order differs from the starts' order (exact).
//! - B, `ring`: a part that is one cycle. With a free cell only single moves are possible
//!   and the cyclic order of the agents is kept; full, the only move turns every agent
//!   together. Infeasible when the goals break that order or, full, are not the starts
//!   turned (exact).
//! - C, `tree`: a part without a cycle and with at most one free cell. Each move slides the
//!   free cell along an edge, and going back undoes it, so in a tree the configuration is
//!   determined by where the free cell is (exact).
//! - D, `dead_end`: a dead-end corridor of `m` cells (a leaf and cells of degree 2 up to
//!   the first cell of degree 3 or more, its opening). An agent with `r` agents behind it
//!   can leave only when the `k - r` agents not behind it fit outside, which needs
//!   `r >= m - e` with `e` free cells in the part; the deepest `m - e` agents never
//!   leave, so no agent can get past them (sufficient condition, any part).
//! - E, `joint_states`: a breadth-first search over the part's configurations with the
//!   moves above, run only when every arrangement of its agents on its cells fits what
//!   is left of the instance's budget (so it always finishes, and all the searches of an
//!   instance see at most [`JOINT_STATES`] configurations: a few ms); exhausting it
//!   without meeting the goals is a proof (exact on those parts).

mod joint;

use crate::grid::{Cell, Grid};
use crate::instance::Instance;
use crate::solver::Infeasibility;

/// The joint search's budget for one instance: a part is searched only when
/// `cells!/(cells - agents)!`, every arrangement of its agents on its cells, is at most
/// what is left of it, and the configurations the search sees are taken off it.
pub const JOINT_STATES: u64 = 100_000;

/// Which classes of proof [`prove_with`] tries (module documentation).
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub struct Proofs {
    /// A: agents that must pass each other on a path.
    pub corridor: bool,
    /// B: agents that must change their cyclic order on a cycle, or turn unequally on a
    /// full one.
    pub ring: bool,
    /// C: trees with at most one free cell.
    pub tree: bool,
    /// D: agents that can never leave a dead-end corridor.
    pub dead_end: bool,
    /// E: the joint search's budget in configurations, for the whole instance (0: off).
    pub joint_states: u64,
}

impl Proofs {
    /// Every class, the joint search with [`JOINT_STATES`].
    pub const ALL: Proofs =
        Proofs { corridor: true, ring: true, tree: true, dead_end: true, joint_states: JOINT_STATES };
    /// None of them.
    pub const NONE: Proofs = Proofs { corridor: false, ring: false, tree: false, dead_end: false, joint_states: 0 };
}

/// A proof that `instance` has no solution, by every class ([`Proofs::ALL`]); `None`
/// when none applies, which says nothing. Instances with a goal outside its start's
/// component are [`Infeasibility::unreachable`]'s, and give `None` here.
pub fn prove(instance: &Instance) -> Option<Infeasibility> {
    prove_with(instance, Proofs::ALL)
}

/// [`prove`] with only the classes `proofs` switches on. Costs `O(cells + agents)` plus
/// the joint searches, which see at most `proofs.joint_states` configurations in all
/// (the parts searched first use it up; a part whose arrangements exceed what is left
/// is skipped at once).
pub fn prove_with(instance: &Instance, proofs: Proofs) -> Option<Infeasibility> {
    let grid = &*instance.grid;
    let (label, count) = grid.components();
    let part_of = |c: Cell| label[c.idx()] as usize;
    if (0..instance.num_agents()).any(|a| part_of(instance.starts[a]) != part_of(instance.goals[a])) {
        return None;
    }
    let mut agents_of = vec![Vec::new(); count as usize];
    for (a, &s) in instance.starts.iter().enumerate() {
        agents_of[part_of(s)].push(a);
    }
    let mut cells_of = vec![Vec::new(); count as usize];
    let mut local = vec![u32::MAX; grid.num_cells()];
    for c in 0..grid.num_cells() {
        let cells = &mut cells_of[label[c] as usize];
        if agents_of[label[c] as usize].len() >= 2 {
            local[c] = cells.len() as u32;
            cells.push(Cell(c as u32));
        }
    }
    let mut joint_budget = proofs.joint_states;
    (0..count as usize).filter(|&p| agents_of[p].len() >= 2).find_map(|p| {
        let part = Part::new(instance, &cells_of[p], &agents_of[p], &local);
        part.prove(proofs, &mut joint_budget)
    })
}

/// One component with two agents or more.
struct Part<'a> {
    instance: &'a Instance,
    grid: &'a Grid,
    /// Its cells, ascending.
    cells: &'a [Cell],
    /// Its agents, ascending.
    agents: &'a [usize],
    /// Cell -> its index in `cells` (for the cells of this part).
    local: &'a [u32],
    edges: usize,
    max_degree: usize,
}

impl<'a> Part<'a> {
    fn new(instance: &'a Instance, cells: &'a [Cell], agents: &'a [usize], local: &'a [u32]) -> Part<'a> {
        let grid = &*instance.grid;
        let degrees = cells.iter().map(|&c| grid.neighbors(c).count());
        let (sum, max_degree) = degrees.fold((0, 0), |(s, m), d| (s + d, m.max(d)));
        Part { instance, grid, cells, agents, local, edges: sum / 2, max_degree }
    }

    /// The first proof of the classes `proofs` names; the joint search only within
    /// what is left of the instance's `joint_budget`.
    fn prove(&self, proofs: Proofs, joint_budget: &mut u64) -> Option<Infeasibility> {
        let n = self.cells.len();
        let acyclic = self.edges + 1 == n;
        let free = n - self.agents.len();
        let mut why = None;
        if proofs.corridor && acyclic && self.max_degree <= 2 {
            why = why.or_else(|| self.corridor());
        }
        if proofs.ring && self.edges == n && self.max_degree == 2 {
            why = why.or_else(|| self.ring());
        }
        if proofs.tree && acyclic && free <= 1 {
            why = why.or_else(|| self.tree(free));
        }
        if proofs.dead_end && self.max_degree >= 3 {
            why = why.or_else(|| self.dead_ends(free));
        }
        if *joint_budget > 0 && why.is_none() {
            let scope = joint::Scope { cells: self.cells, local: self.local, agents: self.agents, cyclic: !acyclic };
            why = joint::search(self.instance, scope, joint_budget);
        }
        why
    }

    fn degree(&self, c: Cell) -> usize {
        self.grid.neighbors(c).count()
    }

    fn xy(&self, c: Cell) -> (u32, u32) {
        self.grid.coords(c)
    }

    /// The cells met walking from `first` along cells of degree at most 2, each step to
    /// the neighbour not just left, until a dead end or `first` again.
    fn walk(&self, first: Cell) -> Vec<Cell> {
        let mut seq = vec![first];
        let (mut prev, mut cur) = (first, first);
        while let Some(next) = self.grid.neighbors(cur).find(|&x| x != prev && x != cur) {
            if next == first {
                break;
            }
            seq.push(next);
            (prev, cur) = (cur, next);
        }
        seq
    }

    /// Index of every cell of the part in `seq` (`seq` holds them all).
    fn positions(&self, seq: &[Cell]) -> Vec<usize> {
        let mut pos = vec![0; self.cells.len()];
        for (i, &c) in seq.iter().enumerate() {
            pos[self.local[c.idx()] as usize] = i;
        }
        pos
    }

    /// Class A: the part is a path; two agents whose goals are in the other order.
    fn corridor(&self) -> Option<Infeasibility> {
        let leaf = *self.cells.iter().find(|&&c| self.degree(c) == 1)?;
        let seq = self.walk(leaf);
        let pos = self.positions(&seq);
        let at = |c: Cell| pos[self.local[c.idx()] as usize];
        let (starts, goals) = (&self.instance.starts, &self.instance.goals);
        let mut order = self.agents.to_vec();
        order.sort_by_key(|&a| at(starts[a]));
        let pair = order.windows(2).find(|w| at(goals[w[0]]) > at(goals[w[1]]))?;
        let ends = (self.xy(seq[0]), self.xy(seq[seq.len() - 1]));
        Some(Infeasibility::Corridor { agents: (pair[0].min(pair[1]), pair[0].max(pair[1])), ends })
    }

    /// Class B: the part is one cycle.
    fn ring(&self) -> Option<Infeasibility> {
        let seq = self.walk(self.cells[0]);
        let n = seq.len();
        let pos = self.positions(&seq);
        let at = |c: Cell| pos[self.local[c.idx()] as usize];
        let (starts, goals) = (&self.instance.starts, &self.instance.goals);
        let (cells, at0) = (n, self.xy(seq[0]));
        if self.agents.len() == n {
            let turn = |a: usize| (at(goals[a]) + n - at(starts[a])) % n;
            let first = self.agents[0];
            let other = *self.agents.iter().find(|&&b| turn(b) != turn(first))?;
            return Some(Infeasibility::Ring { agents: vec![first, other], cells, at: at0, full: true });
        }
        let mut order = self.agents.to_vec();
        order.sort_by_key(|&a| at(starts[a]));
        let first = order[0];
        // In the starts, the others follow `first` in `order`; around the goals too,
        // unless two of them are the other way round.
        let from_first = |a: usize| (at(goals[a]) + n - at(goals[first])) % n;
        let pair = order[1..].windows(2).find(|w| from_first(w[0]) > from_first(w[1]))?;
        Some(Infeasibility::Ring { agents: vec![first, pair[0], pair[1]], cells, at: at0, full: false })
    }

    /// Class C: the part is a tree with `free <= 1` free cells.
    fn tree(&self, free: usize) -> Option<Infeasibility> {
        let (starts, goals) = (&self.instance.starts, &self.instance.goals);
        let (cells, at) = (self.cells.len(), self.xy(self.cells[0]));
        if free == 0 {
            let agent = *self.agents.iter().find(|&&a| starts[a] != goals[a])?;
            return Some(Infeasibility::Tree { agent, free, cells, at });
        }
        const NONE: usize = usize::MAX;
        let n = self.cells.len();
        let li = |c: Cell| self.local[c.idx()] as usize;
        let mut occupant = vec![NONE; n];
        let mut goal_taken = vec![false; n];
        for &a in self.agents {
            occupant[li(starts[a])] = a;
            goal_taken[li(goals[a])] = true;
        }
        let hole = occupant.iter().position(|&o| o == NONE)?;
        let target = goal_taken.iter().position(|&t| !t)?;
        // The tree path from the free cell to where the goals leave it free, by a BFS
        // from the latter; then slide the free cell along it.
        let mut parent = vec![NONE; n];
        parent[target] = target;
        let mut queue = std::collections::VecDeque::from([target]);
        while let Some(u) = queue.pop_front() {
            for v in self.grid.neighbors(self.cells[u]) {
                if parent[li(v)] == NONE {
                    parent[li(v)] = u;
                    queue.push_back(li(v));
                }
            }
        }
        let mut h = hole;
        while h != target {
            let next = parent[h];
            occupant[h] = occupant[next];
            occupant[next] = NONE;
            h = next;
        }
        let agent = *self.agents.iter().find(|&&a| occupant[li(goals[a])] != a)?;
        Some(Infeasibility::Tree { agent, free, cells, at })
    }

    /// Class D: every dead-end corridor of the part (the part has a cell of degree 3 or
    /// more, so each walk from a leaf stops at one: the opening).
    fn dead_ends(&self, free: usize) -> Option<Infeasibility> {
        const NONE: usize = usize::MAX;
        let (starts, goals) = (&self.instance.starts, &self.instance.goals);
        let li = |c: Cell| self.local[c.idx()] as usize;
        let mut start_of = vec![NONE; self.cells.len()];
        let mut goal_of = vec![NONE; self.cells.len()];
        for &a in self.agents {
            start_of[li(starts[a])] = a;
            goal_of[li(goals[a])] = a;
        }
        // Which corridor a cell belongs to (the index of its leaf in `cells`).
        let mut corridor_of = vec![NONE; self.cells.len()];
        for (id, &leaf) in self.cells.iter().enumerate() {
            if self.degree(leaf) != 1 {
                continue;
            }
            let mut corridor = vec![leaf];
            let (mut prev, mut cur) = (leaf, self.grid.neighbors(leaf).next()?);
            while self.degree(cur) == 2 {
                corridor.push(cur);
                let next = self.grid.neighbors(cur).find(|&x| x != prev)?;
                (prev, cur) = (cur, next);
            }
            let m = corridor.len();
            if self.degree(cur) < 3 || m <= free {
                continue;
            }
            for &c in &corridor {
                corridor_of[li(c)] = id;
            }
            // Deepest first: the first `m - free` agents never leave.
            let stuck = corridor.iter().map(|&c| start_of[li(c)]).filter(|&a| a != NONE).take(m - free);
            let mut by_goal = corridor.iter().map(|&c| goal_of[li(c)]).filter(|&a| a != NONE);
            for (deeper, a) in stuck.enumerate() {
                let other = if corridor_of[li(goals[a])] != id {
                    None
                } else {
                    match by_goal.next() {
                        Some(o) if o == a => continue,
                        o => o,
                    }
                };
                let ends = (self.xy(leaf), self.xy(corridor[m - 1]));
                return Some(Infeasibility::DeadEnd { stuck: a, other, ends, cells: m, deeper, free });
            }
        }
        None
    }
}

#[cfg(test)]
mod tests;

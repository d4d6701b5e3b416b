//! Class E of [`super`]: a complete breadth-first search over the joint configurations of
//! one part's agents (docs/design.md section 1.4), with single moves into empty cells and
//! rotations of fully occupied cycles, which reach exactly what joint steps reach.
//!
//! A configuration is the cell of every agent, packed into one `u64` (each cell's index
//! in the part in `bits` bits). The search runs only when every arrangement of the
//! agents on the part's cells fits the budget, so it always ends: at the goals (no
//! claim) or with every reachable configuration seen (a proof).

use crate::grid::{Cell, Grid};
use crate::instance::Instance;
use crate::solver::Infeasibility;
use std::collections::HashSet;

const NONE: u32 = u32::MAX;

/// The part of a search: its cells (a whole component), `local` (cell -> index in
/// `cells`), its agents, and whether it has a cycle.
pub(super) struct Scope<'a> {
    pub cells: &'a [Cell],
    pub local: &'a [u32],
    pub agents: &'a [usize],
    pub cyclic: bool,
}

/// Searches `scope` if its `cells!/(cells - agents)!` arrangements are at most
/// `*budget`, which then loses the configurations the search saw (the budget is the
/// instance's, shared by its parts).
pub(super) fn search(instance: &Instance, scope: Scope<'_>, budget: &mut u64) -> Option<Infeasibility> {
    let cap = *budget;
    let Scope { cells, local, agents, cyclic } = scope;
    let grid: &Grid = &instance.grid;
    let (n, k) = (cells.len() as u64, agents.len() as u64);
    let arrangements = (n - k + 1..=n).try_fold(1u64, |acc, f| acc.checked_mul(f).filter(|&p| p <= cap));
    let bits = u64::BITS - (n - 1).leading_zeros();
    if arrangements.is_none() || u64::from(bits) * k > 64 {
        return None;
    }
    let li = |c: Cell| local[c.idx()];
    let adj = cells
        .iter()
        .map(|&c| {
            let mut out = [NONE; 4];
            for (slot, nb) in out.iter_mut().zip(grid.neighbors(c)) {
                *slot = li(nb);
            }
            out
        })
        .collect();
    let mut joint = Joint { adj, bits, cyclic, occupant: vec![NONE; cells.len()] };
    let start: Vec<u32> = agents.iter().map(|&a| li(instance.starts[a])).collect();
    let goal = joint.encode(&agents.iter().map(|&a| li(instance.goals[a])).collect::<Vec<_>>());
    let mut frontier = Frontier { seen: HashSet::from([joint.encode(&start)]), queue: Vec::new(), goal, budget: cap };
    if frontier.seen.contains(&goal) {
        return None;
    }
    frontier.queue.push(joint.encode(&start));
    let mut head = 0;
    let mut pos = start;
    let mut done = true;
    while done && head < frontier.queue.len() {
        joint.decode(frontier.queue[head], &mut pos);
        head += 1;
        done = joint.expand(&mut pos, &mut frontier);
    }
    *budget = cap.saturating_sub(frontier.seen.len() as u64);
    done.then_some(Infeasibility::NoJointConfiguration { agents: agents.to_vec(), states: frontier.seen.len() as u64 })
}

/// The configurations seen and those still to expand.
struct Frontier {
    seen: HashSet<u64>,
    queue: Vec<u64>,
    goal: u64,
    budget: u64,
}

impl Frontier {
    /// Records `key`; `false` when it is the goal or the budget is spent (stop, no claim).
    fn offer(&mut self, key: u64) -> bool {
        if key == self.goal {
            return false;
        }
        if self.seen.insert(key) {
            self.queue.push(key);
        }
        self.seen.len() as u64 <= self.budget
    }
}

/// The part's adjacency in local indices, and scratch space.
struct Joint {
    adj: Vec<[u32; 4]>,
    bits: u32,
    /// Whether the part has a cycle (else no rotation exists).
    cyclic: bool,
    /// Local cell -> the agent (index in the configuration) on it, or `NONE`.
    occupant: Vec<u32>,
}

impl Joint {
    fn encode(&self, pos: &[u32]) -> u64 {
        pos.iter().fold(0, |key, &p| (key << self.bits) | u64::from(p))
    }

    fn decode(&self, mut key: u64, pos: &mut [u32]) {
        let mask = (1u64 << self.bits) - 1;
        for p in pos.iter_mut().rev() {
            *p = (key & mask) as u32;
            key >>= self.bits;
        }
    }

    /// Offers every successor of `pos` (left as it was); `false` to stop the search.
    fn expand(&mut self, pos: &mut [u32], frontier: &mut Frontier) -> bool {
        for (i, &p) in pos.iter().enumerate() {
            self.occupant[p as usize] = i as u32;
        }
        let go_on = self.single_moves(pos, frontier) && (!self.cyclic || self.rotations(pos, frontier));
        for &p in pos.iter() {
            self.occupant[p as usize] = NONE;
        }
        go_on
    }

    /// Every agent to every empty neighbouring cell.
    fn single_moves(&self, pos: &mut [u32], frontier: &mut Frontier) -> bool {
        for i in 0..pos.len() {
            let from = pos[i];
            for &to in self.adj[from as usize].iter().take_while(|&&v| v != NONE) {
                if self.occupant[to as usize] == NONE {
                    pos[i] = to;
                    let key = self.encode(pos);
                    pos[i] = from;
                    if !frontier.offer(key) {
                        return false;
                    }
                }
            }
        }
        true
    }

    /// Every rotation: each directed simple cycle of 3 or more occupied cells, found once
    /// from its smallest cell, every agent on it moving one cell along.
    fn rotations(&self, pos: &mut [u32], frontier: &mut Frontier) -> bool {
        let mut cycle = Vec::with_capacity(pos.len());
        for i in 0..pos.len() {
            let s = pos[i];
            cycle.clear();
            cycle.push(s);
            if !self.extend(&mut cycle, pos, frontier) {
                return false;
            }
        }
        true
    }

    /// Extends the simple path `cycle` (from its smallest cell `cycle[0]`) over occupied
    /// cells above `cycle[0]`, offering the rotation of each way to close it.
    fn extend(&self, cycle: &mut Vec<u32>, pos: &mut [u32], frontier: &mut Frontier) -> bool {
        let (s, u) = (cycle[0], cycle[cycle.len() - 1]);
        for &v in self.adj[u as usize].iter().take_while(|&&v| v != NONE) {
            if v == s && cycle.len() >= 3 {
                let saved: Vec<u32> = cycle.iter().map(|&c| self.occupant[c as usize]).collect();
                for (i, &agent) in saved.iter().enumerate() {
                    pos[agent as usize] = cycle[(i + 1) % cycle.len()];
                }
                let key = self.encode(pos);
                for (&agent, &c) in saved.iter().zip(cycle.iter()) {
                    pos[agent as usize] = c;
                }
                if !frontier.offer(key) {
                    return false;
                }
            } else if v > s && self.occupant[v as usize] != NONE && !cycle.contains(&v) {
                cycle.push(v);
                let go_on = self.extend(cycle, pos, frontier);
                cycle.pop();
                if !go_on {
                    return false;
                }
            }
        }
        true
    }
}

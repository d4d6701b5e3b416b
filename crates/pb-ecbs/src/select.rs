//! Which agents a parallel bypass round replans (docs/design.md section 4; Guo and Yu,
//! Alg. 2, "choose conflicts with pairwise disjoint agents").
//!
//! Greedy over the node's conflicts in `(t, a, b)` order, up to `batch` picks: a
//! conflict is taken when neither of its agents is in a conflict taken before (so the
//! taken conflicts have pairwise disjoint agents), and one of its agents is replanned.
//! For a target conflict that is the agent crossing the other's goal: the resting agent
//! could only resolve it by arriving after the crossing, a wait of often dozens of
//! steps, where the crosser mostly changes lane at no cost or two steps. At warehouse
//! 2000 agents this cut the phase's low-level work by 18% and SOC / LB from 1.0117 to
//! 1.0096 (docs/pb-ecbs.md). For a vertex or edge conflict it is the agent in more of
//! the node's conflicts (it can resolve more at once), on a tie the smaller index (the
//! root planned in index order made the smaller one the one that never saw the other's
//! path; with the shortest-first root it is a fixed tie-break). A replanned agent must also not
//! be a conflict partner of another replanned agent: every path it currently collides
//! with stays visible in the shared CAT, so the search can steer around all of them.
//!
//! The batch cap matters because replanned agents are invisible to each other (the
//! frozen CAT holds none of their paths): with hundreds of them in one warehouse aisle,
//! most new paths run into the old or new paths of the others and are rejected.
//!
//! A failure memo skips hopeless retries: when an agent's candidate is rejected, the
//! memo keeps that agent's path (as an `Arc`, so pointer identity cannot be fooled by a
//! freed and reused address), and the agent is not tried again while it has the same
//! path object; the other agent of its conflict is tried instead, or neither. The path
//! changes when a split replans the agent. Without the memo, every node popped after a
//! phase stalled would repeat the failed searches. The memo only decides what is
//! *tried*; every adopted path is still checked exactly.

use ecbs_serial::{Conflict, ConflictKind, HlNode, SharedPath};
use std::sync::Arc;

/// Chooses the agents of a round and remembers failed attempts.
#[derive(Debug)]
pub struct Selector {
    batch: usize,
    /// `memo[a]`: the path of `a` when its last candidate was rejected.
    memo: Vec<Option<SharedPath>>,
    /// `start[a]..start[a + 1]` indexes `adj`: the partners of `a` in the node's
    /// conflicts (compressed rows, rebuilt each round).
    start: Vec<u32>,
    adj: Vec<u32>,
    /// Agents of the conflicts taken this round.
    taken: Vec<bool>,
    /// Agents picked this round and their partners.
    near: Vec<bool>,
}

impl Selector {
    /// A selector for `agents` agents that picks at most `batch` (at least 1) a round.
    pub fn new(agents: usize, batch: usize) -> Selector {
        Selector {
            batch: batch.max(1),
            memo: vec![None; agents],
            start: vec![0; agents + 1],
            adj: Vec::new(),
            taken: vec![false; agents],
            near: vec![false; agents],
        }
    }

    fn degree(&self, a: u32) -> u32 {
        self.start[a as usize + 1] - self.start[a as usize]
    }

    /// Whether trying `a` again would repeat a rejected attempt.
    fn blocked(&self, a: u32, paths: &[SharedPath]) -> bool {
        self.memo[a as usize].as_ref().is_some_and(|p| Arc::ptr_eq(p, &paths[a as usize]))
    }

    /// Partner lists from the conflicts (one conflict per pair, so no duplicates).
    fn build_partners(&mut self, node: &HlNode) {
        let n = node.paths.len();
        self.start.iter_mut().for_each(|s| *s = 0);
        for c in &node.conflicts {
            self.start[c.a as usize + 1] += 1;
            self.start[c.b as usize + 1] += 1;
        }
        for a in 0..n {
            self.start[a + 1] += self.start[a];
        }
        self.adj.clear();
        self.adj.resize(node.conflicts.len() * 2, 0);
        let mut fill: Vec<u32> = self.start[..n].to_vec();
        for c in &node.conflicts {
            let (a, b) = c.pair();
            self.adj[fill[a as usize] as usize] = b;
            fill[a as usize] += 1;
            self.adj[fill[b as usize] as usize] = a;
            fill[b as usize] += 1;
        }
    }

    /// The agents to replan this round, in increasing order.
    pub fn choose(&mut self, node: &HlNode) -> Vec<u32> {
        self.build_partners(node);
        let mut order: Vec<usize> = (0..node.conflicts.len()).collect();
        order.sort_by_key(|&i| {
            let c = &node.conflicts[i];
            (c.t, c.a, c.b)
        });
        let mut picks = Vec::new();
        for i in order {
            if picks.len() >= self.batch {
                break;
            }
            let Conflict { a, b, kind, .. } = node.conflicts[i];
            if self.taken[a as usize] || self.taken[b as usize] {
                continue;
            }
            let (first, second) = match kind {
                // `a` crosses the goal that `b` rests on
                ConflictKind::Target { .. } => (a, b),
                ConflictKind::Vertex { .. } | ConflictKind::Edge { .. } => match self.degree(a).cmp(&self.degree(b)) {
                    std::cmp::Ordering::Greater => (a, b),
                    std::cmp::Ordering::Less => (b, a),
                    std::cmp::Ordering::Equal => (a.min(b), a.max(b)),
                },
            };
            let usable = |x: u32| !self.near[x as usize] && !self.blocked(x, &node.paths);
            let agent = if usable(first) {
                first
            } else if usable(second) {
                second
            } else {
                continue;
            };
            self.taken[a as usize] = true;
            self.taken[b as usize] = true;
            self.near[agent as usize] = true;
            for k in self.start[agent as usize]..self.start[agent as usize + 1] {
                self.near[self.adj[k as usize] as usize] = true;
            }
            picks.push(agent);
        }
        for c in &node.conflicts {
            for x in [c.a, c.b] {
                self.taken[x as usize] = false;
                self.near[x as usize] = false;
            }
        }
        picks.sort_unstable();
        picks
    }

    /// Records that the candidate of `agent` was rejected while it had `path`.
    pub fn reject(&mut self, agent: u32, path: &SharedPath) {
        self.memo[agent as usize] = Some(path.clone());
    }

    /// Forgets the memo of an agent whose path was replaced.
    pub fn accept(&mut self, agent: u32) {
        self.memo[agent as usize] = None;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ecbs_serial::conflict::all_conflicts;
    use mapf_core::Cell;

    fn node(paths: &[&[u32]]) -> HlNode {
        let paths: Vec<SharedPath> = paths.iter().map(|p| p.iter().map(|&c| Cell(c)).collect()).collect();
        let goals: Vec<Cell> = paths.iter().map(|p| *p.last().unwrap()).collect();
        let conflicts = all_conflicts(&paths, &goals, 32);
        HlNode {
            lbs: paths.iter().map(|p| p.len() as u32 - 1).collect(),
            lb: 0,
            h: 0,
            mdds: None,
            pairs: None,
            stale: None,
            cost: paths.iter().map(|p| p.len() as u64 - 1).sum(),
            paths,
            conflicts,
            constraints: None,
            depth: 0,
        }
    }

    #[test]
    fn disjoint_pairs_and_higher_degree_first() {
        // 0 and 1 meet on 1 at t = 1; 2 meets 1 on 4 at t = 3; 3 and 4 meet on 20 at t = 1.
        let n = node(&[&[0, 1, 2], &[2, 1, 3, 4], &[5, 6, 7, 4, 8], &[21, 20, 22], &[19, 20, 23]]);
        assert_eq!(n.conflicts.len(), 3, "{:?}", n.conflicts);
        // (0,1) at t = 1 comes first; 1 is in two conflicts, so 1 is replanned; (3,4) is
        // a tie: the smaller, 3; (1,2) shares agent 1 with a taken conflict.
        assert_eq!(Selector::new(5, 100).choose(&n), vec![1, 3]);
        assert_eq!(Selector::new(5, 1).choose(&n), vec![1]);
    }

    #[test]
    fn replanned_agents_are_not_partners() {
        // 0-1 and 2-3 at t = 1, then 1-2 at t = 3 (a chain 0-1-2-3): 1 and 2
        // both have two conflicts; picking 1 makes its partner 2 ineligible, so (2,3)
        // goes to 3.
        let n = node(&[&[0, 1, 9], &[2, 1, 3, 4, 10], &[5, 6, 7, 4, 11], &[8, 6, 12]]);
        assert_eq!(n.conflicts.len(), 3, "{:?}", n.conflicts);
        let picks = Selector::new(4, 100).choose(&n);
        assert_eq!(picks, vec![1, 3]);
    }

    #[test]
    fn target_conflicts_replan_the_crosser() {
        // 0 rests on its goal 5 from t = 1; 1 crosses it at t = 2 and 2 at t = 3. Agent
        // 0 is in both conflicts, but it could only resolve them by waiting: the crosser
        // is replanned, and 0 only once the crosser's attempt has failed.
        let n = node(&[&[4, 5], &[10, 11, 5, 12], &[13, 14, 15, 5, 16]]);
        let kinds: Vec<_> = n.conflicts.iter().map(|c| (c.a, c.b, c.kind)).collect();
        let target = ConflictKind::Target { cell: Cell(5) };
        assert_eq!(kinds, vec![(1, 0, target), (2, 0, target)]);
        let mut s = Selector::new(3, 100);
        assert_eq!(s.choose(&n), vec![1]);
        s.reject(1, &n.paths[1]);
        assert_eq!(s.choose(&n), vec![0]);
    }

    #[test]
    fn memo_switches_to_the_partner_then_skips() {
        let n = node(&[&[0, 1, 2], &[2, 1, 0]]);
        let mut s = Selector::new(2, 100);
        assert_eq!(s.choose(&n), vec![0]);
        s.reject(0, &n.paths[0]);
        assert_eq!(s.choose(&n), vec![1]);
        s.reject(1, &n.paths[1]);
        assert!(s.choose(&n).is_empty());
        // a new path object for agent 1 makes it worth trying again
        let mut m = n.clone();
        m.paths[1] = m.paths[1].to_vec().into();
        assert_eq!(s.choose(&m), vec![1]);
        s.accept(0);
        assert_eq!(s.choose(&n), vec![0]);
    }
}

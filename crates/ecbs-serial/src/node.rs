//! High-level ECBS node (docs/design.md section 2): every agent's path, shared with the
//! parent when unchanged (`Arc<[Cell]>`), each agent's proven lower bound, the node's
//! lower bound and cost, its conflicts, and its constraints as a chain shared with
//! its ancestors.

use crate::conflict::Conflict;
use crate::heuristic::{AgentMdd, PairBound};
use lowlevel::Constraint;
use mapf_core::Cell;
use std::hash::{DefaultHasher, Hash, Hasher};
use std::sync::Arc;

/// A path shared between nodes.
pub type SharedPath = Arc<[Cell]>;

/// One link of a node's constraint chain: the constraints its split added for one agent
/// (one, or a rectangle split's barrier: docs/design.md 2.8), or for every agent but one
/// (a target split's guard of a goal: docs/design.md 2.6), then the parent's chain.
#[derive(Debug)]
pub struct ConstraintLink {
    pub agent: u32,
    /// The constraints are on every agent except `agent`, not on `agent`.
    pub others: bool,
    pub constraint: Constraint,
    /// The split's other constraints on `agent`, after `constraint`: the rest of a
    /// barrier; empty (no allocation) for every other split.
    pub more: Box<[Constraint]>,
    pub parent: Option<Arc<ConstraintLink>>,
}

impl ConstraintLink {
    /// Whether this link's constraints are on agent `x`.
    pub fn applies_to(&self, x: u32) -> bool {
        (self.agent == x) != self.others
    }

    /// The constraints this link added.
    pub fn added(&self) -> impl Iterator<Item = Constraint> + '_ {
        std::iter::once(self.constraint).chain(self.more.iter().copied())
    }
}

/// The constraints a chain from `link` puts on `agent`, newest first.
pub fn chain_of(link: Option<&ConstraintLink>, agent: u32) -> impl Iterator<Item = Constraint> + '_ {
    let mut link = link;
    std::iter::from_fn(move || {
        while let Some(l) = link {
            link = l.parent.as_deref();
            if l.applies_to(agent) {
                return Some(l);
            }
        }
        None
    })
    .flat_map(ConstraintLink::added)
}

/// The two reference counts in front of an `Arc`'s value.
const ARC_COUNTS: usize = 16;

/// The bytes the allocator takes for a request of `bytes`: glibc's malloc (and most
/// others on 64-bit systems) puts an 8-byte header in front of each chunk and rounds
/// chunks up to 16 bytes, 32 at least; an empty request takes nothing.
pub fn heap_chunk(bytes: usize) -> u64 {
    if bytes == 0 { 0 } else { (bytes + 8).next_multiple_of(16).max(32) as u64 }
}

/// A node of the high-level search tree.
#[derive(Clone, Debug)]
pub struct HlNode {
    pub paths: Vec<SharedPath>,
    /// `lbs[a]`: a lower bound on agent `a`'s optimal cost under this node's constraints.
    pub lbs: Vec<u32>,
    /// The node's lower bound: `sum(lbs) + h`, a lower bound on the cost of every plan
    /// of its subtree.
    pub lb: u64,
    /// What the high level's heuristic adds to `sum(lbs)` (`crate::heuristic`; 0 without
    /// it).
    pub h: u64,
    /// With the heuristic: each agent's MDD under this node's constraints, once built
    /// (`None` before), shared with the children that do not constrain the agent; empty
    /// without the heuristic.
    pub mdds: Option<Arc<[Option<AgentMdd>]>>,
    /// With the WDG heuristic: the pairs of agents whose joint cost is bounded under this
    /// node's constraints, shared with the children that constrain neither.
    pub pairs: Option<Arc<[PairBound]>>,
    /// With a heuristic: the node waits for its own heuristic until it is popped
    /// (`crate::Expander::evaluate`), with its parent's lower bound and its parent's
    /// `mdds` and `pairs`, shared instead of copied; these are its replanned agents
    /// (one, or more after a target split's guard), whose entries in them are their
    /// parent's, dropped when the node is evaluated. An agent that a guard constrains
    /// without replanning keeps its parent's MDD: a superset of its own, which can only
    /// find fewer conflicts cardinal, so the bound stays admissible.
    pub stale: Option<Box<[u32]>>,
    /// Sum of the paths' arrival times.
    pub cost: u64,
    /// One per conflicting pair, its earliest.
    pub conflicts: Vec<Conflict>,
    pub constraints: Option<Arc<ConstraintLink>>,
    pub depth: u32,
}

impl HlNode {
    /// The node's cost with `agent`'s path replaced by one of cost `path_cost`.
    pub fn cost_with(&self, agent: usize, path_cost: u64) -> u64 {
        self.cost - (self.paths[agent].len() as u64 - 1) + path_cost
    }

    /// A root: no constraints, the given paths with their searches' lower bounds, and
    /// `conflicts` exactly the conflicts of the paths.
    pub fn root(paths: Vec<SharedPath>, lbs: Vec<u32>, conflicts: Vec<Conflict>) -> HlNode {
        HlNode {
            lb: lbs.iter().map(|&l| l as u64).sum(),
            cost: paths.iter().map(|p| p.len() as u64 - 1).sum(),
            h: 0,
            mdds: None,
            pairs: None,
            stale: None,
            paths,
            lbs,
            conflicts,
            constraints: None,
            depth: 0,
        }
    }

    /// The constraints that apply to `agent`, newest first.
    pub fn constraints_of(&self, agent: u32) -> impl Iterator<Item = Constraint> + '_ {
        chain_of(self.constraints.as_deref(), agent)
    }

    /// Estimated bytes this node keeps alive on its own, as the allocator hands them
    /// out ([`heap_chunk`]): [`HlNode::freed_bytes`] and [`HlNode::shared_bytes`].
    pub fn bytes(&self) -> u64 {
        self.freed_bytes() + self.shared_bytes()
    }

    /// What expanding the node gives back: the node itself and its tables and conflict
    /// list at their capacities.
    pub fn freed_bytes(&self) -> u64 {
        std::mem::size_of::<HlNode>() as u64
            + heap_chunk(self.paths.capacity() * std::mem::size_of::<SharedPath>())
            + heap_chunk(self.lbs.capacity() * std::mem::size_of::<u32>())
            + heap_chunk(self.conflicts.capacity() * std::mem::size_of::<Conflict>())
    }

    /// What the node's children share and so keep alive after it is expanded: the paths
    /// it made (the root's every path, a child's the longest, standing for the one its
    /// split replanned) and its constraint link (with a barrier's list).
    pub fn shared_bytes(&self) -> u64 {
        let path = |p: &SharedPath| heap_chunk(ARC_COUNTS + p.len() * std::mem::size_of::<Cell>());
        let paths = if self.depth == 0 {
            self.paths.iter().map(path).sum()
        } else {
            self.paths.iter().max_by_key(|p| p.len()).map_or(0, path)
        };
        let link = |l: &Arc<ConstraintLink>| {
            heap_chunk(ARC_COUNTS + std::mem::size_of::<ConstraintLink>())
                + heap_chunk(l.more.len() * std::mem::size_of::<Constraint>())
        };
        paths + self.constraints.as_ref().map_or(0, link)
    }

    /// The conflict to split on under `choice`; every rule is a function of the node
    /// alone, so choices are deterministic. A node with MDDs (the high-level heuristic
    /// built them: `crate::heuristic`) takes the rule among its cardinal conflicts, else
    /// among its semi-cardinal ones, else among all: a cardinal split raises both
    /// children's costs, and so the bound.
    pub fn choose_conflict(&self, choice: ConflictChoice) -> Option<Conflict> {
        let Some(mdds) = self.mdds.as_deref() else {
            return self.choose_among(&self.conflicts, choice);
        };
        let class = |c: &Conflict| crate::heuristic::cardinality(c, mdds);
        let best = self.conflicts.iter().map(class).max()?;
        let first: Vec<Conflict> = self.conflicts.iter().filter(|c| class(c) == best).copied().collect();
        self.choose_among(&first, choice)
    }

    /// `choice`'s pick among `conflicts` (sorted, earliest first).
    fn choose_among(&self, conflicts: &[Conflict], choice: ConflictChoice) -> Option<Conflict> {
        match choice {
            ConflictChoice::Earliest => conflicts.iter().min().copied(),
            ConflictChoice::Seeded { seed, first } => {
                let all = conflicts.len();
                let n = if first == 0 { all } else { first.min(all) };
                if n == 0 {
                    return None;
                }
                // `conflicts` is kept sorted (earliest first), so neither the hash nor
                // the pick depends on the order the conflicts were found in
                let mut h = DefaultHasher::new();
                (seed, self.cost, self.lb, self.depth, &conflicts[..all.min(4)]).hash(&mut h);
                conflicts.get((h.finish() % n as u64) as usize).copied()
            }
            ConflictChoice::Busiest => {
                let mut per_agent = vec![0u32; self.paths.len()];
                for c in &self.conflicts {
                    per_agent[c.a as usize] += 1;
                    per_agent[c.b as usize] += 1;
                }
                let busy = |c: &Conflict| per_agent[c.a as usize] + per_agent[c.b as usize];
                conflicts.iter().max_by_key(|c| (busy(c), std::cmp::Reverse(**c))).copied()
            }
        }
    }
}

/// Which of a node's conflicts an expansion splits on.
#[derive(Copy, Clone, Debug, Default, PartialEq, Eq)]
pub enum ConflictChoice {
    /// The earliest (ties by agents): serial ECBS's rule.
    #[default]
    Earliest,
    /// One of the node's `first` earliest conflicts (all of them when `first` is 0),
    /// picked by a hash of the seed and the node (std's `DefaultHasher`), so one seed
    /// always makes the same choice on the same node with one toolchain.
    Seeded { seed: u64, first: usize },
    /// The conflict whose two agents have the most conflicts between them in the node
    /// (ties: the earliest).
    Busiest,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::conflict::ConflictKind;
    use mapf_core::Cell;

    fn node(conflicts: Vec<Conflict>, agents: usize) -> HlNode {
        let paths: Vec<SharedPath> = (0..agents).map(|a| vec![Cell(a as u32)].into()).collect();
        let mut n = HlNode::root(paths, vec![0; agents], conflicts);
        n.conflicts.sort_unstable();
        n
    }

    fn vertex(t: u32, a: u32, b: u32) -> Conflict {
        Conflict { t, a, b, kind: ConflictKind::Vertex { cell: Cell(0) } }
    }

    #[test]
    fn each_rule_picks_one_of_the_nodes_conflicts() {
        // agent 3 is in three conflicts, all later than the earliest (0-1 at t = 1)
        let cs = vec![vertex(5, 3, 4), vertex(1, 0, 1), vertex(7, 2, 3), vertex(9, 3, 5)];
        let n = node(cs.clone(), 6);
        assert_eq!(n.choose_conflict(ConflictChoice::Earliest), Some(vertex(1, 0, 1)));
        // 3-4 and 2-3 and 3-5 all count 3 + 1; the earliest of them wins the tie
        assert_eq!(n.choose_conflict(ConflictChoice::Busiest), Some(vertex(5, 3, 4)));
        for (first, allowed) in [(0, 4), (2, 2), (9, 4)] {
            let mut seen = std::collections::BTreeSet::new();
            for seed in 0..64 {
                let choice = ConflictChoice::Seeded { seed, first };
                let c = n.choose_conflict(choice).unwrap();
                assert!(n.conflicts[..allowed].contains(&c), "{choice:?} chose {c:?}");
                // the same node built with its conflicts found in another order
                let mut shuffled = cs.clone();
                shuffled.rotate_left(1 + seed as usize % 3);
                assert_eq!(node(shuffled, 6).choose_conflict(choice), Some(c), "{choice:?} depends on the order found");
                seen.insert(c);
            }
            assert_eq!(seen.len(), allowed, "64 seeds with first = {first} chose only {seen:?}");
        }
        for choice in [ConflictChoice::Earliest, ConflictChoice::Busiest, ConflictChoice::Seeded { seed: 1, first: 0 }]
        {
            assert_eq!(node(Vec::new(), 2).choose_conflict(choice), None);
        }
    }
}

//! High-level ECBS node (design.md section 2): every agent's path, shared with the
//! parent when unchanged (`Arc<[Cell]>`), each agent's proven lower bound, the node's
//! lower bound and cost, its conflicts, and its constraints as a chain shared with
//! its ancestors.

use crate::conflict::Conflict;
use lowlevel::Constraint;
use mapf_core::Cell;
use std::sync::Arc;

/// A path shared between nodes.
pub type SharedPath = Arc<[Cell]>;

/// One link of a node's constraint chain: the constraint its split added, then the
/// parent's chain.
#[derive(Debug)]
pub struct ConstraintLink {
    pub agent: u32,
    pub constraint: Constraint,
    pub parent: Option<Arc<ConstraintLink>>,
}

/// A node of the high-level search tree.
#[derive(Clone, Debug)]
pub struct HlNode {
    pub paths: Vec<SharedPath>,
    /// `lbs[a]`: a lower bound on agent `a`'s optimal cost under this node's constraints.
    pub lbs: Vec<u32>,
    /// `sum(lbs)`.
    pub lb: u64,
    /// Sum of the paths' arrival times.
    pub cost: u64,
    /// One per conflicting pair, its earliest.
    pub conflicts: Vec<Conflict>,
    pub constraints: Option<Arc<ConstraintLink>>,
    pub depth: u32,
}

impl HlNode {
    /// A root: no constraints, the given paths with their searches' lower bounds, and
    /// `conflicts` exactly the conflicts of the paths.
    pub fn root(paths: Vec<SharedPath>, lbs: Vec<u32>, conflicts: Vec<Conflict>) -> HlNode {
        HlNode {
            lb: lbs.iter().map(|&l| l as u64).sum(),
            cost: paths.iter().map(|p| p.len() as u64 - 1).sum(),
            paths,
            lbs,
            conflicts,
            constraints: None,
            depth: 0,
        }
    }

    /// The constraints that apply to `agent`, newest first.
    pub fn constraints_of(&self, agent: u32) -> impl Iterator<Item = Constraint> + '_ {
        let mut link = self.constraints.as_deref();
        std::iter::from_fn(move || {
            while let Some(l) = link {
                link = l.parent.as_deref();
                if l.agent == agent {
                    return Some(l.constraint);
                }
            }
            None
        })
    }

    /// Estimated bytes this node keeps alive on its own: its tables, its conflicts and
    /// the path its split created (other paths are shared with ancestors).
    pub fn bytes(&self) -> u64 {
        let own_path = self.paths.iter().map(|p| p.len()).max().unwrap_or(0);
        (std::mem::size_of::<HlNode>()
            + self.paths.len() * (std::mem::size_of::<SharedPath>() + 4)
            + self.conflicts.len() * std::mem::size_of::<Conflict>()
            + own_path * std::mem::size_of::<Cell>()
            + std::mem::size_of::<ConstraintLink>()
            + 32) as u64
    }

    /// The conflict to split on: the earliest (ties by agents), so choices are
    /// deterministic.
    pub fn choose_conflict(&self) -> Option<&Conflict> {
        self.conflicts.iter().min()
    }
}

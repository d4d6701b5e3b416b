//! A MAPF instance: a grid and one start and goal per agent, with the checks of
//! docs/design.md section 1 (endpoints on free cells, no shared starts or goals, and
//! each goal reachable from its start).

use crate::grid::{Cell, Grid};
use std::sync::Arc;
use thiserror::Error;

/// Start and goal cells of every agent on a shared grid.
#[derive(Clone, Debug)]
pub struct Instance {
    /// A short human name, e.g. `random-32-32-20-random-1 (200 agents)`.
    pub name: String,
    /// The map's file name as given by the user or scenario (for solution files).
    pub map_file: String,
    pub grid: Arc<Grid>,
    pub starts: Vec<Cell>,
    pub goals: Vec<Cell>,
}

/// Which end of an agent's task a message is about.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum Endpoint {
    Start,
    Goal,
}

impl std::fmt::Display for Endpoint {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Endpoint::Start => "start",
            Endpoint::Goal => "goal",
        })
    }
}

/// Why a set of starts and goals is not a valid instance.
#[derive(Debug, Error, Clone, PartialEq, Eq)]
pub enum InstanceError {
    #[error("the instance has no agents")]
    NoAgents,
    #[error("{starts} starts but {goals} goals")]
    CountMismatch { starts: usize, goals: usize },
    #[error("agent {agent}: {which} ({x},{y}) is outside the {width}x{height} map")]
    OutOfRange { agent: usize, which: Endpoint, x: u32, y: u32, width: u32, height: u32 },
    #[error("agent {agent}: {which} ({x},{y}) is on a blocked cell")]
    Blocked { agent: usize, which: Endpoint, x: u32, y: u32 },
    #[error("agents {first} and {second} share the {which} ({x},{y})")]
    Duplicate { first: usize, second: usize, which: Endpoint, x: u32, y: u32 },
    #[error("{requested} agents requested but the scenario has only {available}")]
    TooManyAgents { requested: usize, available: usize },
}

impl Instance {
    /// Builds an instance from `(x, y)` coordinates, checking every endpoint.
    pub fn from_coords(
        name: impl Into<String>,
        map_file: impl Into<String>,
        grid: Arc<Grid>,
        starts: &[(u32, u32)],
        goals: &[(u32, u32)],
    ) -> Result<Instance, InstanceError> {
        if starts.len() != goals.len() {
            return Err(InstanceError::CountMismatch { starts: starts.len(), goals: goals.len() });
        }
        let resolve = |list: &[(u32, u32)], which| -> Result<Vec<Cell>, InstanceError> {
            list.iter()
                .enumerate()
                .map(|(agent, &(x, y))| {
                    if x >= grid.width() || y >= grid.height() {
                        return Err(InstanceError::OutOfRange {
                            agent,
                            which,
                            x,
                            y,
                            width: grid.width(),
                            height: grid.height(),
                        });
                    }
                    grid.cell_at(x, y).ok_or(InstanceError::Blocked { agent, which, x, y })
                })
                .collect()
        };
        let s = resolve(starts, Endpoint::Start)?;
        let g = resolve(goals, Endpoint::Goal)?;
        Instance::new(name, map_file, grid, s, g)
    }

    /// Builds an instance from cells, checking counts and duplicates.
    pub fn new(
        name: impl Into<String>,
        map_file: impl Into<String>,
        grid: Arc<Grid>,
        starts: Vec<Cell>,
        goals: Vec<Cell>,
    ) -> Result<Instance, InstanceError> {
        if starts.len() != goals.len() {
            return Err(InstanceError::CountMismatch { starts: starts.len(), goals: goals.len() });
        }
        if starts.is_empty() {
            return Err(InstanceError::NoAgents);
        }
        for (list, which) in [(&starts, Endpoint::Start), (&goals, Endpoint::Goal)] {
            let mut owner = vec![usize::MAX; grid.num_cells()];
            for (agent, &c) in list.iter().enumerate() {
                let prev = owner[c.idx()];
                if prev != usize::MAX {
                    let (x, y) = grid.coords(c);
                    return Err(InstanceError::Duplicate { first: prev, second: agent, which, x, y });
                }
                owner[c.idx()] = agent;
            }
        }
        Ok(Instance { name: name.into(), map_file: map_file.into(), grid, starts, goals })
    }

    pub fn num_agents(&self) -> usize {
        self.starts.len()
    }

    /// Agents whose goal lies in another connected component than their start: such an
    /// instance has no solution (solvers report `Infeasible` with this list).
    pub fn unreachable_agents(&self) -> Vec<usize> {
        let (label, _) = self.grid.components();
        (0..self.num_agents()).filter(|&a| label[self.starts[a].idx()] != label[self.goals[a].idx()]).collect()
    }

    /// A copy with only the first `k` agents.
    pub fn truncated(&self, k: usize) -> Result<Instance, InstanceError> {
        if k == 0 {
            return Err(InstanceError::NoAgents);
        }
        if k > self.num_agents() {
            return Err(InstanceError::TooManyAgents { requested: k, available: self.num_agents() });
        }
        let mut inst = self.clone();
        inst.starts.truncate(k);
        inst.goals.truncate(k);
        Ok(inst)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid() -> Arc<Grid> {
        Arc::new(Grid::from_ascii("...\n.@.\n@@."))
    }

    #[test]
    fn accepts_valid_coords() {
        let i = Instance::from_coords("t", "t.map", grid(), &[(0, 0), (2, 0)], &[(2, 2), (0, 1)]).unwrap();
        assert_eq!(i.num_agents(), 2);
        assert!(i.unreachable_agents().is_empty());
    }

    #[test]
    fn rejects_blocked_out_of_range_and_duplicates() {
        let e = Instance::from_coords("t", "m", grid(), &[(1, 1)], &[(0, 0)]).unwrap_err();
        assert_eq!(e, InstanceError::Blocked { agent: 0, which: Endpoint::Start, x: 1, y: 1 });
        let e = Instance::from_coords("t", "m", grid(), &[(0, 0)], &[(3, 0)]).unwrap_err();
        assert!(matches!(e, InstanceError::OutOfRange { which: Endpoint::Goal, x: 3, .. }));
        let e = Instance::from_coords("t", "m", grid(), &[(0, 0), (0, 0)], &[(2, 0), (2, 2)]).unwrap_err();
        assert!(matches!(e, InstanceError::Duplicate { first: 0, second: 1, which: Endpoint::Start, .. }));
        let e = Instance::from_coords("t", "m", grid(), &[(0, 0), (1, 0)], &[(2, 0), (2, 0)]).unwrap_err();
        assert!(matches!(e, InstanceError::Duplicate { which: Endpoint::Goal, .. }));
        assert_eq!(Instance::from_coords("t", "m", grid(), &[], &[]).unwrap_err(), InstanceError::NoAgents);
    }

    #[test]
    fn finds_unreachable_goals_and_truncates() {
        let g = Arc::new(Grid::from_ascii(".@.\n.@."));
        let i = Instance::from_coords("t", "m", g, &[(0, 0), (2, 0)], &[(2, 1), (2, 0)]).unwrap();
        assert_eq!(i.unreachable_agents(), vec![0]);
        assert_eq!(i.truncated(1).unwrap().num_agents(), 1);
        assert!(matches!(i.truncated(3), Err(InstanceError::TooManyAgents { requested: 3, available: 2 })));
        assert_eq!(i.truncated(0).unwrap_err(), InstanceError::NoAgents);
    }
}

//! Paths, solutions and their costs exactly as docs/design.md section 1 defines them.
//!
//! A path lists an agent's cell at t = 0, 1, 2, ...; after its last entry the agent stays
//! where the path ends. An agent's cost is its final arrival time at its goal: trailing
//! waits at the goal do not count. SOC is the sum of those costs.

use crate::grid::Cell;
use serde::{Deserialize, Serialize};

/// One agent's positions over time, from t = 0.
pub type Path = Vec<Cell>;

/// The cell of `path` at time `t` (the last cell once the path has ended).
///
/// # Panics
/// If `path` is empty.
#[inline]
pub fn position(path: &[Cell], t: usize) -> Cell {
    path[t.min(path.len() - 1)]
}

/// Final arrival time at `goal`: the first t from which the path stays on `goal`.
///
/// Returns `None` if the path does not end on `goal` (or is empty).
pub fn arrival_time(path: &[Cell], goal: Cell) -> Option<u64> {
    if path.last() != Some(&goal) {
        return None;
    }
    let stay = path.iter().rev().take_while(|&&c| c == goal).count();
    Some((path.len() - stay) as u64)
}

/// A plan for every agent of an instance, indexed like the instance's agents.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Solution {
    pub paths: Vec<Path>,
}

impl Solution {
    pub fn new(paths: Vec<Path>) -> Solution {
        Solution { paths }
    }

    /// Sum of the agents' arrival times; `None` if some path does not end at its goal.
    pub fn soc(&self, goals: &[Cell]) -> Option<u64> {
        self.paths.iter().zip(goals).map(|(p, &g)| arrival_time(p, g)).sum()
    }

    /// The latest arrival time over all agents; `None` as for [`Solution::soc`].
    pub fn makespan(&self, goals: &[Cell]) -> Option<u64> {
        let mut m = 0;
        for (p, &g) in self.paths.iter().zip(goals) {
            m = m.max(arrival_time(p, g)?);
        }
        Some(m)
    }

    /// Drops trailing waits at the goal from every path (keeps at least one cell).
    pub fn trimmed(mut self, goals: &[Cell]) -> Solution {
        for (p, &g) in self.paths.iter_mut().zip(goals) {
            while p.len() > 1 && p[p.len() - 1] == g && p[p.len() - 2] == g {
                p.pop();
            }
        }
        self
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn c(v: u32) -> Cell {
        Cell(v)
    }

    #[test]
    fn arrival_ignores_trailing_waits_but_not_revisits() {
        assert_eq!(arrival_time(&[c(1)], c(1)), Some(0));
        assert_eq!(arrival_time(&[c(0), c(1), c(1), c(1)], c(1)), Some(1));
        // leaves the goal and comes back: cost is the final arrival
        assert_eq!(arrival_time(&[c(1), c(2), c(1)], c(1)), Some(2));
        assert_eq!(arrival_time(&[c(0), c(1), c(2)], c(1)), None);
        assert_eq!(arrival_time(&[], c(1)), None);
    }

    #[test]
    fn soc_and_makespan() {
        let s = Solution::new(vec![vec![c(0), c(1)], vec![c(5), c(5), c(6), c(7), c(7)]]);
        assert_eq!(s.soc(&[c(1), c(7)]), Some(4));
        assert_eq!(s.makespan(&[c(1), c(7)]), Some(3));
        assert_eq!(s.soc(&[c(0), c(7)]), None);
        let t = s.trimmed(&[c(1), c(7)]);
        assert_eq!(t.paths[1].len(), 4);
    }

    #[test]
    fn position_pads_with_last_cell() {
        let p = [c(3), c(4)];
        assert_eq!(position(&p, 0), c(3));
        assert_eq!(position(&p, 9), c(4));
    }
}

//! The independent validator (docs/design.md section 1): checks a solution against the
//! problem's rules (starts, goals, 4-connected moves, vertex, edge and target conflicts)
//! without sharing any code with the solvers, and reports every violation it finds.
//!
//! # Semantics checked
//!
//! - A path lists an agent's cell at t = 0, 1, 2, ...; after its last entry the agent
//!   stays on its last cell forever. Conflicts are checked for every t below the longest
//!   path's length; after that nothing moves any more.
//! - Each step is a wait or a move to a 4-neighbour. Following an agent into the cell it
//!   has just left is allowed; two agents swapping cells along one edge is not.
//! - Cells are ids of free cells, so a blocked or outside cell can only show up as an id
//!   `>= grid.num_cells()`. Such an entry is reported once as [`Violation::InvalidCell`]
//!   and then ignored by every other check (no check ever looks it up).
//! - Only the first `min(paths, agents)` agents are checked further when the counts differ.
//!
//! # Vertex or target conflict
//!
//! Two agents on one cell at one time are always a violation. It is reported as a
//! [`Violation::Target`] conflict when exactly one of the two is *resting*, and as a
//! [`Violation::Vertex`] conflict otherwise. Agent `b` is resting at time `t` when its
//! path ends on its goal and `t >= arrival(b)`, where `arrival(b)` is its final arrival
//! time (the first t from which it stays on its goal for good, as in
//! [`arrival_time`]): from then on the other agent is passing through `b`'s goal
//! while `b` sits there. An agent whose path does not end on its goal never rests.
//!
//! # Method
//!
//! One sweep over time. At each t the agents' cells are sorted, so agents sharing a
//! cell are neighbours in the list (every pair of them is reported); the step's moves
//! `(from, to)` are sorted too, and a swap is a move `(u, v)` whose reverse `(v, u)` is in
//! the list. This costs O(n log n) per timestep, never O(n^2).

use crate::grid::{Cell, Grid};
use crate::instance::Instance;
use crate::solution::{Solution, arrival_time, position};
use serde::Serialize;
use std::fmt;

/// A cell with its coordinates (`x` column, `y` row), for readable reports.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
pub struct Place {
    pub cell: Cell,
    pub x: u32,
    pub y: u32,
}

impl Place {
    /// The place of a cell of `grid`.
    ///
    /// # Panics
    /// If `cell` is not a cell of `grid`.
    pub fn of(grid: &Grid, cell: Cell) -> Place {
        let (x, y) = grid.coords(cell);
        Place { cell, x, y }
    }
}

impl fmt::Display for Place {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "({},{})", self.x, self.y)
    }
}

/// One broken rule. Times are timesteps; agents are indices into the instance.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Violation {
    /// The solution has `found` paths but the instance has `expected` agents.
    WrongAgentCount { expected: usize, found: usize },
    /// The agent's path has no cell at all.
    EmptyPath { agent: usize },
    /// `path[t]` is not a free cell of the map (blocked, or outside it): a raw id
    /// `>= grid.num_cells()`.
    InvalidCell { agent: usize, cell: Cell, t: usize },
    /// `path[0]` is not the agent's start.
    WrongStart { agent: usize, expected: Place, found: Place },
    /// The path's last cell, at `t = len - 1`, is not the agent's goal.
    WrongGoal { agent: usize, expected: Place, found: Place, t: usize },
    /// A move from `from` (at `t - 1`) to `to` (at `t`) between cells that are not
    /// 4-neighbours: a teleport.
    NonAdjacentMove { agent: usize, from: Place, to: Place, t: usize },
    /// Agents `agents.0 < agents.1` are both on `at` at time `t`.
    Vertex { agents: (usize, usize), at: Place, t: usize },
    /// Between `t - 1` and `t`, agent `agents.0` moves `from -> to` while agent
    /// `agents.1` (`agents.0 < agents.1`) moves `to -> from`.
    Edge { agents: (usize, usize), from: Place, to: Place, t: usize },
    /// At time `t` agent `moving` is on `at`, the goal where agent `resting` has stayed
    /// since its final arrival at time `arrival <= t`.
    Target { resting: usize, moving: usize, at: Place, t: usize, arrival: usize },
}

/// The kind of a [`Violation`], in the order reports are sorted by.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ViolationKind {
    WrongAgentCount,
    EmptyPath,
    InvalidCell,
    WrongStart,
    WrongGoal,
    NonAdjacentMove,
    Vertex,
    Edge,
    Target,
}

impl Violation {
    pub fn kind(&self) -> ViolationKind {
        match self {
            Violation::WrongAgentCount { .. } => ViolationKind::WrongAgentCount,
            Violation::EmptyPath { .. } => ViolationKind::EmptyPath,
            Violation::InvalidCell { .. } => ViolationKind::InvalidCell,
            Violation::WrongStart { .. } => ViolationKind::WrongStart,
            Violation::WrongGoal { .. } => ViolationKind::WrongGoal,
            Violation::NonAdjacentMove { .. } => ViolationKind::NonAdjacentMove,
            Violation::Vertex { .. } => ViolationKind::Vertex,
            Violation::Edge { .. } => ViolationKind::Edge,
            Violation::Target { .. } => ViolationKind::Target,
        }
    }

    /// The timestep the violation happens at (0 for a wrong agent count, an empty path
    /// and a wrong start).
    pub fn time(&self) -> usize {
        match *self {
            Violation::WrongAgentCount { .. } | Violation::EmptyPath { .. } | Violation::WrongStart { .. } => 0,
            Violation::InvalidCell { t, .. }
            | Violation::WrongGoal { t, .. }
            | Violation::NonAdjacentMove { t, .. }
            | Violation::Vertex { t, .. }
            | Violation::Edge { t, .. }
            | Violation::Target { t, .. } => t,
        }
    }

    /// The agents involved, in increasing order (empty for a wrong agent count).
    pub fn agents(&self) -> Vec<usize> {
        match *self {
            Violation::WrongAgentCount { .. } => Vec::new(),
            Violation::EmptyPath { agent }
            | Violation::InvalidCell { agent, .. }
            | Violation::WrongStart { agent, .. }
            | Violation::WrongGoal { agent, .. }
            | Violation::NonAdjacentMove { agent, .. } => vec![agent],
            Violation::Vertex { agents: (a, b), .. } | Violation::Edge { agents: (a, b), .. } => vec![a, b],
            Violation::Target { resting, moving, .. } => vec![resting.min(moving), resting.max(moving)],
        }
    }

    /// Time, then kind, then agents, then the raw cell id: unique for every violation
    /// [`validate`] can produce, so the order of a report is fully determined.
    fn sort_key(&self) -> (usize, ViolationKind, Vec<usize>, u32) {
        let cell = match *self {
            Violation::WrongAgentCount { .. } | Violation::EmptyPath { .. } => 0,
            Violation::InvalidCell { cell, .. } => cell.0,
            Violation::WrongStart { found, .. } | Violation::WrongGoal { found, .. } => found.cell.0,
            Violation::NonAdjacentMove { to, .. } | Violation::Edge { to, .. } => to.cell.0,
            Violation::Vertex { at, .. } | Violation::Target { at, .. } => at.cell.0,
        };
        (self.time(), self.kind(), self.agents(), cell)
    }
}

impl fmt::Display for Violation {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Violation::WrongAgentCount { expected, found } => {
                write!(f, "the solution has {found} paths but the instance has {expected} agents")
            }
            Violation::EmptyPath { agent } => write!(f, "agent {agent} has an empty path"),
            Violation::InvalidCell { agent, cell, t } => {
                write!(f, "t={t}: agent {agent} is on cell id {}, which is not a free cell of the map", cell.0)
            }
            Violation::WrongStart { agent, expected, found } => {
                write!(f, "t=0: agent {agent} starts at {found} instead of its start {expected}")
            }
            Violation::WrongGoal { agent, expected, found, t } => {
                write!(f, "t={t}: agent {agent} ends at {found} instead of its goal {expected}")
            }
            Violation::NonAdjacentMove { agent, from, to, t } => {
                write!(f, "t={t}: agent {agent} jumps from {from} to {to}, which are not neighbours")
            }
            Violation::Vertex { agents: (a, b), at, t } => {
                write!(f, "t={t}: vertex conflict between agents {a} and {b} at {at}")
            }
            Violation::Edge { agents: (a, b), from, to, t } => {
                write!(f, "t={t}: edge conflict: agents {a} and {b} swap between {from} and {to}")
            }
            Violation::Target { resting, moving, at, t, arrival } => write!(
                f,
                "t={t}: target conflict: agent {moving} is on {at}, the goal where agent {resting} rests since t={arrival}"
            ),
        }
    }
}

/// Every violation of `solution` on `instance`, sorted by time, then kind, then agents.
/// An empty list means the solution is valid.
pub fn validate(instance: &Instance, solution: &Solution) -> Vec<Violation> {
    let grid = &*instance.grid;
    let mut out = Vec::new();
    if solution.paths.len() != instance.num_agents() {
        out.push(Violation::WrongAgentCount { expected: instance.num_agents(), found: solution.paths.len() });
    }
    let n = solution.paths.len().min(instance.num_agents());
    let paths = &solution.paths[..n];
    for (agent, path) in paths.iter().enumerate() {
        check_path(grid, agent, path, instance.starts[agent], instance.goals[agent], &mut out);
    }
    check_collisions(grid, paths, &instance.goals[..n], &mut out);
    out.sort_by_cached_key(Violation::sort_key);
    out
}

/// Whether `solution` breaks no rule on `instance`.
pub fn is_valid(instance: &Instance, solution: &Solution) -> bool {
    validate(instance, solution).is_empty()
}

/// `Ok` for a valid solution, otherwise an error holding every violation.
pub fn check(instance: &Instance, solution: &Solution) -> Result<(), ValidationError> {
    let violations = validate(instance, solution);
    if violations.is_empty() { Ok(()) } else { Err(ValidationError { violations }) }
}

/// A solution that failed [`check`]. Its message names the first few violations and the
/// total count; `violations` holds all of them, sorted as [`validate`] returns them.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ValidationError {
    pub violations: Vec<Violation>,
}

impl ValidationError {
    /// How many violations the message spells out.
    pub const SHOWN: usize = 5;
}

impl fmt::Display for ValidationError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let n = self.violations.len();
        write!(f, "invalid solution ({n} violation{}): ", if n == 1 { "" } else { "s" })?;
        for (i, v) in self.violations.iter().take(Self::SHOWN).enumerate() {
            if i > 0 {
                f.write_str("; ")?;
            }
            write!(f, "{v}")?;
        }
        if n > Self::SHOWN {
            write!(f, "; and {} more", n - Self::SHOWN)?;
        }
        Ok(())
    }
}

impl std::error::Error for ValidationError {}

fn on_grid(grid: &Grid, c: Cell) -> bool {
    c.idx() < grid.num_cells()
}

/// The checks that look at one path alone: emptiness, cell ids, start, goal, moves.
fn check_path(grid: &Grid, agent: usize, path: &[Cell], start: Cell, goal: Cell, out: &mut Vec<Violation>) {
    let (Some(&first), Some(&last)) = (path.first(), path.last()) else {
        out.push(Violation::EmptyPath { agent });
        return;
    };
    for (t, &cell) in path.iter().enumerate() {
        if !on_grid(grid, cell) {
            out.push(Violation::InvalidCell { agent, cell, t });
        }
    }
    if on_grid(grid, first) && first != start {
        out.push(Violation::WrongStart { agent, expected: Place::of(grid, start), found: Place::of(grid, first) });
    }
    if on_grid(grid, last) && last != goal {
        let t = path.len() - 1;
        out.push(Violation::WrongGoal { agent, expected: Place::of(grid, goal), found: Place::of(grid, last), t });
    }
    for (i, step) in path.windows(2).enumerate() {
        let (from, to) = (step[0], step[1]);
        if on_grid(grid, from) && on_grid(grid, to) && from != to && !grid.adjacent(from, to) {
            let (from, to) = (Place::of(grid, from), Place::of(grid, to));
            out.push(Violation::NonAdjacentMove { agent, from, to, t: i + 1 });
        }
    }
}

/// The checks between agents: vertex, target and edge conflicts, one timestep at a time.
fn check_collisions(grid: &Grid, paths: &[Vec<Cell>], goals: &[Cell], out: &mut Vec<Violation>) {
    let horizon = paths.iter().map(Vec::len).max().unwrap_or(0);
    // Final arrival time of every agent whose path ends on its goal.
    let arrival: Vec<Option<usize>> =
        paths.iter().zip(goals).map(|(p, &g)| arrival_time(p, g).map(|t| t as usize)).collect();
    // The agent's cell at time t, or None for an empty path or an invalid id.
    let cell_at = |agent: usize, t: usize| -> Option<Cell> {
        let path = &paths[agent];
        if path.is_empty() {
            return None;
        }
        let c = position(path, t);
        on_grid(grid, c).then_some(c)
    };

    let mut occupied: Vec<(Cell, usize)> = Vec::with_capacity(paths.len());
    let mut moves: Vec<(Cell, Cell, usize)> = Vec::with_capacity(paths.len());
    for t in 0..horizon {
        // Vertex and target conflicts: agents sharing a cell at time t.
        occupied.clear();
        occupied.extend((0..paths.len()).filter_map(|a| cell_at(a, t).map(|c| (c, a))));
        occupied.sort_unstable();
        for group in occupied.chunk_by(|p, q| p.0 == q.0) {
            for (i, &(cell, a)) in group.iter().enumerate() {
                for &(_, b) in &group[i + 1..] {
                    // a < b: the group is sorted by agent within one cell.
                    let at = Place::of(grid, cell);
                    let rests = |x: usize| arrival[x].filter(|&r| t >= r);
                    out.push(match (rests(a), rests(b)) {
                        (Some(arrival), None) => Violation::Target { resting: a, moving: b, at, t, arrival },
                        (None, Some(arrival)) => Violation::Target { resting: b, moving: a, at, t, arrival },
                        _ => Violation::Vertex { agents: (a, b), at, t },
                    });
                }
            }
        }

        // Edge conflicts: a move (u, v) between t - 1 and t whose reverse (v, u) is also made.
        if t == 0 {
            continue;
        }
        moves.clear();
        for a in 0..paths.len() {
            if let (Some(u), Some(v)) = (cell_at(a, t - 1), cell_at(a, t))
                && u != v
            {
                moves.push((u, v, a));
            }
        }
        moves.sort_unstable();
        for &(u, v, a) in &moves {
            if u > v {
                continue; // each swap is found once, from the move with u < v
            }
            let lo = moves.partition_point(|m| (m.0, m.1) < (v, u));
            for &(_, _, b) in moves[lo..].iter().take_while(|m| (m.0, m.1) == (v, u)) {
                let (pu, pv) = (Place::of(grid, u), Place::of(grid, v));
                out.push(if a < b {
                    Violation::Edge { agents: (a, b), from: pu, to: pv, t }
                } else {
                    Violation::Edge { agents: (b, a), from: pv, to: pu, t }
                });
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use std::sync::Arc;

    /// An instance on `pic` whose starts and goals are the first and last cells of
    /// `paths` (given as coordinates), and the solution made of those paths.
    fn fixture(pic: &str, paths: &[&[(u32, u32)]]) -> (Instance, Solution) {
        let grid = Arc::new(Grid::from_ascii(pic));
        let starts: Vec<_> = paths.iter().map(|p| p[0]).collect();
        let goals: Vec<_> = paths.iter().map(|p| *p.last().unwrap()).collect();
        let inst = Instance::from_coords("t", "t.map", grid.clone(), &starts, &goals).unwrap();
        (inst, solution(&grid, paths))
    }

    fn solution(grid: &Grid, paths: &[&[(u32, u32)]]) -> Solution {
        Solution::new(paths.iter().map(|p| p.iter().map(|&(x, y)| grid.cell_at(x, y).unwrap()).collect()).collect())
    }

    /// Validates and compares the rendered report with `expected`, one violation a line.
    fn check_report(inst: &Instance, sol: &Solution, expected: &[&str]) {
        let got: Vec<String> = validate(inst, sol).iter().map(ToString::to_string).collect();
        assert_eq!(got, expected);
    }

    fn place(inst: &Instance, x: u32, y: u32) -> Place {
        Place::of(&inst.grid, inst.grid.cell_at(x, y).unwrap())
    }

    #[test]
    fn valid_solution_has_no_violations() {
        let (inst, sol) = fixture("...\n...", &[&[(0, 0), (1, 0), (2, 0)], &[(0, 1), (0, 1), (1, 1)]]);
        assert_eq!(validate(&inst, &sol), vec![]);
        assert!(is_valid(&inst, &sol));
        assert_eq!(check(&inst, &sol), Ok(()));
    }

    #[test]
    fn following_is_allowed() {
        // agent 1 enters (1,0) at the very step agent 0 leaves it
        let (inst, sol) = fixture("....", &[&[(1, 0), (2, 0), (3, 0)], &[(0, 0), (1, 0), (2, 0)]]);
        assert!(is_valid(&inst, &sol));
    }

    #[test]
    fn wrong_agent_count() {
        let (inst, mut sol) = fixture("...", &[&[(0, 0)], &[(2, 0)]]);
        sol.paths.pop();
        assert_eq!(validate(&inst, &sol), vec![Violation::WrongAgentCount { expected: 2, found: 1 }]);
        check_report(&inst, &sol, &["the solution has 1 paths but the instance has 2 agents"]);
    }

    #[test]
    fn empty_path() {
        let (inst, mut sol) = fixture("...", &[&[(0, 0)], &[(2, 0)]]);
        sol.paths[1].clear();
        assert_eq!(validate(&inst, &sol), vec![Violation::EmptyPath { agent: 1 }]);
    }

    #[test]
    fn wrong_start_and_goal() {
        let (inst, _) = fixture("...\n...", &[&[(0, 0), (1, 0)]]);
        let sol = solution(&inst.grid, &[&[(0, 1), (1, 1)]]);
        let v = validate(&inst, &sol);
        assert_eq!(
            v,
            vec![
                Violation::WrongStart { agent: 0, expected: place(&inst, 0, 0), found: place(&inst, 0, 1) },
                Violation::WrongGoal { agent: 0, expected: place(&inst, 1, 0), found: place(&inst, 1, 1), t: 1 },
            ]
        );
        assert_eq!(v[0].to_string(), "t=0: agent 0 starts at (0,1) instead of its start (0,0)");
        assert_eq!(v[1].to_string(), "t=1: agent 0 ends at (1,1) instead of its goal (1,0)");
    }

    #[test]
    fn teleport_is_a_non_adjacent_move() {
        // (0,0) -> (2,0) jumps over a cell; (2,0) -> (2,1) is fine; diagonal (2,1) -> (1,0) is not
        let (inst, sol) = fixture("...\n...", &[&[(0, 0), (2, 0), (2, 1), (1, 0)]]);
        check_report(
            &inst,
            &sol,
            &[
                "t=1: agent 0 jumps from (0,0) to (2,0), which are not neighbours",
                "t=3: agent 0 jumps from (2,1) to (1,0), which are not neighbours",
            ],
        );
    }

    #[test]
    fn out_of_range_cell_is_reported_and_does_not_panic() {
        let (inst, mut sol) = fixture("..@\n...", &[&[(0, 0), (1, 0), (1, 1)], &[(2, 1), (2, 1), (2, 1)]]);
        let bogus = Cell(inst.grid.num_cells() as u32 + 7);
        sol.paths[0][1] = bogus; // where a blocked or outside cell would have to be
        sol.paths[1].push(bogus); // also as the last cell, padded forever after
        let v = validate(&inst, &sol);
        assert_eq!(
            v,
            vec![
                Violation::InvalidCell { agent: 0, cell: bogus, t: 1 },
                Violation::InvalidCell { agent: 1, cell: bogus, t: 3 },
            ]
        );
        assert!(v[0].to_string().contains("cell id 12"));
        // an invalid first cell and a whole invalid path do not panic either
        sol.paths[0] = vec![bogus; 5];
        assert_eq!(validate(&inst, &sol).len(), 6);
    }

    #[test]
    fn vertex_conflict() {
        let (inst, sol) = fixture("...\n...", &[&[(0, 0), (1, 0), (2, 0)], &[(1, 1), (1, 0), (1, 1)]]);
        assert_eq!(validate(&inst, &sol), vec![Violation::Vertex { agents: (0, 1), at: place(&inst, 1, 0), t: 1 }]);
        check_report(&inst, &sol, &["t=1: vertex conflict between agents 0 and 1 at (1,0)"]);
        let json = serde_json::to_string(&validate(&inst, &sol)[0]).unwrap();
        assert!(json.starts_with(r#"{"kind":"vertex","agents":[0,1],"at":{"cell":1,"x":1,"y":0},"t":1"#), "{json}");
    }

    #[test]
    fn edge_conflict_is_a_swap() {
        let (inst, sol) = fixture("...", &[&[(1, 0), (2, 0), (2, 0)], &[(2, 0), (1, 0), (0, 0)]]);
        // the two agents swap between t=0 and t=1; reported from the lower agent's view
        assert_eq!(
            validate(&inst, &sol),
            vec![Violation::Edge { agents: (0, 1), from: place(&inst, 1, 0), to: place(&inst, 2, 0), t: 1 }]
        );
        check_report(&inst, &sol, &["t=1: edge conflict: agents 0 and 1 swap between (1,0) and (2,0)"]);
        // and the same swap with the agents' roles exchanged
        let (inst, sol) = fixture("...", &[&[(2, 0), (1, 0), (0, 0)], &[(1, 0), (2, 0), (2, 0)]]);
        check_report(&inst, &sol, &["t=1: edge conflict: agents 0 and 1 swap between (2,0) and (1,0)"]);
    }

    #[test]
    fn target_conflict_on_a_resting_agent() {
        // agent 0 reaches its goal (1,0) at t=1 and rests; agent 1 passes over it at t=2
        let (inst, sol) = fixture("...\n...", &[&[(0, 0), (1, 0)], &[(2, 1), (2, 0), (1, 0), (0, 0)]]);
        let expected = Violation::Target { resting: 0, moving: 1, at: place(&inst, 1, 0), t: 2, arrival: 1 };
        assert_eq!(validate(&inst, &sol), vec![expected]);
        check_report(
            &inst,
            &sol,
            &["t=2: target conflict: agent 1 is on (1,0), the goal where agent 0 rests since t=1"],
        );
    }

    #[test]
    fn target_rule_counts_from_final_arrival_not_path_end() {
        // agent 1 arrives at (1,0) at t=2 and then waits there (trailing waits); agent 0
        // collides at t=2 (the arrival itself): target.
        let (inst, sol) =
            fixture("...\n...", &[&[(0, 0), (0, 0), (1, 0), (2, 0)], &[(1, 0), (1, 1), (1, 0), (1, 0), (1, 0)]]);
        let v = validate(&inst, &sol);
        assert_eq!(v, vec![Violation::Target { resting: 1, moving: 0, at: place(&inst, 1, 0), t: 2, arrival: 2 }]);
        // agent 1 is on its goal (1,0) at t=1 when agent 0 is, but leaves and only finally
        // arrives at t=3: a vertex conflict
        let (inst, sol) = fixture("...\n...", &[&[(0, 0), (1, 0), (2, 0)], &[(1, 1), (1, 0), (1, 1), (1, 0)]]);
        assert_eq!(validate(&inst, &sol), vec![Violation::Vertex { agents: (0, 1), at: place(&inst, 1, 0), t: 1 }]);
    }

    #[test]
    fn pile_up_reports_every_pair() {
        let (inst, sol) = fixture(
            "...\n...\n...",
            &[&[(0, 1), (1, 1), (0, 1)], &[(1, 0), (1, 1), (1, 0)], &[(2, 1), (1, 1), (2, 1)]],
        );
        check_report(
            &inst,
            &sol,
            &[
                "t=1: vertex conflict between agents 0 and 1 at (1,1)",
                "t=1: vertex conflict between agents 0 and 2 at (1,1)",
                "t=1: vertex conflict between agents 1 and 2 at (1,1)",
            ],
        );
    }

    #[test]
    fn all_violations_are_reported_sorted() {
        // agent 0: wrong start, teleport at t=2; agents 1 and 2 swap at t=1 and
        // collide at t=3; agent 2 ends off its goal
        let grid = Arc::new(Grid::from_ascii("....\n...."));
        let inst = Instance::from_coords("t", "m", grid.clone(), &[(0, 0), (1, 1), (2, 1)], &[(3, 0), (1, 1), (3, 1)])
            .unwrap();
        let sol = solution(
            &grid,
            &[&[(1, 0), (1, 0), (3, 0)], &[(1, 1), (2, 1), (2, 1), (2, 1)], &[(2, 1), (1, 1), (1, 1), (2, 1)]],
        );
        check_report(
            &inst,
            &sol,
            &[
                "t=0: agent 0 starts at (1,0) instead of its start (0,0)",
                "t=1: edge conflict: agents 1 and 2 swap between (1,1) and (2,1)",
                "t=2: agent 0 jumps from (1,0) to (3,0), which are not neighbours",
                "t=3: agent 1 ends at (2,1) instead of its goal (1,1)",
                "t=3: agent 2 ends at (2,1) instead of its goal (3,1)",
                "t=3: vertex conflict between agents 1 and 2 at (2,1)",
            ],
        );
        let err = check(&inst, &sol).unwrap_err();
        assert_eq!(err.violations.len(), 6);
        let msg = err.to_string();
        assert!(msg.starts_with("invalid solution (6 violations): t=0: agent 0 starts at (1,0)"), "{msg}");
        assert!(msg.ends_with("; and 1 more"), "{msg}");
    }

    /// A large valid plan (4000 agents following each other round a Hamiltonian cycle for
    /// 600 steps) validates cleanly, and one injected swap is found exactly. Not timed:
    /// it only shows that the sweep has no quadratic blow-up a test run would notice.
    #[test]
    fn large_plan_with_one_swap() {
        let (w, h) = (80u32, 64u32);
        let grid = Arc::new(Grid::from_mask(w, h, &vec![true; (w * h) as usize]));
        // rows snake through columns 1..w, column 0 leads back up
        let mut cycle = Vec::new();
        for y in 0..h {
            let xs: Vec<u32> = if y % 2 == 0 { (1..w).collect() } else { (1..w).rev().collect() };
            cycle.extend(xs.into_iter().map(|x| (x, y)));
        }
        cycle.extend((0..h).rev().map(|y| (0, y)));
        let (agents, steps) = (4000, 600);
        let mut paths: Vec<Vec<Cell>> = (0..agents)
            .map(|a| {
                (0..=steps).map(|t| cycle[(a + t) % cycle.len()]).map(|(x, y)| grid.cell_at(x, y).unwrap()).collect()
            })
            .collect();
        let starts = paths.iter().map(|p| p[0]).collect();
        let goals = paths.iter().map(|p| *p.last().unwrap()).collect();
        let inst = Instance::new("ring", "m", grid.clone(), starts, goals).unwrap();
        assert!(is_valid(&inst, &Solution::new(paths.clone())));
        // agent 1 steps back onto agent 0's cell while agent 0 steps forward onto its own
        paths[1][300] = paths[0][299];
        paths[0][300] = paths[1][299];
        let v = validate(&inst, &Solution::new(paths));
        let kinds: Vec<_> = v.iter().map(|v| (v.kind(), v.time(), v.agents())).collect();
        assert!(kinds.contains(&(ViolationKind::Edge, 300, vec![0, 1])), "{kinds:?}");
    }

    /// The brute-force oracle: every pair of agents at every timestep, same rules.
    fn oracle(inst: &Instance, sol: &Solution) -> Vec<(usize, ViolationKind, Vec<usize>)> {
        let grid = &inst.grid;
        let mut out = Vec::new();
        let paths = &sol.paths;
        let horizon = paths.iter().map(Vec::len).max().unwrap_or(0);
        for (a, p) in paths.iter().enumerate() {
            if p[0] != inst.starts[a] {
                out.push((0, ViolationKind::WrongStart, vec![a]));
            }
            if *p.last().unwrap() != inst.goals[a] {
                out.push((p.len() - 1, ViolationKind::WrongGoal, vec![a]));
            }
            for t in 1..p.len() {
                if p[t] != p[t - 1] && !grid.neighbors(p[t - 1]).any(|n| n == p[t]) {
                    out.push((t, ViolationKind::NonAdjacentMove, vec![a]));
                }
            }
        }
        for t in 0..horizon {
            for a in 0..paths.len() {
                for b in a + 1..paths.len() {
                    let (pa, pb) = (position(&paths[a], t), position(&paths[b], t));
                    if pa == pb {
                        let rests = |x: usize| arrival_time(&paths[x], inst.goals[x]).is_some_and(|r| t as u64 >= r);
                        let kind = if rests(a) != rests(b) { ViolationKind::Target } else { ViolationKind::Vertex };
                        out.push((t, kind, vec![a, b]));
                    }
                    if t > 0 && pa != pb && pa == position(&paths[b], t - 1) && pb == position(&paths[a], t - 1) {
                        out.push((t, ViolationKind::Edge, vec![a, b]));
                    }
                }
            }
        }
        out.sort();
        out
    }

    proptest! {
        /// On random tiny plans (teleports, waits and collisions included) the validator
        /// finds exactly what the all-pairs oracle finds.
        #[test]
        fn agrees_with_brute_force(
            raw in prop::collection::vec(prop::collection::vec(0u32..9, 1..7), 1..5),
            goal_shift in 0u32..9,
        ) {
            let grid = Arc::new(Grid::from_ascii("...\n...\n..."));
            let n = raw.len();
            // distinct starts and goals, as an instance requires
            let starts: Vec<Cell> = (0..n as u32).map(Cell).collect();
            let goals: Vec<Cell> = (0..n as u32).map(|a| Cell((a + goal_shift) % 9)).collect();
            let inst = Instance::new("p", "m", grid, starts, goals).unwrap();
            let sol = Solution::new(raw.iter().map(|p| p.iter().map(|&c| Cell(c)).collect()).collect());
            let mut got: Vec<_> = validate(&inst, &sol).iter().map(|v| (v.time(), v.kind(), v.agents())).collect();
            got.sort();
            prop_assert_eq!(got, oracle(&inst, &sol));
        }
    }
}

//! One agent's exact optimal cost under its constraints and the single-cell levels of its
//! MDD at that cost (docs/design.md section 2.10): the times at which every optimal path
//! of the agent stands on the same cell. The high level's cardinal-conflict heuristic is
//! built on them.
//!
//! Two breadth-first passes over time layers. The forward pass keeps, at each time `t`,
//! the cells the agent can occupy at `t` (waits included) from which its goal is still
//! reachable by `hi`, the cost of a path the caller already has (`dist(cell) <= hi - t`).
//! That pruning drops no state of a path that arrives by `hi`, so the layers are exact
//! for every arrival up to `hi`, and the optimal cost is the first `T` from `lo` on at
//! which the goal is in layer `T` and the agent may rest there for good (`T >=`
//! [`ConstraintSet::earliest_goal_time`]). The backward pass keeps, from `(goal, T)` down
//! to time 0, the states with an allowed move into a kept state one step later: the MDD.
//! A level of one state is a time at which every path of cost `T` stands on that cell.

use crate::constraints::ConstraintSet;
use crate::dist::{DistTable, UNREACHABLE};
use mapf_core::{Cell, Grid};

/// What one query asks.
#[derive(Clone, Copy, Debug)]
pub struct MddQuery<'a> {
    pub grid: &'a Grid,
    pub dist: &'a DistTable,
    pub start: Cell,
    pub goal: Cell,
    pub constraints: &'a ConstraintSet,
    /// A lower bound on the optimal cost (the low-level search's `f_min`).
    pub lo: u32,
    /// The cost of a path that satisfies the constraints: the optimal cost is at most
    /// this.
    pub hi: u32,
    /// The most `(cell, t)` states the forward pass may hold; past it the query gives up.
    pub max_states: usize,
}

/// The optimal cost of one agent under its constraints and the levels of its MDD at
/// that cost that hold one cell.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Singles {
    /// The optimal cost: the final arrival at the goal of a shortest path.
    pub cost: u32,
    goal: Cell,
    /// `cells[t]` for `t < cost`: the one cell of level `t`, or [`NONE`].
    cells: Box<[u32]>,
}

const NONE: u32 = u32::MAX;

impl Singles {
    /// The cell on which every path of cost [`Singles::cost`] stands at `t`, if there is
    /// one (from `cost` on, the goal: every such path rests there).
    pub fn at(&self, t: u32) -> Option<Cell> {
        match self.cells.get(t as usize) {
            None => Some(self.goal),
            Some(&NONE) => None,
            Some(&c) => Some(Cell(c)),
        }
    }

    /// Approximate bytes held.
    pub fn bytes(&self) -> usize {
        std::mem::size_of::<Singles>() + self.cells.len() * 4
    }
}

/// Reusable scratch space (keep one per thread).
#[derive(Clone, Debug, Default)]
pub struct MddBuilder {
    /// The forward layers, one after another; `starts[t]` is where layer `t` begins.
    states: Vec<Cell>,
    starts: Vec<usize>,
    /// `mark[cell] == t + 1`: the cell is in forward layer `t`.
    mark: Vec<u32>,
    /// The backward pass's kept states of two consecutive levels, by parity: `kept[t %
    /// 2][cell] == t + 1`.
    kept: [Vec<u32>; 2],
}

impl MddBuilder {
    pub fn new() -> MddBuilder {
        MddBuilder::default()
    }

    /// Approximate bytes held (capacities).
    pub fn bytes(&self) -> usize {
        (self.states.capacity() + self.mark.capacity() + self.kept[0].capacity() + self.kept[1].capacity()) * 4
            + self.starts.capacity() * std::mem::size_of::<usize>()
    }

    /// The agent's optimal cost and its MDD's single-cell levels, or `None` when no path
    /// of cost `lo..=hi` exists (`hi` was not the cost of a valid path) or the forward
    /// pass would hold more than `q.max_states` states.
    pub fn singles(&mut self, q: &MddQuery<'_>) -> Option<Singles> {
        let cons = q.constraints;
        let n = q.grid.num_cells();
        let d0 = q.dist.get(q.start);
        if d0 == UNREACHABLE || d0 > q.hi || !cons.may_rest() || cons.vertex_blocked(q.start, 0) {
            return None;
        }
        let lo = q.lo.max(d0).max(cons.earliest_goal_time());
        if lo > q.hi {
            return None;
        }
        let [k0, k1] = &mut self.kept;
        for m in [&mut self.mark, k0, k1] {
            m.clear();
            m.resize(n, 0);
        }
        self.states.clear();
        self.starts.clear();
        self.states.push(q.start);
        self.starts.push(0);
        self.mark[q.start.idx()] = 1;
        // Whether the goal is in the current layer entered from another cell: a path of
        // cost `t` arrives at `t` and was not on the goal at `t - 1` (else its final
        // arrival is earlier, which a length constraint may forbid).
        let mut entered = q.start == q.goal;
        let mut cost = None;
        let mut t = 0u32;
        loop {
            let (from, to) = (self.starts[t as usize], self.states.len());
            if from == to {
                return None;
            }
            if t >= lo && entered {
                cost = Some(t);
                break;
            }
            if t == q.hi {
                break;
            }
            let nt = t + 1;
            self.starts.push(to);
            entered = false;
            for i in from..to {
                let c = self.states[i];
                for v in std::iter::once(c).chain(q.grid.neighbors(c)) {
                    let d = q.dist.get(v);
                    if d == UNREACHABLE || d > q.hi - nt || cons.vertex_blocked(v, nt) || cons.edge_blocked(c, v, nt) {
                        continue;
                    }
                    entered |= v == q.goal && c != q.goal;
                    let m = &mut self.mark[v.idx()];
                    if *m == nt + 1 {
                        continue;
                    }
                    *m = nt + 1;
                    self.states.push(v);
                }
            }
            if self.states.len() > q.max_states {
                return None;
            }
            t = nt;
        }
        let cost = cost?;
        // Backward: level `cost` is the goal alone.
        let mut cells = vec![NONE; cost as usize].into_boxed_slice();
        self.kept[cost as usize % 2][q.goal.idx()] = cost + 1;
        for t in (0..cost).rev() {
            let (from, to) = (self.starts[t as usize], self.starts[t as usize + 1]);
            let [k0, k1] = &mut self.kept;
            let (kept_next, here) = if t % 2 == 0 { (&*k1, k0) } else { (&*k0, k1) };
            let (mut count, mut only) = (0u32, NONE);
            for &c in &self.states[from..to] {
                // the last step enters the goal (a wait on it would arrive earlier)
                let last_wait = t + 1 == cost && c == q.goal;
                let alive = (!last_wait && kept_next[c.idx()] == t + 2 && !cons.edge_blocked(c, c, t + 1))
                    || q.grid.neighbors(c).any(|v| kept_next[v.idx()] == t + 2 && !cons.edge_blocked(c, v, t + 1));
                if alive {
                    here[c.idx()] = t + 1;
                    count += 1;
                    only = c.0;
                }
            }
            debug_assert!(count > 0, "a level of a non-empty MDD is empty");
            if count == 1 {
                cells[t as usize] = only;
            }
        }
        Some(Singles { cost, goal: q.goal, cells })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Constraint;

    fn query<'a>(g: &'a Grid, dist: &'a DistTable, s: Cell, goal: Cell, cons: &'a ConstraintSet) -> MddQuery<'a> {
        MddQuery { grid: g, dist, start: s, goal, constraints: cons, lo: 0, hi: 100, max_states: 1 << 20 }
    }

    #[test]
    fn a_corridor_is_single_everywhere_and_an_open_room_is_not() {
        let g = Grid::from_ascii("....\n");
        let (s, goal) = (g.cell_at(0, 0).unwrap(), g.cell_at(3, 0).unwrap());
        let dist = DistTable::bfs(&g, goal);
        let cons = ConstraintSet::new(goal, []);
        let r = MddBuilder::new().singles(&query(&g, &dist, s, goal, &cons)).unwrap();
        assert_eq!(r.cost, 3);
        for t in 0..6 {
            assert_eq!(r.at(t), g.cell_at(t.min(3), 0), "t {t}");
        }
        let room = Grid::from_ascii("...\n...\n");
        let (s, goal) = (room.cell_at(0, 0).unwrap(), room.cell_at(2, 1).unwrap());
        let dist = DistTable::bfs(&room, goal);
        let r = MddBuilder::new().singles(&query(&room, &dist, s, goal, &ConstraintSet::new(goal, []))).unwrap();
        assert_eq!(r.cost, 3);
        assert_eq!((r.at(0), r.at(1), r.at(2), r.at(3)), (Some(s), None, None, Some(goal)));
    }

    #[test]
    fn constraints_raise_the_cost_and_shape_the_levels() {
        let g = Grid::from_ascii("...\n...\n");
        let c = |x, y| g.cell_at(x, y).unwrap();
        let (s, goal) = (c(0, 0), c(2, 0));
        let dist = DistTable::bfs(&g, goal);
        // the straight path's middle is closed at 1: the detour through the row below
        // costs 4, so every path of cost 3 waits at the start
        let cons = ConstraintSet::new(goal, [Constraint::Vertex { cell: c(1, 0), t: 1 }]);
        let r = MddBuilder::new().singles(&query(&g, &dist, s, goal, &cons)).unwrap();
        assert_eq!(r.cost, 3);
        assert_eq!((r.at(0), r.at(1), r.at(2)), (Some(s), Some(s), Some(c(1, 0))));
        // and closed at 2 as well: the wait costs 4 too, and at 1 the paths part
        let cons = ConstraintSet::new(
            goal,
            [Constraint::Vertex { cell: c(1, 0), t: 1 }, Constraint::Vertex { cell: c(1, 0), t: 2 }],
        );
        let r = MddBuilder::new().singles(&query(&g, &dist, s, goal, &cons)).unwrap();
        assert_eq!(r.cost, 4);
        assert_eq!((r.at(0), r.at(1)), (Some(s), None));
        // a vertex constraint on the goal at 5: the agent rests there only from 6
        let cons = ConstraintSet::new(goal, [Constraint::Vertex { cell: goal, t: 5 }]);
        let r = MddBuilder::new().singles(&query(&g, &dist, s, goal, &cons)).unwrap();
        assert_eq!(r.cost, 6);
        assert_eq!((r.at(6), r.at(9)), (Some(goal), Some(goal)));
        // no path of cost at most hi
        let q = MddQuery { hi: 5, ..query(&g, &dist, s, goal, &cons) };
        assert_eq!(MddBuilder::new().singles(&q), None);
        // a goal to keep off for good
        let cons = ConstraintSet::new(goal, [Constraint::AvoidFrom { cell: goal, t: 4 }]);
        assert_eq!(MddBuilder::new().singles(&query(&g, &dist, s, goal, &cons)), None);
        // too many states
        let free = ConstraintSet::new(goal, []);
        let q = MddQuery { max_states: 2, ..query(&g, &dist, s, goal, &free) };
        assert_eq!(MddBuilder::new().singles(&q), None);
    }

    /// Every path of the given cost under `cons`, by brute force: the reference the
    /// levels are checked against.
    fn all_paths(g: &Grid, s: Cell, goal: Cell, cost: u32, cons: &ConstraintSet) -> Vec<Vec<Cell>> {
        let mut out = Vec::new();
        let mut stack = vec![vec![s]];
        while let Some(p) = stack.pop() {
            let t = p.len() as u32 - 1;
            if t == cost {
                let arrives = t == 0 || p[t as usize - 1] != goal;
                if *p.last().unwrap() == goal && arrives && t >= cons.earliest_goal_time() && cons.may_rest() {
                    out.push(p);
                }
                continue;
            }
            let c = *p.last().unwrap();
            for v in std::iter::once(c).chain(g.neighbors(c)) {
                if !cons.vertex_blocked(v, t + 1) && !cons.edge_blocked(c, v, t + 1) {
                    let mut q = p.clone();
                    q.push(v);
                    stack.push(q);
                }
            }
        }
        out
    }

    #[test]
    fn the_levels_match_every_optimal_path_on_random_constraints() {
        let g = Grid::from_ascii("....\n.@..\n....\n");
        let cells: Vec<Cell> = (0..g.num_cells() as u32).map(Cell).collect();
        let mut next = crate::test_rng(7);
        let mut builder = MddBuilder::new();
        for _ in 0..300 {
            let (s, goal) = (cells[next(11) as usize], cells[next(11) as usize]);
            let mut cons = Vec::new();
            for _ in 0..next(6) {
                let cell = cells[next(11) as usize];
                let t = 1 + next(6);
                cons.push(match next(5) {
                    0 | 1 => Constraint::Vertex { cell, t },
                    2 => Constraint::Edge { from: cell, to: g.neighbors(cell).next().unwrap(), t },
                    3 => Constraint::ArriveAfter { t },
                    _ => Constraint::Range { cell, lo: t, hi: t + next(3) },
                });
            }
            let cs = ConstraintSet::new(goal, cons.iter().copied());
            let dist = DistTable::bfs(&g, goal);
            let Some(r) = builder.singles(&MddQuery { hi: 14, ..query(&g, &dist, s, goal, &cs) }) else {
                assert!((0..=14).all(|c| all_paths(&g, s, goal, c, &cs).is_empty()), "{cons:?}");
                continue;
            };
            assert!((0..r.cost).all(|c| all_paths(&g, s, goal, c, &cs).is_empty()), "cost {} not optimal", r.cost);
            let paths = all_paths(&g, s, goal, r.cost, &cs);
            assert!(!paths.is_empty());
            for t in 0..=r.cost + 1 {
                let at: std::collections::BTreeSet<Cell> =
                    paths.iter().map(|p| p[(t as usize).min(p.len() - 1)]).collect();
                let single = (at.len() == 1).then(|| *at.first().unwrap());
                assert_eq!(r.at(t), single, "t {t} of {paths:?} under {cons:?}");
            }
        }
    }
}

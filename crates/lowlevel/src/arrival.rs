//! The earliest time one agent can stand on a cell under its constraints, other agents
//! ignored (docs/design.md section 2.7): the times corridor reasoning bounds its range
//! constraints by. A breadth-first search over time layers: up to the last constraint
//! time each layer holds the cells the agent can occupy at that time (waits included);
//! after it the constraints no longer change, the reachable cells only grow, and the
//! search goes on as a plain BFS from the newly reached cells.

use crate::constraints::ConstraintSet;
use mapf_core::{Cell, Grid};

/// What one query asks.
#[derive(Clone, Copy, Debug)]
pub struct ArrivalQuery<'a> {
    pub grid: &'a Grid,
    pub start: Cell,
    pub target: Cell,
    pub constraints: &'a ConstraintSet,
    /// The target may not be entered from this cell (the move is closed at every time).
    pub not_from: Option<Cell>,
    /// The latest arrival worth knowing: a later one is reported as `None`.
    pub limit: u32,
}

/// Reusable scratch space (keep one per thread).
#[derive(Clone, Debug, Default)]
pub struct Arrival {
    /// The layer stamp of every cell: `t + 1` when the cell is in layer `t` of the
    /// time-dependent part, [`STATIC`] once reached in the static part.
    mark: Vec<u32>,
    layer: Vec<Cell>,
    next: Vec<Cell>,
}

const STATIC: u32 = u32::MAX;

impl Arrival {
    pub fn new() -> Arrival {
        Arrival::default()
    }

    /// Approximate bytes held (capacities).
    pub fn bytes(&self) -> usize {
        (self.mark.capacity() + self.layer.capacity() + self.next.capacity()) * 4
    }

    /// The earliest time `<= q.limit` at which the agent can be on `q.target`, moving
    /// (or waiting) one step at a time from `q.start` at 0 under `q.constraints`, or
    /// `None` if there is none. The length constraint ([`crate::Constraint::ArriveAfter`])
    /// does not bound where an agent may stand, so it plays no part.
    pub fn earliest(&mut self, q: &ArrivalQuery<'_>) -> Option<u32> {
        let cons = q.constraints;
        if cons.vertex_blocked(q.start, 0) {
            return None;
        }
        if q.start == q.target {
            return Some(0);
        }
        self.mark.clear();
        self.mark.resize(q.grid.num_cells(), 0);
        self.layer.clear();
        self.layer.push(q.start);
        self.mark[q.start.idx()] = 1;
        // After `last` no constraint depends on the time (an `AvoidFrom` holds from its
        // time on, which is at most `last`).
        let last = cons.max_time();
        // A cell farther from the target (by the Manhattan distance, which no way is
        // shorter than) than the time left to the limit cannot lie on an arrival in time.
        let (tx, ty) = q.grid.coords(q.target);
        let too_far = |v: Cell, t: u32| {
            let (x, y) = q.grid.coords(v);
            t.saturating_add(x.abs_diff(tx) + y.abs_diff(ty)) > q.limit
        };
        let mut t = 0u32;
        while !self.layer.is_empty() && t < q.limit {
            let nt = t + 1;
            let stamp = if nt > last { STATIC } else { nt + 1 };
            self.next.clear();
            for &c in &self.layer {
                // in the static part a wait reaches nothing new
                let wait = (stamp != STATIC).then_some(c);
                for v in wait.into_iter().chain(q.grid.neighbors(c)) {
                    let m = &mut self.mark[v.idx()];
                    if *m == stamp
                        || cons.vertex_blocked(v, nt)
                        || cons.edge_blocked(c, v, nt)
                        || (v == q.target && q.not_from == Some(c))
                    {
                        continue;
                    }
                    if v == q.target {
                        return Some(nt);
                    }
                    if too_far(v, nt) {
                        continue;
                    }
                    *m = stamp;
                    self.next.push(v);
                }
            }
            std::mem::swap(&mut self.layer, &mut self.next);
            t = nt;
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::constraints::Constraint;

    fn earliest(
        grid: &Grid,
        from: (u32, u32),
        to: (u32, u32),
        cons: &[Constraint],
        not_from: Option<(u32, u32)>,
    ) -> Option<u32> {
        let at = |(x, y)| grid.cell_at(x, y).unwrap();
        let target = at(to);
        let constraints = ConstraintSet::new(target, cons.iter().copied());
        let q = ArrivalQuery {
            grid,
            start: at(from),
            target,
            constraints: &constraints,
            not_from: not_from.map(at),
            limit: 1000,
        };
        Arrival::new().earliest(&q)
    }

    #[test]
    fn distances_without_constraints_and_a_closed_entry() {
        let g = Grid::from_ascii("....\n.@@.\n....");
        assert_eq!(earliest(&g, (0, 0), (0, 0), &[], None), Some(0));
        assert_eq!(earliest(&g, (0, 0), (3, 2), &[], None), Some(5));
        assert_eq!(earliest(&g, (0, 0), (3, 0), &[], None), Some(3));
        // (3, 0) entered only from below: round the block
        assert_eq!(earliest(&g, (0, 0), (3, 0), &[], Some((2, 0))), Some(7));
        // a dead end entered only from its one neighbour: unreachable
        let line = Grid::from_ascii("...");
        assert_eq!(earliest(&line, (0, 0), (2, 0), &[], Some((1, 0))), None);
        assert_eq!(earliest(&line, (0, 0), (2, 0), &[], None), Some(2));
    }

    #[test]
    fn constraints_delay_the_arrival() {
        let line = Grid::from_ascii("....");
        let at = |x| line.cell_at(x, 0).unwrap();
        // a wait at (1, 0) is forced by a vertex constraint on (2, 0) at 2
        assert_eq!(earliest(&line, (0, 0), (3, 0), &[Constraint::Vertex { cell: at(2), t: 2 }], None), Some(4));
        // a range keeps (2, 0) closed up to 6
        let range = Constraint::Range { cell: at(2), lo: 0, hi: 6 };
        assert_eq!(earliest(&line, (0, 0), (3, 0), &[range], None), Some(8));
        // an edge constraint and a range on the way: the wait must happen before
        let cons = [Constraint::Edge { from: at(0), to: at(1), t: 1 }, Constraint::Range { cell: at(1), lo: 2, hi: 3 }];
        assert_eq!(earliest(&line, (0, 0), (3, 0), &cons, None), Some(6));
        // closed for good from 1 on: never
        assert_eq!(earliest(&line, (0, 0), (3, 0), &[Constraint::AvoidFrom { cell: at(2), t: 1 }], None), None);
        // the start blocked at 0, and the limit
        assert_eq!(earliest(&line, (0, 0), (3, 0), &[Constraint::Vertex { cell: at(0), t: 0 }], None), None);
        let target = at(3);
        let cs = ConstraintSet::new(target, []);
        let q = ArrivalQuery { grid: &line, start: at(0), target, constraints: &cs, not_from: None, limit: 2 };
        assert_eq!(Arrival::new().earliest(&q), None);
        assert_eq!(Arrival::new().earliest(&ArrivalQuery { limit: 3, ..q }), Some(3));
    }

    #[test]
    fn arrivals_match_a_search_over_every_time_step() {
        let grid = crate::test_map();
        let cells = grid.num_cells() as u32;
        let mut next = crate::test_rng(0x2545_f491_4f6c_dd1d);
        let mut arrival = Arrival::new();
        for _ in 0..400 {
            let cons = crate::random_constraints(&grid, &mut next, (8, 10), false);
            let (start, target) = (Cell(next(cells)), Cell(next(cells)));
            let set = ConstraintSet::new(target, cons.iter().copied());
            let not_from = (next(3) == 0).then(|| grid.neighbors(target).next()).flatten();
            let limit = next(16);
            let q = ArrivalQuery { grid: &grid, start, target, constraints: &set, not_from, limit };
            assert_eq!(
                arrival.earliest(&q),
                crate::first_arrival(&grid, (start, target), &set, not_from, (0, limit)),
                "{cons:?} from {start:?} to {target:?} not from {not_from:?} by {limit}"
            );
        }
    }
}

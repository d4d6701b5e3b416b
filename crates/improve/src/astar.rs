//! The space-time A* among reserved paths that [`crate::sipp::Sipp`] replaced in the
//! improvement: one state per cell and timestep. Kept for the tests only, as the
//! reference SIPP's arrivals are held to (`reserve`'s brute-force and long-horizon
//! tests).

use crate::reserve::{DENSE_STATES, NOBODY, Reservations, Safe};
use crate::sipp::Buckets;
use hashbrown::HashMap;
use lowlevel::focal::state_key;
use lowlevel::{DistTable, UNREACHABLE};
use mapf_core::{Cell, Grid};

#[derive(Clone, Copy, Debug)]
struct Node {
    cell: Cell,
    t: u32,
    parent: u32,
}

/// Space-time A* among reserved paths, with reusable scratch space.
#[derive(Debug)]
pub struct ShortestSafe {
    nodes: Vec<Node>,
    /// At most this many states in the dense part of the visited table.
    dense_cap: usize,
    open: Buckets,
    /// Generated states: `stamp[t * cells + cell] == generation` for `t < window`, the
    /// rest in `seen`.
    stamp: Vec<u32>,
    generation: u32,
    cells: usize,
    seen: HashMap<u64, ()>,
    /// Expansions over all searches.
    pub expanded: u64,
}

impl Default for ShortestSafe {
    fn default() -> Self {
        ShortestSafe::with_dense_cap(DENSE_STATES)
    }
}

impl ShortestSafe {
    pub fn new() -> ShortestSafe {
        ShortestSafe::default()
    }

    /// A search whose visited table keeps at most `cap` states dense (the rest hashed;
    /// [`DENSE_STATES`] by default).
    pub fn with_dense_cap(cap: usize) -> ShortestSafe {
        ShortestSafe {
            nodes: Vec::new(),
            dense_cap: cap,
            open: Buckets::default(),
            stamp: Vec::new(),
            generation: 0,
            cells: 0,
            seen: HashMap::new(),
            expanded: 0,
        }
    }

    /// A shortest path from `start` to `goal` that collides with nobody in `table` and
    /// after which nobody passes `goal`, or why there is none. Paths no longer than
    /// `limit` (arrival time) are searched; `max_expansions` bounds the work.
    pub fn search(
        &mut self,
        grid: &Grid,
        dist: &DistTable,
        (start, goal): (Cell, Cell),
        table: &Reservations,
        limit: u32,
        max_expansions: u64,
    ) -> Safe {
        let cells = grid.num_cells();
        let limit = table.search_limit(limit, cells);
        self.nodes.clear();
        self.open.reset(limit);
        self.seen.clear();
        let window = (limit as usize + 1).min(self.dense_cap / cells.max(1));
        if self.cells != cells || self.generation == u32::MAX {
            self.stamp.clear();
            self.generation = 0;
            self.cells = cells;
        }
        if self.stamp.len() < window * cells {
            self.stamp.resize(window * cells, 0);
        }
        self.generation += 1;
        let generation = self.generation;
        if table.taken(start, 0) || dist.get(start) == UNREACHABLE {
            return Safe::NoPath;
        }
        // The agent may stop on its goal only once nobody passes it any more.
        let earliest = table.last_pass(goal).map_or(0, |t| t + 1);
        if table.resting[goal.idx()].1 != NOBODY {
            return Safe::NoPath;
        }
        let h = |c: Cell, t: u32| dist.get(c).max(earliest.saturating_sub(t));
        let push = |s: &mut ShortestSafe, cell: Cell, t: u32, parent: u32| {
            let f = t + h(cell, t);
            if f > limit {
                return;
            }
            let id = s.nodes.len() as u32;
            s.nodes.push(Node { cell, t, parent });
            s.open.push(f, id);
        };
        // Marks `(cell, t)` generated; returns whether it was new.
        let first_visit = |s: &mut ShortestSafe, cell: Cell, t: u32| -> bool {
            if (t as usize) < window {
                let e = &mut s.stamp[t as usize * cells + cell.idx()];
                let new = *e != generation;
                *e = generation;
                new
            } else {
                s.seen.insert(state_key(cell, t), ()).is_none()
            }
        };
        first_visit(self, start, 0);
        push(self, start, 0, u32::MAX);
        let mut expanded = 0u64;
        while let Some(id) = self.open.pop() {
            let Node { cell, t, .. } = self.nodes[id as usize];
            if cell == goal && t >= earliest {
                self.expanded += expanded;
                return Safe::Path(self.path_to(id));
            }
            expanded += 1;
            if expanded > max_expansions {
                self.expanded += expanded;
                return Safe::GaveUp;
            }
            let moves = std::iter::once(cell).chain(grid.neighbors(cell));
            for next in moves {
                if dist.get(next) == UNREACHABLE || table.blocked(cell, next, t) {
                    continue;
                }
                if first_visit(self, next, t + 1) {
                    push(self, next, t + 1, id);
                }
            }
        }
        self.expanded += expanded;
        Safe::NoPath
    }

    /// Makes the next searches run through the wrap of the generation counter.
    pub(crate) fn near_wrap(&mut self) {
        self.generation = u32::MAX - 1;
    }

    fn path_to(&self, mut id: u32) -> Vec<Cell> {
        let mut path = Vec::with_capacity(self.nodes[id as usize].t as usize + 1);
        while id != u32::MAX {
            let n = self.nodes[id as usize];
            path.push(n.cell);
            id = n.parent;
        }
        path.reverse();
        path
    }
}

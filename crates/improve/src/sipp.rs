//! Safe-interval path planning (SIPP; Phillips and Likhachev, 2011) among reserved
//! paths: a shortest path that collides with nobody in a [`Reservations`] table and
//! after which nobody passes the goal, with far fewer states than a space-time A* (the
//! tests hold its arrivals to one, `astar`, and to a breadth-first search).
//!
//! A cell's safe intervals are the gaps between the times someone stands on it (its
//! timeline) and before an agent comes to rest on it for good. A search state is a cell
//! and one of its safe intervals, reached at the earliest time possible: waiting inside
//! an interval is free to choose, so the states of every wait of space-time A* collapse
//! into one. From `(u, [lo, hi])` reached at `g`, a move to a neighbour `v` may leave at
//! any time in `g..=hi`; it arrives in each safe interval of `v` that overlaps
//! `g + 1..=hi + 1`, at the earliest time that is not a swap with someone coming the
//! other way. Arrivals are earliest per state, so A* on them (with a consistent
//! heuristic: the distance, raised to the goal's first free time) finds a shortest path.

use crate::reserve::{Reservations, Safe};
use lowlevel::{DistTable, UNREACHABLE};
use mapf_core::{Cell, Grid};

const NONE: u32 = u32::MAX;

/// A search gives up once it holds more than this many nodes per expansion allowed
/// (each expansion makes one per safe interval a neighbour can be reached in, usually
/// one or two), so that its memory stays within [`crate::estimated_bytes`].
pub const NODES_PER_EXPANSION: u64 = 8;

#[derive(Clone, Copy, Debug)]
struct Node {
    cell: Cell,
    /// The arrival time.
    t: u32,
    /// The last time of the node's safe interval (`u32::MAX`: for good).
    hi: u32,
    /// The node's state (cell and interval) in [`Seen`].
    state: u32,
    parent: u32,
}

/// The earliest arrival found per state (cell, safe interval) in the current search: per
/// cell (stamped with the search's generation) a short list of the intervals reached,
/// dense and small enough to stay in cache, where a hash map missed on every probe.
#[derive(Debug, Default)]
struct Seen {
    generation: u32,
    /// Per cell: `(generation, first entry)`.
    head: Vec<(u32, u32)>,
    /// `(interval end, earliest arrival, next entry of the cell)`.
    entries: Vec<(u32, u32, u32)>,
}

impl Seen {
    fn reset(&mut self, cells: usize) {
        if self.head.len() != cells || self.generation == u32::MAX {
            self.head.clear();
            self.head.resize(cells, (0, NONE));
            self.generation = 0;
        }
        self.generation += 1;
        self.entries.clear();
    }

    /// The state of `cell`'s interval that ends at `hi` (made on first sight, with no
    /// arrival yet: `u32::MAX`).
    fn state(&mut self, cell: Cell, hi: u32) -> u32 {
        let (stamp, first) = &mut self.head[cell.idx()];
        if *stamp != self.generation {
            *stamp = self.generation;
            *first = NONE;
        }
        let mut at = *first;
        while at != NONE {
            let (h, _, next) = self.entries[at as usize];
            if h == hi {
                return at;
            }
            at = next;
        }
        let id = self.entries.len() as u32;
        self.entries.push((hi, u32::MAX, *first));
        *first = id;
        id
    }

    fn arrival(&self, state: u32) -> u32 {
        self.entries[state as usize].1
    }

    fn set_arrival(&mut self, state: u32, t: u32) {
        self.entries[state as usize].1 = t;
    }
}

/// OPEN of a search by integer `f` up to a limit: a stack per value. The heuristics are
/// consistent, so the lowest non-empty bucket only moves up; the node pushed last (a
/// child of the last expansion: the deepest) comes out first among equal `f`.
#[derive(Debug, Default)]
pub(crate) struct Buckets {
    lists: Vec<Vec<u32>>,
    /// The buckets the current search may fill (`0..used`).
    used: usize,
    lowest: usize,
}

impl Buckets {
    /// Empties the queue for values `0..=max_f`.
    pub(crate) fn reset(&mut self, max_f: u32) {
        for b in &mut self.lists[..self.used] {
            b.clear();
        }
        self.used = max_f as usize + 1;
        if self.lists.len() < self.used {
            self.lists.resize_with(self.used, Vec::new);
        }
        self.lowest = 0;
    }

    /// Pushes node `id` with value `f` (at most the `max_f` of the last reset).
    #[inline]
    pub(crate) fn push(&mut self, f: u32, id: u32) {
        self.lists[f as usize].push(id);
    }

    /// A node of the lowest value, the last pushed among them.
    #[inline]
    pub(crate) fn pop(&mut self) -> Option<u32> {
        while self.lowest < self.used && self.lists[self.lowest].is_empty() {
            self.lowest += 1;
        }
        self.lists.get_mut(self.lowest).and_then(|b| b.pop())
    }
}

/// SIPP among reserved paths, with reusable scratch space.
#[derive(Debug, Default)]
pub struct Sipp {
    nodes: Vec<Node>,
    /// OPEN by `f`, the deepest first among equal `f`.
    open: Buckets,
    seen: Seen,
    /// Expansions over all searches.
    pub expanded: u64,
}

/// The safe intervals of `cell` that a move may arrive in at a time in `first..=to`:
/// `(interval end, earliest arrival in it)`, in time order (an interval's end names it:
/// `u32::MAX` for the last one when nobody comes to rest on the cell). `first` is the
/// first free time from the earliest arrival on ([`Reservations::next_free`]).
fn arrivals(table: &Reservations, cell: Cell, first: u32, to: u32, mut each: impl FnMut(u32, u32)) {
    let rest = table.resting[cell.idx()].0;
    let mut t = first;
    loop {
        if t > to || t >= rest {
            return;
        }
        let hi = match table.next_busy(cell, t) {
            Some(busy) => busy.min(rest) - 1,
            None if rest == u32::MAX => u32::MAX,
            None => rest - 1,
        };
        each(hi, t);
        if hi >= to {
            return;
        }
        t = table.next_free(cell, hi + 1);
    }
}

impl Sipp {
    pub fn new() -> Sipp {
        Sipp::default()
    }

    /// A shortest path from `start` to `goal` that collides with nobody in `table` and
    /// after which nobody passes `goal`, or why there is none ([`Safe`]). Paths no longer
    /// than `limit` (arrival time) are searched; `max_expansions` bounds the work (one
    /// expansion is one safe interval, not one timestep).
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
        self.seen.reset(cells);
        if table.taken(start, 0) || dist.get(start) == UNREACHABLE || table.resting[goal.idx()].1 != NONE {
            return Safe::NoPath;
        }
        // The agent may stop on its goal only once nobody passes it any more.
        let earliest = table.last_pass(goal).map_or(0, |t| t + 1);
        let f_of = |c: Cell, t: u32| (t + dist.get(c)).max(earliest);
        let mut first = None;
        arrivals(table, start, 0, 0, |hi, _| first = Some(hi));
        let Some(hi) = first else { return Safe::NoPath };
        let state = self.seen.state(start, hi);
        self.seen.set_arrival(state, 0);
        if f_of(start, 0) <= limit {
            self.nodes.push(Node { cell: start, t: 0, hi, state, parent: NONE });
            self.open.push(f_of(start, 0), 0);
        }
        let mut expanded = 0u64;
        while let Some(id) = self.open.pop() {
            let node = self.nodes[id as usize];
            if self.seen.arrival(node.state) < node.t {
                continue; // reached earlier since
            }
            if node.cell == goal && node.t >= earliest {
                self.expanded += expanded;
                return Safe::Path(self.path_to(id));
            }
            expanded += 1;
            if expanded > max_expansions || self.nodes.len() as u64 > NODES_PER_EXPANSION * max_expansions {
                self.expanded += expanded;
                return Safe::GaveUp;
            }
            let last_arrival = node.hi.saturating_add(1);
            // The neighbours' timelines first, all at once: each is a cache miss, and
            // these do not wait for one another.
            let mut around = [(node.cell, 0u32, 0u32); 4];
            let mut count = 0;
            for next in grid.neighbors(node.cell) {
                debug_assert!(count < around.len(), "a 4-connected grid");
                let d = dist.get(next);
                // arrivals later than `limit - d` are over the limit: not even scanned
                if d != UNREACHABLE && d <= limit {
                    around[count] = (next, table.next_free(next, node.t + 1), last_arrival.min(limit - d));
                    count += 1;
                }
            }
            for &(next, first, latest) in &around[..count] {
                let (nodes, open, seen) = (&mut self.nodes, &mut self.open, &mut self.seen);
                arrivals(table, next, first, latest, |hi, mut t| {
                    // Leaving at t - 1 is safe at `node.cell` (inside its interval) and
                    // arriving at `t` is (inside `next`'s), unless the move swaps with
                    // someone coming the other way: `blocked`'s vertex half cannot hold.
                    while t <= hi.min(latest) && table.swapped(node.cell, next, t - 1) {
                        t += 1;
                    }
                    if t > hi.min(latest) {
                        return;
                    }
                    let f = f_of(next, t);
                    if f > limit {
                        return;
                    }
                    let state = seen.state(next, hi);
                    if seen.arrival(state) <= t {
                        return;
                    }
                    seen.set_arrival(state, t);
                    open.push(f, nodes.len() as u32);
                    nodes.push(Node { cell: next, t, hi, state, parent: id });
                });
            }
        }
        self.expanded += expanded;
        Safe::NoPath
    }

    /// The path to node `id`: each step waits where it is until the next arrival.
    fn path_to(&self, id: u32) -> Vec<Cell> {
        let mut chain = Vec::new();
        let mut at = id;
        while at != NONE {
            let n = self.nodes[at as usize];
            chain.push((n.cell, n.t));
            at = n.parent;
        }
        let mut path = Vec::with_capacity(self.nodes[id as usize].t as usize + 1);
        for &(cell, t) in chain.iter().rev() {
            while path.len() < t as usize {
                let here = *path.last().expect("the start comes first, at t = 0");
                path.push(here);
            }
            path.push(cell);
        }
        path
    }
}

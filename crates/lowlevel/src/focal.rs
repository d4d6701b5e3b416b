//! Space-time focal search for one agent (docs/design.md sections 2 and 6), the low level of
//! ECBS (Barer et al. 2014).
//!
//! States are `(cell, t)`. `f = t + h` with `h = max(dist(cell), earliest_goal - t)`, the
//! BFS distance sharpened by the first time the goal may be accepted. Over one node
//! arena: OPEN as buckets by `f` (the heuristic is consistent, so a child's `f` is never
//! below its parent's and `f_min` only rises: it is a pointer moving up over buckets, with
//! closed nodes dropped lazily), and FOCAL as a heap by `(conflicts, f, deeper first,
//! id)` packed into one `u128` (or, with [`Query::greed`], by conflicts and then a
//! weighted `f` that prefers depth). The buckets above `w * f_min` are the nodes not yet
//! admitted to FOCAL: when `f_min` rises, the newly admissible buckets are walked once
//! and their open nodes pushed to FOCAL; nothing is re-sorted.
//! The search returns a path of cost `<= w * f_min` and `f_min` itself, a lower bound on
//! the agent's optimal cost under its constraints.

use crate::arrival::{Arrival, ArrivalQuery};
use crate::cat::Cat;
use crate::constraints::ConstraintSet;
use crate::dist::{DistTable, UNREACHABLE};
use hashbrown::HashMap;
use hashbrown::hash_map::Entry;
use mapf_core::{Budget, Cell, Grid, Stop};
use std::cmp::Reverse;
use std::collections::BinaryHeap;

/// What one search needs to know.
#[derive(Clone, Copy, Debug)]
pub struct Query<'a> {
    pub grid: &'a Grid,
    pub dist: &'a DistTable,
    pub start: Cell,
    pub goal: Cell,
    pub constraints: &'a ConstraintSet,
    /// The other agents' paths (this agent's own path must not be in it).
    pub cat: &'a Cat,
    /// Suboptimality factor, `>= 1`.
    pub w: f64,
    /// Checked (deadline and cancel only) every few thousand expansions.
    pub budget: Option<&'a Budget>,
    /// Conflict-avoidance effort cap: once this many nodes are expanded and a path to
    /// the goal within the bound is known, return the known path with the fewest
    /// conflicts instead of searching on. Without it, a conflict that no path can avoid
    /// makes the search expand every conflict-free state with `f <= w * f_min`
    /// (millions on a large map). The cost bound and `f_min` stay exact.
    pub effort_cap: Option<u64>,
    /// Expansions without a goal after which the search takes A* order (`f`, then fewer
    /// conflicts: a shortest path with ties broken by the CAT, in about a path length of
    /// further expansions). `None`: `8 * effort_cap` (no cap: never). A search that
    /// reaches A* order before its effort cap's dive does not dive.
    pub backstop: Option<u64>,
    /// The backstop's order. `0`: A* (`f`, then fewer conflicts). `p >= 1`: weighted A*
    /// on the cost plus `p` per conflict (`g + 2h + p * conflicts`), over the nodes
    /// with `f <= w * f_min` only: a path that goes round a conflict when that costs
    /// less than about `p` steps, found in about a path length of expansions. Either
    /// way the cost bound and `f_min` stay exact.
    pub backstop_penalty: u32,
    /// How FOCAL orders nodes of equal conflicts. `0`: by `f`, then deeper first (plain
    /// ECBS). `k >= 1`: by `k * f - t = (k - 1) * g + k * h`, i.e. weighted A*
    /// `g + k / (k - 1) * h` (`k = 1`: by `h` alone), then deeper first. Any order inside
    /// FOCAL keeps the cost bound and the exact `f_min`. A small weight (`k = 33`: `1.03`)
    /// makes a search that cannot reach the goal without a conflict dive towards it
    /// instead of widening over every conflict-free state of low `f` first (docs/pb-ecbs.md,
    /// "Greed", has the measurements). The key
    /// saturates at `u32::MAX` (where `k * f` passes 32 bits the order among those nodes
    /// is deeper first); the bound holds either way. The CLI takes `k <= 65535`.
    pub greed: u32,
}

/// The FOCAL order ([`Query::greed`]) a search takes from when it has spent its effort
/// cap without generating its goal: weighted A* `g + 2h` among nodes of equal conflicts
/// (from [`DIVE_PENALTY_AFTER`] times the cap on, plus [`DIVE_PENALTY`] per conflict
/// instead). On an open map a search that must go round the others' paths otherwise widens over
/// every conflict-free state below the detour's cost before it reaches its goal once
/// (Shanghai_0_256 with 2000 agents: a quarter to a half of the searches ran to `8 * cap`; the
/// measurements are in docs/experiment-results.md, section 15). Any order inside FOCAL
/// keeps the cost bound and the exact `f_min`.
pub const DIVE_GREED: u32 = 2;

/// What one conflict weighs in the dive's order ([`DIVE_GREED`]) from
/// [`DIVE_PENALTY_AFTER`] times the effort cap on, with no goal found: FOCAL orders by
/// `g + 2h + DIVE_PENALTY * conflicts`, then by conflicts. Conflicts first, a search
/// that cannot get past a conflict within the bound (a crowded street on an open city
/// map) expands every conflict-free state of the bound before it takes the conflict, and
/// ran to its A* backstop at `8 * cap`, whose shortest path then carried 7-20 conflicts.
/// With the penalty it takes a conflict once avoiding it would cost more than about
/// `DIVE_PENALTY` steps' worth of the key (docs/experiment-results.md, section 15.1).
/// Any order inside FOCAL keeps the cost bound and the exact `f_min`.
pub const DIVE_PENALTY: u32 = 32;

/// From this many times the effort cap on, a search still without a goal weighs its
/// conflicts by [`DIVE_PENALTY`]. Before that the dive keeps conflicts first, which
/// finds the conflict-free way round when there is one: with the penalty from the cap
/// itself, more splits came back with a conflict and the high level needed up to 18
/// times the expansions on the city map (section 15.1).
pub const DIVE_PENALTY_AFTER: u64 = 4;

/// A path found by the search.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Found {
    /// Positions from t = 0 to the arrival at the goal (no trailing waits).
    pub path: Vec<Cell>,
    /// Arrival time: `path.len() - 1`.
    pub cost: u32,
    /// `f_min` when the path was accepted: a lower bound on the optimal cost.
    pub lb: u32,
    /// Conflicts with the CAT's paths counted along the path (including later visits of
    /// others to this agent's goal).
    pub conflicts: u32,
}

/// Why no path came back.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum Failure {
    /// No path exists within the time horizon (constraints block every way).
    NoPath,
    /// The budget said stop.
    Stopped(Stop),
}

/// Work counters of a search.
#[derive(Copy, Clone, Debug, Default, PartialEq, Eq)]
pub struct Counters {
    pub expanded: u64,
    pub generated: u64,
    /// Searches that passed their effort cap without a goal and took the dive's order
    /// ([`DIVE_GREED`]).
    pub dives: u64,
    /// Searches that passed `8 * effort_cap` expansions without a goal and took A* order.
    pub backstops: u64,
    /// Searches ended by the walled-in check ([`WALLED_CHECK_AFTER`]).
    pub walled: u64,
}

/// At most this many entries (4 bytes each) in the dense part of the visited table: all
/// of a 60x60 map's states up to t = 1165, a 340x164 warehouse's up to t = 108.
pub const DENSE_ENTRIES: usize = 1 << 22;

/// A search moves to the dense table when it generates this many nodes.
pub const DENSE_AFTER: u32 = 8192;

/// On a map of at most [`DENSE_FROM_START`]` / 256` cells (a 32x32 map) a search uses the
/// dense table from its first node, for the states below `t = DENSE_FROM_START / cells`
/// (at least 256): one load per state where the hash table costs a hash and a probe,
/// for 1 MB of table per scratch.
pub const DENSE_FROM_START: usize = 1 << 18;

/// A search whose constraints close a cell for good ([`ConstraintSet::closes_for_good`])
/// asks, once it has expanded this many times the map's cells (and at least a quarter
/// of what the check can cost), whether its goal can be reached at all within its
/// horizon ([`Arrival`]: a breadth-first search over the time layers up to the last
/// constraint, then over the cells). Target reasoning's child that keeps an agent off
/// another's goal for good can wall its own goal off: such a search then fails only
/// after expanding every state up to its horizon, the last constraint's time plus the
/// number of cells (about 500,000 on a 32x32 maze). The check costs at most one visit
/// per cell and time layer up to the last constraint, then one per cell.
pub const WALLED_CHECK_AFTER: u64 = 2;

/// When a search under `constraints` runs the walled-off check ([`WALLED_CHECK_AFTER`]):
/// never without a cell closed for good.
fn walled_check_at(grid: &Grid, constraints: &ConstraintSet) -> u64 {
    if !constraints.closes_for_good() {
        return u64::MAX;
    }
    let layers = (constraints.max_time() as u64 + 2) / 4;
    WALLED_CHECK_AFTER.max(layers).saturating_mul(grid.num_cells() as u64)
}

/// Nodes above this `t` are never generated; see [`FocalSearch::search`].
fn horizon(grid: &Grid, constraints: &ConstraintSet) -> u32 {
    constraints.max_time().saturating_add(grid.num_cells() as u32).saturating_add(1)
}

#[derive(Clone, Copy, Debug)]
struct Node {
    cell: Cell,
    t: u32,
    f: u32,
    conflicts: u32,
    parent: u32,
    closed: bool,
    in_focal: bool,
    /// A copy of a goal node whose conflicts include later visits to the goal.
    terminal: bool,
}

const NO_PARENT: u32 = u32::MAX;

/// A heap entry `(major, minor, deeper (larger t) first, node id)` packed so that one
/// integer comparison orders two entries. FOCAL's order is `(conflicts, f, ..)`; the A*
/// order used past the effort cap is `(f, conflicts, ..)`.
#[inline]
fn pack(major: u32, minor: u32, t: u32, id: u32) -> u128 {
    (major as u128) << 96 | (minor as u128) << 64 | ((u32::MAX - t) as u128) << 32 | id as u128
}

/// FOCAL's order: by conflicts, then by `f` or the greedy key ([`Query::greed`]); or,
/// with a `penalty` (the dive's, [`DIVE_PENALTY`]), by the greedy key plus `penalty` per
/// conflict, then by conflicts.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
struct Order {
    greed: u32,
    penalty: u32,
}

impl Order {
    #[inline]
    fn key(self, n: &Node, id: u32) -> u128 {
        let g = self.greed as u64;
        let minor = if g == 0 { n.f as u64 } else { g * n.f as u64 - n.t as u64 };
        if self.penalty == 0 {
            pack(n.conflicts, minor.min(u32::MAX as u64) as u32, n.t, id)
        } else {
            let major = minor + self.penalty as u64 * n.conflicts as u64;
            pack(major.min(u32::MAX as u64) as u32, n.conflicts, n.t, id)
        }
    }

    /// The conflicts a key of this order was made with.
    #[inline]
    fn conflicts(self, key: u128) -> u32 {
        let (major, minor, _) = unpack(key);
        if self.penalty == 0 { major } else { minor }
    }
}

/// The backstop's order ([`Query::backstop_penalty`]): A* by `f`, then conflicts; or,
/// with a penalty, the dive's penalized order (`g + 2h + penalty * conflicts`, then
/// conflicts). Either way the conflicts are the key's minor part.
#[inline]
fn astar_key(n: &Node, id: u32, penalty: u32) -> u128 {
    if penalty == 0 { pack(n.f, n.conflicts, n.t, id) } else { Order { greed: DIVE_GREED, penalty }.key(n, id) }
}

/// `(major, minor, node id)` of a packed entry.
#[inline]
fn unpack(key: u128) -> (u32, u32, u32) {
    ((key >> 96) as u32, (key >> 64) as u32, key as u32)
}

/// Reusable search state: keep one per thread so that arenas, heaps and the visited
/// table are allocated once (docs/design.md section 6).
#[derive(Debug, Default)]
pub struct FocalSearch {
    nodes: Vec<Node>,
    /// The visited table: `visited` maps `(t << 32 | cell)` to the node id. A search that
    /// passes [`DENSE_AFTER`] nodes moves its states with `t < window` into
    /// `dense[t * dense_cells + cell]` (node id + 1, 0: not visited) and keeps them
    /// there: one load where a probe of a hash table too large for the cache was two
    /// misses. Small searches stay in the hash table, which their few states keep in
    /// cache, but on a map small enough for [`DENSE_FROM_START`] the early states are dense
    /// from the start. `dense` is sized to at most [`DENSE_ENTRIES`] and cleared through the node
    /// list, so a search pays only for the states it generated.
    visited: HashMap<u64, u32>,
    dense: Vec<u32>,
    dense_cells: usize,
    /// States with `t < window` are in `dense` (0 until the search moves there).
    window: u32,
    /// The last time the search may reach (what bounds the window).
    max_t: u32,
    /// `buckets[f - f_base]`: ids of the nodes generated with that `f` (closed ones are
    /// dropped lazily from the top of the lowest bucket).
    buckets: Vec<Vec<u32>>,
    /// `f` of `buckets[0]` in the current search.
    f_base: u32,
    /// Buckets below this index hold no open node.
    low: usize,
    /// Buckets in use by the current search: `buckets[..used]`.
    used: usize,
    focal: BinaryHeap<Reverse<u128>>,
    /// Open nodes in A* order, built when a search passes `8 * effort_cap` expansions.
    astar: BinaryHeap<Reverse<u128>>,
    astar_mode: bool,
    /// [`Query::backstop_penalty`] of the current search.
    backstop_penalty: u32,
    /// FOCAL's order in the current search ([`Query::greed`], then the dive's).
    order: Order,
    /// The current search's [`ConstraintSet::earliest_goal_time`]: a path is never
    /// trimmed below it.
    earliest: u32,
    goal_visits: Vec<u32>,
    /// The walled-in check's scratch ([`WALLED_CHECK_AFTER`]).
    arrival: Arrival,
    /// Totals over every search run with this object.
    pub counters: Counters,
}

impl FocalSearch {
    pub fn new() -> FocalSearch {
        FocalSearch::default()
    }

    /// Approximate bytes held by the scratch space (what the largest search so far made
    /// it keep: capacities, not lengths).
    pub fn bytes(&self) -> usize {
        use std::mem::size_of;
        self.nodes.capacity() * size_of::<Node>()
            + self.visited.capacity() * (size_of::<(u64, u32)>() + 1)
            + self.dense.capacity() * 4
            + self.buckets.iter().map(|b| b.capacity() * 4 + size_of::<Vec<u32>>()).sum::<usize>()
            + (self.focal.capacity() + self.astar.capacity()) * size_of::<u128>()
            + self.goal_visits.capacity() * 4
            + self.arrival.bytes()
    }

    fn reset(&mut self, f_base: u32, cells: usize, max_t: u32) {
        if self.window > 0 {
            for i in 0..self.nodes.len() {
                if let Some(d) = self.dense_index(&self.nodes[i]) {
                    self.dense[d] = 0;
                }
            }
        }
        self.nodes.clear();
        self.visited.clear();
        (self.window, self.dense_cells, self.max_t) = (0, cells, max_t);
        self.buckets[..self.used].iter_mut().for_each(Vec::clear);
        self.f_base = f_base;
        self.low = 0;
        self.used = 0;
        self.focal.clear();
        self.astar.clear();
        self.astar_mode = false;
    }

    fn push_node(&mut self, node: Node, threshold: u32) -> u32 {
        let id = self.nodes.len() as u32;
        self.nodes.push(node);
        if id == DENSE_AFTER && self.window == 0 {
            self.go_dense(DENSE_ENTRIES);
        }
        let b = (node.f - self.f_base) as usize;
        if b >= self.buckets.len() {
            self.buckets.resize_with(b + 1, Vec::new);
        }
        self.used = self.used.max(b + 1);
        self.buckets[b].push(id);
        // In A* mode FOCAL is never popped again: only the A* heap is fed.
        if self.astar_mode {
            if self.backstop_penalty == 0 || node.f <= threshold {
                self.astar.push(Reverse(astar_key(&node, id, self.backstop_penalty)));
            }
        } else if node.f <= threshold {
            self.nodes[id as usize].in_focal = true;
            self.focal.push(Reverse(self.order.key(&node, id)));
        }
        self.counters.generated += 1;
        id
    }

    /// Smallest f among open nodes, dropping closed entries from the top of the lowest
    /// bucket.
    fn f_min(&mut self) -> Option<u32> {
        while self.low < self.used {
            let bucket = &mut self.buckets[self.low];
            while let Some(&id) = bucket.last() {
                if self.nodes[id as usize].closed {
                    bucket.pop();
                } else {
                    return Some(self.f_base + self.low as u32);
                }
            }
            self.low += 1;
        }
        None
    }

    /// The buckets of the nodes with `old < f <= new`.
    fn buckets_between(&self, old: u32, new: u32) -> std::ops::Range<usize> {
        let from = (old.saturating_add(1).max(self.f_base) - self.f_base) as usize;
        let to = ((new.max(self.f_base) - self.f_base) as usize + 1).min(self.used);
        from..to
    }

    /// Admits to FOCAL the open nodes with `old < f <= new` (thresholds).
    fn admit(&mut self, old: u32, new: u32) {
        let order = self.order;
        for b in self.buckets_between(old, new) {
            for &id in &self.buckets[b] {
                let n = &mut self.nodes[id as usize];
                if !n.closed && !n.in_focal {
                    n.in_focal = true;
                    self.focal.push(Reverse(order.key(n, id)));
                }
            }
        }
    }

    /// Orders FOCAL by `order` from now on: every open entry is keyed again.
    fn reorder(&mut self, order: Order) {
        let old = std::mem::replace(&mut self.order, order);
        let nodes = &self.nodes;
        let entries: Vec<_> = self.focal.drain().collect();
        self.focal.extend(entries.into_iter().filter_map(|Reverse(key)| {
            let id = unpack(key).2;
            let n = &nodes[id as usize];
            (!n.closed && n.conflicts == old.conflicts(key)).then(|| Reverse(order.key(n, id)))
        }));
    }

    /// Switches to A* order: every open node goes into the A* heap, and new nodes follow.
    /// With a penalty only the nodes with `f <= threshold` enter (see [`Self::admit_astar`]).
    fn enter_astar_mode(&mut self, threshold: u32) {
        self.astar_mode = true;
        self.counters.backstops += 1;
        let penalty = self.backstop_penalty;
        let open = self.nodes.iter().enumerate().filter(|(_, n)| !n.closed && (penalty == 0 || n.f <= threshold));
        self.astar.extend(open.map(|(id, n)| Reverse(astar_key(n, id as u32, penalty))));
    }

    /// In A* mode with a penalty: admits the open nodes with `old < f <= new`
    /// (thresholds) to the A* heap.
    fn admit_astar(&mut self, old: u32, new: u32) {
        for b in self.buckets_between(old, new) {
            for &id in &self.buckets[b] {
                let n = &self.nodes[id as usize];
                if !n.closed {
                    self.astar.push(Reverse(astar_key(n, id, self.backstop_penalty)));
                }
            }
        }
    }

    /// Whether no path reaches `q.goal` by `max_t` at all, the CAT and the bound aside
    /// (the moves the search makes, by the same constraints).
    fn walled_off(&mut self, q: &Query<'_>, max_t: u32) -> bool {
        let aq = ArrivalQuery {
            grid: q.grid,
            start: q.start,
            target: q.goal,
            constraints: q.constraints,
            not_from: None,
            limit: max_t,
        };
        self.arrival.earliest(&aq).is_none()
    }

    /// Runs the search.
    ///
    /// Time is bounded by the last constraint time plus the number of cells: after the
    /// last constraint a shortest path needs fewer steps than there are cells, so no
    /// optimal path is cut. An agent whose goal constraints have walled off for good fails
    /// once the check of [`WALLED_CHECK_AFTER`] finds no way to it.
    pub fn search(&mut self, q: &Query<'_>) -> Result<Found, Failure> {
        let earliest = q.constraints.earliest_goal_time();
        let max_t = horizon(q.grid, q.constraints);
        let h = |c: Cell, t: u32| -> u32 {
            let d = q.dist.get(c);
            if d == UNREACHABLE { UNREACHABLE } else { d.max(earliest.saturating_sub(t)) }
        };
        let h0 = h(q.start, 0);
        if h0 == UNREACHABLE || q.constraints.vertex_blocked(q.start, 0) || !q.constraints.may_rest() {
            return Err(Failure::NoPath);
        }
        self.reset(h0, q.grid.num_cells(), max_t);
        self.order = Order { greed: q.greed, penalty: 0 };
        self.backstop_penalty = q.backstop_penalty;
        self.earliest = earliest;
        q.cat.visits_from(q.goal, &mut self.goal_visits);
        let mut threshold = threshold32(q.w, h0);
        let root = Node {
            cell: q.start,
            t: 0,
            f: h0,
            conflicts: 0,
            parent: NO_PARENT,
            closed: false,
            in_focal: false,
            terminal: false,
        };
        if q.grid.num_cells() * 256 <= DENSE_FROM_START {
            self.go_dense(DENSE_FROM_START);
        }
        let root_id = self.push_node(root, threshold);
        if self.window > 0 {
            self.dense[q.start.idx()] = root_id + 1;
        } else {
            self.visited.insert(state_key(q.start, 0), root_id);
        }
        let mut since_check = 0u32;
        let mut expanded_here = 0u64;
        let cap = q.effort_cap.unwrap_or(u64::MAX);
        let backstop = q.backstop.unwrap_or(cap.saturating_mul(8));
        let check_at = walled_check_at(q.grid, q.constraints);
        // Best goal node generated within the bound: (conflicts incl. later visits, id).
        let mut best: Option<(u32, u32)> = None;
        // Whether FOCAL has taken `DIVE_GREED`'s order (once past the cap without a goal).
        let mut dived = false;
        if q.start == q.goal && earliest == 0 {
            best = Some((self.goal_visits.get(1).copied().unwrap_or(0), root_id));
        }

        // `f_min` of the last pop: the threshold moves only when it does.
        let mut last_f_min = h0;
        loop {
            let Some(f_min) = self.f_min() else { return Err(Failure::NoPath) };
            let new_threshold = if f_min == last_f_min { threshold } else { threshold32(q.w, f_min) };
            last_f_min = f_min;
            if new_threshold > threshold {
                if !self.astar_mode {
                    self.admit(threshold, new_threshold);
                } else if self.backstop_penalty > 0 {
                    self.admit_astar(threshold, new_threshold);
                }
                threshold = new_threshold;
            }
            if !self.astar_mode && best.is_none() && expanded_here >= backstop {
                self.enter_astar_mode(threshold);
            }
            if !dived && best.is_none() && expanded_here >= cap && !self.astar_mode {
                dived = true;
                self.counters.dives += 1;
                let greed = if (1..=DIVE_GREED).contains(&self.order.greed) { self.order.greed } else { DIVE_GREED };
                let order = Order { greed, penalty: 0 };
                if order != self.order {
                    self.reorder(order);
                }
            }
            if dived
                && self.order.penalty == 0
                && !self.astar_mode
                && expanded_here >= cap.saturating_mul(DIVE_PENALTY_AFTER)
            {
                self.reorder(Order { penalty: DIVE_PENALTY, ..self.order });
            }
            // Far past the effort cap with no goal found yet: A* order (f, then fewer
            // conflicts, then deeper first) reaches the goal in about a path length of
            // expansions, on the least-conflicting of the shortest ways it tries. Every
            // node popped has f = f_min <= w * f_min, so the bound holds. (Switching at
            // 2 * cap made warehouse 2000 and 4000 agents time out; the conflicts in the
            // A* order cut the low-level work at 4000 agents by a tenth.)
            let heap = if self.astar_mode { &mut self.astar } else { &mut self.focal };
            // FOCAL is never empty while OPEN is not (the node with f_min is always
            // admitted); treat it as exhausted to be safe.
            let Some(Reverse(key)) = heap.pop() else { return Err(Failure::NoPath) };
            let id = unpack(key).2;
            let conflicts = if self.astar_mode { unpack(key).1 } else { self.order.conflicts(key) };
            if self.nodes[id as usize].conflicts != conflicts {
                continue; // stale entry
            }
            let node = self.nodes[id as usize];
            if node.closed {
                continue;
            }
            if node.terminal {
                return Ok(self.finish(id, f_min));
            }
            if node.cell == q.goal && node.t >= earliest {
                let later = self.goal_visits.get(node.t as usize + 1).copied().unwrap_or(0);
                if later == 0 {
                    return Ok(self.finish(id, f_min));
                }
                let term = Node { conflicts: node.conflicts + later, parent: id, terminal: true, ..node };
                self.push_node(term, threshold);
            }
            self.nodes[id as usize].closed = true;
            self.counters.expanded += 1;
            expanded_here += 1;
            if expanded_here == check_at && self.walled_off(q, max_t) {
                self.counters.walled += 1;
                return Err(Failure::NoPath);
            }
            // a penalized backstop runs until it pops a goal (its order weighs conflicts)
            if let Some((c, best_id)) = best
                && expanded_here >= cap
                && !(self.astar_mode && self.backstop_penalty > 0)
            {
                return Ok(self.finish_with(best_id, c, f_min));
            }
            since_check += 1;
            if since_check >= 4096 {
                since_check = 0;
                if let Some(b) = q.budget {
                    b.check_time().map_err(Failure::Stopped)?;
                }
            }
            let nt = node.t + 1;
            if nt > max_t {
                continue;
            }
            let moves = std::iter::once(node.cell).chain(q.grid.neighbors(node.cell));
            for v in moves {
                if q.constraints.vertex_blocked(v, nt) || q.constraints.edge_blocked(node.cell, v, nt) {
                    continue;
                }
                let hv = h(v, nt);
                if hv == UNREACHABLE {
                    continue;
                }
                let conflicts = node.conflicts + q.cat.vertex_count(v, nt) + q.cat.edge_count(node.cell, v, nt);
                let f = nt + hv;
                // One probe finds the state or claims it for a new node.
                let new_id = self.nodes.len() as u32;
                let seen = if nt < self.window {
                    let e = &mut self.dense[nt as usize * self.dense_cells + v.idx()];
                    let old = e.checked_sub(1);
                    if old.is_none() {
                        *e = new_id + 1;
                    }
                    old
                } else {
                    match self.visited.entry(state_key(v, nt)) {
                        Entry::Occupied(e) => Some(*e.get()),
                        Entry::Vacant(e) => {
                            e.insert(new_id);
                            None
                        }
                    }
                };
                if let Some(old) = seen {
                    let o = &mut self.nodes[old as usize];
                    if o.closed || o.conflicts <= conflicts {
                        continue;
                    }
                    o.conflicts = conflicts;
                    o.parent = id;
                    if self.astar_mode {
                        if self.backstop_penalty == 0 || o.f <= threshold {
                            self.astar.push(Reverse(astar_key(o, old, self.backstop_penalty)));
                        }
                    } else if o.in_focal {
                        self.focal.push(Reverse(self.order.key(o, old)));
                    }
                } else {
                    let n = Node {
                        cell: v,
                        t: nt,
                        f,
                        conflicts,
                        parent: id,
                        closed: false,
                        in_focal: false,
                        terminal: false,
                    };
                    self.push_node(n, threshold);
                    if v == q.goal && nt >= earliest && f <= threshold {
                        let total = conflicts + self.goal_visits.get(nt as usize + 1).copied().unwrap_or(0);
                        if best.is_none_or(|(c, _)| total < c) {
                            best = Some((total, new_id));
                        }
                    }
                }
            }
        }
    }

    /// Moves the search's states with `t < window` into the dense table (the map may be
    /// too large for any window: then it stays 0 and everything stays hashed).
    #[cold]
    fn go_dense(&mut self, entries: usize) {
        self.window = (entries / self.dense_cells.max(1)).min(self.max_t as usize + 1) as u32;
        let need = self.window as usize * self.dense_cells;
        if self.dense.len() < need {
            self.dense.resize(need, 0);
        }
        for id in 0..self.nodes.len() {
            if let Some(d) = self.dense_index(&self.nodes[id]) {
                self.dense[d] = id as u32 + 1;
            }
        }
    }

    /// Where `n`'s state sits in the dense table, if it does (terminal copies share
    /// their goal node's state and are never entered).
    #[inline]
    fn dense_index(&self, n: &Node) -> Option<usize> {
        (n.t < self.window && !n.terminal).then(|| n.t as usize * self.dense_cells + n.cell.idx())
    }

    fn finish_with(&self, id: u32, conflicts: u32, f_min: u32) -> Found {
        let mut f = self.finish(id, f_min);
        f.conflicts = conflicts;
        f
    }

    fn finish(&self, mut id: u32, f_min: u32) -> Found {
        let conflicts = self.nodes[id as usize].conflicts;
        if self.nodes[id as usize].terminal {
            id = self.nodes[id as usize].parent;
        }
        let mut path = Vec::with_capacity(self.nodes[id as usize].t as usize + 1);
        while id != NO_PARENT {
            let n = &self.nodes[id as usize];
            path.push(n.cell);
            id = n.parent;
        }
        path.reverse();
        // Waits on the goal before acceptance are not part of the cost, down to the
        // earliest time the goal may be accepted: a vertex constraint on the goal keeps
        // the agent off it there anyway, but a length constraint
        // (`Constraint::ArriveAfter`) lets it wait on the goal and still counts the
        // path to that time.
        let goal = *path.last().expect("a path has a cell");
        while path.len() > 1 && path.len() as u32 - 1 > self.earliest && path[path.len() - 2] == goal {
            path.pop();
        }
        let cost = path.len() as u32 - 1;
        Found { path, cost, lb: f_min.min(cost), conflicts }
    }
}

/// The visited-table key of state `(cell, t)`.
#[inline]
pub fn state_key(cell: Cell, t: u32) -> u64 {
    (t as u64) << 32 | cell.0 as u64
}

/// The largest integer cost admitted to FOCAL: `floor(w * lb)`, robust to rounding.
#[inline]
pub fn threshold_of(w: f64, lb: u64) -> u64 {
    let x = w * lb as f64;
    let r = x.round();
    let v = if (x - r).abs() < 1e-9 * x.max(1.0) { r } else { x.floor() };
    if v >= u64::MAX as f64 { u64::MAX } else { v as u64 }
}

/// [`threshold_of`] for the low level's `u32` costs.
#[inline]
fn threshold32(w: f64, lb: u32) -> u32 {
    threshold_of(w, lb as u64).min(u32::MAX as u64) as u32
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::constraints::Constraint;

    struct Fixture {
        grid: Grid,
        dist: DistTable,
        start: Cell,
        goal: Cell,
    }

    fn fixture(pic: &str, start: (u32, u32), goal: (u32, u32)) -> Fixture {
        let grid = Grid::from_ascii(pic);
        let start = grid.cell_at(start.0, start.1).unwrap();
        let goal = grid.cell_at(goal.0, goal.1).unwrap();
        let dist = DistTable::bfs(&grid, goal);
        Fixture { grid, dist, start, goal }
    }

    /// The uncapped query of `fx` under `cs` against `cat`.
    fn query<'a>(fx: &'a Fixture, cs: &'a ConstraintSet, cat: &'a Cat, w: f64) -> Query<'a> {
        Query {
            grid: &fx.grid,
            dist: &fx.dist,
            start: fx.start,
            goal: fx.goal,
            constraints: cs,
            cat,
            w,
            budget: None,
            effort_cap: None,
            backstop: None,
            backstop_penalty: 0,
            greed: 0,
        }
    }

    fn run(fx: &Fixture, cons: &[Constraint], cat: &Cat, w: f64) -> Result<Found, Failure> {
        let cs = ConstraintSet::new(fx.goal, cons.iter().copied());
        FocalSearch::new().search(&query(fx, &cs, cat, w))
    }

    fn coords(fx: &Fixture, p: &[Cell]) -> Vec<(u32, u32)> {
        p.iter().map(|&c| fx.grid.coords(c)).collect()
    }

    #[test]
    fn shortest_path_without_constraints() {
        let fx = fixture("....\n.@@.\n....", (0, 0), (3, 2));
        let cat = Cat::new(fx.grid.num_cells());
        let r = run(&fx, &[], &cat, 1.0).unwrap();
        assert_eq!(r.cost, 5);
        assert_eq!(r.lb, 5);
        assert_eq!(r.conflicts, 0);
        assert_eq!(r.path.first(), Some(&fx.start));
        assert_eq!(r.path.last(), Some(&fx.goal));
        for w in r.path.windows(2) {
            assert!(fx.grid.adjacent(w[0], w[1]));
        }
    }

    #[test]
    fn start_equal_goal_is_cost_zero() {
        let fx = fixture("...", (1, 0), (1, 0));
        let r = run(&fx, &[], &Cat::new(3), 1.0).unwrap();
        assert_eq!(r.path, vec![fx.start]);
        assert_eq!((r.cost, r.lb), (0, 0));
    }

    #[test]
    fn vertex_constraint_forces_a_wait_or_detour() {
        let fx = fixture("...", (0, 0), (2, 0));
        let mid = fx.grid.cell_at(1, 0).unwrap();
        let r = run(&fx, &[Constraint::Vertex { cell: mid, t: 1 }], &Cat::new(3), 1.0).unwrap();
        assert_eq!(r.cost, 3);
        assert_eq!(coords(&fx, &r.path), vec![(0, 0), (0, 0), (1, 0), (2, 0)]);
        assert_eq!(r.lb, 3);
    }

    #[test]
    fn edge_constraint_is_directional() {
        let fx = fixture("..", (0, 0), (1, 0));
        let cons = [Constraint::Edge { from: fx.start, to: fx.goal, t: 1 }];
        let r = run(&fx, &cons, &Cat::new(2), 1.0).unwrap();
        assert_eq!(r.cost, 2);
        let back = [Constraint::Edge { from: fx.goal, to: fx.start, t: 1 }];
        assert_eq!(run(&fx, &back, &Cat::new(2), 1.0).unwrap().cost, 1);
    }

    #[test]
    fn goal_constraint_forces_leaving_and_returning() {
        // start on the goal, but the goal is forbidden at t = 2: the agent must step off.
        let fx = fixture("..", (0, 0), (0, 0));
        let r = run(&fx, &[Constraint::Vertex { cell: fx.goal, t: 2 }], &Cat::new(2), 1.0).unwrap();
        assert_eq!(r.cost, 3);
        assert_eq!(r.lb, 3);
        assert_eq!(coords(&fx, &r.path)[2], (1, 0));
    }

    #[test]
    fn a_length_constraint_keeps_the_path_to_its_time() {
        // The goal may be reached at t = 2 but not rested on before t = 5: waiting on it
        // is allowed, and the waits up to t = 5 stay in the path and its cost.
        let fx = fixture("...", (0, 0), (2, 0));
        let r = run(&fx, &[Constraint::ArriveAfter { t: 4 }], &Cat::new(3), 1.0).unwrap();
        assert_eq!((r.cost, r.lb, r.path.len()), (5, 5, 6));
        assert_eq!(r.path.last(), Some(&fx.goal));
        // an earlier length constraint than the shortest path changes nothing
        let r = run(&fx, &[Constraint::ArriveAfter { t: 1 }], &Cat::new(3), 1.0).unwrap();
        assert_eq!((r.cost, r.lb), (2, 2));
    }

    #[test]
    fn a_range_constraint_holds_at_every_later_time() {
        let fx = fixture("...\n...", (0, 0), (2, 0));
        let mid = fx.grid.cell_at(1, 0).unwrap();
        // (1,0) is closed from t = 1 on: waiting does not help, the way is round below
        let r = run(&fx, &[Constraint::AvoidFrom { cell: mid, t: 1 }], &Cat::new(6), 1.0).unwrap();
        assert_eq!((r.cost, r.lb), (4, 4));
        assert!(!r.path.contains(&mid), "{:?}", coords(&fx, &r.path));
        // closed only from t = 5 on: the straight way passes at t = 1
        let r = run(&fx, &[Constraint::AvoidFrom { cell: mid, t: 5 }], &Cat::new(6), 1.0).unwrap();
        assert_eq!(r.cost, 2);
        // an agent kept off its own goal from some time on can never rest there
        let cons = [Constraint::AvoidFrom { cell: fx.goal, t: 30 }];
        assert_eq!(run(&fx, &cons, &Cat::new(6), 2.0), Err(Failure::NoPath));
    }

    #[test]
    fn walled_in_agent_fails_quickly() {
        let fx = fixture("...", (0, 0), (2, 0));
        let mid = fx.grid.cell_at(1, 0).unwrap();
        // The only way on is blocked at every time up to 20, and waiting at the start
        // is forbidden at t = 1: after that the agent can still wait... make it
        // impossible by blocking the start from t = 1 on as far as the horizon reaches.
        let mut cons: Vec<Constraint> = (1..30).map(|t| Constraint::Vertex { cell: fx.start, t }).collect();
        cons.extend((1..30).map(|t| Constraint::Vertex { cell: mid, t }));
        assert_eq!(run(&fx, &cons, &Cat::new(3), 2.0), Err(Failure::NoPath));
    }

    #[test]
    fn a_goal_walled_off_for_good_fails_after_the_check() {
        // The goal's two neighbours are closed from t = 0 on: no way in, ever. Without
        // the check the search would expand every state up to its horizon (about
        // 400 cells x 400 times).
        let pic = vec!["....................".to_string(); 20].join("\n");
        let fx = fixture(&pic, (0, 0), (19, 19));
        let at = |x, y| fx.grid.cell_at(x, y).unwrap();
        let cons = [Constraint::AvoidFrom { cell: at(18, 19), t: 0 }, Constraint::AvoidFrom { cell: at(19, 18), t: 0 }];
        let cs = ConstraintSet::new(fx.goal, cons.iter().copied());
        let mut search = FocalSearch::new();
        let cat = Cat::new(fx.grid.num_cells());
        assert_eq!(search.search(&query(&fx, &cs, &cat, 2.0)), Err(Failure::NoPath));
        assert_eq!(search.counters.walled, 1);
        assert_eq!(search.counters.expanded, walled_check_at(&fx.grid, &cs));
        assert_eq!(walled_check_at(&fx.grid, &cs), WALLED_CHECK_AFTER * fx.grid.num_cells() as u64);
        // closed only from t = 50 on, the way is open before: found, no check fired
        let late =
            [Constraint::AvoidFrom { cell: at(18, 19), t: 50 }, Constraint::AvoidFrom { cell: at(19, 18), t: 50 }];
        let cs = ConstraintSet::new(fx.goal, late.iter().copied());
        assert_eq!(search.search(&query(&fx, &cs, &cat, 1.0)).map(|f| f.cost), Ok(38));
        assert_eq!(search.counters.walled, 1);
    }

    #[test]
    fn searches_with_cells_closed_for_good_match_a_search_over_every_time_step() {
        // Random constraints, many of them closing cells for good, on a small map: the
        // search at w = 1 fails exactly when no arrival on the goal at or after its
        // earliest goal time exists up to the horizon, and otherwise costs the first such
        // arrival (a breadth-first search over every time layer).
        let grid = crate::test_map();
        let cells = grid.num_cells() as u32;
        let mut next = crate::test_rng(0x9e37_79b9_7f4a_7c15);
        let mut search = FocalSearch::new();
        let mut failed = 0;
        for _ in 0..2000 {
            let cons = crate::random_constraints(&grid, &mut next, (10, 12), true);
            let (start, goal) = (Cell(next(cells)), Cell(next(cells)));
            let fx = Fixture { dist: DistTable::bfs(&grid, goal), grid: grid.clone(), start, goal };
            let cs = ConstraintSet::new(goal, cons.iter().copied());
            // the goal, reached at or after its earliest goal time by the horizon
            let reach = (cs.earliest_goal_time(), horizon(&grid, &cs));
            let expected = crate::first_arrival(&grid, (start, goal), &cs, None, reach).filter(|_| cs.may_rest());
            let found = search.search(&query(&fx, &cs, &Cat::new(grid.num_cells()), 1.0));
            assert_eq!(found.as_ref().ok().map(|f| f.cost), expected, "{cons:?} from {start:?} to {goal:?}");
            failed += usize::from(expected.is_none());
        }
        // the sample holds failures, and some that the check ended
        assert!(failed > 100 && search.counters.walled > 5, "{failed} failures, {} walled", search.counters.walled);
    }

    #[test]
    fn focal_avoids_conflicts_within_the_bound() {
        // Two parallel lanes; another agent occupies the top lane.
        let fx = fixture("....\n....", (0, 0), (3, 0));
        let mut cat = Cat::new(fx.grid.num_cells());
        let other: Vec<Cell> =
            [(3, 0), (2, 0), (1, 0), (0, 0)].iter().map(|&(x, y)| fx.grid.cell_at(x, y).unwrap()).collect();
        cat.add_path(&other);
        let optimal = run(&fx, &[], &cat, 1.0).unwrap();
        assert_eq!(optimal.cost, 3);
        assert!(optimal.conflicts > 0);
        let bounded = run(&fx, &[], &cat, 2.0).unwrap();
        assert_eq!(bounded.conflicts, 0);
        assert!(bounded.cost <= threshold32(2.0, bounded.lb));
        assert_eq!(bounded.lb, 3);
    }

    #[test]
    fn later_visits_to_the_goal_count_as_conflicts() {
        // The other agent passes over our goal at t = 3; w = 2 lets us arrive later.
        let fx = fixture(".....", (0, 0), (2, 0));
        let mut cat = Cat::new(fx.grid.num_cells());
        let other: Vec<Cell> =
            [(4, 0), (4, 0), (3, 0), (2, 0), (1, 0)].iter().map(|&(x, y)| fx.grid.cell_at(x, y).unwrap()).collect();
        cat.add_path(&other);
        let r = run(&fx, &[], &cat, 1.0).unwrap();
        assert_eq!(r.cost, 2);
        assert!(r.conflicts >= 1, "arriving at t=2 and resting collides at t=3");
    }

    #[test]
    fn threshold_rounding() {
        assert_eq!(threshold_of(1.2, 10), 12);
        assert_eq!(threshold_of(2.0, 7), 14);
        assert_eq!(threshold_of(1.5, 3), 4);
        assert_eq!(threshold_of(1.0, 0), 0);
    }

    /// An open `side` x `side` grid whose goal (the far corner) another agent visits
    /// late, so that every way to the goal has a conflict and a w = 2 search without a
    /// cap floods the conflict-free states (many more than `DENSE_AFTER`).
    fn flood(side: usize) -> (Fixture, Cat) {
        let row = ".".repeat(side);
        let pic = vec![row; side].join("\n");
        let s = side as u32 - 1;
        let fx = fixture(&pic, (0, 0), (s, s));
        let mut cat = Cat::new(fx.grid.num_cells());
        let late: Vec<Cell> = std::iter::repeat_n(fx.grid.cell_at(s, s - 1).unwrap(), 4 * side)
            .chain([fx.goal, fx.grid.cell_at(s - 1, s).unwrap()])
            .collect();
        cat.add_path(&late);
        (fx, cat)
    }

    #[test]
    fn every_greed_keeps_the_bound_and_an_exact_lower_bound() {
        // A flood (every way has a conflict), capped and not, and a small grid with a
        // constraint: whatever the order inside FOCAL, the path runs from start to goal,
        // obeys the constraints, costs at most w * lb, and lb is at most the optimum.
        let (big, big_cat) = flood(30);
        let small = fixture("....\n.@@.\n....", (0, 0), (3, 2));
        let small_cat = Cat::new(small.grid.num_cells());
        let wait = Constraint::Vertex { cell: small.grid.cell_at(1, 0).unwrap(), t: 1 };
        for (fx, cat, cons, cap) in [
            (&big, &big_cat, vec![], None),
            (&big, &big_cat, vec![], Some(500)),
            (&small, &small_cat, vec![wait], None),
        ] {
            let cs = ConstraintSet::new(fx.goal, cons.iter().copied());
            let optimal = FocalSearch::new().search(&query(fx, &cs, &Cat::new(fx.grid.num_cells()), 1.0)).unwrap();
            for greed in [0, 1, 2, 33] {
                let q = Query { effort_cap: cap, greed, ..query(fx, &cs, cat, 2.0) };
                let r = FocalSearch::new().search(&q).unwrap();
                assert_eq!((r.path[0], *r.path.last().unwrap()), (fx.start, fx.goal), "greed {greed}");
                assert_eq!(r.cost as usize, r.path.len() - 1);
                assert!(r.lb <= optimal.cost && r.cost <= threshold32(2.0, r.lb), "greed {greed}: {r:?}");
                for (t, step) in r.path.windows(2).enumerate() {
                    let t = t as u32 + 1;
                    assert!(!cs.vertex_blocked(step[1], t) && !cs.edge_blocked(step[0], step[1], t), "greed {greed}");
                }
            }
        }
    }

    /// An open 40x40 grid, the goal 39 cells to the right of the start, and half way
    /// three agents resting in a column on the only shortest way.
    fn resting_column() -> (Fixture, Cat) {
        let side = 40;
        let pic = vec![".".repeat(side); side].join("\n");
        let fx = fixture(&pic, (0, 0), (39, 0));
        let mut cat = Cat::new(fx.grid.num_cells());
        for y in 0..3 {
            cat.add_path(&vec![fx.grid.cell_at(20, y).unwrap(); 100]);
        }
        (fx, cat)
    }

    #[test]
    fn a_search_past_its_cap_without_a_goal_dives() {
        // An open 40x40 grid, the goal 39 cells to the right, and half way three agents
        // resting in a column on the only shortest path: the conflict-free way goes round
        // them (cost 45), and by f the search expands more than 80 states before it finds
        // it. With a cap of 10 it has no goal at 10 and dives (FOCAL by g + 2h); a cap
        // past that search's expansions finds the way before it. Either way the path keeps the bound and the lower
        // bound is exact.
        let (fx, cat) = resting_column();
        let cs = ConstraintSet::new(fx.goal, []);
        let mut wide = FocalSearch::new();
        let r = wide.search(&query(&fx, &cs, &cat, 2.0)).unwrap();
        assert_eq!((r.conflicts, r.cost, wide.counters.dives), (0, 45, 0));
        assert!(wide.counters.expanded > 80, "uncapped: {} expansions", wide.counters.expanded);
        for (cap, dives) in [(10, 1), (wide.counters.expanded + 1, 0)] {
            let mut capped = FocalSearch::new();
            let r = capped.search(&Query { effort_cap: Some(cap), ..query(&fx, &cs, &cat, 2.0) }).unwrap();
            assert_eq!(capped.counters.dives, dives, "cap {cap}");
            assert!(r.cost <= threshold32(2.0, r.lb) && r.lb == 39, "cap {cap}: {r:?}");
            assert_eq!((r.path[0], *r.path.last().unwrap()), (fx.start, fx.goal));
        }
    }

    #[test]
    fn a_dive_takes_a_conflict_it_cannot_avoid_instead_of_flooding() {
        // An open 100x30 grid cut by a column of agents resting on x = 70 for good:
        // every way from the start on the left to the goal on the right crosses it, so
        // every path has a conflict. Conflicts first, a search expands every
        // conflict-free state left of the column within the bound before it crosses (far
        // more than 8 times a cap of 2000, its A* backstop). The dive's penalty, from 4
        // times the cap on, makes it cross before the backstop, with the one conflict no path
        // avoids; the path keeps the bound and the constraints (a wait forced at t = 1),
        // and the lower bound is exact.
        let (width, height) = (100, 30);
        let pic = vec![".".repeat(width); height].join("\n");
        let fx = fixture(&pic, (0, 15), (99, 15));
        let mut cat = Cat::new(fx.grid.num_cells());
        for y in 0..height as u32 {
            cat.add_path(&[fx.grid.cell_at(70, y).unwrap()]);
        }
        let wait = Constraint::Vertex { cell: fx.grid.cell_at(1, 15).unwrap(), t: 1 };
        let cs = ConstraintSet::new(fx.goal, [wait]);
        let cap = 2000;
        let mut wide = FocalSearch::new();
        let r = wide.search(&query(&fx, &cs, &cat, 2.0)).unwrap();
        // the wait at t = 1 makes the optimum 100
        assert_eq!((r.conflicts, r.lb), (1, 100));
        assert!(wide.counters.expanded > 8 * cap, "uncapped: {} expansions", wide.counters.expanded);
        let mut capped = FocalSearch::new();
        let r = capped.search(&Query { effort_cap: Some(cap), greed: 33, ..query(&fx, &cs, &cat, 2.0) }).unwrap();
        assert_eq!((capped.counters.dives, r.conflicts, r.lb), (1, 1, 100));
        assert!(
            capped.counters.expanded < 8 * cap,
            "capped: {} expansions, uncapped {}",
            capped.counters.expanded,
            wide.counters.expanded
        );
        assert!(r.cost <= threshold32(2.0, r.lb));
        assert_eq!((r.path[0], *r.path.last().unwrap()), (fx.start, fx.goal));
        for (t, step) in r.path.windows(2).enumerate() {
            let t = t as u32 + 1;
            assert!(fx.grid.adjacent(step[0], step[1]) || step[0] == step[1]);
            assert!(!cs.vertex_blocked(step[1], t) && !cs.edge_blocked(step[0], step[1], t));
        }
    }

    #[test]
    fn a_penalized_backstop_goes_round_a_conflict_that_a_star_takes() {
        // `resting_column`: three agents rest in a column on the only shortest way. From the first expansion (backstop 0) plain
        // A* takes a shortest path through them; weighing a conflict as 16 steps, the
        // backstop goes round (cost 45 <= 2 * 39). Both keep the bound and the exact lb.
        let (fx, cat) = resting_column();
        let cs = ConstraintSet::new(fx.goal, []);
        for (penalty, conflict_free) in [(0, false), (16, true)] {
            let mut s = FocalSearch::new();
            let q = Query {
                effort_cap: Some(1 << 20),
                backstop: Some(0),
                backstop_penalty: penalty,
                ..query(&fx, &cs, &cat, 2.0)
            };
            let r = s.search(&q).unwrap();
            assert_eq!((s.counters.backstops, s.counters.dives), (1, 0), "penalty {penalty}");
            assert_eq!((r.path[0], *r.path.last().unwrap()), (fx.start, fx.goal));
            assert!(r.path.windows(2).all(|m| m[0] == m[1] || fx.grid.adjacent(m[0], m[1])));
            assert_eq!(r.lb, 39, "penalty {penalty}");
            assert!(r.cost <= threshold32(2.0, r.lb), "penalty {penalty}: {r:?}");
            assert_eq!(r.conflicts == 0, conflict_free, "penalty {penalty}: {r:?}");
            if !conflict_free {
                assert_eq!(r.cost, 39, "A* order: a shortest path");
            }
        }
    }

    #[test]
    fn a_penalized_backstop_keeps_the_bound_where_every_way_has_a_conflict() {
        // The flood: no way avoids the late visit to the goal. Penalized backstops after
        // few expansions, under a constraint too: valid paths, within the bound, with a
        // lower bound at most the optimum.
        let (fx, cat) = flood(30);
        let wait = Constraint::Vertex { cell: fx.grid.cell_at(1, 0).unwrap(), t: 1 };
        for cons in [vec![], vec![wait]] {
            let cs = ConstraintSet::new(fx.goal, cons.iter().copied());
            let optimal = FocalSearch::new().search(&query(&fx, &cs, &Cat::new(fx.grid.num_cells()), 1.0)).unwrap();
            for (backstop, penalty) in [(0, 1), (5, 8), (50, 64)] {
                let mut s = FocalSearch::new();
                let q = Query {
                    effort_cap: Some(100),
                    backstop: Some(backstop),
                    backstop_penalty: penalty,
                    greed: 33,
                    ..query(&fx, &cs, &cat, 2.0)
                };
                let r = s.search(&q).unwrap();
                assert_eq!(s.counters.backstops, 1);
                assert_eq!((r.path[0], *r.path.last().unwrap()), (fx.start, fx.goal));
                assert_eq!(r.cost as usize, r.path.len() - 1);
                assert!(r.lb <= optimal.cost && r.cost <= threshold32(2.0, r.lb), "{backstop}, {penalty}: {r:?}");
                for (t, step) in r.path.windows(2).enumerate() {
                    let t = t as u32 + 1;
                    assert!(fx.grid.adjacent(step[0], step[1]) || step[0] == step[1]);
                    assert!(!cs.vertex_blocked(step[1], t) && !cs.edge_blocked(step[0], step[1], t));
                }
                assert!(r.conflicts >= 1, "the goal's late visit cannot be avoided");
            }
        }
    }

    #[test]
    fn one_scratch_gives_what_fresh_ones_give() {
        // Floods (dense visited table) and small searches on grids of two sizes, in turns
        // on one scratch: each must match a fresh scratch's result and work exactly.
        let small = fixture("....\n.@@.\n....", (0, 0), (3, 2));
        let small_cat = Cat::new(small.grid.num_cells());
        let (big_a, cat_a) = flood(40);
        let (big_b, cat_b) = flood(28);
        let mut shared = FocalSearch::new();
        let mut dense_used = 0;
        for (fx, cat) in
            [(&big_a, &cat_a), (&small, &small_cat), (&big_b, &cat_b), (&big_a, &cat_a), (&small, &small_cat)]
        {
            let cs = ConstraintSet::new(fx.goal, []);
            let q = query(fx, &cs, cat, 2.0);
            let mut fresh = FocalSearch::new();
            let expect = fresh.search(&q).unwrap();
            let before = shared.counters;
            assert_eq!(shared.search(&q).unwrap(), expect);
            let done = shared.counters.expanded - before.expanded;
            assert_eq!(done, fresh.counters.expanded, "the same search, expansion for expansion");
            dense_used += usize::from(shared.window > 0);
        }
        assert!(dense_used >= 3, "the floods used the dense table ({dense_used} of 3)");
    }
}

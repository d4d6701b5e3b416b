//! Conflict-avoidance table (docs/design.md sections 2 and 6): how many other agents stand on
//! a cell at a time, move along an edge at a time, or rest on a cell from some time on.
//!
//! Vertex occupancy is a dense time-major array (`t * cells + cell`), so the search's
//! hot query is one load. Moves sit in a hash map that is only consulted when both
//! endpoints are occupied at the right times, which is rare. An agent's resting phase
//! (from its arrival on) is kept per cell, so paths of any length cost O(length).
//! The counts guide the focal search only: exact conflicts come from `ecbs-serial`'s
//! detector and every returned plan is checked by the validator.

use hashbrown::HashMap;
use mapf_core::Cell;

const NO_REST: u32 = u32::MAX;

/// Occupancy counts of a set of paths, with incremental add and remove.
#[derive(Clone, Debug)]
pub struct Cat {
    cells: usize,
    /// `vertex[t * cells + c]`: paths on `c` at `t`, for `t < len` of each path.
    vertex: Vec<u16>,
    /// One bit per `vertex` entry, set when it is non-zero: 1/16 of the size, so the
    /// common answer "nobody there" comes from cache (docs/design.md section 6).
    occupied: Vec<u64>,
    /// `(t, from, to)` -> number of paths moving from `from` at `t-1` to `to` at `t`.
    moves: HashMap<(u32, u32, u32), u16>,
    /// Per cell, the time from which some path rests there (its length), or `NO_REST`.
    rest_from: Vec<u32>,
    /// Per cell, how many paths rest there (more than one only for invalid instances).
    rest_count: Vec<u16>,
    paths: usize,
}

impl Cat {
    pub fn new(cells: usize) -> Cat {
        Cat {
            cells,
            vertex: Vec::new(),
            occupied: Vec::new(),
            moves: HashMap::new(),
            rest_from: vec![NO_REST; cells],
            rest_count: vec![0; cells],
            paths: 0,
        }
    }

    /// The number of cells of the grid it was made for.
    pub fn cells(&self) -> usize {
        self.cells
    }

    /// Number of timesteps with dense occupancy stored.
    pub fn horizon(&self) -> usize {
        self.vertex.len() / self.cells.max(1)
    }

    /// Number of paths in the table.
    pub fn len(&self) -> usize {
        self.paths
    }

    pub fn is_empty(&self) -> bool {
        self.paths == 0
    }

    /// Adds a path (positions at t = 0..len; it rests on its last cell afterwards).
    pub fn add_path(&mut self, path: &[Cell]) {
        let Some(&last) = path.last() else { return };
        if path.len() > self.horizon() {
            self.vertex.resize(path.len() * self.cells, 0);
            self.occupied.resize(self.vertex.len().div_ceil(64), 0);
        }
        for (t, &c) in path.iter().enumerate() {
            let i = t * self.cells + c.idx();
            let e = &mut self.vertex[i];
            *e = e.saturating_add(1);
            self.occupied[i / 64] |= 1 << (i % 64);
            if t > 0 && path[t - 1] != c {
                *self.moves.entry((t as u32, path[t - 1].0, c.0)).or_insert(0) += 1;
            }
        }
        let r = last.idx();
        self.rest_count[r] += 1;
        self.rest_from[r] = self.rest_from[r].min(path.len() as u32);
        self.paths += 1;
    }

    /// Makes room for paths of up to `max_len` positions with `moves` moves in all, so
    /// that adding them does not grow the tables step by step.
    pub fn reserve(&mut self, max_len: usize, moves: usize) {
        if max_len > self.horizon() {
            self.vertex.resize(max_len * self.cells, 0);
            self.occupied.resize(self.vertex.len().div_ceil(64), 0);
        }
        self.moves.reserve(moves.saturating_sub(self.moves.len()));
    }

    /// Removes a path previously added (the exact same cells).
    pub fn remove_path(&mut self, path: &[Cell]) {
        let Some(&last) = path.last() else { return };
        for (t, &c) in path.iter().enumerate() {
            let i = t * self.cells + c.idx();
            let e = &mut self.vertex[i];
            debug_assert!(*e > 0, "removing a path that was not added");
            *e = e.saturating_sub(1);
            if *e == 0 {
                self.occupied[i / 64] &= !(1 << (i % 64));
            }
            if t > 0 && path[t - 1] != c {
                let key = (t as u32, path[t - 1].0, c.0);
                if let Some(m) = self.moves.get_mut(&key) {
                    *m -= 1;
                    if *m == 0 {
                        self.moves.remove(&key);
                    }
                }
            }
        }
        let r = last.idx();
        self.rest_count[r] -= 1;
        if self.rest_count[r] == 0 {
            self.rest_from[r] = NO_REST;
        }
        self.paths -= 1;
    }

    /// Removes every path, keeping the allocations.
    pub fn clear(&mut self) {
        self.vertex.fill(0);
        self.occupied.fill(0);
        self.moves.clear();
        self.rest_from.fill(NO_REST);
        self.rest_count.fill(0);
        self.paths = 0;
    }

    /// Number of moving paths on `cell` at `t` (resting ones not counted).
    #[inline]
    fn moving(&self, cell: Cell, t: u32) -> u32 {
        let i = t as usize * self.cells + cell.idx();
        match self.occupied.get(i / 64) {
            Some(&word) if word & (1 << (i % 64)) != 0 => self.vertex[i] as u32,
            _ => 0,
        }
    }

    /// Paths on `cell` at time `t`, counting those resting there since an earlier arrival.
    #[inline]
    pub fn vertex_count(&self, cell: Cell, t: u32) -> u32 {
        let resting = if self.rest_from[cell.idx()] <= t { self.rest_count[cell.idx()] as u32 } else { 0 };
        self.moving(cell, t) + resting
    }

    /// Paths that swap with a move from `from` at `t-1` to `to` at `t`, i.e. that move
    /// from `to` to `from` at the same time.
    #[inline]
    pub fn edge_count(&self, from: Cell, to: Cell, t: u32) -> u32 {
        if t == 0 || from == to || self.moving(to, t - 1) == 0 || self.moving(from, t) == 0 {
            return 0;
        }
        self.moves.get(&(t, to.0, from.0)).map_or(0, |&m| m as u32)
    }

    /// For each time `t`, how many path cells lie on `cell` at times `>= t`
    /// (`out[t]`, with `out.len() == horizon + 1` and a trailing 0). A path that
    /// accepts its goal at `t` conflicts with `out[t + 1]` later visits.
    pub fn visits_from(&self, cell: Cell, out: &mut Vec<u32>) {
        let h = self.horizon();
        out.clear();
        out.resize(h + 1, 0);
        for t in (0..h).rev() {
            out[t] = out[t + 1] + self.vertex[t * self.cells + cell.idx()] as u32;
        }
    }

    /// Approximate bytes held.
    pub fn bytes(&self) -> usize {
        self.vertex.capacity() * 2 + self.occupied.capacity() * 8 + self.moves.capacity() * 16 + self.cells * 6
    }
}

/// A [`Cat`] kept equal to a set of shared paths by diffing pointers: syncing to a node
/// that differs from the last one in a few paths costs only those paths. A clone copies
/// the table, which is much cheaper than building it again.
#[derive(Clone, Debug)]
pub struct SyncedCat<P> {
    cat: Cat,
    current: Vec<Option<P>>,
}

impl<P: AsRef<[Cell]> + Clone> SyncedCat<P> {
    pub fn new(cells: usize) -> Self {
        SyncedCat { cat: Cat::new(cells), current: Vec::new() }
    }

    /// Takes over `cat`, which must hold exactly `paths` (added path by path, e.g. by
    /// [`crate::plan_in_batches`]), so that the next sync costs only what differs.
    ///
    /// # Panics
    /// If `cat` does not hold as many paths as `paths` has non-empty ones.
    pub fn holding(cat: Cat, paths: &[P]) -> Self {
        let held = paths.iter().filter(|p| !p.as_ref().is_empty()).count();
        assert_eq!(cat.len(), held, "the table does not hold these paths");
        #[cfg(debug_assertions)]
        {
            let mut fresh = Cat::new(cat.cells);
            for p in paths {
                fresh.add_path(p.as_ref());
            }
            let same = (0..cat.horizon().max(fresh.horizon()) as u32 + 1)
                .all(|t| (0..cat.cells as u32).all(|c| cat.vertex_count(Cell(c), t) == fresh.vertex_count(Cell(c), t)));
            assert!(same && cat.moves == fresh.moves, "the table does not hold these paths");
        }
        SyncedCat { cat, current: paths.iter().map(|p| Some(p.clone())).collect() }
    }

    /// Whether the table holds no path (as before its first sync).
    pub fn is_empty(&self) -> bool {
        self.cat.is_empty()
    }

    /// Makes the table hold exactly `paths`, except agent `skip` (if any). `same` tells
    /// whether two paths are the same object (e.g. `Arc::ptr_eq`).
    pub fn sync(&mut self, paths: &[P], skip: Option<usize>, same: impl Fn(&P, &P) -> bool) -> &Cat {
        if self.current.len() != paths.len() {
            self.cat.clear();
            self.current = vec![None; paths.len()];
        }
        if self.cat.is_empty() {
            // A whole table to build: size it once.
            let (mut longest, mut moves) = (0, 0);
            for p in paths {
                let p = p.as_ref();
                longest = longest.max(p.len());
                moves += p.windows(2).filter(|m| m[0] != m[1]).count();
            }
            self.cat.reserve(longest, moves);
        }
        for (a, p) in paths.iter().enumerate() {
            let want = if Some(a) == skip { None } else { Some(p) };
            let keep = match (&self.current[a], want) {
                (None, None) => true,
                (Some(old), Some(new)) => same(old, new),
                _ => false,
            };
            if keep {
                continue;
            }
            if let Some(old) = self.current[a].take() {
                self.cat.remove_path(old.as_ref());
            }
            if let Some(new) = want {
                self.cat.add_path(new.as_ref());
                self.current[a] = Some(new.clone());
            }
        }
        &self.cat
    }

    pub fn cat(&self) -> &Cat {
        &self.cat
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Arc;

    fn p(v: &[u32]) -> Vec<Cell> {
        v.iter().map(|&c| Cell(c)).collect()
    }

    #[test]
    fn vertex_and_rest_counts() {
        let mut cat = Cat::new(5);
        cat.add_path(&p(&[0, 1, 2]));
        cat.add_path(&p(&[4, 1]));
        assert_eq!(cat.vertex_count(Cell(1), 1), 2);
        assert_eq!(cat.vertex_count(Cell(2), 2), 1);
        // resting: the second path ends on 1 at t = 1 and stays
        assert_eq!(cat.vertex_count(Cell(1), 2), 1);
        assert_eq!(cat.vertex_count(Cell(1), 1000), 1);
        assert_eq!(cat.vertex_count(Cell(2), 1000), 1);
        assert_eq!(cat.vertex_count(Cell(0), 1), 0);
        cat.remove_path(&p(&[4, 1]));
        assert_eq!(cat.vertex_count(Cell(1), 1), 1);
        assert_eq!(cat.vertex_count(Cell(1), 1000), 0);
        assert_eq!(cat.len(), 1);
    }

    #[test]
    fn edge_counts_only_swaps() {
        let mut cat = Cat::new(4);
        cat.add_path(&p(&[1, 0]));
        // a move 0 -> 1 arriving at t = 1 swaps with it
        assert_eq!(cat.edge_count(Cell(0), Cell(1), 1), 1);
        // following (1 -> 0 at t=1 is the same direction) is no swap
        assert_eq!(cat.edge_count(Cell(1), Cell(0), 1), 0);
        assert_eq!(cat.edge_count(Cell(0), Cell(1), 2), 0);
        cat.remove_path(&p(&[1, 0]));
        assert_eq!(cat.edge_count(Cell(0), Cell(1), 1), 0);
        assert!(cat.moves.is_empty());
    }

    #[test]
    fn visits_from_counts_suffix() {
        let mut cat = Cat::new(3);
        cat.add_path(&p(&[0, 1, 2]));
        cat.add_path(&p(&[1, 1, 0, 1, 2]));
        let mut v = Vec::new();
        cat.visits_from(Cell(1), &mut v);
        assert_eq!(v, vec![4, 3, 1, 1, 0, 0]);
    }

    #[test]
    fn synced_cat_follows_pointer_changes() {
        let a: Arc<[Cell]> = p(&[0, 1]).into();
        let b: Arc<[Cell]> = p(&[3, 2, 1, 2]).into();
        let b2: Arc<[Cell]> = p(&[2, 3]).into();
        let mut s = SyncedCat::new(4);
        let same = |x: &Arc<[Cell]>, y: &Arc<[Cell]>| Arc::ptr_eq(x, y);
        s.sync(&[a.clone(), b.clone()], None, same);
        assert_eq!(s.cat().vertex_count(Cell(1), 2), 2);
        s.sync(&[a.clone(), b2.clone()], None, same);
        assert_eq!(s.cat().vertex_count(Cell(1), 2), 1);
        assert_eq!(s.cat().vertex_count(Cell(3), 1), 1);
        s.sync(&[a.clone(), b2.clone()], Some(0), same);
        assert_eq!(s.cat().vertex_count(Cell(1), 2), 0);
        assert_eq!(s.cat().len(), 1);
        // the table equals one built from scratch
        let mut fresh = Cat::new(4);
        fresh.add_path(&b2);
        // one taken over from a table built path by path syncs as one built by syncing
        let mut built = Cat::new(4);
        built.add_path(&a);
        built.add_path(&b);
        let mut taken = SyncedCat::holding(built, &[a.clone(), b.clone()]);
        taken.sync(&[a.clone(), b2.clone()], Some(0), same);
        for t in 0..4 {
            for c in 0..4 {
                assert_eq!(taken.cat().vertex_count(Cell(c), t), fresh.vertex_count(Cell(c), t));
            }
        }
        assert_eq!(taken.cat().moves, fresh.moves);
        for t in 0..4 {
            for c in 0..4 {
                assert_eq!(s.cat().vertex_count(Cell(c), t), fresh.vertex_count(Cell(c), t));
            }
        }
    }
}

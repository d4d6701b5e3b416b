//! Conflict detection (docs/design.md sections 1, 2 and 4): vertex, edge (swap) and target
//! conflicts, one per conflicting pair (its earliest), found three ways that must agree:
//! between two paths, between one new path and all others (filtered through the CAT,
//! for incremental upkeep in O(T) plus the hits), and over all paths in a time window
//! (a per-timestep occupancy sweep, so windows can be counted in parallel).

use lowlevel::{Cat, Constraint};
use mapf_core::{Cell, position};

/// What kind of collision a conflict is.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum ConflictKind {
    /// `a` and `b` on `cell` at `t`.
    Vertex { cell: Cell },
    /// `a` moves `from -> to` while `b` moves `to -> from`, arriving at `t`.
    Edge { from: Cell, to: Cell },
    /// `b` has finally arrived at its goal `cell` before `t`; `a` is there at `t`.
    Target { cell: Cell },
}

/// The earliest collision of a pair of agents.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Conflict {
    pub t: u32,
    pub a: u32,
    pub b: u32,
    pub kind: ConflictKind,
}

impl Conflict {
    /// The pair, smaller agent first.
    pub fn pair(&self) -> (u32, u32) {
        (self.a.min(self.b), self.a.max(self.b))
    }

    pub fn involves(&self, agent: u32) -> bool {
        self.a == agent || self.b == agent
    }

    /// The two branches of a split: one constraint for each agent (docs/design.md section 2).
    /// For a target conflict the resting agent `b` may not be on its goal at `t`, which
    /// forces its path past `t`; the other agent may not be there at `t`.
    pub fn branches(&self) -> [(u32, Constraint); 2] {
        let t = self.t;
        match self.kind {
            ConflictKind::Vertex { cell } | ConflictKind::Target { cell } => {
                [(self.a, Constraint::Vertex { cell, t }), (self.b, Constraint::Vertex { cell, t })]
            }
            ConflictKind::Edge { from, to } => {
                [(self.a, Constraint::Edge { from, to, t }), (self.b, Constraint::Edge { from: to, to: from, t })]
            }
        }
    }

    /// Same conflict with the agents named in canonical order where that is free to do
    /// (a target conflict keeps the resting agent as `b`).
    fn canonical(self) -> Conflict {
        match self.kind {
            ConflictKind::Target { .. } => self,
            ConflictKind::Vertex { .. } if self.a > self.b => Conflict { a: self.b, b: self.a, ..self },
            ConflictKind::Edge { from, to } if self.a > self.b => {
                Conflict { a: self.b, b: self.a, kind: ConflictKind::Edge { from: to, to: from }, ..self }
            }
            _ => self,
        }
    }
}

/// Classifies a collision of `a` (path `pa`) and `b` (path `pb`) on `cell` at `t`.
fn vertex_or_target(a: u32, pa: &[Cell], b: u32, pb: &[Cell], cell: Cell, t: u32) -> Conflict {
    let kind = ConflictKind::Target { cell };
    if t as usize >= pb.len() {
        Conflict { t, a, b, kind }
    } else if t as usize >= pa.len() {
        Conflict { t, a: b, b: a, kind }
    } else {
        Conflict { t, a, b, kind: ConflictKind::Vertex { cell } }.canonical()
    }
}

/// The earliest conflict between two paths, if any.
pub fn first_conflict(a: u32, pa: &[Cell], b: u32, pb: &[Cell]) -> Option<Conflict> {
    let end = pa.len().max(pb.len());
    for t in 0..end {
        let (ca, cb) = (position(pa, t), position(pb, t));
        if ca == cb {
            return Some(vertex_or_target(a, pa, b, pb, ca, t as u32));
        }
        if t > 0 && ca == position(pb, t - 1) && cb == position(pa, t - 1) {
            let kind = ConflictKind::Edge { from: cb, to: ca };
            return Some(Conflict { t: t as u32, a, b, kind }.canonical());
        }
    }
    None
}

/// Conflicts of agent `a`'s path with every other path, one per pair (the earliest).
///
/// `cat` must hold exactly the other agents' paths (not `a`'s). It filters the
/// timesteps: only where it reports someone do we look up who, so the cost is O(T)
/// plus O(n) per hit instead of O(n T).
pub fn conflicts_of(a: u32, path: &[Cell], paths: &[impl AsRef<[Cell]>], cat: &Cat) -> Vec<Conflict> {
    let mut suspects: Vec<u32> = Vec::new();
    let push_at = |cell: Cell, t: usize, suspects: &mut Vec<u32>| {
        for (b, pb) in paths.iter().enumerate() {
            if b as u32 != a && position(pb.as_ref(), t) == cell {
                suspects.push(b as u32);
            }
        }
    };
    for t in 0..path.len() {
        let c = path[t];
        if cat.vertex_count(c, t as u32) > 0 {
            push_at(c, t, &mut suspects);
        }
        if t > 0 && path[t - 1] != c && cat.edge_count(path[t - 1], c, t as u32) > 0 {
            push_at(path[t - 1], t, &mut suspects);
        }
    }
    // After arrival `a` rests on its goal: anyone passing later collides with it.
    let goal = *path.last().expect("paths are never empty");
    let arrival = path.len() - 1;
    let mut later = Vec::new();
    cat.visits_from(goal, &mut later);
    if later.get(arrival + 1).copied().unwrap_or(0) > 0 {
        for (b, pb) in paths.iter().enumerate() {
            let pb = pb.as_ref();
            if b as u32 != a && pb.len() > arrival + 1 && pb[arrival + 1..].contains(&goal) {
                suspects.push(b as u32);
            }
        }
    }
    suspects.sort_unstable();
    suspects.dedup();
    suspects.iter().filter_map(|&b| first_conflict(a, path, b, paths[b as usize].as_ref())).collect()
}

/// Conflicts among all paths whose earliest collision lies in `window` (times
/// `start..end`), found by a per-timestep occupancy sweep. `goal_owner[cell]` is the
/// agent whose goal `cell` is (`u32::MAX` for none). Counting disjoint windows that
/// cover `0..makespan+1` and merging with [`merge_windows`] equals one full count.
///
/// Correctness at window borders: a swap arriving at `t` is found in the window that
/// holds `t` (it reads `t - 1` from the paths, not from the window), so none is missed
/// or counted twice; a pair keeps only its earliest conflict across windows.
pub fn conflicts_in_window(
    paths: &[impl AsRef<[Cell]>],
    goal_owner: &[u32],
    window: std::ops::Range<u32>,
    scratch: &mut WindowScratch,
) -> Vec<Conflict> {
    let n = paths.len();
    scratch.head.resize(goal_owner.len(), u32::MAX);
    scratch.next.resize(n, u32::MAX);
    let mut found: Vec<Conflict> = Vec::new();
    let mut active: Vec<u32> = Vec::with_capacity(n);
    for t in window {
        let tu = t as usize;
        active.clear();
        // Agents still moving at t (a resting agent is found through goal_owner).
        for (b, p) in paths.iter().enumerate() {
            if p.as_ref().len() > tu {
                active.push(b as u32);
            }
        }
        for &b in &active {
            let c = paths[b as usize].as_ref()[tu];
            let mut o = scratch.head[c.idx()];
            while o != u32::MAX {
                found.push(vertex_or_target(o, paths[o as usize].as_ref(), b, paths[b as usize].as_ref(), c, t));
                o = scratch.next[o as usize];
            }
            scratch.next[b as usize] = scratch.head[c.idx()];
            scratch.head[c.idx()] = b;
            let owner = goal_owner[c.idx()];
            if owner != u32::MAX && owner != b && paths[owner as usize].as_ref().len() <= tu {
                found.push(vertex_or_target(
                    b,
                    paths[b as usize].as_ref(),
                    owner,
                    paths[owner as usize].as_ref(),
                    c,
                    t,
                ));
            }
        }
        if t > 0 {
            for &b in &active {
                let pb = paths[b as usize].as_ref();
                let (from, to) = (pb[tu - 1], pb[tu]);
                if from == to {
                    continue;
                }
                // Who stands on `from` now and came from `to`?
                let mut o = scratch.head[from.idx()];
                while o != u32::MAX {
                    let po = paths[o as usize].as_ref();
                    if o > b && position(po, tu - 1) == to {
                        found.push(Conflict { t, a: b, b: o, kind: ConflictKind::Edge { from, to } });
                    }
                    o = scratch.next[o as usize];
                }
            }
        }
        for &b in &active {
            let c = paths[b as usize].as_ref()[tu];
            scratch.head[c.idx()] = u32::MAX;
        }
    }
    keep_earliest(found)
}

/// Reusable buffers of [`conflicts_in_window`].
#[derive(Debug, Default, Clone)]
pub struct WindowScratch {
    head: Vec<u32>,
    next: Vec<u32>,
}

/// One conflict per pair, the earliest (ties by kind), sorted by `(t, a, b)`.
pub fn keep_earliest(mut found: Vec<Conflict>) -> Vec<Conflict> {
    found.sort_unstable_by_key(|c| (c.pair(), c.t, c.kind));
    found.dedup_by_key(|c| c.pair());
    found.sort_unstable();
    found
}

/// Joins the per-window results of [`conflicts_in_window`].
pub fn merge_windows(parts: impl IntoIterator<Item = Vec<Conflict>>) -> Vec<Conflict> {
    keep_earliest(parts.into_iter().flatten().collect())
}

/// `goal_owner` table for [`conflicts_in_window`].
pub fn goal_owners(cells: usize, goals: &[Cell]) -> Vec<u32> {
    let mut owner = vec![u32::MAX; cells];
    for (a, g) in goals.iter().enumerate() {
        owner[g.idx()] = a as u32;
    }
    owner
}

/// The time range that holds every conflict: `0..max path length`.
pub fn conflict_horizon(paths: &[impl AsRef<[Cell]>]) -> u32 {
    paths.iter().map(|p| p.as_ref().len()).max().unwrap_or(0) as u32
}

/// All conflicts among `paths` in one serial sweep.
pub fn all_conflicts(paths: &[impl AsRef<[Cell]>], goals: &[Cell], cells: usize) -> Vec<Conflict> {
    let owner = goal_owners(cells, goals);
    conflicts_in_window(paths, &owner, 0..conflict_horizon(paths), &mut WindowScratch::default())
}

/// Pairwise reference (O(n^2 T)): for tests only.
pub fn all_conflicts_pairwise(paths: &[impl AsRef<[Cell]>]) -> Vec<Conflict> {
    let mut out = Vec::new();
    for a in 0..paths.len() {
        for b in a + 1..paths.len() {
            if let Some(c) = first_conflict(a as u32, paths[a].as_ref(), b as u32, paths[b].as_ref()) {
                out.push(c);
            }
        }
    }
    keep_earliest(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p(v: &[u32]) -> Vec<Cell> {
        v.iter().map(|&c| Cell(c)).collect()
    }

    #[test]
    fn vertex_edge_target_and_following() {
        let c = first_conflict(0, &p(&[0, 1, 2]), 1, &p(&[2, 1, 0])).unwrap();
        assert_eq!(c, Conflict { t: 1, a: 0, b: 1, kind: ConflictKind::Vertex { cell: Cell(1) } });
        let e = first_conflict(0, &p(&[0, 1]), 1, &p(&[1, 0])).unwrap();
        assert_eq!(e, Conflict { t: 1, a: 0, b: 1, kind: ConflictKind::Edge { from: Cell(0), to: Cell(1) } });
        // b rests on 1 from t = 1; a passes at t = 2
        let g = first_conflict(0, &p(&[3, 2, 1, 0]), 1, &p(&[2, 1])).unwrap();
        assert_eq!(g, Conflict { t: 2, a: 0, b: 1, kind: ConflictKind::Target { cell: Cell(1) } });
        let g = first_conflict(0, &p(&[3, 3, 3, 1, 0]), 1, &p(&[2, 1])).unwrap();
        assert_eq!(g, Conflict { t: 3, a: 0, b: 1, kind: ConflictKind::Target { cell: Cell(1) } });
        let g2 = first_conflict(1, &p(&[2, 1]), 0, &p(&[3, 3, 3, 1, 0])).unwrap();
        assert_eq!(g2, g);
        // following into a just-vacated cell is allowed
        assert_eq!(first_conflict(0, &p(&[0, 1, 2]), 1, &p(&[1, 2, 3])), None);
    }

    #[test]
    fn branches_of_each_kind() {
        let v = Conflict { t: 4, a: 1, b: 2, kind: ConflictKind::Vertex { cell: Cell(9) } };
        assert_eq!(v.branches()[1], (2, Constraint::Vertex { cell: Cell(9), t: 4 }));
        let e = Conflict { t: 4, a: 1, b: 2, kind: ConflictKind::Edge { from: Cell(3), to: Cell(5) } };
        assert_eq!(e.branches()[0], (1, Constraint::Edge { from: Cell(3), to: Cell(5), t: 4 }));
        assert_eq!(e.branches()[1], (2, Constraint::Edge { from: Cell(5), to: Cell(3), t: 4 }));
    }

    #[test]
    fn sweep_window_and_cat_agree_with_pairwise() {
        // 0..4 in a row, 5..9 below; a few crossing paths
        let paths =
            vec![p(&[0, 1, 2, 3]), p(&[3, 2, 1, 0]), p(&[5, 5, 1, 6]), p(&[4, 4, 4, 4, 3, 4]), p(&[8, 7, 6, 6, 6, 2])];
        let goals: Vec<Cell> = paths.iter().map(|q| *q.last().unwrap()).collect();
        let reference = all_conflicts_pairwise(&paths);
        assert!(reference.len() >= 4, "fixture should collide: {reference:?}");
        assert_eq!(all_conflicts(&paths, &goals, 10), reference);
        let owner = goal_owners(10, &goals);
        for k in 1..=8u32 {
            let h = conflict_horizon(&paths);
            let parts = (0..k).map(|i| {
                let (s, e) = (h * i / k, h * (i + 1) / k);
                conflicts_in_window(&paths, &owner, s..e, &mut WindowScratch::default())
            });
            assert_eq!(merge_windows(parts), reference, "{k} windows");
        }
        for a in 0..paths.len() {
            let mut cat = Cat::new(10);
            for (b, q) in paths.iter().enumerate() {
                if b != a {
                    cat.add_path(q);
                }
            }
            let mut mine = conflicts_of(a as u32, &paths[a], &paths, &cat);
            mine.iter_mut().for_each(|c| *c = c.canonical());
            let expect: Vec<Conflict> = reference.iter().filter(|c| c.involves(a as u32)).copied().collect();
            assert_eq!(keep_earliest(mine), expect, "agent {a}");
        }
    }
}

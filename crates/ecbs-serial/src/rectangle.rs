//! Rectangle reasoning (docs/design.md section 2.8; after the rectangle symmetry of Li,
//! Harabor, Stuckey, Ma and Koenig, 2019 and 2021), in a form that stays sound for the
//! paths ECBS plans, which need not be shortest and may wait: the split of a vertex
//! conflict of two agents whose paths cross a rectangle of the grid at right angles into
//! one *barrier* on each agent, a vertex constraint on each cell of the side where it
//! leaves the rectangle, at the time a path that has run straight from its start without
//! a wait or a step back would stand there.
//!
//! # Monotone prefixes
//!
//! Write `md` for the Manhattan distance. A path `p` (its agent on `p[0]` at time 0) is
//! *monotone up to `T`* when every step up to `T` is a move to a 4-neighbour and
//! `md(p[0], p[t]) = t` for every `t <= T`: each step takes it one further from its
//! start, so it never turns back along either axis, and its cells up to `T` lie in the
//! bounding box of `p[0]` and `p[T]`. Conversely, any path that stands on a cell `x` at
//! time `md(p[0], x)` is monotone up to then, whatever it does before or after: after `t`
//! steps it is at most `t` from its start and at most `md(p[0], x) - t` from `x`, so by
//! the triangle inequality both are equalities.
//!
//! # The rectangle
//!
//! Take a vertex conflict of agents `a` and `b` on cell `v` at `t`, with both current
//! paths monotone up to `t` and `T_a`, `T_b` the ends of their longest monotone prefixes
//! (`g_a = p_a[T_a]`, `g_b = p_b[T_b]`). Flip the axes so that neither prefix moves left
//! or up (the two must not move in opposite directions along an axis). Both are on `v` at
//! `t = md(s_a, v) = md(s_b, v)`, so their starts lie on one anti-diagonal: the one
//! further left, `H` (the *horizontal* agent), starts lower than the other, `V`. The
//! rectangle is `[R_s, R_g]` with `R_s = (x(s_V), y(s_H))` and
//! `R_g = (min x(g_a, g_b), min y(g_a, g_b))`: `H` starts `d` cells left of `R_s` on its
//! top row, `V` the same `d` cells above it on its left column. The split is made when
//! `R_g >= R_s` on both axes and the rectangle has two cells at least, `v` is inside it,
//! `H`'s prefix first reaches the rectangle's right column `x = x(R_g)` at a row
//! `<= y(R_g)` and `V`'s prefix first reaches its bottom row `y = y(R_g)` at a column
//! `<= x(R_g)`. Its children are
//!
//! 1. for `H`, the barrier on the right column: not on `(x(R_g), y)` at time
//!    `md(s_H, (x(R_g), y))`, for every row `y` of the rectangle;
//! 2. for `V`, the barrier on the bottom row: not on `(x, y(R_g))` at time
//!    `md(s_V, (x, y(R_g)))`, for every column `x` of the rectangle
//!
//! (blocked cells left out). Both current paths break their barrier (they reach the
//! side monotonically, at a row or column inside it), so both children exclude the
//! node's plan.
//!
//! # Why it is sound for any paths
//!
//! Take two paths, one for each agent, that break both barriers, whatever else they do.
//! `H` stands on `x = (x(R_g), y)` at `md(s_H, x)`, so (above) it is monotone up to then,
//! within the box of `s_H` and `x`: rows `y(R_s)..=y`, inside the rectangle's, and every
//! column from `x(s_H)` to `x(R_g)`. From its first step on column `x(R_s)` it is a
//! 4-connected walk inside the rectangle from its left column to its right, moving only
//! right or down, and it stands on each cell `c` of it at time `md(s_H, c)`. Likewise
//! `V` walks inside the rectangle from its top row to its bottom, only down or right, on
//! each cell `c` at `md(s_V, c)`. Such walks share a cell: at column `x` `H`'s walk holds
//! the rows `lo(x)..=hi(x)`, with `lo(x + 1) = hi(x)`; `V` begins on the top row, on or
//! above `H`'s walk, and ends on the bottom row, on or below it; a step down from above
//! lands above or on it, a step right from above stays above (`y < lo(x) <= lo(x + 1)`),
//! so `V` cannot get below without standing on it. On a shared cell `c`, `md(s_H, c) = d +
//! (x(c) - x(R_s)) + (y(c) - y(R_s)) = md(s_V, c)`: both agents are on `c` at the same
//! time, a vertex conflict. So every valid plan keeps at least one barrier, and every
//! plan of the node lies in a child; the children are mutually disjunctive for any
//! paths, shortest or not, with waits anywhere (a wait before the barrier only makes the
//! path late for it). The argument uses the positions alone, so the node's other
//! constraints do not enter.
//!
//! # Why the bound holds
//!
//! As for every split: each child only adds constraints on one agent, so its low-level
//! `f_min` bounds that agent's cost in every plan of the child, the expander keeps
//! `lbs[a] = max(f_min, parent's lbs[a])` and a path of cost `<= w * f_min`, and
//! `LB <= OPT` because an optimal plan of the node lies in a child.

use crate::conflict::{Conflict, ConflictKind};
use lowlevel::Constraint;
use mapf_core::{Cell, Grid};

/// A rectangle of a split, in the grid's own coordinates.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Rectangle {
    /// The agent that crosses it from its start side to its far column (`H`).
    pub across: u32,
    /// The agent that crosses it from its start side to its far row (`V`).
    pub down: u32,
    /// The corner nearest the starts, `R_s`.
    pub near: (u32, u32),
    /// The opposite corner, `R_g`.
    pub far: (u32, u32),
}

/// The two barriers of a split: the agent and its vertex constraints, each.
pub type Barriers = [(u32, Vec<Constraint>); 2];

/// The length of the longest prefix of `p` that is monotone (module docs): the largest
/// `T` with unit moves and `md(p[0], p[t]) = t` for all `t <= T`.
fn monotone_until(grid: &Grid, p: &[Cell]) -> usize {
    let xy = |c: Cell| {
        let (x, y) = grid.coords(c);
        (x as i64, y as i64)
    };
    let md = |a: (i64, i64), b: (i64, i64)| (a.0 - b.0).abs() + (a.1 - b.1).abs();
    let s = xy(p[0]);
    let mut prev = s;
    for (t, &c) in p.iter().enumerate().skip(1) {
        let here = xy(c);
        if md(prev, here) != 1 || md(s, here) != t as i64 {
            return t - 1;
        }
        prev = here;
    }
    p.len() - 1
}

/// The sign of `b - a`.
fn sign(a: u32, b: u32) -> i64 {
    (b as i64 - a as i64).signum()
}

/// One axis's direction for both prefixes: `None` if they move opposite ways or neither
/// moves along it.
fn common(d1: i64, d2: i64) -> Option<i64> {
    match (d1, d2) {
        (0, 0) => None,
        (d, 0) | (0, d) => Some(d),
        (d, e) if d == e => Some(d),
        _ => None,
    }
}

/// The rectangle of `conflict` among `paths` (each from its agent's start at time 0),
/// or `None` when the conditions of the module docs do not hold.
pub fn rectangle_of(conflict: &Conflict, grid: &Grid, paths: &[impl AsRef<[Cell]>]) -> Option<Rectangle> {
    let ConflictKind::Vertex { cell: v } = conflict.kind else { return None };
    let t = conflict.t as usize;
    let (a, b) = (conflict.a, conflict.b);
    let (pa, pb) = (paths[a as usize].as_ref(), paths[b as usize].as_ref());
    let (ta, tb) = (monotone_until(grid, pa), monotone_until(grid, pb));
    if ta < t || tb < t || pa[t] != v || pb[t] != v {
        return None;
    }
    let c = |p: Cell| grid.coords(p);
    let (sa, sb, ga, gb) = (c(pa[0]), c(pb[0]), c(pa[ta]), c(pb[tb]));
    let fx = common(sign(sa.0, ga.0), sign(sb.0, gb.0))?;
    let fy = common(sign(sa.1, ga.1), sign(sb.1, gb.1))?;
    // coordinates with the axes flipped so that the prefixes move right and down
    let o = |(x, y): (u32, u32)| (fx * x as i64, fy * y as i64);
    let (osa, osb, oga, ogb, ov) = (o(sa), o(sb), o(ga), o(gb), o(c(v)));
    let ((h, sh), (vv, sv)) = if osa.0 < osb.0 { ((a, osa), (b, osb)) } else { ((b, osb), (a, osa)) };
    let (ph, pv) = (paths[h as usize].as_ref(), paths[vv as usize].as_ref());
    if sh.0 >= sv.0 || sv.1 >= sh.1 || sh.0 + sh.1 != sv.0 + sv.1 {
        return None;
    }
    let near = (sv.0, sh.1);
    let far = (oga.0.min(ogb.0), oga.1.min(ogb.1));
    let inside = |p: (i64, i64)| near.0 <= p.0 && p.0 <= far.0 && near.1 <= p.1 && p.1 <= far.1;
    if far.0 < near.0 || far.1 < near.1 || near == far || !inside(ov) {
        return None;
    }
    // where each current path first reaches its far side, within its monotone prefix
    let (th, tv) = if h == a { (ta, tb) } else { (tb, ta) };
    let h_exit = ph[..=th].iter().map(|&x| o(c(x))).find(|p| p.0 == far.0)?;
    let v_exit = pv[..=tv].iter().map(|&x| o(c(x))).find(|p| p.1 == far.1)?;
    if h_exit.1 > far.1 || v_exit.0 > far.0 {
        return None;
    }
    let back = |(x, y): (i64, i64)| ((fx * x) as u32, (fy * y) as u32);
    Some(Rectangle { across: h, down: vv, near: back(near), far: back(far) })
}

impl Rectangle {
    /// The flips that make the far corner lie right of and below the near one (`+1` or
    /// `-1` per axis; `+1` where they share the coordinate).
    fn flips(&self) -> (i64, i64) {
        let f = |a: u32, b: u32| if b < a { -1 } else { 1 };
        (f(self.near.0, self.far.0), f(self.near.1, self.far.1))
    }

    /// The two barriers (module docs), for agents starting on `starts`: the crossing
    /// agent's on the far column, the other's on the far row, as vertex constraints.
    pub fn barriers(&self, grid: &Grid, starts: &[Cell]) -> Barriers {
        let (fx, fy) = self.flips();
        let o = |(x, y): (u32, u32)| (fx * x as i64, fy * y as i64);
        let (near, far) = (o(self.near), o(self.far));
        let md = |a: (i64, i64), b: (i64, i64)| ((a.0 - b.0).abs() + (a.1 - b.1).abs()) as u32;
        let side = |agent: u32, cells: Vec<(i64, i64)>| {
            let s = o(grid.coords(starts[agent as usize]));
            let cons = cells
                .into_iter()
                .filter_map(|p| {
                    let cell = grid.cell_at((fx * p.0) as u32, (fy * p.1) as u32)?;
                    Some(Constraint::Vertex { cell, t: md(s, p) })
                })
                .collect();
            (agent, cons)
        };
        let column = (near.1..=far.1).map(|y| (far.0, y)).collect();
        let row = (near.0..=far.0).map(|x| (x, far.1)).collect();
        [side(self.across, column), side(self.down, row)]
    }
}

/// The rectangle split of `conflict` among `paths` on `grid` (agent `x` starts on
/// `starts[x]`, the first cell of its path), or `None` when the conditions of the
/// module docs do not hold. The first branch is `conflict.a`'s, the second
/// `conflict.b`'s.
pub fn rectangle_branches(
    conflict: &Conflict,
    grid: &Grid,
    starts: &[Cell],
    paths: &[impl AsRef<[Cell]>],
) -> Option<Barriers> {
    let r = rectangle_of(conflict, grid, paths)?;
    let [h, v] = r.barriers(grid, starts);
    Some(if h.0 == conflict.a { [h, v] } else { [v, h] })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(g: &Grid, xy: &[(u32, u32)]) -> Vec<Cell> {
        xy.iter().map(|&(x, y)| g.cell_at(x, y).unwrap()).collect()
    }

    fn vertex(g: &Grid, t: u32, (x, y): (u32, u32)) -> Conflict {
        Conflict { t, a: 0, b: 1, kind: ConflictKind::Vertex { cell: g.cell_at(x, y).unwrap() } }
    }

    fn split(g: &Grid, c: &Conflict, paths: &[Vec<Cell>]) -> Option<Barriers> {
        let starts: Vec<Cell> = paths.iter().map(|p| p[0]).collect();
        rectangle_branches(c, g, &starts, paths)
    }

    fn open(w: usize, h: usize) -> Grid {
        Grid::from_ascii(&vec![".".repeat(w); h].join("\n"))
    }

    /// Agent 0 from (0, 1) right along row 1 and down to (4, 3); agent 1 from (1, 0)
    /// down column 1 and right to (3, 4). They meet on (1, 1) at t = 1.
    fn crossing(g: &Grid) -> Vec<Vec<Cell>> {
        let a = at(g, &[(0, 1), (1, 1), (2, 1), (3, 1), (4, 1), (4, 2), (4, 3)]);
        let b = at(g, &[(1, 0), (1, 1), (1, 2), (1, 3), (1, 4), (2, 4), (3, 4)]);
        vec![a, b]
    }

    #[test]
    fn crossing_agents_split_on_the_far_sides_of_their_rectangle() {
        let g = open(6, 6);
        let paths = crossing(&g);
        let c = vertex(&g, 1, (1, 1));
        let r = rectangle_of(&c, &g, &paths).unwrap();
        // R_s = (x of b's start, y of a's start), R_g = (min(4, 3), min(3, 4))
        assert_eq!(r, Rectangle { across: 0, down: 1, near: (1, 1), far: (3, 3) });
        let v = |x, y, t| Constraint::Vertex { cell: g.cell_at(x, y).unwrap(), t };
        // agent 0 off column 3 at md from (0, 1); agent 1 off row 3 at md from (1, 0)
        let expect = [(0, vec![v(3, 1, 3), v(3, 2, 4), v(3, 3, 5)]), (1, vec![v(1, 3, 3), v(2, 3, 4), v(3, 3, 5)])];
        assert_eq!(split(&g, &c, &paths), Some(expect.clone()));
        // the agents named the other way round: the branches follow the conflict
        let swapped = vec![paths[1].clone(), paths[0].clone()];
        let [x, y] = expect;
        assert_eq!(split(&g, &Conflict { a: 0, b: 1, ..c }, &swapped), Some([(0, y.1.clone()), (1, x.1.clone())]));
        // the same crossing mirrored left to right and top to bottom
        let mirror = |p: &Vec<Cell>| -> Vec<Cell> {
            p.iter()
                .map(|&c| {
                    let (x, y) = g.coords(c);
                    g.cell_at(5 - x, 5 - y).unwrap()
                })
                .collect()
        };
        let mirrored: Vec<Vec<Cell>> = paths.iter().map(mirror).collect();
        let m = rectangle_of(&vertex(&g, 1, (4, 4)), &g, &mirrored).unwrap();
        assert_eq!(m, Rectangle { across: 0, down: 1, near: (4, 4), far: (2, 2) });
        let [(_, bh), (_, bv)] = split(&g, &vertex(&g, 1, (4, 4)), &mirrored).unwrap();
        assert_eq!(bh, vec![v(2, 4, 3), v(2, 3, 4), v(2, 2, 5)]);
        assert_eq!(bv, vec![v(4, 2, 3), v(3, 2, 4), v(2, 2, 5)]);
        // a blocked cell on a side is left out of its barrier
        let walled = Grid::from_ascii("......\n......\n......\n..@...\n......\n......");
        let [_, (_, bv)] = split(&walled, &vertex(&walled, 1, (1, 1)), &crossing(&walled)).unwrap();
        let w = |x, y, t| Constraint::Vertex { cell: walled.cell_at(x, y).unwrap(), t };
        assert_eq!(bv, vec![w(1, 3, 3), w(3, 3, 5)]);
    }

    #[test]
    fn no_rectangle_split_unless_both_cross_it_monotonically() {
        let g = open(6, 6);
        let paths = crossing(&g);
        let c = vertex(&g, 1, (1, 1));
        // a wait at the start: agent 0 is not monotone up to the conflict
        let mut waits = paths.clone();
        for p in &mut waits {
            p.insert(0, p[0]);
        }
        assert_eq!(split(&g, &vertex(&g, 2, (1, 1)), &waits), None);
        // a step that is not a move to a 4-neighbour (a diagonal jump)
        let mut jump = paths.clone();
        jump[0] = at(&g, &[(0, 0), (1, 1), (2, 1), (3, 1), (4, 1)]);
        assert_eq!(split(&g, &c, &jump), None);
        // a step back before the conflict: agent 0 goes right, left, right
        let back = at(&g, &[(1, 1), (0, 1), (1, 1), (2, 1), (3, 1)]);
        let down = at(&g, &[(2, 0), (1, 0), (1, 1), (1, 2), (1, 3)]);
        assert_eq!(split(&g, &vertex(&g, 2, (1, 1)), &[back, down]), None);
        // the conflict outside the rectangle: both monotone only up to (1, 1), where
        // they meet again later after a detour; and a conflict after the prefixes end
        let mut late = paths.clone();
        late[0] = at(&g, &[(0, 1), (1, 1), (1, 1), (2, 1), (3, 1)]);
        late[1] = at(&g, &[(1, 0), (1, 1), (2, 1), (2, 1), (3, 1)]);
        assert_eq!(split(&g, &vertex(&g, 3, (2, 1)), &late), None, "after agent 0's monotone prefix");
        // head on along one row: the prefixes move opposite ways
        let row = vec![at(&g, &[(0, 2), (1, 2), (2, 2), (3, 2)]), at(&g, &[(4, 2), (3, 2), (2, 2), (1, 2)])];
        assert_eq!(split(&g, &vertex(&g, 2, (2, 2)), &row), None);
        // agent 0 turns down before agent 1's column ends the rectangle: agent 0 reaches
        // the far column below the far row, so its child would not exclude its path
        let turn = vec![
            at(&g, &[(0, 1), (1, 1), (1, 2), (1, 3), (1, 4), (1, 5), (2, 5), (3, 5)]),
            at(&g, &[(1, 0), (1, 1), (2, 1), (3, 1), (3, 2)]),
        ];
        assert_eq!(rectangle_of(&c, &g, &turn), None);
        // an edge conflict
        let e = Conflict { t: 1, a: 0, b: 1, kind: ConflictKind::Edge { from: paths[0][0], to: paths[0][1] } };
        assert_eq!(split(&g, &e, &paths), None);
    }

    /// Every walk from `start` on `g` (moves and waits, detours and steps back alike, by
    /// depth-first search up to the barrier's last time) up to the first time it stands
    /// on some `(cell, t)` of `barrier`, where it ends; walks that can no longer reach a
    /// barrier cell in time are cut off.
    fn breakers(g: &Grid, start: Cell, barrier: &[Constraint]) -> Vec<Vec<Cell>> {
        let targets: Vec<(Cell, u32)> = barrier
            .iter()
            .map(|c| match *c {
                Constraint::Vertex { cell, t } => (cell, t),
                other => panic!("{other:?} in a barrier"),
            })
            .collect();
        let md = |a: Cell, b: Cell| {
            let ((ax, ay), (bx, by)) = (g.coords(a), g.coords(b));
            ax.abs_diff(bx) + ay.abs_diff(by)
        };
        let (mut out, mut walk, mut stack) = (Vec::new(), Vec::new(), vec![(start, 0u32)]);
        while let Some((here, t)) = stack.pop() {
            walk.truncate(t as usize);
            walk.push(here);
            if targets.contains(&(here, t)) {
                out.push(walk.clone());
                continue;
            }
            if targets.iter().any(|&(c, tc)| tc > t && md(here, c) <= tc - t) {
                stack.extend(std::iter::once(here).chain(g.neighbors(here)).map(|n| (n, t + 1)));
            }
        }
        out
    }

    /// Whether two walks collide (a vertex conflict or a swap) while both last.
    fn collide(p: &[Cell], q: &[Cell]) -> bool {
        (0..p.len().min(q.len())).any(|t| p[t] == q[t] || (t > 0 && p[t] == q[t - 1] && p[t - 1] == q[t]))
    }

    /// A staircase from `from` to `to` on `g`: along the row first when `across_first`,
    /// else down the column first, or `None` through a blocked cell.
    fn stair(g: &Grid, from: (u32, u32), to: (u32, u32), across_first: bool) -> Option<Vec<Cell>> {
        let (mut x, mut y) = from;
        let mut p = vec![g.cell_at(x, y)?];
        while (x, y) != to {
            if (across_first && x != to.0) || y == to.1 {
                x = if to.0 > x { x + 1 } else { x - 1 };
            } else {
                y = if to.1 > y { y + 1 } else { y - 1 };
            }
            p.push(g.cell_at(x, y)?);
        }
        Some(p)
    }

    /// The two barriers are mutually disjunctive: on small grids, open and with blocked
    /// cells, for every pair of staircase paths (one along its row first, one down its
    /// column first, every start and goal) whose first vertex conflict takes the split,
    /// every pair of walks of the two agents that break both barriers collides, so every
    /// pair that does not collide keeps one. The walks are all of them, with waits,
    /// detours and steps back: only those that stand on a barrier cell at its time count.
    #[test]
    fn every_pair_of_walks_breaking_both_barriers_collides() {
        let grids = [open(5, 5), Grid::from_ascii(".....\n.....\n..@..\n.....\n....@"), open(4, 6)];
        let (mut splits, mut pairs) = (0, 0u64);
        for g in &grids {
            let all: Vec<(u32, u32)> = (0..g.height()).flat_map(|y| (0..g.width()).map(move |x| (x, y))).collect();
            let mut seen = std::collections::HashSet::new();
            for (&s0, &s1) in all.iter().flat_map(|a| all.iter().map(move |b| (a, b))).filter(|(a, b)| a != b) {
                for (&g0, &g1) in all.iter().flat_map(|a| all.iter().map(move |b| (a, b))).filter(|(a, b)| a != b) {
                    let (Some(p0), Some(p1)) = (stair(g, s0, g0, true), stair(g, s1, g1, false)) else { continue };
                    let Some(t) = (0..p0.len().min(p1.len())).find(|&t| p0[t] == p1[t]) else { continue };
                    let c = Conflict { t: t as u32, a: 0, b: 1, kind: ConflictKind::Vertex { cell: p0[t] } };
                    let paths = [p0, p1];
                    let Some(barriers) = split(g, &c, &paths) else { continue };
                    splits += 1;
                    let [(x, bx), (y, by)] = barriers.clone();
                    if !seen.insert((paths[0][0], paths[1][0], barriers)) {
                        continue;
                    }
                    let wx = breakers(g, paths[x as usize][0], &bx);
                    let wy = breakers(g, paths[y as usize][0], &by);
                    // the current paths break their barriers
                    assert!(wx.iter().any(|w| paths[x as usize].starts_with(w)), "{c:?}: {bx:?}");
                    assert!(wy.iter().any(|w| paths[y as usize].starts_with(w)), "{c:?}: {by:?}");
                    for p in &wx {
                        for q in &wy {
                            pairs += 1;
                            assert!(collide(p, q), "{c:?} on {g:?}: {p:?} and {q:?} break both barriers");
                        }
                    }
                }
            }
        }
        eprintln!("{splits} rectangle splits, {pairs} pairs of walks breaking both barriers");
        assert!(splits >= 100, "only {splits} rectangle splits to check");
    }
}

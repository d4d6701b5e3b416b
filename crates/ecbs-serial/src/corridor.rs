//! Corridor reasoning (docs/design.md section 2.7; Li, Harabor, Stuckey and Koenig,
//! "Pairwise symmetry reasoning for multi-agent path finding search", 2021, in the
//! bounded-suboptimal form of EECBS): the split of a conflict of two agents that cross
//! a corridor in opposite directions into one range constraint on each agent's exit,
//! and the corridor-target split of a conflict with an agent whose goal is inside it.
//!
//! # Corridors
//!
//! A corridor is a maximal chain `c_1, ..., c_{k-1}` of cells with two neighbours each
//! (its inside), with `c_0 = e_0` and `c_k = e_1` its ends: the cells next to the chain
//! that do not have two neighbours ([`Corridor::around`]). Its length `k` is the number
//! of moves from one end to the other through it. The inside touches the rest of the
//! grid only through the ends: `c_1` is the only inside cell next to `e_0`, `c_{k-1}`
//! the only one next to `e_1`. A chain that closes on itself (a ring) or whose two ends
//! are one cell is not a corridor here.
//!
//! # The split
//!
//! Let `a` and `b` collide on the inside (a vertex or target conflict on it, or an edge
//! conflict with a cell of it), with `a` heading for end `e1` and `b` for the other end
//! `e2` (where their paths next leave the inside). An agent that starts inside enters
//! the corridor at its start: the corridor is then the part between the two entries
//! ([`Corridor::part`]), its ends those cells, and `k`, `e1` and `e2` are the part's (no
//! split when the starts leave no cell between them). Under each
//! agent's constraints in the node, other agents ignored ([`lowlevel::Arrival`]), let
//!
//! - `t3` be the earliest time `a` can stand on `e1`, and `t3'` the earliest when it
//!   enters `e1` from a cell other than the inside's last cell before `e1` (not through
//!   the corridor; excursions into it allowed);
//! - `t4` and `t4'` the same for `b` and `e2`.
//!
//! With `t1 = min(t3' - 1, t4 + k)` and `t2 = min(t4' - 1, t3 + k)`, the children are
//!
//! 1. for `a`: never on `e1` during `[0, t1]` ([`Constraint::Range`]);
//! 2. for `b`: never on `e2` during `[0, t2]`.
//!
//! The split is made only when both agents' current paths break their child's
//! constraint (so both children exclude the node's plan); otherwise the plain split
//! ([`Conflict::branches`]) is used.
//!
//! # The corridor-target split
//!
//! When instead `b`'s path ends on its goal `g` inside the corridor, `j` moves from the
//! end `e_in` opposite the one `a` heads for (`e_out`), and neither agent starts inside,
//! let (as above, under each agent's constraints) `t_in` and `t_out` be the earliest
//! times `a` can stand on `e_in` and on `e_out`, `t'` the earliest at which `a` can enter
//! `e_out` not through the corridor, and `r_in` the earliest `b` can stand on `e_in`
//! (each searched up to the two paths' lengths plus `k`; `t'` and `r_in` taken as that
//! limit plus one when not found). With `x = min(t_out + k - j, max(t_in + j, r_in + j -
//! 1))` the children are
//!
//! 1. for `a`: never on `e_out` during `[0, t' - 1]` ([`Constraint::Range`]);
//! 2. for `b`: its final arrival is later than `x` ([`Constraint::ArriveAfter`]),
//!
//! made when `b`'s path is not longer than `x` and `a`'s stands on `e_out` by `t' - 1`.
//! Take a valid plan in which `a` first stands on `e_out` at `u < t'`: as below, `a` came
//! in at `e_in` at a time `s >= t_in`, stayed inside until `u`, and passed `g` at times
//! `>= s + j`. `b` rests on `g` from `T_b` on; let `r` be the last time before `T_b` it
//! was on an end (it started outside), so it is inside from `r + 1` on. If that end is
//! `e_out` and `r <= u`, `a` must get past `b` (the argument below: a vertex conflict or
//! a swap), so `r > u` and `T_b >= u + 1 + k - j >= t_out + 1 + k - j`. If it is `e_in`
//! and `r <= s`, likewise; so `r > s`, `b` follows `a` and reaches `g` after `a` has
//! left it: `T_b >= s + j + 1 >= t_in + j + 1` and `T_b >= r + j >= r_in + j`. Either way
//! `T_b > x`: the plan keeps child 2. With target reasoning on, a target conflict takes
//! the target split of [`crate::reasoning`] first.
//!
//! # Why it is sound
//!
//! Number the chain from `b`'s exit: `c_0 = e2`, `c_k = e1`. Take any plan satisfying
//! the node's constraints, and suppose it breaks both children: `a` first stands on
//! `e1` at `u1 <= t1` and `b` first on `e2` at `u2 <= t2`. Since `u1 < t3'`, `a`
//! entered `e1` at `u1` from `c_{k-1}`, inside. It did not start inside (a part cut at
//! its start has it start on `c_0`) and was not on `e1` before, so it came in from
//! `e2 = c_0`: at the last time
//! `s_a < u1` it was on `c_0`, it was inside throughout `(s_a, u1)`, and `u1 - s_a >= k`.
//! Likewise `b` is on `c_k` at `s_b`, inside throughout `(s_b, u2)`, and on `c_0` at `u2`.
//! If the intervals `[s_a, u1]` and `[s_b, u2]` overlap, the position `i` of `a` on the
//! chain minus that of `b` is `<= 0` at the overlap's start (`a` on `c_0` or `b` on
//! `c_k`) and `>= 0` at its end; it changes by at most 2 a step, so it is 0 at some time
//! (a vertex conflict) or goes from -1 to 1 in one step (the two swap: an edge
//! conflict). The plan has neither, so the intervals are apart. If `u1 < s_b`, then
//! `u2 >= s_b + k > u1 + k >= t3 + k >= t2`; if `u2 < s_a`, then
//! `u1 > u2 + k >= t4 + k >= t1`. Both contradict, so every plan of the node satisfies a child, and no solution
//! is lost. The argument only needs `t3 <= u1`, `t4 <= u2` and `u1 < t3'`, `u2 < t4'`
//! for the plan's first arrivals: any lower bounds on the four times keep it sound, so
//! the length constraints (which never bar a cell) may be ignored in computing them.
//!
//! # Why the bound holds
//!
//! Each child adds one constraint for one agent, so, as for every split, its low-level
//! `f_min` is a lower bound on that agent's cost in any plan of the child, the expander
//! keeps `lbs[a] = max(f_min, parent's lbs[a])` and the path's cost `<= w * f_min`, and
//! `LB <= OPT` because an optimal plan of the node lies in one of the children.

use crate::conflict::{Conflict, ConflictKind};
use lowlevel::Constraint;
use mapf_core::{Cell, Grid};

/// A corridor of the grid: its inside from `ends[0]`'s side to `ends[1]`'s.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Corridor {
    /// The cells with two neighbours, in order along the chain.
    pub inside: Vec<Cell>,
    pub ends: [Cell; 2],
}

fn degree(grid: &Grid, c: Cell) -> usize {
    grid.neighbors(c).count()
}

impl Corridor {
    /// The corridor whose inside holds `cell`, or `None` if `cell` does not have two
    /// neighbours, or its chain is a ring or has one cell at both ends.
    pub fn around(grid: &Grid, cell: Cell) -> Option<Corridor> {
        if degree(grid, cell) != 2 {
            return None;
        }
        let mut sides = grid.neighbors(cell).map(|first| {
            let (mut prev, mut cur, mut cells) = (cell, first, Vec::new());
            while cur != cell && degree(grid, cur) == 2 {
                cells.push(cur);
                let next = grid.neighbors(cur).find(|&n| n != prev).expect("two neighbours");
                (prev, cur) = (cur, next);
            }
            (cells, cur)
        });
        let (mut back, e0) = sides.next()?;
        let (ahead, e1) = sides.next()?;
        if e0 == cell || e0 == e1 {
            return None;
        }
        back.reverse();
        back.push(cell);
        back.extend(ahead);
        Some(Corridor { inside: back, ends: [e0, e1] })
    }

    /// Moves from one end to the other through the corridor (its inside is never empty).
    pub fn length(&self) -> u32 {
        self.inside.len() as u32 + 1
    }

    pub fn holds(&self, c: Cell) -> bool {
        self.inside.contains(&c)
    }

    /// The position of `c` along the chain (`ends[0]` is 0, `ends[1]` is
    /// [`Corridor::length`]) if it is inside.
    fn position(&self, c: Cell) -> Option<u32> {
        self.inside.iter().position(|&x| x == c).map(|i| i as u32 + 1)
    }

    /// The part between positions `lo` and `hi` (`lo + 2 <= hi <= length`), a corridor of
    /// its own: its inside touches the rest of the grid only through its two ends.
    fn part(&self, lo: u32, hi: u32) -> Corridor {
        let cell = |i: u32| match i {
            0 => self.ends[0],
            i if i == self.length() => self.ends[1],
            i => self.inside[i as usize - 1],
        };
        Corridor { inside: self.inside[lo as usize..hi as usize - 1].to_vec(), ends: [cell(lo), cell(hi)] }
    }

    /// The inside cell next to `end`.
    fn next_to(&self, end: Cell) -> Cell {
        if end == self.ends[0] { self.inside[0] } else { self.inside[self.inside.len() - 1] }
    }
}

/// Where path `p` is at `t` (on its last cell after its end).
fn at(p: &[Cell], t: u32) -> Cell {
    p[(t as usize).min(p.len() - 1)]
}

/// The end of `corridor` at which `p`, inside at `t` (or at `t - 1` if not at `t`), next
/// leaves it, or `None` if it is inside at neither or ends its path inside.
fn exit(corridor: &Corridor, p: &[Cell], t: u32) -> Option<Cell> {
    let mut i = if corridor.holds(at(p, t)) { t as usize } else { t.checked_sub(1)? as usize };
    if !corridor.holds(at(p, i as u32)) {
        return None;
    }
    while i < p.len() && corridor.holds(p[i]) {
        i += 1;
    }
    p.get(i).copied()
}

/// Whether `p` stands on `cell` at some time in `[0, hi]`.
fn visits(p: &[Cell], cell: Cell, hi: u32) -> bool {
    p[..=(hi as usize).min(p.len() - 1)].contains(&cell)
}

/// The corridor split (or corridor-target split) of `conflict` among `paths` on `grid`
/// (agent `x` starts on `starts[x]`), or `None` when the conditions of the module docs
/// do not hold.
/// `earliest(x, cell, not_from, limit)` is the earliest time `<= limit` at which agent
/// `x` can stand on `cell` under its constraints, entering it from any cell but
/// `not_from`, or `None` if it cannot by then (any lower bound keeps the split sound).
/// The first branch is `conflict.a`'s, the second `conflict.b`'s.
pub fn corridor_branches(
    conflict: &Conflict,
    grid: &Grid,
    starts: &[Cell],
    paths: &[impl AsRef<[Cell]>],
    mut earliest: impl FnMut(u32, Cell, Option<Cell>, u32) -> Option<u32>,
) -> Option<[(u32, Constraint); 2]> {
    let cell = match conflict.kind {
        ConflictKind::Vertex { cell } | ConflictKind::Target { cell } => cell,
        ConflictKind::Edge { from, to } => {
            if degree(grid, from) == 2 {
                from
            } else {
                to
            }
        }
    };
    let corridor = Corridor::around(grid, cell)?;
    let (a, b) = (conflict.a, conflict.b);
    let (pa, pb) = (paths[a as usize].as_ref(), paths[b as usize].as_ref());
    let outside = |x: u32| !corridor.holds(starts[x as usize]);
    let ends_inside = |p: &[Cell]| corridor.holds(p[p.len() - 1]);
    let (mut e1, mut e2) = match (exit(&corridor, pa, conflict.t), exit(&corridor, pb, conflict.t)) {
        (Some(e1), Some(e2)) if e1 != e2 => (e1, e2),
        (Some(out), None) if ends_inside(pb) && outside(a) && outside(b) => {
            return target_in_corridor(&corridor, (a, pa), (b, pb), out, earliest);
        }
        (None, Some(out)) if ends_inside(pa) && outside(a) && outside(b) => {
            let [bs, as_] = target_in_corridor(&corridor, (b, pb), (a, pa), out, earliest)?;
            return Some([as_, bs]);
        }
        _ => return None,
    };
    // An agent that starts inside enters the corridor at its start: the part between the
    // two agents' entries is the corridor the split is about.
    let starts_inside = !outside(a) || !outside(b);
    let mut corridor = corridor;
    if starts_inside {
        let up = e1 == corridor.ends[1];
        let (from_a, from_b) = (corridor.position(starts[a as usize]), corridor.position(starts[b as usize]));
        let (from_lo, from_hi) = if up { (from_a, from_b) } else { (from_b, from_a) };
        let (lo, hi) = (from_lo.unwrap_or(0), from_hi.unwrap_or(corridor.length()));
        if hi < lo + 2 {
            return None;
        }
        corridor = corridor.part(lo, hi);
        (e1, e2) = if up { (corridor.ends[1], corridor.ends[0]) } else { (corridor.ends[0], corridor.ends[1]) };
    }
    let k = corridor.length();
    // The current paths reach the exits and keep the constraints: no later than they do.
    let last = |p: &[Cell]| p.len() as u32;
    let t3 = earliest(a, e1, None, last(pa))?;
    let t4 = earliest(b, e2, None, last(pb))?;
    // `t1 <= t4 + k` and `t2 <= t3 + k`: if a current path reaches its exit later, the
    // split would not exclude it, and the searches round the corridor are not needed
    if !visits(pa, e1, t4 + k) || !visits(pb, e2, t3 + k) {
        return None;
    }
    let bypass = |x: Option<u32>, other: u32| match x {
        Some(0) => None,
        Some(x) => Some((x - 1).min(other + k)),
        None => Some(other + k),
    };
    let t1 = bypass(earliest(a, e1, Some(corridor.next_to(e1)), t4 + k + 1), t4)?;
    let t2 = bypass(earliest(b, e2, Some(corridor.next_to(e2)), t3 + k + 1), t3)?;
    if !visits(pa, e1, t1) || !visits(pb, e2, t2) {
        return None;
    }
    Some([(a, Constraint::Range { cell: e1, lo: 0, hi: t1 }), (b, Constraint::Range { cell: e2, lo: 0, hi: t2 })])
}

/// The corridor-target split (module docs): `rester`'s path ends on its goal inside
/// `corridor`, `crosser` (path `pa`) leaves the corridor at `out`. The crosser's branch
/// first.
fn target_in_corridor(
    corridor: &Corridor,
    (crosser, pa): (u32, &[Cell]),
    (rester, pb): (u32, &[Cell]),
    out: Cell,
    mut earliest: impl FnMut(u32, Cell, Option<Cell>, u32) -> Option<u32>,
) -> Option<[(u32, Constraint); 2]> {
    let (goal, k) = (pb[pb.len() - 1], corridor.length());
    let into = if out == corridor.ends[0] { corridor.ends[1] } else { corridor.ends[0] };
    let at = corridor.inside.iter().position(|&c| c == goal)? as u32;
    // moves from `into` to the goal along the corridor
    let j = if into == corridor.ends[0] { at + 1 } else { k - 1 - at };
    let limit = (pa.len() + pb.len()) as u32 + k;
    let t_in = earliest(crosser, into, None, limit)?;
    let t_out = earliest(crosser, out, None, limit)?;
    // the rester's earliest on `into`, or a lower bound on it
    let r_in = earliest(rester, into, None, limit).unwrap_or(limit + 1);
    let x = (t_out + k - j).min((t_in + j).max(r_in + j - 1));
    if pb.len() as u32 - 1 > x {
        return None;
    }
    let y = match earliest(crosser, out, Some(corridor.next_to(out)), limit) {
        Some(0) => return None,
        Some(t) => t - 1,
        None => limit,
    };
    if !visits(pa, out, y) {
        return None;
    }
    Some([(crosser, Constraint::Range { cell: out, lo: 0, hi: y }), (rester, Constraint::ArriveAfter { t: x })])
}

#[cfg(test)]
mod tests {
    use super::*;
    use lowlevel::{Arrival, ArrivalQuery, ConstraintSet};

    fn cells(g: &Grid, xy: &[(u32, u32)]) -> Vec<Cell> {
        xy.iter().map(|&(x, y)| g.cell_at(x, y).unwrap()).collect()
    }

    #[test]
    fn corridors_are_chains_of_two_neighbour_cells_between_two_ends() {
        // a corridor from (1, 1) round the bend to (4, 2), between two rooms
        let g = Grid::from_ascii("..@@@@\n...@@@\n@@....\n@@@@..");
        let c = Corridor::around(&g, g.cell_at(3, 2).unwrap()).unwrap();
        // (1, 1) has three neighbours, (2, 1) and (2, 2) two, (3, 2) two, (4, 2) three
        assert_eq!(c.inside, cells(&g, &[(2, 1), (2, 2), (3, 2)]));
        assert_eq!(c.ends.to_vec(), cells(&g, &[(1, 1), (4, 2)]));
        assert_eq!(c.length(), 4);
        assert_eq!(Corridor::around(&g, g.cell_at(2, 1).unwrap()), Some(c.clone()));
        assert_eq!(c.next_to(c.ends[0]), g.cell_at(2, 1).unwrap());
        assert_eq!(c.next_to(c.ends[1]), g.cell_at(3, 2).unwrap());
        // a cell with three neighbours is in no corridor
        assert_eq!(Corridor::around(&g, g.cell_at(1, 1).unwrap()), None);
        // a dead end is an end: the corridor runs up to the leaf
        let line = Grid::from_ascii("....");
        let d = Corridor::around(&line, line.cell_at(1, 0).unwrap()).unwrap();
        assert_eq!((d.inside, d.ends.to_vec()), (cells(&line, &[(1, 0), (2, 0)]), cells(&line, &[(0, 0), (3, 0)])));
        // a ring, and a loop whose two ends are one cell
        let ring = Grid::from_ascii("...\n.@.\n...");
        assert_eq!(Corridor::around(&ring, ring.cell_at(1, 0).unwrap()), None);
        let lasso = Grid::from_ascii("...\n.@.\n...\n@.@\n@.@");
        assert_eq!(Corridor::around(&lasso, lasso.cell_at(1, 0).unwrap()), None, "both ends are (1, 2)");
    }

    /// The split on `grid` with no constraints in the node.
    fn split(g: &Grid, c: &Conflict, paths: &[Vec<Cell>]) -> Option<[(u32, Constraint); 2]> {
        let starts: Vec<Cell> = paths.iter().map(|p| p[0]).collect();
        let none = ConstraintSet::default();
        let mut arrival = Arrival::new();
        corridor_branches(c, g, &starts, paths, |x, target, not_from, limit| {
            let q = ArrivalQuery { grid: g, start: starts[x as usize], target, constraints: &none, not_from, limit };
            arrival.earliest(&q)
        })
    }

    fn row(g: &Grid, xs: impl IntoIterator<Item = u32>) -> Vec<Cell> {
        xs.into_iter().map(|x| g.cell_at(x, 1).unwrap()).collect()
    }

    /// Two rooms joined by a corridor, inside (2, 1)..(6, 1) between the rooms' cells
    /// (1, 1) and (7, 1), k = 6: without a way round, and with one below (11 moves from
    /// (0, 1) to (7, 1)).
    fn rooms() -> [Grid; 2] {
        let closed = Grid::from_ascii("..@@@@@..\n.........\n..@@@@@..");
        let round = Grid::from_ascii("..@@@@@..\n.........\n..@@@@@..\n.........");
        [closed, round]
    }

    #[test]
    fn a_swap_in_a_corridor_splits_on_the_exits() {
        let [closed, round] = rooms();
        for (g, hi) in [(&closed, 13), (&round, 10)] {
            let (left, right) = (g.cell_at(1, 1).unwrap(), g.cell_at(7, 1).unwrap());
            let a = row(g, 0..=8);
            let b = row(g, (0..=8).rev());
            // they meet on (4, 1) at t = 4; each is 7 moves from its exit. Without a way
            // round, t1 = t4 + k = 13; with one, t3' - 1 = 10.
            let v = Conflict { t: 4, a: 0, b: 1, kind: ConflictKind::Vertex { cell: g.cell_at(4, 1).unwrap() } };
            let expect =
                [(0, Constraint::Range { cell: right, lo: 0, hi }), (1, Constraint::Range { cell: left, lo: 0, hi })];
            assert_eq!(split(g, &v, &[a.clone(), b.clone()]), Some(expect));
            // b a step later: they swap over (4, 1) -> (5, 1) arriving at t = 5
            let late: Vec<Cell> = std::iter::once(b[0]).chain(b.iter().copied()).collect();
            let e = Conflict {
                t: 5,
                a: 0,
                b: 1,
                kind: ConflictKind::Edge { from: g.cell_at(4, 1).unwrap(), to: g.cell_at(5, 1).unwrap() },
            };
            let [(x, cx), (y, cy)] = split(g, &e, &[a.clone(), late.clone()]).unwrap();
            assert_eq!((x, y), (0, 1));
            assert!(matches!(cx, Constraint::Range { cell, lo: 0, .. } if cell == right), "{cx:?}");
            assert!(matches!(cy, Constraint::Range { cell, lo: 0, .. } if cell == left), "{cy:?}");
        }
    }

    /// Agents that start inside enter the corridor at their starts: the split is on the
    /// part between them, its ends their starts (k = 2 here).
    #[test]
    fn agents_that_start_inside_split_on_the_part_between_their_starts() {
        let [closed, round] = rooms();
        // both start inside: t3 = t4 = 2 and no way round is shorter than t + k = 4
        for (g, hi) in [(&closed, 4), (&round, 4)] {
            let (at3, at5) = (g.cell_at(3, 1).unwrap(), g.cell_at(5, 1).unwrap());
            let v = Conflict { t: 1, a: 0, b: 1, kind: ConflictKind::Vertex { cell: g.cell_at(4, 1).unwrap() } };
            let (a, b) = (row(g, [3, 4, 5, 6, 7, 8]), row(g, [5, 4, 3, 2, 1, 0]));
            let expect =
                [(0, Constraint::Range { cell: at5, lo: 0, hi }), (1, Constraint::Range { cell: at3, lo: 0, hi })];
            assert_eq!(split(g, &v, &[a.clone(), b.clone()]), Some(expect));
            // only a starts inside: b comes in at the room's end (7, 1), k = 4, t3 = 4,
            // t4 = 5, and both ways round are longer, so t1 = t4 + k, t2 = t3 + k
            let b = row(g, [8, 7, 6, 5, 4, 3, 2, 1, 0]);
            let v = Conflict { t: 2, a: 0, b: 1, kind: ConflictKind::Vertex { cell: g.cell_at(5, 1).unwrap() } };
            let right = g.cell_at(7, 1).unwrap();
            let expect = [
                (0, Constraint::Range { cell: right, lo: 0, hi: 9 }),
                (1, Constraint::Range { cell: at3, lo: 0, hi: 8 }),
            ];
            assert_eq!(split(g, &v, &[a, b]), Some(expect));
        }
    }

    #[test]
    fn no_corridor_split_unless_the_agents_cross() {
        let [g, _] = rooms();
        let mid = g.cell_at(4, 1).unwrap();
        let v = |t| Conflict { t, a: 0, b: 1, kind: ConflictKind::Vertex { cell: mid } };
        // both heading right (b waits on (4, 1), a runs into it)
        let a = row(&g, 0..=8);
        let b: Vec<Cell> = row(&g, [1, 2, 3, 4, 4, 4, 4, 5, 6, 7, 8]);
        assert_eq!(split(&g, &v(4), &[a.clone(), b]), None);
        // b's goal is inside the corridor and a starts inside: no corridor-target split
        let b = row(&g, [8, 7, 6, 5, 4]);
        assert_eq!(split(&g, &v(2), &[row(&g, [2, 3, 4, 5, 6, 7]), b]), None);
        // b starts inside, behind a: they do not cross
        let b = row(&g, [2, 3, 4, 4, 5, 6, 7, 8]);
        assert_eq!(split(&g, &v(2), &[row(&g, [3, 4, 5, 6, 7, 8]), b]), None);
        // a conflict in a room
        let room = g.cell_at(0, 1).unwrap();
        let c = Conflict { t: 1, a: 0, b: 1, kind: ConflictKind::Vertex { cell: room } };
        assert_eq!(split(&g, &c, &[row(&g, [1, 0]), row(&g, [0, 0])]), None);
        // both goals inside
        let c = Conflict { t: 3, a: 0, b: 1, kind: ConflictKind::Vertex { cell: mid } };
        assert_eq!(split(&g, &c, &[row(&g, [1, 2, 3, 4, 5]), row(&g, [7, 6, 5, 4, 3])]), None);
    }

    #[test]
    fn a_goal_inside_a_corridor_takes_the_corridor_target_split() {
        let [closed, round] = rooms();
        // agent 1 arrives on its goal (4, 1) at t = 4, where agent 0 crossing to the
        // right stands then. j = 3; agent 0 can be on (1, 1) at 1 and on (7, 1) at 7,
        // agent 1 on (1, 1) at 7, so x = min(7 + 6 - 3, max(1 + 3, 7 + 3 - 1)) = 9.
        // Without a way round t' is past the limit 9 + 5 + 6; with one it is 11.
        for (g, hi) in [(&closed, 20), (&round, 10)] {
            let (mid, right) = (g.cell_at(4, 1).unwrap(), g.cell_at(7, 1).unwrap());
            let a = row(g, 0..=8);
            let b = row(g, [8, 7, 6, 5, 4]);
            let arrive = Constraint::ArriveAfter { t: 9 };
            let range = Constraint::Range { cell: right, lo: 0, hi };
            for kind in [ConflictKind::Vertex { cell: mid }, ConflictKind::Target { cell: mid }] {
                let c = Conflict { t: 4, a: 0, b: 1, kind };
                assert_eq!(split(g, &c, &[a.clone(), b.clone()]), Some([(0, range), (1, arrive)]));
                // the same with the agents named the other way round
                let c = Conflict { t: 4, a: 1, b: 0, kind };
                assert_eq!(split(g, &c, &[a.clone(), b.clone()]), Some([(1, arrive), (0, range)]));
            }
            // agent 1 arriving after 9: its path is not excluded
            let late = row(g, [8, 8, 8, 8, 8, 8, 8, 7, 6, 5, 4]);
            let c = Conflict { t: 4, a: 0, b: 1, kind: ConflictKind::Vertex { cell: g.cell_at(5, 1).unwrap() } };
            let paths = [row(g, [0, 1, 2, 3, 4, 5, 6, 7, 8]), late];
            assert_eq!(split(g, &c, &paths), None);
        }
    }
}

//! CBS constraints of one agent (docs/design.md section 2): vertex `<v, t>` and edge
//! `<u, v, t>` (no move from u to v arriving at t), the two of target reasoning
//! (docs/design.md section 2.6): a length constraint (the final arrival at the goal is
//! later than `t`) and a vertex constraint over the unbounded range `t..` (never on `v`
//! from `t` on), and the one of corridor reasoning (section 2.7): a vertex constraint
//! over a bounded range `<v, [lo, hi]>`, gathered into a set the low-level search can
//! test in O(1) (a range costs a scan of the ranges on its cell, usually one). A target
//! conflict is resolved with vertex constraints on the resting agent's goal (or, with
//! target reasoning, a length constraint), which the search honours by accepting the
//! goal only after the last constraint on it.

use hashbrown::{HashMap, HashSet};
use mapf_core::Cell;

/// One constraint on one agent.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Constraint {
    /// The agent may not be on `cell` at time `t`.
    Vertex { cell: Cell, t: u32 },
    /// The agent may not move from `from` at `t - 1` to `to` at `t`.
    Edge { from: Cell, to: Cell, t: u32 },
    /// The agent's final arrival at its goal is later than `t`: it may stand on its goal
    /// at `t`, but not rest there for good from `t` or earlier (its path is longer than
    /// `t`). The resting agent's child of a target split.
    ArriveAfter { t: u32 },
    /// The agent may not be on `cell` at any time `>= t`. The crossing agent's child of
    /// a target split; tested without enumerating the times.
    AvoidFrom { cell: Cell, t: u32 },
    /// The agent may not be on `cell` at any time in `lo..=hi`. A child of a corridor
    /// split; tested without enumerating the times.
    Range { cell: Cell, lo: u32, hi: u32 },
}

impl Constraint {
    pub fn time(&self) -> u32 {
        match *self {
            Constraint::Vertex { t, .. }
            | Constraint::Edge { t, .. }
            | Constraint::ArriveAfter { t }
            | Constraint::AvoidFrom { t, .. } => t,
            Constraint::Range { hi, .. } => hi,
        }
    }
}

/// The constraints of one agent in a form the search can query quickly.
#[derive(Clone, Debug, Default)]
pub struct ConstraintSet {
    vertex: HashSet<(u32, u32)>,
    edge: HashSet<(u32, u32, u32)>,
    /// `cell -> [(lo, hi)]`: the times the agent may not be on `cell`, disjoint and
    /// sorted: its [`Constraint::Range`]s, and its [`Constraint::AvoidFrom`]s as
    /// `(t, u32::MAX)`.
    ranges: HashMap<u32, Vec<(u32, u32)>>,
    /// Bit `c` is set when cell `c` has a vertex, range or avoid constraint: most cells
    /// have none, and one bit test spares them the hash probes (sized to the largest
    /// constrained cell, so a cell past its end has none).
    vertex_cells: Vec<u64>,
    /// Bit `c` is set when some edge constraint arrives at cell `c`.
    edge_cells: Vec<u64>,
    /// An [`Constraint::AvoidFrom`] names the agent's own goal: it can never rest there.
    goal_avoided: bool,
    /// Some [`Constraint::AvoidFrom`] closes a cell for good.
    closes_for_good: bool,
    max_t: u32,
    earliest_goal: u32,
}

impl ConstraintSet {
    /// Builds the set for an agent with goal `goal`.
    pub fn new(goal: Cell, constraints: impl IntoIterator<Item = Constraint>) -> ConstraintSet {
        let mut s = ConstraintSet::default();
        s.reset(goal, constraints);
        s
    }

    /// Refills the set in place, keeping its allocations.
    pub fn reset(&mut self, goal: Cell, constraints: impl IntoIterator<Item = Constraint>) {
        self.vertex.clear();
        self.edge.clear();
        self.ranges.clear();
        self.vertex_cells.clear();
        self.edge_cells.clear();
        self.goal_avoided = false;
        self.closes_for_good = false;
        self.max_t = 0;
        self.earliest_goal = 0;
        for c in constraints {
            self.max_t = self.max_t.max(c.time());
            match c {
                Constraint::Vertex { cell, t } => {
                    mark(&mut self.vertex_cells, cell);
                    self.vertex.insert((cell.0, t));
                    if cell == goal {
                        self.earliest_goal = self.earliest_goal.max(t + 1);
                    }
                }
                Constraint::Edge { from, to, t } => {
                    mark(&mut self.edge_cells, to);
                    self.edge.insert((from.0, to.0, t));
                }
                Constraint::ArriveAfter { t } => self.earliest_goal = self.earliest_goal.max(t + 1),
                Constraint::AvoidFrom { cell, t } => {
                    mark(&mut self.vertex_cells, cell);
                    add_range(self.ranges.entry(cell.0).or_default(), t, u32::MAX);
                    self.goal_avoided |= cell == goal;
                    self.closes_for_good = true;
                }
                Constraint::Range { cell, lo, hi } => {
                    if lo > hi {
                        continue;
                    }
                    mark(&mut self.vertex_cells, cell);
                    add_range(self.ranges.entry(cell.0).or_default(), lo, hi);
                    if cell == goal {
                        self.earliest_goal = self.earliest_goal.max(hi + 1);
                    }
                }
            }
        }
    }

    pub fn is_empty(&self) -> bool {
        self.vertex.is_empty() && self.edge.is_empty() && self.ranges.is_empty() && self.earliest_goal == 0
    }

    /// Whether the agent may not be on `cell` at `t`: a vertex constraint at `t`, an
    /// [`Constraint::AvoidFrom`] on `cell` from `t` or earlier, or a
    /// [`Constraint::Range`] on `cell` over `t`.
    #[inline]
    pub fn vertex_blocked(&self, cell: Cell, t: u32) -> bool {
        marked(&self.vertex_cells, cell) && self.vertex_blocked_slow(cell, t)
    }

    /// [`ConstraintSet::vertex_blocked`] on a cell that has constraints.
    #[inline(never)]
    fn vertex_blocked_slow(&self, cell: Cell, t: u32) -> bool {
        self.vertex.contains(&(cell.0, t))
            || self.ranges.get(&cell.0).is_some_and(|r| r.iter().any(|&(lo, hi)| lo <= t && t <= hi))
    }

    /// Whether the agent may end its path on its goal at all: not when it must keep off
    /// its goal from some time on.
    pub fn may_rest(&self) -> bool {
        !self.goal_avoided
    }

    /// Whether some cell is closed to the agent for good (an [`Constraint::AvoidFrom`]):
    /// without one, every cell of the agent's part of the map is open again after
    /// [`ConstraintSet::max_time`], so the goal can always be reached in the end.
    pub fn closes_for_good(&self) -> bool {
        self.closes_for_good
    }

    #[inline]
    pub fn edge_blocked(&self, from: Cell, to: Cell, t: u32) -> bool {
        marked(&self.edge_cells, to) && self.edge.contains(&(from.0, to.0, t))
    }

    /// The latest time any constraint speaks of (0 if none).
    pub fn max_time(&self) -> u32 {
        self.max_t
    }

    /// The first time at which the agent may end its path on its goal: one after the
    /// last vertex constraint on the goal and after every [`Constraint::ArriveAfter`].
    pub fn earliest_goal_time(&self) -> u32 {
        self.earliest_goal
    }

    /// Whether a path that ends on the agent's goal (and rests there from its last step
    /// on) keeps every constraint of the set: no constrained state or move on the way,
    /// the final arrival no earlier than [`ConstraintSet::earliest_goal_time`], and
    /// nothing that keeps the agent off its goal afterwards.
    pub fn admits(&self, path: &[Cell]) -> bool {
        let Some((&goal, _)) = path.split_last() else { return false };
        let end = path.len() as u32 - 1;
        if self.is_empty() {
            return true;
        }
        if !self.may_rest() || end < self.earliest_goal {
            return false;
        }
        // a constraint on the goal after the arrival has raised `earliest_goal` above it
        debug_assert!(!(end + 1..=self.max_t).any(|t| self.vertex_blocked(goal, t)));
        let on_way = path.iter().enumerate().any(|(t, &c)| self.vertex_blocked(c, t as u32));
        let moves = path.windows(2).enumerate().any(|(t, m)| self.edge_blocked(m[0], m[1], t as u32 + 1));
        !on_way && !moves
    }
}

/// Sets `cell`'s bit in `bits`, growing it as needed.
fn mark(bits: &mut Vec<u64>, cell: Cell) {
    let word = cell.idx() / 64;
    if bits.len() <= word {
        bits.resize(word + 1, 0);
    }
    bits[word] |= 1 << (cell.idx() % 64);
}

#[inline(always)]
fn marked(bits: &[u64], cell: Cell) -> bool {
    bits.get(cell.idx() / 64).is_some_and(|w| w & (1 << (cell.idx() % 64)) != 0)
}

/// Adds `lo..=hi` to the disjoint sorted ranges `ranges`, merging those it overlaps or
/// touches.
fn add_range(ranges: &mut Vec<(u32, u32)>, mut lo: u32, mut hi: u32) {
    ranges.retain(|&(l, h)| {
        let apart = h.saturating_add(1) < lo || hi.saturating_add(1) < l;
        if !apart {
            (lo, hi) = (lo.min(l), hi.max(h));
        }
        apart
    });
    let at = ranges.partition_point(|&(l, _)| l < lo);
    ranges.insert(at, (lo, hi));
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn queries_and_goal_time() {
        let goal = Cell(3);
        let s = ConstraintSet::new(
            goal,
            [
                Constraint::Vertex { cell: Cell(1), t: 2 },
                Constraint::Vertex { cell: goal, t: 5 },
                Constraint::Vertex { cell: goal, t: 4 },
                Constraint::Edge { from: Cell(1), to: Cell(2), t: 7 },
            ],
        );
        assert!(s.vertex_blocked(Cell(1), 2));
        assert!(!s.vertex_blocked(Cell(1), 3));
        assert!(s.edge_blocked(Cell(1), Cell(2), 7));
        assert!(!s.edge_blocked(Cell(2), Cell(1), 7));
        assert_eq!(s.earliest_goal_time(), 6);
        assert_eq!(s.max_time(), 7);
        let e = ConstraintSet::new(goal, []);
        assert!(e.is_empty());
        assert_eq!(e.earliest_goal_time(), 0);
    }

    #[test]
    fn a_path_is_admitted_when_it_keeps_every_constraint() {
        let goal = Cell(3);
        let s = ConstraintSet::new(
            goal,
            [
                Constraint::Vertex { cell: Cell(1), t: 1 },
                Constraint::Edge { from: Cell(2), to: Cell(3), t: 4 },
                Constraint::Range { cell: Cell(2), lo: 5, hi: 6 },
            ],
        );
        let c = |ids: &[u32]| ids.iter().map(|&i| Cell(i)).collect::<Vec<_>>();
        assert!(!s.admits(&c(&[0, 1, 2, 3])), "on cell 1 at 1");
        assert!(!s.admits(&c(&[0, 0, 1, 2, 3])), "moves 2 -> 3 arriving at 4");
        assert!(s.admits(&c(&[0, 0, 1, 2, 2, 3])));
        assert!(!s.admits(&c(&[0, 0, 1, 1, 2, 2, 2, 3])), "on cell 2 at 5 and 6");
        assert!(ConstraintSet::new(goal, []).admits(&c(&[3])));
        let late = ConstraintSet::new(goal, [Constraint::Vertex { cell: goal, t: 4 }]);
        assert!(!late.admits(&c(&[0, 1, 2, 3])), "rests on the goal at 4");
        assert!(late.admits(&c(&[0, 1, 2, 2, 2, 3])));
        let away = ConstraintSet::new(goal, [Constraint::AvoidFrom { cell: goal, t: 9 }]);
        assert!(!away.admits(&c(&[0, 1, 2, 3])), "may never rest on its goal");
    }

    #[test]
    fn length_and_range_constraints() {
        let goal = Cell(3);
        let s = ConstraintSet::new(
            goal,
            [
                Constraint::ArriveAfter { t: 6 },
                Constraint::AvoidFrom { cell: Cell(1), t: 9 },
                Constraint::AvoidFrom { cell: Cell(1), t: 4 },
                Constraint::ArriveAfter { t: 2 },
            ],
        );
        assert!(!s.is_empty());
        assert_eq!(s.earliest_goal_time(), 7, "after the later length constraint");
        assert!(!s.vertex_blocked(goal, 6), "a length constraint blocks no cell");
        assert!(!s.vertex_blocked(Cell(1), 3));
        assert!(s.vertex_blocked(Cell(1), 4) && s.vertex_blocked(Cell(1), 9) && s.vertex_blocked(Cell(1), u32::MAX));
        assert!(!s.vertex_blocked(Cell(2), 100));
        assert_eq!(s.max_time(), 9);
        assert!(s.may_rest());
        assert!(!ConstraintSet::new(goal, [Constraint::AvoidFrom { cell: goal, t: 50 }]).may_rest());
        assert!(!ConstraintSet::new(goal, [Constraint::ArriveAfter { t: 0 }]).is_empty());
    }

    #[test]
    fn bounded_range_constraints() {
        let goal = Cell(3);
        let s = ConstraintSet::new(
            goal,
            [
                Constraint::Range { cell: Cell(1), lo: 0, hi: 4 },
                Constraint::Range { cell: Cell(1), lo: 9, hi: 12 },
                Constraint::Range { cell: Cell(1), lo: 5, hi: 6 },
                Constraint::Range { cell: Cell(2), lo: 3, hi: 3 },
            ],
        );
        assert!(!s.is_empty());
        for t in 0..=6 {
            assert!(s.vertex_blocked(Cell(1), t), "t {t}");
        }
        assert!(!s.vertex_blocked(Cell(1), 7) && !s.vertex_blocked(Cell(1), 8));
        assert!(s.vertex_blocked(Cell(1), 9) && s.vertex_blocked(Cell(1), 12));
        assert!(!s.vertex_blocked(Cell(1), 13));
        assert_eq!(s.ranges[&1], vec![(0, 6), (9, 12)], "touching ranges merge");
        assert!(s.vertex_blocked(Cell(2), 3) && !s.vertex_blocked(Cell(2), 2) && !s.vertex_blocked(Cell(2), 4));
        assert_eq!((s.max_time(), s.earliest_goal_time()), (12, 0), "no range on the goal");
        // a range on the goal: the agent rests there only after it
        let g = ConstraintSet::new(goal, [Constraint::Range { cell: goal, lo: 0, hi: 7 }]);
        assert_eq!(g.earliest_goal_time(), 8);
        assert!(g.may_rest());
        // an empty range blocks nothing
        let e = ConstraintSet::new(goal, [Constraint::Range { cell: Cell(1), lo: 5, hi: 4 }]);
        assert!(!e.vertex_blocked(Cell(1), 4) && !e.vertex_blocked(Cell(1), 5));
        let mut merged = vec![(0, 2), (5, 6), (10, 11)];
        add_range(&mut merged, 3, 9);
        assert_eq!(merged, vec![(0, 11)]);
        add_range(&mut merged, 20, u32::MAX);
        add_range(&mut merged, 15, 16);
        assert_eq!(merged, vec![(0, 11), (15, 16), (20, u32::MAX)]);
    }

    #[test]
    fn the_cell_filter_agrees_with_the_constraints() {
        // Random sets over a few cells (some past a word of the filter), every query
        // checked against the constraints themselves.
        let mut next = crate::test_rng(0x9e37_79b9_7f4a_7c15);
        let cells = [0u32, 1, 5, 63, 64, 65, 130, 200];
        let mut set = ConstraintSet::default();
        for _ in 0..200 {
            let cs: Vec<Constraint> = (0..next(6))
                .map(|_| {
                    let cell = Cell(cells[next(cells.len() as u32) as usize]);
                    let t = next(8);
                    match next(4) {
                        0 => Constraint::Vertex { cell, t },
                        1 => Constraint::Edge { from: Cell(cells[next(cells.len() as u32) as usize]), to: cell, t },
                        2 => Constraint::AvoidFrom { cell, t },
                        _ => Constraint::Range { cell, lo: t, hi: t + next(3) },
                    }
                })
                .collect();
            set.reset(Cell(1), cs.iter().copied());
            for &c in &cells {
                for t in 0..12 {
                    let v = cs.iter().any(|k| match *k {
                        Constraint::Vertex { cell, t: u } => cell.0 == c && u == t,
                        Constraint::AvoidFrom { cell, t: u } => cell.0 == c && u <= t,
                        Constraint::Range { cell, lo, hi } => cell.0 == c && lo <= t && t <= hi,
                        _ => false,
                    });
                    assert_eq!(set.vertex_blocked(Cell(c), t), v, "{cs:?}: cell {c} at {t}");
                    for &f in &cells {
                        let e = cs.contains(&Constraint::Edge { from: Cell(f), to: Cell(c), t });
                        assert_eq!(set.edge_blocked(Cell(f), Cell(c), t), e, "{cs:?}: {f} -> {c} at {t}");
                    }
                }
            }
        }
    }
}

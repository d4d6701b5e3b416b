//! Target reasoning (docs/design.md section 2.6; Li, Harabor, Stuckey and Koenig,
//! "Pairwise symmetry reasoning for multi-agent path finding search", 2021, in the
//! bounded-suboptimal form of EECBS): the split of a conflict with an agent that rests
//! on its goal into a length constraint on the resting agent and a range constraint on
//! the other (or, with the guard, every other agent).
//!
//! # The split
//!
//! Let agent `b` rest on its goal `g` from its final arrival `T_b` on, and let agent `a`
//! be on `g` at a time `t >= T_b` (a target conflict, or a vertex conflict on `g` at
//! `t = T_b`, the very step `b` arrives). The children are
//!
//! 1. for `b`: its final arrival is later than `t` ([`Constraint::ArriveAfter`]);
//! 2. for `a`: it is never on `g` at any time `>= t` ([`Constraint::AvoidFrom`]); with
//!    [`Reasoning::target_guard`], the same for every agent but `b` (a *guard* of `g`),
//!    and the expander replans `a` and every other agent whose path is on `g` at `t` or
//!    later ([`crate::Expander::expand`]).
//!
//!
//! # Why it is sound
//!
//! Take any plan that satisfies the node's constraints. Either `b`'s final arrival in it
//! is later than `t`, and the plan satisfies child 1; or it is at `t` or earlier, so `b`
//! stands on `g` at every time from `t` on, and since the plan has no vertex or target
//! conflict no other agent is on `g` at any of those times: the plan satisfies child 2,
//! with or without the guard.
//! So every plan of the node is a plan of a child (the children may share plans: child 2
//! does not bound `b`'s arrival), and no solution is lost. Both children exclude the
//! conflict they split on: in child 1 `b`'s current path, which rests on `g` from `T_b <=
//! t`, is forbidden; in child 2 `a` may not be on `g` at `t`.
//!
//! The plain split puts a vertex constraint `<g, t>` on each agent, and repeats itself
//! when `a` then crosses `g` at `t + 1`, `t + 2`, ...: one split for every time step.
//! Child 2 closes all those times at once (with the guard, for every agent that would
//! cross `g`).
//!
//! # Why the bound holds
//!
//! Each child's constraints only remove paths, so the low-level `f_min` of each agent it
//! replans is a lower bound on that agent's cost in any plan of the child, and the
//! expander keeps `lbs[x] = max(f_min, parent's lbs[x])` and the path's cost `<= w *
//! f_min` as for every split; an agent the guard constrains without replanning keeps its
//! path and bound. So `cost_i <= w * lbs_i` holds in both children, and `LB <= OPT`
//! because the optimal plan lies in one of them.

use crate::conflict::{Conflict, ConflictKind};
use lowlevel::Constraint;
use mapf_core::Cell;

/// Which reasoning the expander applies to its splits ([`crate::Expander::reasoning`]);
/// all off by default, which is plain ECBS's split.
#[derive(Copy, Clone, Debug, Default, PartialEq, Eq)]
pub struct Reasoning {
    /// Split conflicts with a resting agent by [`target_branches`].
    pub target: bool,
    /// Split conflicts of two agents crossing a corridor by
    /// [`crate::corridor::corridor_branches`] (after the target split, when both apply).
    pub corridor: bool,
    /// Split vertex conflicts of two agents crossing a rectangle at right angles by
    /// [`crate::rectangle::rectangle_branches`] (after the target and corridor splits,
    /// when more than one applies).
    pub rectangle: bool,
    /// With `target`: the child that keeps the resting agent on its goal guards the goal
    /// against every other agent, replanning each one that crosses it later, instead of
    /// against the conflict's other agent alone (docs/design.md 2.6).
    pub target_guard: bool,
}

impl Reasoning {
    /// Every reasoning on (the target split without its guard).
    pub const ALL: Reasoning = Reasoning { target: true, corridor: true, rectangle: true, target_guard: false };

    /// The reasonings on in either.
    pub fn or(self, other: Reasoning) -> Reasoning {
        Reasoning {
            target: self.target || other.target,
            corridor: self.corridor || other.corridor,
            rectangle: self.rectangle || other.rectangle,
            target_guard: self.target_guard || other.target_guard,
        }
    }
}

/// The target split of `conflict` among `paths` (agent `x` goes to `goals[x]`), or `None`
/// when neither agent rests on the conflict's cell from the conflict's time or earlier.
/// The first branch is the crossing agent's, the second the resting agent's, as in
/// [`Conflict::branches`].
pub fn target_branches(
    conflict: &Conflict,
    paths: &[impl AsRef<[Cell]>],
    goals: &[Cell],
) -> Option<[(u32, Constraint); 2]> {
    let t = conflict.t;
    let rests_by = |x: u32, cell: Cell| goals[x as usize] == cell && paths[x as usize].as_ref().len() as u32 <= t + 1;
    let (crosser, rester, cell) = match conflict.kind {
        ConflictKind::Target { cell } => (conflict.a, conflict.b, cell),
        ConflictKind::Vertex { cell } if rests_by(conflict.b, cell) => (conflict.a, conflict.b, cell),
        ConflictKind::Vertex { cell } if rests_by(conflict.a, cell) => (conflict.b, conflict.a, cell),
        _ => return None,
    };
    debug_assert!(rests_by(rester, cell), "{conflict:?}: the resting agent does not rest there");
    Some([(crosser, Constraint::AvoidFrom { cell, t }), (rester, Constraint::ArriveAfter { t })])
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p(v: &[u32]) -> Vec<Cell> {
        v.iter().map(|&c| Cell(c)).collect()
    }

    #[test]
    fn target_and_arrival_conflicts_split_by_length_and_range() {
        // agent 1 rests on 1 from t = 1; agent 0 passes at t = 2
        let paths = [p(&[3, 2, 1, 0]), p(&[2, 1])];
        let goals = [Cell(0), Cell(1)];
        let c = Conflict { t: 2, a: 0, b: 1, kind: ConflictKind::Target { cell: Cell(1) } };
        assert_eq!(
            target_branches(&c, &paths, &goals),
            Some([(0, Constraint::AvoidFrom { cell: Cell(1), t: 2 }), (1, Constraint::ArriveAfter { t: 2 })])
        );
        // agent 0 arrives on its goal 1 at t = 1, where agent 1 stands: a vertex conflict
        // whose resting agent is `a`
        let paths = [p(&[0, 1]), p(&[2, 1, 2])];
        let goals = [Cell(1), Cell(2)];
        let v = Conflict { t: 1, a: 0, b: 1, kind: ConflictKind::Vertex { cell: Cell(1) } };
        assert_eq!(
            target_branches(&v, &paths, &goals),
            Some([(1, Constraint::AvoidFrom { cell: Cell(1), t: 1 }), (0, Constraint::ArriveAfter { t: 1 })])
        );
        // a vertex conflict on a goal its agent only passes, and a swap: no target split
        let passing = [p(&[0, 1, 2]), p(&[2, 1, 0])];
        let goals = [Cell(2), Cell(0)];
        let v = Conflict { t: 1, a: 0, b: 1, kind: ConflictKind::Vertex { cell: Cell(1) } };
        assert_eq!(target_branches(&v, &passing, &[Cell(1), Cell(0)]), None, "agent 0 leaves its goal 1");
        assert_eq!(target_branches(&v, &passing, &goals), None);
        let e = Conflict { t: 1, a: 0, b: 1, kind: ConflictKind::Edge { from: Cell(0), to: Cell(1) } };
        assert_eq!(target_branches(&e, &passing, &goals), None);
    }
}

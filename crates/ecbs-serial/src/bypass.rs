//! The bypass admission rule (Boyarski et al. 2015 in the bounded form of EECBS), the
//! one check that both serial bypass ([`crate::Expander::expand`]) and PB-ECBS's
//! parallel bypass apply before adopting a replanned path into a node.

use crate::node::HlNode;
use lowlevel::threshold_of;

/// What [`admit`] decided about a candidate path.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum Admission {
    /// Adopt it: the node's cost becomes `cost`, and its conflicts fall by `fewer_by`
    /// (at least 1).
    Adopt { cost: u64, fewer_by: usize },
    /// The node would leave FOCAL (`cost > floor(w * LB_min)`), or the path would cost
    /// more than `floor(w * lbs[a])`.
    OverBound,
    /// The conflicts would not fall.
    NotFewer,
}

/// Whether a path of cost `path_cost` for `agent`, planned under `node`'s constraints,
/// may replace the agent's path in `node`. `threshold` is `floor(w * LB_min)`;
/// `conflicts` counts the conflicts that change with the path, `(before, after)`, and is
/// called only once both bounds hold.
///
/// Bypass keeps two bounds: the node stays in FOCAL (`cost <= w * LB_min`), and the path
/// stays within w of the node's own bound for `agent`, so that every node keeps
/// `cost_i <= w * lbs_i` for each agent and hence `cost <= w * lb`. Without the second,
/// children inherit a path over its agent's bound and can end with `cost > w * lb`
/// (found by the property tests; see `bypass_keeps_soc_within_w_times_lb`). The node's
/// `lbs[agent]` stays, because its constraints are looser than the child's the path may
/// come from.
pub fn admit(
    node: &HlNode,
    agent: usize,
    path_cost: u64,
    w: f64,
    threshold: u64,
    conflicts: impl FnOnce() -> (usize, usize),
) -> Admission {
    admit_all(node, &[(agent, path_cost)], w, threshold, conflicts)
}

/// [`admit`] for paths of several agents at once, `(agent, path cost)` each (a target
/// split's guard replans more than one): each path within `floor(w * lbs[agent])`, the
/// node's cost with all of them within `threshold`, and fewer conflicts.
pub fn admit_all(
    node: &HlNode,
    paths: &[(usize, u64)],
    w: f64,
    threshold: u64,
    conflicts: impl FnOnce() -> (usize, usize),
) -> Admission {
    let cost = paths.iter().fold(node.cost, |c, &(x, cost_x)| c - (node.paths[x].len() as u64 - 1) + cost_x);
    if cost > threshold || paths.iter().any(|&(x, cost_x)| cost_x > threshold_of(w, node.lbs[x] as u64)) {
        return Admission::OverBound;
    }
    match conflicts() {
        (before, after) if after < before => Admission::Adopt { cost, fewer_by: before - after },
        _ => Admission::NotFewer,
    }
}

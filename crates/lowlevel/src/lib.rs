//! The low level of conflict-based search (docs/design.md sections 2 and 6): per-agent
//! distance tables, constraint sets, the earliest arrival under them (corridor reasoning), the conflict-avoidance table, the space-time focal
//! search, planning agents in parallel batches (PB-ECBS's root), and scratch space kept
//! per thread of a rayon pool.

pub mod arrival;
pub mod batch;
pub mod cat;
pub mod constraints;
pub mod dist;
pub mod focal;
pub mod mdd;
pub mod per_thread;

pub use arrival::{Arrival, ArrivalQuery};
pub use batch::{plan_in_batches, plan_in_batches_settled};
pub use cat::{Cat, SyncedCat};
pub use constraints::{Constraint, ConstraintSet};
pub use dist::{DistTable, UNREACHABLE, build_all, sum_of_distances, table_bytes};
pub use focal::{Counters, Failure, FocalSearch, Found, Query, threshold_of};
pub use mdd::{MddBuilder, MddQuery, Singles};
pub use per_thread::PerThread;

/// The tests' random numbers: `below(n)` in `0..n` from a xorshift generator seeded by
/// `seed` (not 0).
#[cfg(test)]
pub(crate) fn test_rng(mut seed: u64) -> impl FnMut(u32) -> u32 {
    move |n: u32| {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed % n as u64) as u32
    }
}

/// The small map with a few walls that the tests' random constraint sets are drawn on
/// ([`random_constraints`]).
#[cfg(test)]
pub(crate) fn test_map() -> mapf_core::Grid {
    mapf_core::Grid::from_ascii("......\n.@@.@.\n......\n.@....\n...@..")
}

/// The tests' random constraint sets on `grid`: fewer than `most` constraints at times
/// below `times`, vertex, range and edge ones, and with `avoid` also, a third of them,
/// ones that close a cell for good ([`Constraint::AvoidFrom`]).
#[cfg(test)]
pub(crate) fn random_constraints(
    grid: &mapf_core::Grid,
    next: &mut impl FnMut(u32) -> u32,
    (most, times): (u32, u32),
    avoid: bool,
) -> Vec<Constraint> {
    use mapf_core::Cell;
    let cells = grid.num_cells() as u32;
    (0..next(most))
        .map(|_| {
            let cell = Cell(next(cells));
            let t = next(times);
            match next(if avoid { 6 } else { 4 }) {
                0 | 1 => Constraint::Vertex { cell, t },
                2 => Constraint::Range { cell, lo: t, hi: t + next(5) },
                3 => Constraint::Edge { from: cell, to: grid.neighbors(cell).next().unwrap_or(cell), t },
                _ => Constraint::AvoidFrom { cell, t },
            }
        })
        .collect()
}

/// The tests' reference for arrivals: a breadth-first search over every `(cell, t)` with
/// no pruning, the first `t` in `from..=limit` at which the agent can stand on `target`
/// (never entering it from `not_from`).
#[cfg(test)]
pub(crate) fn first_arrival(
    grid: &mapf_core::Grid,
    (start, target): (mapf_core::Cell, mapf_core::Cell),
    cons: &ConstraintSet,
    not_from: Option<mapf_core::Cell>,
    (from, limit): (u32, u32),
) -> Option<u32> {
    if cons.vertex_blocked(start, 0) {
        return None;
    }
    let mut layer = vec![start];
    for t in 0..=limit {
        if t >= from && layer.contains(&target) {
            return Some(t);
        }
        let mut next = Vec::new();
        for &c in &layer {
            for v in std::iter::once(c).chain(grid.neighbors(c)) {
                let closed = cons.vertex_blocked(v, t + 1)
                    || cons.edge_blocked(c, v, t + 1)
                    || (v == target && not_from == Some(c) && v != c);
                if !closed && !next.contains(&v) {
                    next.push(v);
                }
            }
        }
        layer = next;
    }
    None
}

//! PB-ECBS: ECBS with parallel bypass and parallel conflict counting for large instances
//! with sparse interactions (docs/design.md section 4; Guo and Yu, "Targeted Parallelization
//! of Conflict-Based Search for Multi-Robot Path Planning", Alg. 2).
//!
//! This crate holds only coordination. The search is `ecbs_serial::ecbs::run_with`, the
//! one ECBS loop, with [`bypass::ParallelBypass`] as its `BeforeExpand` step: every
//! popped node with at least `alpha` conflicts first goes through bypass rounds, then
//! the normal ECBS step (goal test, split or serial bypass) runs on what is left.
//! PB-EECBS is the same with EECBS's high level (`ecbs_serial::HighLevel::Ees` in
//! `PbConfig::ecbs`): only which node is popped changes.
//!
//! A round:
//! 1. **Choose** ([`select`]): greedily, over the node's conflicts in `(t, a, b)` order
//!    and up to `batch` of them, conflicts with pairwise disjoint agents; for each, the
//!    crosser of a target conflict, else the agent in more conflicts (ties: the smaller
//!    index) is replanned, provided it is not
//!    a conflict partner of another replanned agent and a failure memo (its path when
//!    its last candidate was rejected, compared by pointer) does not block it; else the
//!    partner is tried, or neither.
//! 2. **Search** in parallel: one CAT holds every path of the node except the chosen
//!    agents' (so no agent sees its own old path, and each sees every path it collides
//!    with), frozen and shared read-only by all searches; each search is a low-level
//!    `FocalSearch` under the node's own constraints for that agent (no new
//!    constraint), with the run's `w` and the expander's effort cap, on its worker
//!    thread's long-lived scratch. The same task counts the candidate's conflicts with
//!    the agents not chosen.
//! 3. **Accept** in agent order: a candidate is adopted when the node's cost with it
//!    stays `<= floor(w * LB_min)`, its own cost `<= floor(w * lbs[a])` (the per-agent
//!    invariant of ECBS's bypass), and its exact conflicts (one per pair) with the
//!    current paths, including candidates adopted earlier in the round, are fewer than
//!    the old path's. Each adoption strictly lowers the node's conflict count.
//! 4. **Recount** ([`count`]): all conflicts of the node in parallel over `k` time
//!    windows of equal sweep work, merged to one conflict per pair; equal to the serial
//!    count by construction (checked in debug builds).
//!
//! The phase stops after a round that adopted nothing, when no conflict is worth trying,
//! when the node is conflict-free, or when the deadline or cancel flag says stop. The
//! node's `lbs` and `lb` stay as they are: bypass paths satisfy the node's constraints,
//! so its lower bounds remain valid. The root is planned in parallel batches
//! (`root_batch`), shortest agents first (`root_order`): each agent first by
//! safe-interval search for a path that collides with nobody planned before it
//! (`root_safe`), and failing that by the focal search with `root_effort_cap` (by
//! default the low-level cap); once its table is dense, those searches take a
//! penalized backstop (`root_penalty`).
//!
//! When the search stalls (the fewest conflicts of the popped nodes stop falling), the
//! popped node goes through a *group repair* ([`repair`], after MAPF-LNS2): groups of
//! agents linked by conflicts are replanned one after the other against everybody and
//! kept together when the group's conflicts fall, within the same bounds as a bypass.
//!
//! Every choice is independent of the thread count and of timing, so a run with any
//! number of threads returns the same solution; `threads = 1` runs the same code on one
//! thread. See `docs/pb-ecbs.md` for the design, the measurements and the parameters.

pub mod bypass;
pub mod count;
pub mod repair;
pub mod select;
pub mod solver;

pub use solver::{
    DEFAULT_ALPHA, DEFAULT_BATCH, DEFAULT_GREED, DEFAULT_MIN_YIELD, DEFAULT_REPAIR_GROUP, DEFAULT_REPAIR_PENALTY,
    DEFAULT_REPAIR_WINDOW, DEFAULT_ROOT_BATCH, DEFAULT_ROOT_EFFORT_CAP, DEFAULT_ROOT_ORDER, DEFAULT_ROOT_PENALTY,
    DEFAULT_ROOT_SAFE, PbConfig, PbEcbs, RootOrder, WINDOWS_PER_THREAD,
};

//! The low level of conflict-based search (design.md sections 2 and 8): per-agent
//! distance tables, constraint sets, the conflict-avoidance table and the space-time
//! focal search.

#[cfg(test)]
mod astar;
pub mod batch;
pub mod cat;
pub mod constraints;
pub mod dist;
pub mod focal;
pub mod improve;
pub mod per_thread;
pub mod reserve;
pub mod sipp;

pub use batch::plan_in_batches;
pub use cat::{Cat, SyncedCat};
pub use constraints::{Constraint, ConstraintSet};
pub use dist::{DistTable, UNREACHABLE, build_all, table_bytes};
pub use focal::{Counters, Failure, FocalSearch, Found, Query, threshold_of};
pub use improve::{ImproveConfig, Improving, improve};
pub use per_thread::PerThread;
pub use reserve::{Reservations, Safe};
pub use sipp::Sipp;

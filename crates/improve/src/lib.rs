//! The improvement after the search (`docs/improve.md`): a valid plan's delayed agents
//! are replanned, alone and in groups, against a reservation table of everyone else,
//! and their new paths kept when their costs sum to less. The plan stays valid after
//! every step and its SOC never rises, so the search's bound `SOC <= w * LB` still holds.
//!
//! - [`reserve`]: the reservation table of a valid plan (who is where, when);
//! - [`sipp`]: the safe-interval search that plans one agent on it;
//! - [`replan`]: the replanning loop ([`improve`]) and its limits;
//! - [`neighbours`]: who is replanned together (MAPF-LNS's neighbourhoods), and
//!   `adapt`, the adaptive choice among them;
//! - `round`: groups replanned in parallel rounds and committed in order;
//! - [`improving`]: [`Improving`], any solver followed by the improvement.
//!
//! The space-time A* that the safe-interval search replaced (`astar`) is compiled for
//! the tests only, as their reference.

mod adapt;
#[cfg(test)]
mod astar;
pub mod improving;
pub mod neighbours;
pub mod replan;
pub mod reserve;
mod round;
pub mod sipp;

pub use improving::{ImproveConfig, Improving, estimated_bytes};
pub use neighbours::Generator;
pub use replan::{Limits, Neighbourhoods, Replanning, Setting, improve};
pub use reserve::{Reservations, Safe};
pub use sipp::Sipp;

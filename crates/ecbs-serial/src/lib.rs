//! Serial ECBS (docs/design.md section 2) and its building blocks, public so that the
//! parallel solvers reuse them: conflict detection, the high-level node, the focal
//! queue and EECBS's explicit-estimation queue (`ees`), the expander (split, target, corridor and rectangle reasoning, incremental conflicts, bypass), the shell of a
//! run, and
//! the background freeing of large trees.

pub mod bypass;
pub mod conflict;
pub mod corridor;
pub mod ecbs;
pub mod ees;
pub mod expand;
pub mod heuristic;
pub mod node;
pub mod queue;
pub mod reap;
pub mod reasoning;
pub mod rectangle;
pub mod shell;

pub use bypass::Admission;
pub use conflict::{Conflict, ConflictKind};
pub use ecbs::{BeforeExpand, Ecbs, EcbsConfig, HighLevel, NoHook, PushNode};
pub use ees::EesQueue;
pub use expand::{Expander, Expansion, Join, Problem};
pub use heuristic::HlHeuristic;
pub use node::{ConflictChoice, ConstraintLink, HlNode, SharedPath};
pub use queue::FocalQueue;
pub use reasoning::Reasoning;
pub use shell::Shell;

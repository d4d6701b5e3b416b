//! The MAPF vocabulary (docs/design.md section 1): grid, MovingAI files, instances and their
//! generators, a goal's BFS distance table, paths and solutions, the independent
//! validator, proofs of infeasibility (`feasibility`), solution files, and the `Solver`
//! trait with its `Budget`, `Outcome`, `Stats` and `Handoff`.
//!
//! This crate has no threads, no command-line parsing and no solver.

pub mod dist;
pub mod feasibility;
pub mod generate;
pub mod grid;
pub mod instance;
pub mod movingai;
pub mod progress;
pub mod resident;
pub mod solution;
pub mod solution_file;
pub mod solver;
pub mod stats;
pub mod validate;

pub use grid::{Cell, Grid};
pub use instance::{Endpoint, Instance, InstanceError};
pub use progress::{Phase, Progress};
pub use solution::{Path, Solution, arrival_time, position};
pub use solver::{
    AutoChoice, Budget, GeneratorFigures, Handoff, HandoffSlot, ImproveFigures, Infeasibility, Limit, Outcome,
    PbFigures, PhaseTimes, SolveReport, Solver, Stats, Status, Stop, ThreadStats,
};

/// `1 agent`, `2 agents`: a count of agents in messages and names.
pub fn agents(n: usize) -> String {
    if n == 1 { "1 agent".to_string() } else { format!("{n} agents") }
}

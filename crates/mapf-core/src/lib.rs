//! The MAPF vocabulary (design.md section 1): grid, MovingAI files, instances and their
//! generators, paths and solutions, the independent validator, solution files, and the
//! `Solver` trait with its `Budget`, `Outcome` and `Stats`.
//!
//! This crate has no threads, no command-line parsing and no solver.

pub mod generate;
pub mod grid;
pub mod instance;
pub mod movingai;
pub mod solution;
pub mod solution_file;
pub mod solver;
pub mod validate;

pub use grid::{Cell, Grid};
pub use instance::{Endpoint, Instance, InstanceError};
pub use solution::{Path, Solution, arrival_time, position};
pub use solver::{
    AutoChoice, Budget, Handoff, ImproveFigures, Limit, Outcome, SolveReport, Solver, Stats, Status, Stop, ThreadStats,
};

//! The solver registry: one typed specification of a solver configuration
//! ([`SolverSpec`]) that the command line (clap), the experiment files and the sweep
//! records (serde) all read and write, one [`SolverSpec::build`] that turns it into a
//! solver, and `auto` ([`auto`]), which measures an instance and picks the solver, its
//! rule and its threads for it (`docs/auto.md`).
//!
//! Adding a knob is one field of [`SolverSpec`] (its flag, its file key and its help
//! line), one line in [`SolverSpec::given`] saying which solvers take it, and its use in
//! `build`.

pub mod auto;
pub mod parse;
mod spec;

pub use auto::{Auto, Features, Pick};
pub use spec::{Algo, SolverSpec, SpecError, TUNING};

//! The exit codes of `mapf` and the error type that carries one: every failure the
//! CLI reports is an `anyhow` chain paired with the code the process exits with.

use mapf_core::Status;
use std::fmt;

/// What the process exit code says. The numbers are part of the interface (README,
/// `--help`): scripts and `cargo xtask` branch on them.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum Code {
    /// Solved, or the solution is valid.
    Ok,
    /// A bug: a solver returned an invalid solution, or an unexpected failure.
    Internal,
    /// `mapf validate` found violations or mismatches.
    Invalid,
    /// Bad input: unreadable or malformed files, bad parameters (clap's usage errors
    /// exit with the same code).
    BadInput,
    Timeout,
    Infeasible,
    /// The expansion cap or the memory budget ran out.
    ResourceLimit,
    /// Ctrl-C (SIGINT).
    Interrupted,
    /// SIGTERM (128 + 15, as a shell reports a process it ended).
    Terminated,
}

impl Code {
    pub fn value(self) -> u8 {
        match self {
            Code::Ok => 0,
            Code::Internal | Code::Invalid => 1,
            Code::BadInput => 2,
            Code::Timeout => 3,
            Code::Infeasible => 4,
            Code::ResourceLimit => 5,
            Code::Interrupted => 130,
            Code::Terminated => 143,
        }
    }

    /// The code a solver run ends with.
    pub fn of_status(status: Status) -> Code {
        match status {
            Status::Solved => Code::Ok,
            Status::Timeout => Code::Timeout,
            Status::Infeasible => Code::Infeasible,
            Status::ResourceLimit => Code::ResourceLimit,
            Status::Interrupted => Code::Interrupted,
        }
    }
}

impl From<Code> for std::process::ExitCode {
    fn from(code: Code) -> std::process::ExitCode {
        std::process::ExitCode::from(code.value())
    }
}

/// The exit codes as `--help` shows them.
pub const HELP: &str = "\
Exit codes:
  0    solved (solve), the solution is valid (validate), files written (gen, render)
  1    internal error, or validate found violations
  2    bad input: unreadable or malformed files (file:line: reason), bad parameters
  3    timeout
  4    infeasible: the instance has no solution
  5    resource limit: --max-expansions, --memory-limit-mb, or threads not started
  130  interrupted (Ctrl-C, SIGINT)
  143  terminated (SIGTERM): stopped as by the first Ctrl-C";

/// An error with the code the process exits with.
pub struct Failure {
    pub code: Code,
    pub error: anyhow::Error,
}

impl Failure {
    pub fn new(code: Code, error: impl Into<anyhow::Error>) -> Failure {
        Failure { code, error: error.into() }
    }

    /// A bad-input failure with the message `msg`.
    pub fn input(msg: impl fmt::Display) -> Failure {
        Failure::new(Code::BadInput, anyhow::anyhow!("{msg}"))
    }
}

impl fmt::Debug for Failure {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "Failure({:?}, {:#})", self.code, self.error)
    }
}

pub type CliResult<T> = Result<T, Failure>;

/// Attaches an exit code to any error.
pub trait WithCode<T> {
    fn code(self, code: Code) -> CliResult<T>;

    /// Shorthand for `code(Code::BadInput)`.
    fn bad_input(self) -> CliResult<T>
    where
        Self: Sized,
    {
        self.code(Code::BadInput)
    }
}

impl<T, E: Into<anyhow::Error>> WithCode<T> for Result<T, E> {
    fn code(self, code: Code) -> CliResult<T> {
        self.map_err(|e| Failure::new(code, e))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn codes_are_the_documented_numbers() {
        let cases = [
            (Status::Solved, 0),
            (Status::Timeout, 3),
            (Status::Infeasible, 4),
            (Status::ResourceLimit, 5),
            (Status::Interrupted, 130),
        ];
        for (status, value) in cases {
            assert_eq!(Code::of_status(status).value(), value, "{status}");
            assert!(HELP.contains(&format!("  {value} ")), "{value} is not in the help text");
        }
        assert_eq!((Code::Internal.value(), Code::Invalid.value(), Code::BadInput.value()), (1, 1, 2));
        assert_eq!(Code::Terminated.value(), 143);
        assert!(HELP.contains("  143 "), "143 is not in the help text");
    }
}

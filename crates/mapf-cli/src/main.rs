//! `mapf`: solve MovingAI MAPF instances with bounded-suboptimal conflict-based search,
//! validate solution files, generate instances, and draw plans. Only this binary prints; the
//! solvers report through `SolveReport` (ARCHITECTURE.md: solvers never print).

mod exit;
mod r#gen;
mod load;
mod progress;
mod render;
mod signals;
mod solve;
mod validate;

use clap::{Parser, Subcommand};
use std::process::ExitCode;

/// Bounded-suboptimal multi-agent path finding on MovingAI grids.
#[derive(Parser, Debug)]
#[command(name = "mapf", version, after_long_help = exit::HELP)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Solve an instance (the built-in default one without --map) and check the solution
    #[command(after_long_help = exit::HELP)]
    Solve(Box<solve::SolveArgs>),
    /// Check a LaCAM-format solution file against its instance
    #[command(after_long_help = exit::HELP)]
    Validate(validate::ValidateArgs),
    /// Write generated instances as .map and .scen files
    #[command(after_long_help = exit::HELP)]
    Gen(r#gen::GenArgs),
    /// Draw a solution file: a page that plays it (.html), or a still picture (.png, .svg)
    #[command(after_long_help = exit::HELP)]
    Render(render::RenderArgs),
}

fn main() -> ExitCode {
    // clap exits with 2 on usage errors and with 0 for --help and --version.
    let cli = Cli::parse();
    let result = match &cli.command {
        Command::Solve(args) => solve::run(args),
        Command::Validate(args) => validate::run(args),
        Command::Gen(args) => r#gen::run(args),
        Command::Render(args) => render::run(args),
    };
    match result {
        Ok(code) => code.into(),
        Err(failure) => {
            eprintln!("error: {:#}", failure.error);
            failure.code.into()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::CommandFactory;

    #[test]
    fn the_command_line_is_well_formed() {
        Cli::command().debug_assert();
    }
}

//! `cargo xtask`: the one benchmark harness, experiment sweeps over MovingAI data
//! (micro-benchmarks live in the crates' `benches/`). One module a subcommand; this file
//! only parses the command line and finds the repository.

mod bench_one;
mod child;
mod cluster;
mod sweep;

use anyhow::{Context, Result, bail};
use clap::{Parser, Subcommand};
use std::path::{Path, PathBuf};

#[derive(Debug, Parser)]
#[command(name = "cargo xtask", about = "Experiment sweeps and benchmarks for the MAPF solvers")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Solve one instance and print one JSON line (the child of `sweep run`).
    #[command(hide = true)]
    BenchOne(bench_one::Args),
    /// The paper's experiments from data files: `sweep run NAME`, `merge`, `report`,
    /// `list` (docs/sweeps.md).
    Sweep(sweep::Args),
    /// Install a one-node Slurm on localhost and run `docs/cluster/sweep.slurm` on it:
    /// shards, cancel, resume and the time limit (as root; docs/sweeps.md).
    ClusterTest(cluster::Args),
}

fn main() -> Result<()> {
    match Cli::parse().command {
        Command::BenchOne(args) => bench_one::run(args),
        Command::Sweep(args) => sweep::run(args),
        Command::ClusterTest(args) => cluster::run(args),
    }
}

/// The workspace root: the parent of `xtask/`.
pub fn repo_root() -> PathBuf {
    let xtask = Path::new(env!("CARGO_MANIFEST_DIR"));
    xtask.parent().unwrap_or(xtask).to_path_buf()
}

/// The environment variable naming the benchmark folder when `--bench-dir` is not given
/// (for instance the full MovingAI set).
pub const BENCH_DIR_VAR: &str = "MAPF_BENCHMARKS";

/// The benchmark folder: `given` (`--bench-dir`), else `$MAPF_BENCHMARKS`, else the
/// files vendored in `<root>/data/benchmarks` (data/benchmarks/README.md).
pub fn bench_dir(given: Option<&Path>) -> Result<PathBuf> {
    let from_env = std::env::var_os(BENCH_DIR_VAR).filter(|v| !v.is_empty()).map(PathBuf::from);
    let (dir, how) = match (given, from_env) {
        (Some(d), _) => (d.to_path_buf(), "--bench-dir"),
        (None, Some(d)) => (d, BENCH_DIR_VAR),
        (None, None) => (repo_root().join("data").join("benchmarks"), "the default, data/benchmarks"),
    };
    if !dir.join("maps").is_dir() || !dir.join("scens").is_dir() {
        bail!(
            "benchmark data not found: {} ({how}) should hold the MovingAI maps/ and scens/ folders; \
             pass --bench-dir DIR or set {BENCH_DIR_VAR}=DIR to use another folder, such as the full MovingAI set",
            dir.display()
        );
    }
    dir.canonicalize().with_context(|| format!("cannot resolve {}", dir.display()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::CommandFactory;

    #[test]
    fn command_line_is_well_formed() {
        Cli::command().debug_assert();
    }

    #[test]
    fn a_child_takes_exactly_one_source() {
        let spec = r#"--time-limit 1 --spec {"algo":"ecbs"}"#;
        let parse = |args: &str| Cli::try_parse_from(format!("xtask bench-one {args} {spec}").split_whitespace());
        assert!(parse("--corner 100 --seed 1").is_ok());
        assert!(parse("--corner 100").is_err());
        assert!(parse("--seed 1 --map m --scen s --agents 3").is_err());
        assert!(parse("--corner 100 --seed 1 --map m").is_err());
        assert!(parse("--corner 100 --seed 1 --agents 5").is_err());
        assert!(parse("--map m --scen s --agents 3").is_ok());
        assert!(parse("--map m --scen s --random-seed 2 --agents 3").is_err());
        assert!(parse("--map m --agents 3").is_err());
        assert!(parse("--map m --scen s").is_err());
    }
}

//! `cargo xtask bench-dp`: serial ECBS against DP-ECBS (design.md sections 3, 5 and 6;
//! issue 3) on the dense instances, random-32-32-20 at 300 to 400 agents and the 60x60
//! corner rearrangement at 900 to 1100. Every (instance, solver) run is a child process; the figures
//! are per (point, solver): success rate, mean time with failures at the limit, SOC / LB
//! over the instances all solvers solved, and high-level expansions per second, with
//! per-thread idle time and traffic of the DP runs and the issue's targets.

pub mod aggregate;
pub mod points;
pub mod report;

use crate::bench_one::{Algo, Rule};
use crate::runner::{self, CommonArgs, Runner};
use aggregate::{RunResult, summarize};
use anyhow::{Result, bail};
use report::PointResult;
use std::io::Write;

/// One solver of the comparison.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub struct SolverSpec {
    pub name: &'static str,
    pub algo: Algo,
}

/// The serial baseline's name.
pub const SERIAL: &str = "ecbs";

/// The solvers, in run order: serial ECBS, DP-ECBS at 1 thread (the rule does not matter
/// there), DP-ECBS at 2 threads with each of the paper's distribution rules, and the
/// portfolio rule.
pub const SOLVERS: [SolverSpec; 5] = [
    SolverSpec { name: SERIAL, algo: Algo::Ecbs },
    SolverSpec { name: "dp-1", algo: Algo::DpEcbs { threads: 1, distribution: Rule::Random } },
    SolverSpec { name: "dp-random", algo: Algo::DpEcbs { threads: 2, distribution: Rule::Random } },
    SolverSpec { name: "dp-det", algo: Algo::DpEcbs { threads: 2, distribution: Rule::Deterministic } },
    SolverSpec { name: "dp-portfolio", algo: Algo::DpEcbs { threads: 2, distribution: Rule::Portfolio } },
];

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Instances per point: the first N scenarios (`random-1` ...) or seeds (0 ...).
    #[arg(long, value_name = "N", default_value_t = points::MAX_INSTANCES)]
    instances: usize,
    /// Run only the instances matching NAME (`corner:1000`, `random-32-32-20:300`,
    /// `random-1`, `:400`, `seed 3`); may be given more than once.
    #[arg(long, value_name = "NAME")]
    only: Vec<String>,
    /// Run only this solver (`ecbs`, `dp-1`, `dp-random`, `dp-det`); may be given more
    /// than once.
    #[arg(long, value_name = "SOLVER")]
    solver: Vec<String>,
    #[command(flatten)]
    common: CommonArgs,
}

/// The solvers named by `--solver` (all when none is), in [`SOLVERS`] order.
fn select_solvers(names: &[String]) -> Result<Vec<SolverSpec>> {
    if let Some(bad) = names.iter().find(|n| !SOLVERS.iter().any(|s| s.name == n.as_str())) {
        let all: Vec<&str> = SOLVERS.iter().map(|s| s.name).collect();
        bail!("unknown --solver {bad}; the solvers are {}", all.join(", "));
    }
    Ok(SOLVERS.into_iter().filter(|s| names.is_empty() || names.iter().any(|n| n == s.name)).collect())
}

pub fn run(args: Args) -> Result<()> {
    let base = args.common.config.resolve()?;
    let solvers = select_solvers(&args.solver)?;
    let chosen = points::select(&args.only, args.instances)?;
    let bench_dir = crate::bench_dir(args.common.bench_dir.as_deref())?;
    let all: Vec<_> = chosen.iter().flat_map(|(_, e)| e.iter().copied()).collect();
    let mut runner = Runner::new(bench_dir, &all, args.common.json.as_deref())?;
    let total = all.len() * solvers.len();
    eprintln!(
        "bench-dp: {total} runs ({} instances x {} solvers), at most about {:.0} min",
        all.len(),
        solvers.len(),
        total as f64 * base.time_limit_s / 60.0
    );
    let names: Vec<&'static str> = solvers.iter().map(|s| s.name).collect();
    let mut results = Vec::with_capacity(chosen.len());
    let mut rows = Vec::with_capacity(total);
    let mut step = 0;
    for (point, entries) in &chosen {
        let mut runs = Vec::with_capacity(entries.len() * solvers.len());
        // Interleaved, so drift of the machine touches every solver alike.
        for entry in entries {
            for s in &solvers {
                step += 1;
                let config = crate::bench_one::RunConfig { algo: s.algo, ..base };
                let row = runner.run(entry, s.name, &config, step, total)?;
                runs.push(RunResult::of(s.name, &row));
                rows.push((s.name, row));
            }
        }
        let summary = summarize(&runs, &names, base.time_limit_s);
        results.push(PointResult { point: *point, runs, summary });
    }
    let dp2: Vec<&str> = solvers
        .iter()
        .filter(|s| matches!(s.algo, Algo::DpEcbs { threads, .. } if threads > 1))
        .map(|s| s.name)
        .collect();
    let dp_all: Vec<&str> = solvers.iter().filter(|s| s.algo != Algo::Ecbs).map(|s| s.name).collect();
    let mut out = std::io::stdout().lock();
    writeln!(out, "\nbench-dp: {}; {}", base.describe(), runner.env.describe())?;
    writeln!(
        out,
        "success and mean time over all runs of a point (a failure counts at the {} s limit); \
         SOC/LB: mean over the `common` instances of the point that ALL solvers solved; \
         HL/s: total high-level expansions / total time over all runs of the point, solved or not; \
         ratio: against {SERIAL}\n",
        base.time_limit_s
    )?;
    write!(out, "{}", report::main_table(&results, SERIAL))?;
    if !dp_all.is_empty() {
        writeln!(out, "\nDP-ECBS per thread, means per run (idle: blocked waiting for work, % of the run)\n")?;
        write!(out, "{}", report::thread_table(&results, &dp_all))?;
    }
    let refs = report::reference_lines(&results);
    if !refs.is_empty() {
        writeln!(out, "\nEECBS (plain ECBS, w = 2, the 2-core machine; xtask/src/reference.rs)")?;
        for l in refs {
            writeln!(out, "  {l}")?;
        }
    }
    let targets = report::target_lines(&results, &dp2, SERIAL);
    if !targets.is_empty() {
        writeln!(out, "\nissue 3 targets (DP-ECBS at 2 threads against serial ECBS)")?;
        for l in targets {
            writeln!(out, "  {l}")?;
        }
    }
    runner::report_failures(&mut out, rows.iter().map(|(s, r)| (*s, r)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn solvers_of_issue_3() {
        let names: Vec<&str> = SOLVERS.iter().map(|s| s.name).collect();
        assert_eq!(names, ["ecbs", "dp-1", "dp-random", "dp-det", "dp-portfolio"]);
        assert_eq!(SOLVERS[1].algo, Algo::DpEcbs { threads: 1, distribution: Rule::Random });
        assert_eq!(SOLVERS[3].algo, Algo::DpEcbs { threads: 2, distribution: Rule::Deterministic });
        assert_eq!(SOLVERS[4].algo, Algo::DpEcbs { threads: 2, distribution: Rule::Portfolio });
        assert_eq!(select_solvers(&[]).unwrap(), SOLVERS);
        let two = select_solvers(&["dp-det".into(), "ecbs".into()]).unwrap();
        assert_eq!(two.iter().map(|s| s.name).collect::<Vec<_>>(), ["ecbs", "dp-det"]);
        let err = select_solvers(&["pb-ecbs".into()]).unwrap_err().to_string();
        assert!(err.contains("dp-random"), "{err}");
    }
}

//! What every benchmark subcommand does around one run: check the data, start the child
//! (`xtask bench-one`, through [`crate::bench_ecbs::child`]), print progress, append the
//! run's JSON line, and at the end list the runs that failed loudly (invalid plan, crash,
//! kill) and turn them into a non-zero exit.

use crate::bench_ecbs::child::{self, ChildOutcome};
use crate::bench_ecbs::sets::{Entry, Source};
use crate::bench_ecbs::table::Row;
use crate::bench_one::{ConfigArgs, RunConfig, Validation};
use anyhow::{Context, Result, bail};
use serde::Serialize;
use std::fs::File;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, SystemTime};

/// The options of every benchmark command.
#[derive(Debug, clap::Args)]
pub struct CommonArgs {
    /// Append one JSON line per run to this file.
    #[arg(long, value_name = "FILE")]
    pub json: Option<PathBuf>,
    /// The benchmark data (default: `<repo>/../shared/benchmarks`).
    #[arg(long, value_name = "DIR")]
    pub bench_dir: Option<PathBuf>,
    #[command(flatten)]
    pub config: ConfigArgs,
}

/// How long past its time limit a child may run before it is killed.
const KILL_GRACE: Duration = Duration::from_secs(30);

/// One line of a `--json` file.
#[derive(Debug, Serialize)]
struct JsonRecord<'a> {
    instance: String,
    label: String,
    map: &'a str,
    scen: Option<&'a str>,
    seed: Option<u64>,
    agents: usize,
    /// The solver's name in the table (`ecbs`, `dp-random`, ...).
    solver: &'a str,
    config: &'a RunConfig,
    /// The table's status: the solver's, or INVALID / KILLED / CRASHED / OOM?.
    status: String,
    problem: Option<String>,
    stats: Option<&'a mapf_core::Stats>,
    validation: Option<&'a Validation>,
    load_ms: Option<f64>,
    peak_rss_kb: Option<u64>,
    git_rev: Option<&'a str>,
    git_dirty: Option<bool>,
    nproc: usize,
    unix_time: u64,
}

/// Facts about the machine and the tree, recorded with every run (of the benchmarks and
/// of `sweep`).
#[derive(Clone, Debug, Default)]
pub struct Environment {
    pub git_rev: Option<String>,
    pub git_dirty: Option<bool>,
    pub nproc: usize,
    pub host: Option<String>,
}

impl Environment {
    pub fn probe(root: &Path) -> Environment {
        let git = |args: &[&str]| -> Option<String> {
            let out = Command::new("git").arg("-C").arg(root).args(args).output().ok()?;
            out.status.success().then(|| String::from_utf8_lossy(&out.stdout).trim().to_string())
        };
        let host = std::env::var("HOSTNAME")
            .ok()
            .or_else(|| std::fs::read_to_string("/etc/hostname").ok())
            .map(|h| h.trim().to_string())
            .filter(|h| !h.is_empty());
        Environment {
            git_rev: git(&["rev-parse", "--short", "HEAD"]).filter(|s| !s.is_empty()),
            git_dirty: git(&["status", "--porcelain", "--untracked-files=no"]).map(|s| !s.is_empty()),
            nproc: std::thread::available_parallelism().map_or(1, |n| n.get()),
            host,
        }
    }

    /// `2 cores, rev abc1234 (uncommitted changes)`.
    pub fn describe(&self) -> String {
        let rev = self.git_rev.as_deref().unwrap_or("unknown revision");
        let dirty = if self.git_dirty == Some(true) { " (uncommitted changes)" } else { "" };
        format!("{} cores, rev {rev}{dirty}", self.nproc)
    }
}

/// Runs benchmark children one at a time and records each run.
#[derive(Debug)]
pub struct Runner {
    exe: PathBuf,
    bench_dir: PathBuf,
    pub env: Environment,
    json: Option<File>,
}

impl Runner {
    /// Checks that the files of every entry exist under `bench_dir`, and opens `json`
    /// for appending.
    pub fn new(bench_dir: PathBuf, entries: &[Entry], json: Option<&Path>) -> Result<Runner> {
        let missing: Vec<String> = entries
            .iter()
            .flat_map(|e| e.files(&bench_dir))
            .filter(|f| !f.is_file())
            .map(|f| f.display().to_string())
            .collect();
        if !missing.is_empty() {
            bail!("benchmark files missing: {}", missing.join(", "));
        }
        let exe = std::env::current_exe().context("cannot find the xtask executable to run children")?;
        let json = match json {
            None => None,
            Some(p) => Some(
                std::fs::OpenOptions::new()
                    .create(true)
                    .append(true)
                    .open(p)
                    .with_context(|| format!("cannot open {} for appending", p.display()))?,
            ),
        };
        Ok(Runner { exe, bench_dir, env: Environment::probe(&crate::repo_root()), json })
    }

    /// Runs `entry` with `config` in a child, printing progress (`step` of `total`) to
    /// standard error, and appends the run's JSON line.
    pub fn run(&mut self, entry: &Entry, solver: &str, config: &RunConfig, step: usize, total: usize) -> Result<Row> {
        eprintln!("[{step}/{total}] {solver} {} {} agents ...", entry.label(), entry.agents);
        let kill_after = Duration::from_secs_f64(config.time_limit_s) + KILL_GRACE;
        let outcome = child::run_child(&self.exe, &child::child_args(entry, &self.bench_dir, config), kill_after, None);
        let row = Row { entry: *entry, outcome };
        eprintln!("      {}", summary(&row));
        if let Some(file) = self.json.as_mut() {
            let line = serde_json::to_string(&record(&row, solver, config, &self.env))?;
            writeln!(file, "{line}").context("cannot write the JSON file")?;
        }
        Ok(row)
    }
}

/// Prints a `!!` line for each failed run (`(solver, row)`) and returns an error if
/// there was any.
pub fn report_failures<'a>(out: &mut impl Write, runs: impl IntoIterator<Item = (&'a str, &'a Row)>) -> Result<()> {
    let (mut failed, mut all) = (0, 0);
    for (solver, r) in runs {
        all += 1;
        if r.is_failure() {
            failed += 1;
            let (label, k, status) = (r.entry.label(), r.entry.agents, r.status());
            writeln!(out, "!! {solver} {label} {k} agents: {status}: {}", r.problem().unwrap_or_default())?;
        }
    }
    out.flush()?;
    if failed > 0 {
        bail!("{failed} of {all} runs failed (see the rows marked in capitals)");
    }
    Ok(())
}

/// The progress line after a run.
fn summary(row: &Row) -> String {
    match &row.outcome {
        ChildOutcome::Report(r) => {
            let s = &r.stats;
            let status = row.status();
            format!("{status} in {:.2} s, {} HL / {} LL expansions", s.runtime_ms / 1e3, s.hl_expanded, s.ll_expanded)
        }
        _ => format!("{}: {}", row.status(), row.problem().unwrap_or_default()),
    }
}

fn record<'a>(row: &'a Row, solver: &'a str, config: &'a RunConfig, env: &'a Environment) -> JsonRecord<'a> {
    let e: &Entry = &row.entry;
    let report = match &row.outcome {
        ChildOutcome::Report(r) => Some(r),
        _ => None,
    };
    let (scen, seed) = match e.source {
        Source::Scenario(s) => (Some(s), None),
        Source::Random { seed } | Source::Corner { seed } => (None, Some(seed)),
    };
    JsonRecord {
        instance: e.id(),
        label: e.label(),
        map: e.map,
        scen,
        seed,
        agents: e.agents,
        solver,
        config,
        status: row.status(),
        problem: row.problem(),
        stats: report.map(|r| &r.stats),
        validation: report.map(|r| &r.validation),
        load_ms: report.map(|r| r.load_ms),
        peak_rss_kb: row.peak_rss_kb(),
        git_rev: env.git_rev.as_deref(),
        git_dirty: env.git_dirty,
        nproc: env.nproc,
        unix_time: SystemTime::now().duration_since(SystemTime::UNIX_EPOCH).map_or(0, |d| d.as_secs()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bench_ecbs::sets::{Set, entries};
    use crate::bench_one::{Algo, ChildReport};
    use mapf_core::{Stats, Status};

    fn config() -> RunConfig {
        RunConfig { algo: Algo::Ecbs, w: 2.0, bypass: true, ll_effort_cap: None, time_limit_s: 60.0, improve_s: 0.0 }
    }

    fn solved_row(entry: Entry, validation: Validation) -> Row {
        let stats = Stats { status: Some(Status::Solved), agents: 500, soc: Some(10), lb: Some(9), ..Stats::default() };
        let report = ChildReport { instance: "w".into(), load_ms: 2.0, stats, validation, peak_rss_kb: Some(4096) };
        Row { entry, outcome: ChildOutcome::Report(Box::new(report)) }
    }

    #[test]
    fn json_record_carries_config_stats_and_environment() {
        let entry = entries(Set::Quick)[2];
        let row = solved_row(entry, Validation::Valid);
        let env = Environment { git_rev: Some("abc1234".into()), git_dirty: Some(false), nproc: 2, host: None };
        let v: serde_json::Value = serde_json::to_value(record(&row, "ecbs", &config(), &env)).unwrap();
        assert_eq!(v["instance"], "warehouse-20-40-10-2-2-10000agents-1:500");
        assert_eq!(v["scen"], "warehouse-20-40-10-2-2-10000agents-1.scen");
        assert_eq!(v["agents"], 500);
        assert_eq!(v["solver"], "ecbs");
        assert_eq!(v["config"]["ll_effort_cap"], serde_json::Value::Null);
        assert_eq!(v["config"]["bypass"], true);
        assert_eq!(v["config"]["algo"]["name"], "ecbs");
        assert_eq!(v["stats"]["soc"], 10);
        assert_eq!(v["status"], "solved");
        assert_eq!(v["validation"]["verdict"], "valid");
        assert_eq!(v["peak_rss_kb"], 4096);
        assert_eq!(v["git_rev"], "abc1234");
        assert_eq!(v["nproc"], 2);
        let killed = Row { entry, outcome: ChildOutcome::Killed { after_s: 91.0, peak_rss_kb: None } };
        let v = serde_json::to_value(record(&killed, "ecbs", &config(), &env)).unwrap();
        assert_eq!(v["status"], "KILLED");
        assert_eq!(v["stats"], serde_json::Value::Null);
        let corner = solved_row(Entry::corner(100, 4), Validation::Valid);
        let v = serde_json::to_value(record(&corner, "dp-det", &config(), &env)).unwrap();
        assert_eq!(
            (&v["scen"], &v["seed"], &v["map"]),
            (&serde_json::Value::Null, &serde_json::json!(4), &"corner-60-60".into())
        );
    }

    #[test]
    fn failures_are_listed_and_fail_the_command() {
        let ok = solved_row(entries(Set::Quick)[0], Validation::Valid);
        let bad = solved_row(Entry::corner(100, 1), Validation::Invalid { message: "edge conflict".into() });
        let mut out = Vec::new();
        assert!(report_failures(&mut out, [("ecbs", &ok)]).is_ok());
        assert!(out.is_empty());
        let err = report_failures(&mut out, [("ecbs", &ok), ("dp-det", &bad)]).unwrap_err().to_string();
        assert_eq!(err, "1 of 2 runs failed (see the rows marked in capitals)");
        let text = String::from_utf8(out).unwrap();
        assert_eq!(text, "!! dp-det corner-60-60 seed 1 100 agents: INVALID: edge conflict\n");
    }
}

//! `xtask bench-one` (hidden): the child process of `sweep run`. It loads one instance (a
//! MovingAI scenario, a seeded random instance, or the generated 60x60 corner
//! rearrangement), solves it with the solver a [`SolverSpec`] names, validates the
//! solution and its bound, and prints one JSON line: the solver's stats, the validation
//! verdict and the process's peak RSS. Running each instance in its own process measures
//! memory per instance and keeps one instance's heap from affecting the next.

use anyhow::{Context, Result, bail};
use lowlevel::threshold_of;
use mapf_core::{Budget, Instance, Stats, generate, movingai, validate};
use mapf_solvers::SolverSpec;
use serde::{Deserialize, Serialize};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::{Duration, Instant};

#[derive(Debug, clap::Args)]
#[command(group(clap::ArgGroup::new("source").required(true).args(["scen", "random_seed", "corner"])))]
pub struct Args {
    /// The MovingAI map (not with `--corner`, whose map is generated).
    #[arg(long, required_unless_present = "corner", conflicts_with = "corner")]
    map: Option<PathBuf>,
    /// The scenario; the instance is its first `--agents` rows.
    #[arg(long)]
    scen: Option<PathBuf>,
    /// Instead of a scenario: uniformly random starts and goals with this seed.
    #[arg(long)]
    random_seed: Option<u64>,
    /// Instead of a map: the 60x60 corner rearrangement with K agents
    /// (`mapf_core::generate::corner_instance`), seeded by `--seed`.
    #[arg(long, value_name = "K", requires = "seed")]
    corner: Option<usize>,
    /// The seed of the `--corner` instance.
    #[arg(long, conflicts_with_all = ["scen", "random_seed"])]
    seed: Option<u64>,
    /// How many agents (with `--scen` or `--random-seed`).
    #[arg(long, required_unless_present = "corner", conflicts_with = "corner")]
    agents: Option<usize>,
    /// The solver, as the JSON of a [`SolverSpec`] (what records hold).
    #[arg(long, value_name = "JSON", value_parser = parse_spec)]
    spec: SolverSpec,
    /// Time limit in seconds.
    #[arg(long, value_name = "SECONDS")]
    time_limit: f64,
    /// End at once when standard input closes: the sweep that started this run holds it
    /// open, so the sweep's end, even by SIGKILL, ends the run too.
    #[arg(long, hide = true)]
    watch_parent: bool,
}

fn parse_spec(s: &str) -> std::result::Result<SolverSpec, String> {
    let spec: SolverSpec = serde_json::from_str(s).map_err(|e| e.to_string())?;
    spec.check().map_err(|e| e.to_string())?;
    Ok(spec)
}

/// A child's arguments that pick its solver and time limit.
pub fn spec_args(spec: &SolverSpec, time_limit_s: f64) -> Vec<String> {
    let json = match serde_json::to_string(spec) {
        Ok(j) => j,
        Err(e) => unreachable!("a specification serializes: {e}"),
    };
    vec!["--spec".into(), json, "--time-limit".into(), time_limit_s.to_string()]
}

/// Whether the returned plan passed the validator and its bound.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "verdict", rename_all = "snake_case")]
pub enum Validation {
    Valid,
    /// No plan came back (timeout, infeasible, ...): nothing to check.
    NotSolved,
    Invalid {
        message: String,
    },
}

/// The child's one line of output.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ChildReport {
    pub instance: String,
    pub load_ms: f64,
    pub stats: Stats,
    pub validation: Validation,
    /// `VmHWM` of the child at the end of the run, in kB.
    pub peak_rss_kb: Option<u64>,
    /// The agents' start-goal distances summed, for a solved run (worked out after the
    /// run and its peak resident size).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sum_dist: Option<u64>,
}

/// The exit code of a `--watch-parent` run whose sweep has ended: nobody reads it.
pub const ORPHANED: i32 = 70;

pub fn run(args: Args) -> Result<()> {
    if !(args.time_limit > 0.0 && args.time_limit.is_finite()) {
        bail!("--time-limit must be a positive number of seconds, not {}", args.time_limit);
    }
    if args.watch_parent {
        std::thread::spawn(|| {
            let _ = std::io::copy(&mut std::io::stdin().lock(), &mut std::io::sink());
            std::process::exit(ORPHANED);
        });
    }
    let t = Instant::now();
    let instance = load(&args)?;
    let load_ms = t.elapsed().as_secs_f64() * 1e3;
    let mut solver = args.spec.build()?;
    let budget = Budget::unlimited().with_time_limit(Duration::from_secs_f64(args.time_limit));
    let report = solver.solve(&instance, &budget);
    let validation = match report.outcome.solution() {
        None => Validation::NotSolved,
        Some(solution) => match validate::check(&instance, solution) {
            Err(e) => Validation::Invalid { message: e.to_string() },
            Ok(()) => check_bound(&report.stats, args.spec.w),
        },
    };
    let out = ChildReport {
        instance: instance.name.clone(),
        load_ms,
        peak_rss_kb: read_peak_rss_kb(Path::new("/proc/self/status")),
        // after the peak resident size is read; the improvement's figure when it has one
        sum_dist: match report.stats.improve.as_ref().map(|i| i.sum_dist) {
            _ if validation != Validation::Valid => None,
            Some(d) if d > 0 => Some(d),
            _ => lowlevel::sum_of_distances(&instance.grid, &instance.starts, &instance.goals),
        },
        stats: report.stats,
        validation,
    };
    let mut stdout = std::io::stdout().lock();
    writeln!(stdout, "{}", serde_json::to_string(&out)?)?;
    stdout.flush()?;
    if let Validation::Invalid { message } = &out.validation {
        bail!("INVALID SOLUTION for {}: {message}", out.instance);
    }
    Ok(())
}

fn load(args: &Args) -> Result<Instance> {
    if let (Some(k), Some(seed)) = (args.corner, args.seed) {
        return Source::Corner { seed }.load(k);
    }
    let (Some(map), Some(agents)) = (&args.map, args.agents) else { bail!("give --map and --agents, or --corner") };
    match (&args.scen, args.random_seed) {
        (Some(scen), _) => Source::Scen { map, scen }.load(agents),
        (None, Some(seed)) => Source::Random { map, seed }.load(agents),
        (None, None) => bail!("give --scen, --random-seed or --corner"),
    }
}

/// Where a run's instance comes from, with its files' paths: what a child's command line
/// names ([`Source::args`]) and what it loads ([`Source::load`]). The benchmarks and the
/// sweeps both build their children's sources through it.
#[derive(Copy, Clone, Debug)]
pub enum Source<'a> {
    /// The first K rows of a MovingAI scenario.
    Scen { map: &'a Path, scen: &'a Path },
    /// `generate::random_instance` on the map with this seed.
    Random { map: &'a Path, seed: u64 },
    /// `generate::corner_instance` with this seed.
    Corner { seed: u64 },
}

impl Source<'_> {
    /// The child's arguments for this source with `agents` agents.
    pub fn args(self, agents: usize) -> Vec<String> {
        let path = |p: &Path| p.to_string_lossy().into_owned();
        let k = agents.to_string();
        match self {
            Source::Scen { map, scen } => {
                vec!["--map".into(), path(map), "--scen".into(), path(scen), "--agents".into(), k]
            }
            Source::Random { map, seed } => {
                vec!["--map".into(), path(map), "--random-seed".into(), seed.to_string(), "--agents".into(), k]
            }
            Source::Corner { seed } => vec!["--corner".into(), k, "--seed".into(), seed.to_string()],
        }
    }

    /// Loads (or generates) the instance with `agents` agents.
    pub fn load(self, agents: usize) -> Result<Instance> {
        match self {
            Source::Scen { map, scen } => movingai::load_instance(map, scen, agents)
                .with_context(|| format!("loading {agents} agents of {}", scen.display())),
            Source::Random { map, seed } => {
                let grid = movingai::read_map(map)?;
                let name = map.file_name().map_or(String::new(), |n| n.to_string_lossy().into_owned());
                generate::random_instance(Arc::new(grid), &name, agents, seed)
                    .with_context(|| format!("generating {agents} random agents on {}", map.display()))
            }
            Source::Corner { seed } => generate::corner_instance(agents, seed)
                .with_context(|| format!("generating the corner instance with {agents} agents, seed {seed}")),
        }
    }
}

/// A solved run must certify `soc <= w * lb`.
fn check_bound(stats: &Stats, w: f64) -> Validation {
    match (stats.soc, stats.lb) {
        (Some(soc), Some(lb)) if soc <= threshold_of(w, lb) => Validation::Valid,
        (soc, lb) => Validation::Invalid { message: format!("bound not met: SOC {soc:?}, LB {lb:?}, w = {w}") },
    }
}

/// The peak resident set size (`VmHWM`) in a `/proc/<pid>/status` file, in kB.
pub fn read_peak_rss_kb(status_file: &Path) -> Option<u64> {
    parse_vm_hwm(&std::fs::read_to_string(status_file).ok()?)
}

/// `VmHWM` from the text of a `/proc/<pid>/status` file, in kB.
pub fn parse_vm_hwm(status: &str) -> Option<u64> {
    let line = status.lines().find_map(|l| l.strip_prefix("VmHWM:"))?;
    let mut parts = line.split_whitespace();
    let value: u64 = parts.next()?.parse().ok()?;
    match parts.next() {
        Some("kB") | None => Some(value),
        Some(_) => None,
    }
}

/// The report in a child's standard output: its last line that is a JSON object.
pub fn parse_report(stdout: &str) -> Result<ChildReport> {
    let line =
        stdout.lines().rev().map(str::trim).find(|l| l.starts_with('{')).context("the child printed no JSON report")?;
    serde_json::from_str(line).context("the child's JSON report does not parse")
}

#[cfg(test)]
mod tests {
    use super::*;
    use mapf_core::Status;

    const STATUS: &str = "Name:\txtask\nUmask:\t0022\nState:\tR (running)\nVmPeak:\t  912340 kB\n\
                          VmSize:\t  900000 kB\nVmHWM:\t  123456 kB\nVmRSS:\t  120000 kB\nThreads:\t3\n";

    #[test]
    fn rss_is_read_from_vm_hwm() {
        assert_eq!(parse_vm_hwm(STATUS), Some(123456));
        assert_eq!(parse_vm_hwm("VmRSS:\t 5 kB\n"), None);
        assert_eq!(parse_vm_hwm("VmHWM:\t 5 MB\n"), None);
        assert_eq!(parse_vm_hwm("VmHWM:\n"), None);
        // this process has one (Linux only)
        if Path::new("/proc/self/status").exists() {
            assert!(read_peak_rss_kb(Path::new("/proc/self/status")).is_some_and(|kb| kb > 0));
        }
    }

    fn sample() -> ChildReport {
        let stats = Stats {
            solver: "ecbs".into(),
            status: Some(Status::Solved),
            agents: 200,
            w: 2.0,
            runtime_ms: 123.5,
            hl_expanded: 42,
            soc: Some(9000),
            lb: Some(8800),
            ..Stats::default()
        };
        ChildReport {
            instance: "random-32-32-20-random-1 (200 agents)".into(),
            load_ms: 1.5,
            stats,
            validation: Validation::Valid,
            peak_rss_kb: Some(20480),
            sum_dist: Some(8500),
        }
    }

    #[test]
    fn report_round_trips_through_the_last_json_line() {
        let r = sample();
        let out = format!("some noise\n{}\n\n", serde_json::to_string(&r).unwrap());
        assert_eq!(parse_report(&out).unwrap(), r);
        let bad = Validation::Invalid { message: "vertex conflict".into() };
        let r2 = ChildReport { validation: bad, ..sample() };
        let line = serde_json::to_string(&r2).unwrap();
        assert!(line.contains("\"verdict\":\"invalid\""), "{line}");
        assert_eq!(parse_report(&line).unwrap(), r2);
        assert!(parse_report("thread 'main' panicked at ...\n").is_err());
        assert!(parse_report("{\"instance\": 3}\n").is_err());
    }

    #[test]
    fn a_child_gets_the_spec_back() {
        #[derive(clap::Parser)]
        struct Wrap {
            #[command(flatten)]
            one: Args,
        }
        let spec: SolverSpec = serde_json::from_str(r#"{"algo": "pb-ecbs", "threads": 2, "root_batch": 1}"#).unwrap();
        let mut argv: Vec<String> = ["x", "--corner", "100", "--seed", "1"].map(String::from).into();
        argv.extend(spec_args(&spec, 2.5));
        let w = <Wrap as clap::Parser>::try_parse_from(argv).unwrap();
        assert_eq!((w.one.spec, w.one.time_limit), (spec, 2.5));
        let bad =
            ["x", "--corner", "100", "--seed", "1", "--time-limit", "1", "--spec", r#"{"algo": "ecbs", "alpha": 3}"#];
        assert!(<Wrap as clap::Parser>::try_parse_from(bad).is_err());
    }

    #[test]
    fn bound_check() {
        let s = sample().stats;
        assert_eq!(check_bound(&s, 2.0), Validation::Valid);
        assert!(matches!(check_bound(&s, 1.01), Validation::Invalid { .. }));
        assert!(matches!(check_bound(&Stats::default(), 2.0), Validation::Invalid { .. }));
    }
}

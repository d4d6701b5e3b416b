//! `xtask bench-one` (hidden): the child process of `bench-ecbs` and `bench-dp`. It loads
//! one instance (a MovingAI scenario, a seeded random instance, or the generated 60x60
//! corner rearrangement), solves it with serial ECBS or DP-ECBS, validates the solution
//! and its bound, and prints one JSON line: the solver's stats, the validation verdict and
//! the process's peak RSS. Running each instance in its own process measures memory per
//! instance and keeps one instance's heap from affecting the next.

use anyhow::{Context, Result, bail};
use dp_ecbs::{Distribution, DpConfig, DpEcbs};
use ecbs_serial::ecbs::DEFAULT_LL_EFFORT_CAP;
use ecbs_serial::{Ecbs, EcbsConfig};
use improve::{ImproveConfig, Improving};
use lowlevel::threshold_of;
use mapf_core::{Budget, Instance, Solver, Stats, generate, movingai, validate};
use pb_ecbs::{PbConfig, PbEcbs, RootOrder};
use serde::{Deserialize, Serialize};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// The seed of DP-ECBS's random distribution rule in every benchmark run.
pub const DISTRIBUTION_SEED: u64 = 0;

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
    #[command(flatten)]
    config: ConfigArgs,
    #[command(flatten)]
    solver: SolverArgs,
}

/// The solver settings shared by every algorithm, as given on a command line.
#[derive(Debug, Clone, clap::Args)]
pub struct ConfigArgs {
    /// Time limit per instance, in seconds.
    #[arg(long, default_value_t = 60.0)]
    pub time_limit: f64,
    /// Suboptimality bound.
    #[arg(long, default_value_t = 2.0)]
    pub w: f64,
    /// Turn bypass off.
    #[arg(long)]
    pub no_bypass: bool,
    /// Low-level effort cap in expansions per search (0 = unlimited; default: the
    /// solver's default).
    #[arg(long)]
    pub ll_cap: Option<u64>,
    /// Seconds of improvement after the search (`improve::Improving`; 0 = none).
    #[arg(long, default_value_t = 0.0)]
    pub improve: f64,
}

/// Which algorithm a child runs, as given on its command line.
#[derive(Debug, Clone, clap::Args)]
pub struct SolverArgs {
    #[arg(long, value_enum, default_value_t = AlgoName::Ecbs)]
    algo: AlgoName,
    /// DP-ECBS worker threads.
    #[arg(long, default_value_t = 1)]
    threads: usize,
    /// DP-ECBS's rule for where children go (default: the library's and the CLI's).
    #[arg(long, value_enum, default_value_t = Rule::default())]
    distribution: Rule,
    /// PB-ECBS's alpha (default: the solver's).
    #[arg(long)]
    alpha: Option<usize>,
    /// PB-ECBS's low-level effort cap for the root (0: the same as `--ll-cap`; default:
    /// the solver's).
    #[arg(long)]
    root_cap: Option<u64>,
    /// PB-ECBS's root batch (1: one agent at a time; default: the solver's).
    #[arg(long)]
    root_batch: Option<usize>,
    /// PB-ECBS's root order (default: the solver's, shortest first).
    #[arg(long, value_parser = parse_root_order)]
    root_order: Option<RootOrder>,
    /// PB-ECBS's low-level FOCAL order (`lowlevel::Query::greed`; default: the solver's).
    #[arg(long)]
    ll_greed: Option<u32>,
}

#[derive(Copy, Clone, Debug, PartialEq, Eq, clap::ValueEnum)]
enum AlgoName {
    Ecbs,
    DpEcbs,
    PbEcbs,
}

/// DP-ECBS's distribution rule (`dp_ecbs::Distribution` without its seed). Its names
/// (`random`, `deterministic`, `leader`, `portfolio`) are the same on a child's command line, in
/// experiment files and in records.
#[derive(Copy, Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum Rule {
    /// Each child to a random thread (seed [`DISTRIBUTION_SEED`]).
    Random,
    /// One child stays, the other goes to the next thread.
    Deterministic,
    /// Thread 0 runs serial ECBS and sends copies of the other children to the helpers.
    Leader,
    /// Each thread searches its own tree from a copy of the root, split in its own order
    /// (the default, as in the library and the CLI).
    #[default]
    Portfolio,
}

impl Rule {
    pub const ALL: [Rule; 4] = [Rule::Deterministic, Rule::Random, Rule::Leader, Rule::Portfolio];

    pub fn name(self) -> &'static str {
        match self {
            Rule::Random => "random",
            Rule::Deterministic => "deterministic",
            Rule::Leader => "leader",
            Rule::Portfolio => "portfolio",
        }
    }

    /// The rule called `name`, if any.
    pub fn parse(name: &str) -> Option<Rule> {
        Rule::ALL.into_iter().find(|r| r.name() == name)
    }
}

/// The algorithm of one run.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(tag = "name", rename_all = "kebab-case")]
pub enum Algo {
    /// Serial ECBS (`ecbs_serial::Ecbs`).
    Ecbs,
    /// DP-ECBS (`dp_ecbs::DpEcbs`).
    DpEcbs { threads: usize, distribution: Rule },
    /// PB-ECBS (`pb_ecbs::PbEcbs`).
    PbEcbs {
        threads: usize,
        alpha: usize,
        /// The root's effort cap as given (`None`: the solver's default; 0: the `ll cap`).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        root_cap: Option<u64>,
        /// The root's batch as given (`None`: the solver's default).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        root_batch: Option<usize>,
        /// The root's order as given (`None`: the solver's default).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        root_order: Option<RootOrder>,
        /// The low-level FOCAL order as given (`None`: the solver's default).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        ll_greed: Option<u32>,
    },
}

impl Algo {
    /// The arguments that select this algorithm in a child.
    fn to_args(self) -> Vec<String> {
        match self {
            Algo::Ecbs => vec!["--algo".into(), "ecbs".into()],
            Algo::DpEcbs { threads, distribution } => {
                ["--algo", "dp-ecbs", "--threads", &threads.to_string(), "--distribution", distribution.name()]
                    .map(String::from)
                    .into()
            }
            Algo::PbEcbs { threads, alpha, root_cap, root_batch, root_order, ll_greed } => {
                let mut v: Vec<String> =
                    ["--algo", "pb-ecbs", "--threads", &threads.to_string(), "--alpha", &alpha.to_string()]
                        .map(String::from)
                        .into();
                if let Some(c) = root_cap {
                    v.extend(["--root-cap".to_string(), c.to_string()]);
                }
                if let Some(b) = root_batch {
                    v.extend(["--root-batch".to_string(), b.to_string()]);
                }
                if let Some(o) = root_order {
                    v.extend(["--root-order".to_string(), o.name().to_string()]);
                }
                if let Some(g) = ll_greed {
                    v.extend(["--ll-greed".to_string(), g.to_string()]);
                }
                v
            }
        }
    }
}

/// `--root-order`: a [`RootOrder`] by name.
fn parse_root_order(s: &str) -> std::result::Result<RootOrder, String> {
    RootOrder::parse(s).ok_or_else(|| {
        let names: Vec<&str> = RootOrder::ALL.iter().map(|r| r.name()).collect();
        format!("{s:?} is not one of {}", names.join(", "))
    })
}

impl SolverArgs {
    fn resolve(&self) -> Result<Algo> {
        match self.algo {
            _ if (self.alpha.is_some()
                || self.root_cap.is_some()
                || self.root_batch.is_some()
                || self.root_order.is_some()
                || self.ll_greed.is_some())
                && self.algo != AlgoName::PbEcbs =>
            {
                bail!("--alpha, --root-cap, --root-batch, --root-order and --ll-greed are for --algo pb-ecbs")
            }
            _ if self.root_batch == Some(0) => bail!("--root-batch must be at least 1"),
            AlgoName::Ecbs if self.threads != 1 => bail!("--threads is for --algo dp-ecbs; serial ECBS has one"),
            AlgoName::Ecbs => Ok(Algo::Ecbs),
            AlgoName::DpEcbs if self.threads == 0 => bail!("--threads must be at least 1"),
            AlgoName::DpEcbs => Ok(Algo::DpEcbs { threads: self.threads, distribution: self.distribution }),
            AlgoName::PbEcbs if self.threads == 0 => bail!("--threads must be at least 1"),
            AlgoName::PbEcbs => {
                let alpha = self.alpha.unwrap_or(pb_ecbs::DEFAULT_ALPHA);
                Ok(Algo::PbEcbs {
                    threads: self.threads,
                    alpha,
                    root_cap: self.root_cap,
                    root_batch: self.root_batch,
                    root_order: self.root_order,
                    ll_greed: self.ll_greed,
                })
            }
        }
    }
}

/// The solver settings of one run, resolved.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RunConfig {
    pub algo: Algo,
    pub w: f64,
    pub bypass: bool,
    /// `None`: unlimited.
    pub ll_effort_cap: Option<u64>,
    pub time_limit_s: f64,
    /// Seconds of improvement after the search (0: none).
    #[serde(default)]
    pub improve_s: f64,
}

impl ConfigArgs {
    /// The settings, for serial ECBS (set [`RunConfig::algo`] for another algorithm).
    pub fn resolve(&self) -> Result<RunConfig> {
        if !(self.w >= 1.0 && self.w.is_finite()) {
            bail!("--w must be a finite number >= 1, not {}", self.w);
        }
        if !(self.time_limit > 0.0 && self.time_limit.is_finite()) {
            bail!("--time-limit must be a positive number of seconds, not {}", self.time_limit);
        }
        if !(self.improve >= 0.0 && self.improve.is_finite()) {
            bail!("--improve must be a finite number of seconds >= 0, not {}", self.improve);
        }
        let ll_effort_cap = match self.ll_cap {
            None => Some(DEFAULT_LL_EFFORT_CAP),
            Some(0) => None,
            Some(n) => Some(n),
        };
        Ok(RunConfig {
            algo: Algo::Ecbs,
            w: self.w,
            bypass: !self.no_bypass,
            ll_effort_cap,
            time_limit_s: self.time_limit,
            improve_s: self.improve,
        })
    }
}

impl RunConfig {
    /// The command-line arguments that make a child use this configuration.
    pub fn to_args(self) -> Vec<String> {
        let mut v = vec![
            "--time-limit".to_string(),
            self.time_limit_s.to_string(),
            "--w".to_string(),
            self.w.to_string(),
            "--ll-cap".to_string(),
            self.ll_effort_cap.unwrap_or(0).to_string(),
        ];
        if !self.bypass {
            v.push("--no-bypass".to_string());
        }
        if self.improve_s > 0.0 {
            v.extend(["--improve".to_string(), self.improve_s.to_string()]);
        }
        v.extend(self.algo.to_args());
        v
    }

    fn ecbs(&self) -> EcbsConfig {
        EcbsConfig { w: self.w, bypass: self.bypass, ll_effort_cap: self.ll_effort_cap, ..EcbsConfig::default() }
    }

    /// The solver this configuration names, with the improvement after it if any.
    fn solver(&self) -> Box<dyn Solver> {
        let search = self.search();
        if self.improve_s <= 0.0 {
            return search;
        }
        // As in `mapf solve`: the improvement runs on the search's threads.
        let threads = match self.algo {
            Algo::Ecbs => 1,
            Algo::DpEcbs { threads, .. } | Algo::PbEcbs { threads, .. } => threads,
        };
        let config =
            ImproveConfig { time: Duration::from_secs_f64(self.improve_s), threads, ..ImproveConfig::default() };
        Box::new(Improving { inner: search, config })
    }

    /// The search this configuration names.
    fn search(&self) -> Box<dyn Solver> {
        match self.algo {
            Algo::Ecbs => Box::new(Ecbs::new(self.ecbs())),
            Algo::DpEcbs { threads, distribution } => {
                let distribution = match distribution {
                    Rule::Random => Distribution::Random,
                    Rule::Deterministic => Distribution::Deterministic,
                    Rule::Leader => Distribution::Leader,
                    Rule::Portfolio => Distribution::Portfolio,
                };
                Box::new(DpEcbs::new(DpConfig { ecbs: self.ecbs(), threads, distribution, seed: DISTRIBUTION_SEED }))
            }
            Algo::PbEcbs { threads, alpha, root_cap, root_batch, root_order, ll_greed } => {
                let root_effort_cap = match root_cap {
                    None => pb_ecbs::DEFAULT_ROOT_EFFORT_CAP,
                    Some(0) => None,
                    Some(c) => Some(c),
                };
                let root_batch = root_batch.unwrap_or(pb_ecbs::DEFAULT_ROOT_BATCH);
                // PB-ECBS's own low-level order unless given, as `mapf solve --algo pb-ecbs` has it
                let ecbs = EcbsConfig { ll_greed: ll_greed.unwrap_or(pb_ecbs::DEFAULT_GREED), ..self.ecbs() };
                let root_order = root_order.unwrap_or(pb_ecbs::DEFAULT_ROOT_ORDER);
                let config =
                    PbConfig { ecbs, threads, alpha, root_effort_cap, root_batch, root_order, ..PbConfig::default() };
                Box::new(PbEcbs::new(config))
            }
        }
    }

    /// `w = 2, bypass on, ll cap 16384, limit 60 s`.
    pub fn describe(&self) -> String {
        let cap = self.ll_effort_cap.map_or("unlimited".to_string(), |c| c.to_string());
        let improve =
            if self.improve_s > 0.0 { format!(", {} s of improvement", self.improve_s) } else { String::new() };
        format!(
            "w = {}, bypass {}, ll effort cap {cap}, time limit {} s{improve}",
            self.w,
            if self.bypass { "on" } else { "off" },
            self.time_limit_s
        )
    }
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
}

impl Args {
    pub fn config(&self) -> Result<RunConfig> {
        Ok(RunConfig { algo: self.solver.resolve()?, ..self.config.resolve()? })
    }

    /// The number of agents: `--agents`, or K of `--corner K`.
    #[cfg(test)]
    pub fn agents(&self) -> Option<usize> {
        self.agents.or(self.corner)
    }
}

pub fn run(args: Args) -> Result<()> {
    let config = args.config()?;
    let t = Instant::now();
    let instance = load(&args)?;
    let load_ms = t.elapsed().as_secs_f64() * 1e3;
    let mut solver = config.solver();
    let budget = Budget::unlimited().with_time_limit(Duration::from_secs_f64(config.time_limit_s));
    let report = solver.solve(&instance, &budget);
    let validation = match report.outcome.solution() {
        None => Validation::NotSolved,
        Some(solution) => match validate::check(&instance, solution) {
            Err(e) => Validation::Invalid { message: e.to_string() },
            Ok(()) => check_bound(&report.stats, config.w),
        },
    };
    let out = ChildReport {
        instance: instance.name.clone(),
        load_ms,
        stats: report.stats,
        validation,
        peak_rss_kb: read_peak_rss_kb(Path::new("/proc/self/status")),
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
    fn config_resolves_the_cap_and_round_trips_through_args() {
        let base = ConfigArgs { time_limit: 60.0, w: 2.0, no_bypass: false, ll_cap: None, improve: 0.0 };
        let c = base.resolve().unwrap();
        assert_eq!(
            c,
            RunConfig {
                algo: Algo::Ecbs,
                w: 2.0,
                bypass: true,
                ll_effort_cap: Some(DEFAULT_LL_EFFORT_CAP),
                time_limit_s: 60.0,
                improve_s: 0.0
            }
        );
        let improved = ConfigArgs { improve: 1.5, ..base.clone() }.resolve().unwrap();
        assert_eq!(improved.to_args()[6..9], ["--improve", "1.5", "--algo"]);
        assert!(ConfigArgs { improve: -1.0, ..base.clone() }.resolve().is_err());
        assert!(ConfigArgs { improve: f64::NAN, ..base.clone() }.resolve().is_err());
        let unlimited = ConfigArgs { ll_cap: Some(0), no_bypass: true, ..base.clone() }.resolve().unwrap();
        assert_eq!((unlimited.ll_effort_cap, unlimited.bypass), (None, false));
        assert_eq!(
            unlimited.to_args(),
            ["--time-limit", "60", "--w", "2", "--ll-cap", "0", "--no-bypass", "--algo", "ecbs"]
        );
        let dp = RunConfig { algo: Algo::DpEcbs { threads: 2, distribution: Rule::Deterministic }, ..c };
        assert_eq!(dp.to_args()[6..], ["--algo", "dp-ecbs", "--threads", "2", "--distribution", "deterministic"]);
        assert!(ConfigArgs { w: 0.5, ..base.clone() }.resolve().is_err());
        assert!(ConfigArgs { time_limit: 0.0, ..base }.resolve().is_err());
    }

    #[test]
    fn rule_names_are_the_command_lines() {
        for r in Rule::ALL {
            assert_eq!(Rule::parse(r.name()), Some(r));
            let clap_name = clap::ValueEnum::to_possible_value(&r).expect("a visible value");
            assert_eq!(clap_name.get_name(), r.name());
            assert_eq!(serde_json::to_value(r).unwrap(), serde_json::json!(r.name()));
        }
        assert_eq!(Rule::parse("sideways"), None);
    }

    #[test]
    fn default_rule_is_the_libraries() {
        #[derive(clap::Parser)]
        struct Wrap {
            #[command(flatten)]
            solver: SolverArgs,
        }
        let w = <Wrap as clap::Parser>::try_parse_from(["x", "--algo", "dp-ecbs", "--threads", "2"]).unwrap();
        let Algo::DpEcbs { distribution, .. } = w.solver.resolve().unwrap() else { panic!("not dp-ecbs") };
        assert_eq!(distribution, Rule::Portfolio);
        assert_eq!(dp_ecbs::DpConfig::default().distribution, dp_ecbs::Distribution::Portfolio);
    }

    #[test]
    fn solver_choice_is_checked() {
        let args = |algo, threads| SolverArgs {
            algo,
            threads,
            distribution: Rule::Random,
            alpha: None,
            root_cap: None,
            root_batch: None,
            root_order: None,
            ll_greed: None,
        };
        assert_eq!(args(AlgoName::Ecbs, 1).resolve().unwrap(), Algo::Ecbs);
        let serial_root = SolverArgs { root_batch: Some(1), ..args(AlgoName::PbEcbs, 2) };
        assert_eq!(
            serial_root.resolve().unwrap(),
            Algo::PbEcbs {
                threads: 2,
                alpha: pb_ecbs::DEFAULT_ALPHA,
                root_cap: None,
                root_batch: Some(1),
                root_order: None,
                ll_greed: None
            }
        );
        for other in [
            SolverArgs { root_order: Some(RootOrder::Index), ..args(AlgoName::DpEcbs, 2) },
            SolverArgs { ll_greed: Some(0), ..args(AlgoName::Ecbs, 1) },
        ] {
            assert!(other.resolve().is_err(), "{other:?}");
        }
        for r in RootOrder::ALL {
            assert_eq!(parse_root_order(r.name()), Ok(r));
            assert_eq!(serde_json::to_value(r).unwrap(), serde_json::json!(r.name()));
        }
        assert!(parse_root_order("random").unwrap_err().contains("index, shortest"));
        assert!(SolverArgs { root_batch: Some(0), ..args(AlgoName::PbEcbs, 2) }.resolve().is_err());
        assert!(SolverArgs { root_batch: Some(1), ..args(AlgoName::Ecbs, 1) }.resolve().is_err());
        assert!(args(AlgoName::Ecbs, 2).resolve().is_err());
        assert!(args(AlgoName::DpEcbs, 0).resolve().is_err());
        let dp = args(AlgoName::DpEcbs, 2).resolve().unwrap();
        assert_eq!(dp, Algo::DpEcbs { threads: 2, distribution: Rule::Random });
        let json = serde_json::to_value(dp).unwrap();
        assert_eq!(json, serde_json::json!({"name": "dp-ecbs", "threads": 2, "distribution": "random"}));
        let ecbs =
            ConfigArgs { time_limit: 1.0, w: 2.0, no_bypass: false, ll_cap: None, improve: 0.0 }.resolve().unwrap();
        assert_eq!(ecbs.solver().name(), "ecbs");
        assert_eq!(RunConfig { algo: dp, ..ecbs }.solver().name(), "dp-ecbs");
    }

    #[test]
    fn bound_check() {
        let s = sample().stats;
        assert_eq!(check_bound(&s, 2.0), Validation::Valid);
        assert!(matches!(check_bound(&s, 1.01), Validation::Invalid { .. }));
        assert!(matches!(check_bound(&Stats::default(), 2.0), Validation::Invalid { .. }));
    }
}

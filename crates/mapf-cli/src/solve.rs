//! `mapf solve`: load an instance, run one solver within one `Budget`, check every
//! returned solution with the independent validator (design.md section 1), then report
//! on stderr and write the LaCAM-format solution file and the stats JSON.

use crate::algo::{self, Algo, DistributionArg, Params};
use crate::exit::{CliResult, Code, Failure, WithCode};
use crate::load::{self, Loaded};
use anyhow::Context;
use clap::Args;
use mapf_core::solution_file::{self, SolutionFile, SourceLines};
use mapf_core::{Budget, Outcome, SolveReport, Stats, validate};
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

/// How many violations an invalid solver result prints.
const SHOWN_VIOLATIONS: usize = 20;

#[derive(Args, Debug)]
pub struct SolveArgs {
    /// MovingAI .map file. Without it (and without --scen) the built-in default instance
    /// is solved
    #[arg(short = 'm', long, value_name = "FILE")]
    pub map: Option<PathBuf>,

    /// MovingAI .scen file (EECBS: -a, LaCAM: -i). Without --map, the map it names is
    /// looked up beside it and in the sibling maps/ folder
    #[arg(short = 'a', visible_short_alias = 'i', long, value_name = "FILE")]
    pub scen: Option<PathBuf>,

    /// Number of agents: the first K of the scenario (EECBS: -k, LaCAM: -N) [default:
    /// all]
    #[arg(short = 'k', visible_short_alias = 'N', long, value_name = "K", allow_negative_numbers = true,
          value_parser = parse_count)]
    pub agents: Option<usize>,

    /// Suboptimality bound: SOC <= w * LB <= w * OPT (finite, >= 1)
    #[arg(short = 'w', long = "w", visible_alias = "suboptimality", value_name = "W", default_value = "2",
          allow_hyphen_values = true, value_parser = parse_w)]
    pub w: f64,

    /// Time limit in seconds (fractions allowed, > 0)
    #[arg(short = 't', long, value_name = "SECONDS", default_value = "60", allow_hyphen_values = true,
          value_parser = parse_seconds)]
    pub time_limit: Duration,

    /// Seed, recorded in the output files (ECBS itself is deterministic)
    #[arg(short = 's', long, default_value_t = 0)]
    pub seed: u64,

    /// The solver
    #[arg(long, value_enum, default_value_t = Algo::Ecbs)]
    pub algo: Algo,

    /// Worker threads (ecbs accepts only 1; more threads than cores is fine)
    #[arg(long, value_name = "N", default_value = "1", allow_negative_numbers = true, value_parser = parse_count)]
    pub threads: usize,

    /// PB-ECBS: run the parallel bypass phase on nodes with at least this many conflicts
    /// [default: 8]
    #[arg(long, value_name = "A")]
    pub alpha: Option<usize>,

    /// PB-ECBS: agents planned at once when the root is built, each against the batches
    /// before its own (1: one by one; with --root-order index and --ll-greed 0 as serial
    /// ECBS builds it) [default: 32]
    #[arg(long, value_name = "N", allow_negative_numbers = true, value_parser = parse_count)]
    pub root_batch: Option<usize>,

    /// PB-ECBS: the low-level effort cap of the root's searches (0: the --ll-cap value,
    /// as serial ECBS). Smaller is a cheaper root with more conflicts [default: 0]
    #[arg(long, value_name = "N")]
    pub root_cap: Option<u64>,

    /// PB-ECBS: once a parallel bypass phase adopts fewer than this share of its
    /// candidates, later nodes skip the phase (0: every node with >= --alpha conflicts
    /// runs it, as in the paper; at most 1) [default: 0.5]
    #[arg(long, value_name = "Y", allow_hyphen_values = true, value_parser = parse_share)]
    pub min_yield: Option<f64>,

    /// PB-ECBS: the order in which the root plans the agents, each seeing those before
    /// it: `shortest` start-goal distance first (agents that arrive early are then seen by
    /// those that pass their goals later) or `index`, as serial ECBS [default: shortest]
    #[arg(long, value_name = "ORDER", value_parser = root_order_parser())]
    pub root_order: Option<pb_ecbs::RootOrder>,

    /// DP-ECBS: how the threads share the search (where the children of an expanded node go)
    #[arg(long, value_enum, default_value_t = DistributionArg::Portfolio)]
    pub distribution: DistributionArg,

    /// Turn bypass off (on by default): always split on a conflict
    #[arg(long)]
    pub no_bypass: bool,

    /// Low-level effort cap: expansions one focal search spends looking for fewer
    /// conflicts before it returns its best path within the bound (0 = unlimited)
    #[arg(long, value_name = "N", default_value_t = ecbs_serial::ecbs::DEFAULT_LL_EFFORT_CAP)]
    pub ll_cap: u64,

    /// Low-level FOCAL order among paths with equal conflicts: 0 by f = g + h (plain
    /// ECBS); K >= 1 by g + K/(K-1) * h, diving towards the goal (1: by h alone). The
    /// bound holds for every K. [default: 33 with pb-ecbs, 0 otherwise]
    #[arg(long, value_name = "K", allow_negative_numbers = true, value_parser = parse_greed)]
    pub ll_greed: Option<u32>,

    /// After a solution is found, spend up to SECONDS (within the time limit) improving
    /// it: groups of agents are replanned on shortest collision-free paths and kept
    /// when their SOC falls. The search's bound SOC <= w * LB still holds. 0 = off
    #[arg(long, value_name = "SECONDS", default_value = "0", allow_hyphen_values = true,
          value_parser = parse_seconds_or_zero)]
    pub improve: Duration,

    /// Threads of --improve, which replans 16 groups per thread at once (default:
    /// --threads; more threads than cores is fine). The result depends on N, not on the
    /// threads' timing
    #[arg(long, value_name = "N", allow_negative_numbers = true, value_parser = parse_count)]
    pub improve_threads: Option<usize>,

    /// Stop after N high-level expansions (exit 5)
    #[arg(long, value_name = "N", allow_negative_numbers = true, value_parser = parse_count_u64)]
    pub max_expansions: Option<u64>,

    /// Stop before the process's memory passes N MiB (exit 5): the search's estimate of
    /// its distance tables, scratch space and high-level nodes is held to (N - 16) * 3/4 MiB,
    /// leaving room for the program itself and the allocator
    #[arg(long, value_name = "N", allow_negative_numbers = true, value_parser = parse_count_u64)]
    pub memory_limit_mb: Option<u64>,

    /// Write the solution in the LaCAM / mapf-visualizer format (solved=0 when unsolved)
    #[arg(short = 'o', long, value_name = "FILE")]
    pub output: Option<PathBuf>,

    /// Write the run's statistics as JSON
    #[arg(long, value_name = "FILE")]
    pub stats: Option<PathBuf>,

    /// Print nothing but errors
    #[arg(short = 'q', long)]
    pub quiet: bool,
}

/// The `--stats` file.
#[derive(Serialize)]
struct StatsFile<'a> {
    stats: &'a Stats,
    /// The process's peak resident set size (VmHWM), where /proc reports it.
    peak_rss_kb: Option<u64>,
    instance: &'a str,
    map: Option<String>,
    scen: Option<String>,
    seed: u64,
    time_limit_s: f64,
    /// Why an infeasible instance has no solution.
    reason: Option<String>,
}

pub fn run(args: &SolveArgs) -> CliResult<Code> {
    let params = Params {
        w: args.w,
        bypass: !args.no_bypass,
        ll_cap: args.ll_cap,
        threads: args.threads,
        seed: args.seed,
        distribution: args.distribution,
        alpha: args.alpha,
        root_batch: args.root_batch,
        root_cap: args.root_cap,
        min_yield: args.min_yield,
        root_order: args.root_order,
        ll_greed: args.ll_greed,
        improve: args.improve,
        improve_threads: args.improve_threads,
    };
    let mut solver = algo::build(args.algo, &params)?;
    for path in [&args.output, &args.stats].into_iter().flatten() {
        check_writable(path)?;
    }
    let loaded = load::load(args.map.as_deref(), args.scen.as_deref(), args.agents)?;
    let instance = &loaded.instance;
    let say = |msg: String| {
        if !args.quiet {
            eprintln!("{msg}");
        }
    };
    if loaded.is_builtin() {
        say("no --map given: solving the built-in default instance (`mapf gen default` writes it as files)".into());
    }

    let cancel = Arc::new(AtomicBool::new(false));
    let flag = cancel.clone();
    if let Err(e) = ctrlc::set_handler(move || {
        // A second Ctrl-C while the search winds down ends the process at once.
        if flag.swap(true, Ordering::SeqCst) {
            std::process::exit(Code::Interrupted.value().into());
        }
    }) {
        say(format!("warning: Ctrl-C will not stop the search cleanly: {e}"));
    }
    let mut budget = Budget::unlimited().with_time_limit(args.time_limit).with_cancel(cancel);
    if let Some(n) = args.max_expansions {
        budget = budget.with_expansions(n);
    }
    if let Some(mb) = args.memory_limit_mb {
        budget = budget.with_memory(search_budget_bytes(mb));
    }

    say(format!(
        "solving {} ({}x{} map, {} free cells) with {}, w={}, time limit {} s",
        instance.name,
        instance.grid.width(),
        instance.grid.height(),
        instance.grid.num_cells(),
        solver.name(),
        args.w,
        args.time_limit.as_secs_f64()
    ));
    let report = solver.solve(instance, &budget);
    let SolveReport { outcome, stats } = &report;
    say(summary(&report));
    if !args.improve.is_zero() && outcome.solution().is_some() && stats.improve.is_none() {
        say("note: --improve skipped: its tables would not fit the memory limit".into());
    }
    if let (Some(imp), Some(soc)) = (&stats.improve, stats.soc) {
        let ms = stats.phase_ms.improve.unwrap_or(0.0);
        // Cheaper groups that met a group committed before them in a parallel round.
        let clashed =
            if imp.clashed > 0 { format!(", {} clashed with another group", imp.clashed) } else { String::new() };
        say(format!(
            "improved: SOC {} -> {soc} in {:.3} s on {} thread{} ({} of {} replanning attempts kept{clashed})",
            imp.soc_before,
            ms / 1e3,
            imp.threads,
            if imp.threads == 1 { "" } else { "s" },
            imp.kept,
            imp.tried
        ));
    }
    let reason = match outcome {
        Outcome::Infeasible(why) => {
            say(format!("infeasible: {why}"));
            Some(why.to_string())
        }
        _ => None,
    };

    let checked = match outcome.solution() {
        Some(solution) => validate::check(instance, solution).map(|()| Some(solution)),
        None => Ok(None),
    };
    if let Some(path) = &args.stats {
        let file = StatsFile {
            stats,
            peak_rss_kb: peak_rss_kb(),
            instance: &instance.name,
            map: loaded.map.as_ref().map(|p| p.display().to_string()),
            scen: loaded.scen.as_ref().map(|p| p.display().to_string()),
            seed: args.seed,
            time_limit_s: args.time_limit.as_secs_f64(),
            reason,
        };
        let json = serde_json::to_string_pretty(&file).context("serializing the stats").code(Code::Internal)?;
        write_file(path, &(json + "\n"))?;
    }
    let solution = match checked {
        Ok(s) => s,
        Err(e) => {
            let n = e.violations.len();
            let mut msg = format!("internal error: {} returned an invalid solution ({n} violations):", stats.solver);
            for v in e.violations.iter().take(SHOWN_VIOLATIONS) {
                msg.push_str(&format!("\n  {v}"));
            }
            if n > SHOWN_VIOLATIONS {
                msg.push_str(&format!("\n  ... and {} more", n - SHOWN_VIOLATIONS));
            }
            return Err(Failure::new(Code::Internal, anyhow::anyhow!(msg)));
        }
    };
    if let Some(path) = &args.output {
        let mut file = match solution {
            Some(solution) => SolutionFile::from_solution(instance, solution, &stats.solver, stats),
            None => unsolved_file(&loaded, stats),
        };
        file.extra.push(("seed".into(), args.seed.to_string()));
        write_file(path, &solution_file::write(&file))?;
    }
    Ok(Code::of_status(outcome.status()))
}

/// The one-line summary: status, agents, SOC, LB, SOC/LB, time, expansions.
fn summary(report: &SolveReport) -> String {
    let s = &report.stats;
    let num = |v: Option<u64>| v.map_or("-".to_string(), |v| v.to_string());
    let ratio = match (s.soc, s.lb) {
        (Some(soc), Some(lb)) if lb > 0 => format!("{:.3}", soc as f64 / lb as f64),
        _ => "-".to_string(),
    };
    format!(
        "{}: {} agents, SOC {}, LB {}, SOC/LB {ratio}, {:.3} s, HL {} / LL {} expansions",
        report.outcome.status(),
        s.agents,
        num(s.soc),
        num(s.lb),
        s.runtime_ms / 1e3,
        s.hl_expanded,
        s.ll_expanded
    )
}

/// The solution file of a run without a solution: `solved=0`, the endpoints, no steps
/// (what LaCAM writes).
fn unsolved_file(loaded: &Loaded, stats: &Stats) -> SolutionFile {
    let inst = &loaded.instance;
    let xy = |cells: &[mapf_core::Cell]| cells.iter().map(|&c| inst.grid.coords(c)).collect();
    SolutionFile {
        agents: inst.num_agents(),
        map_file: inst.map_file.clone(),
        solver: stats.solver.clone(),
        solved: false,
        soc: None,
        soc_lb: None,
        makespan: None,
        comp_time_ms: Some(stats.runtime_ms.max(0.0).round()),
        starts: xy(&inst.starts),
        goals: xy(&inst.goals),
        steps: Vec::new(),
        extra: Vec::new(),
        source: SourceLines::default(),
    }
}

/// Fails early, before a long search, when `path` cannot be a file we write.
fn check_writable(path: &Path) -> CliResult<()> {
    if path.is_dir() {
        return Err(Failure::input(format!("{}: is a directory, not a file", path.display())));
    }
    let dir = path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    if !dir.is_dir() {
        return Err(Failure::input(format!("{}: the folder {} does not exist", path.display(), dir.display())));
    }
    Ok(())
}

pub fn write_file(path: &Path, text: &str) -> CliResult<()> {
    std::fs::write(path, text).with_context(|| format!("cannot write {}", path.display())).bad_input()
}

/// `VmHWM` of /proc/self/status in kB, where it exists (Linux).
fn peak_rss_kb() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    line["VmHWM:".len()..].trim().trim_end_matches("kB").trim().parse().ok()
}

fn parse_w(s: &str) -> Result<f64, String> {
    let w: f64 = s.trim().parse().map_err(|_| format!("w must be a number >= 1, not '{s}'"))?;
    if !w.is_finite() || w < 1.0 {
        return Err(format!("w must be a finite number >= 1, not {s}"));
    }
    Ok(w)
}

fn parse_seconds(s: &str) -> Result<Duration, String> {
    let t: f64 = s.trim().parse().map_err(|_| format!("the time limit must be a number of seconds, not '{s}'"))?;
    if !t.is_finite() || t <= 0.0 {
        return Err(format!("the time limit must be a finite number of seconds > 0, not {s}"));
    }
    Duration::try_from_secs_f64(t).map_err(|_| format!("the time limit {s} s is too large"))
}

/// A number of seconds >= 0 (`--improve`).
fn parse_seconds_or_zero(s: &str) -> Result<Duration, String> {
    let t: f64 = s.trim().parse().map_err(|_| format!("must be a number of seconds, not '{s}'"))?;
    if !t.is_finite() || t < 0.0 {
        return Err(format!("must be a finite number of seconds >= 0, not {s}"));
    }
    Duration::try_from_secs_f64(t).map_err(|_| format!("{s} s is too large"))
}

/// A share: a number from 0 to 1 (`--min-yield`).
fn parse_share(s: &str) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(y) if (0.0..=1.0).contains(&y) => Ok(y),
        _ => Err(format!("must be a number from 0 to 1, not '{s}'")),
    }
}

/// A whole number >= 1.
pub fn parse_count(s: &str) -> Result<usize, String> {
    match s.trim().parse::<usize>() {
        Ok(0) => Err("must be at least 1, not 0".to_string()),
        Ok(n) => Ok(n),
        Err(_) if !s.trim().is_empty() && s.trim().bytes().all(|b| b.is_ascii_digit()) => {
            Err(format!("{} is too large (at most {})", s.trim(), usize::MAX))
        }
        Err(_) => Err(format!("must be a whole number >= 1, not '{s}'")),
    }
}

/// `--root-order`: one of [`pb_ecbs::RootOrder`]'s names (clap lists them in the help and
/// in the error for any other word).
fn root_order_parser() -> impl clap::builder::TypedValueParser<Value = pb_ecbs::RootOrder> {
    use clap::builder::TypedValueParser;
    clap::builder::PossibleValuesParser::new(pb_ecbs::RootOrder::ALL.map(pb_ecbs::RootOrder::name))
        .map(|s: String| pb_ecbs::RootOrder::parse(&s).expect("a possible value"))
}

/// `--ll-greed`: a whole number from 0 to [`MAX_GREED`].
fn parse_greed(s: &str) -> Result<u32, String> {
    match s.trim().parse::<u32>() {
        Ok(k) if k <= MAX_GREED => Ok(k),
        _ => Err(format!("must be a whole number from 0 to {MAX_GREED}, not '{s}'")),
    }
}

/// The largest `--ll-greed`: beyond it the search's key `K * f` would pass 32 bits on
/// paths longer than 65535 steps and stop meaning `g + K/(K-1) * h`.
const MAX_GREED: u32 = 65535;

fn parse_count_u64(s: &str) -> Result<u64, String> {
    parse_count(s).map(|n| n as u64)
}

/// What `--memory-limit-mb` leaves the search's own estimate
/// ([`mapf_core::Budget::max_memory_bytes`]) so that the process's resident memory stays
/// under the limit: 16 MiB for the program, its instance and its threads, then a third
/// on top of the estimate for what it leaves out: the allocator's overhead (worst with
/// PB-ECBS's threads allocating in parallel), buffers being moved, short-lived lists.
/// Measured on warehouse-20-40-10-2-2 with 4000 agents: peak RSS under the limit for
/// every solver at every limit tried (docs/bad-inputs.md).
pub fn search_budget_bytes(limit_mb: u64) -> u64 {
    const PROGRAM_BYTES: u64 = 16 << 20;
    limit_mb.saturating_mul(1 << 20).saturating_sub(PROGRAM_BYTES) / 4 * 3
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The PB-ECBS options have no clap default (given with another algorithm they are
    /// bad input), so their help states the solver's defaults by hand: keep it true.
    #[test]
    fn the_help_states_pb_ecbs_defaults() {
        let help = SolveArgs::augment_args(clap::Command::new("solve")).render_long_help().to_string();
        let help = help.split_whitespace().collect::<Vec<_>>().join(" ");
        for default in [
            pb_ecbs::DEFAULT_ALPHA.to_string(),
            pb_ecbs::DEFAULT_ROOT_BATCH.to_string(),
            pb_ecbs::DEFAULT_ROOT_EFFORT_CAP.unwrap_or(0).to_string(),
            pb_ecbs::DEFAULT_MIN_YIELD.to_string(),
            pb_ecbs::DEFAULT_ROOT_ORDER.name().to_string(),
        ] {
            assert!(help.contains(&format!("[default: {default}]")), "no [default: {default}] in {help}");
        }
        let greed = format!("[default: {} with pb-ecbs, 0 otherwise]", pb_ecbs::DEFAULT_GREED);
        assert!(help.contains(&greed), "no {greed} in {help}");
    }

    #[test]
    fn parsers_reject_what_the_issue_lists() {
        assert_eq!(parse_w("1"), Ok(1.0));
        assert_eq!(parse_w("2.5"), Ok(2.5));
        for bad in ["0.5", "NaN", "inf", "-3", "x", ""] {
            assert!(parse_w(bad).is_err(), "{bad}");
        }
        assert_eq!(parse_seconds("0.25"), Ok(Duration::from_millis(250)));
        for bad in ["0", "-1", "NaN", "inf", "1e300", "soon"] {
            assert!(parse_seconds(bad).is_err(), "{bad}");
        }
        assert_eq!(parse_greed("0"), Ok(0));
        assert_eq!(parse_greed("65535"), Ok(65535));
        for bad in ["65536", "-1", "1.5", "x", ""] {
            assert!(parse_greed(bad).is_err(), "{bad}");
        }
        assert_eq!(parse_count("7"), Ok(7));
        for bad in ["0", "-1", "1.5", "many"] {
            assert!(parse_count(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn summary_reads_well_without_a_solution() {
        let stats = Stats { agents: 3, runtime_ms: 1500.0, hl_expanded: 2, ll_expanded: 40, ..Stats::default() };
        let report = SolveReport { outcome: Outcome::Timeout, stats };
        assert_eq!(summary(&report), "timeout: 3 agents, SOC -, LB -, SOC/LB -, 1.500 s, HL 2 / LL 40 expansions");
    }

    #[test]
    fn peak_rss_is_read_on_linux() {
        if Path::new("/proc/self/status").exists() {
            assert!(peak_rss_kb().is_some_and(|kb| kb > 0));
        }
    }

    #[test]
    fn the_memory_limit_leaves_room_for_the_program() {
        assert_eq!(search_budget_bytes(16), 0);
        assert_eq!(search_budget_bytes(1), 0);
        assert_eq!(search_budget_bytes(116), 75 << 20);
        assert_eq!(search_budget_bytes(u64::MAX), u64::MAX / 4 * 3 - (12 << 20));
    }
}

//! `mapf solve`: load an instance, run one solver within one `Budget`, check every
//! returned solution with the independent validator (docs/design.md section 1), then report
//! on stderr and write the LaCAM-format solution file and the stats JSON.

use crate::exit::{CliResult, Code, Failure, WithCode};
use crate::load::{self, Loaded};
use crate::signals::{SIGTERM, Signals};
use anyhow::Context;
use clap::Args;
use mapf_core::solution_file::{self, SolutionFile, SourceLines};
use mapf_core::{Budget, Limit, Outcome, SolveReport, Stats, validate};
use mapf_solvers::{SolverSpec, parse};
use serde::Serialize;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::time::Duration;

/// How many violations an invalid solver result prints.
const SHOWN_VIOLATIONS: usize = 20;

#[derive(Args, Debug)]
pub struct SolveArgs {
    /// MovingAI .map file [default: the built-in instance, without --scen too]
    #[arg(short = 'm', long, value_name = "FILE")]
    pub map: Option<PathBuf>,

    /// MovingAI .scen file (EECBS: -a, LaCAM: -i); its map is found beside it or in ../maps/
    #[arg(short = 'a', visible_short_alias = 'i', long, value_name = "FILE")]
    pub scen: Option<PathBuf>,

    /// The first K agents of the scenario (EECBS: -k, LaCAM: -N) [default: all]
    #[arg(short = 'k', visible_short_alias = 'N', long, value_name = "K", allow_negative_numbers = true,
          value_parser = parse::count)]
    pub agents: Option<usize>,

    #[command(flatten)]
    pub solver: SolverSpec,

    /// Time limit in seconds (fractions allowed, > 0)
    #[arg(short = 't', long, value_name = "SECONDS", default_value = "60", allow_hyphen_values = true,
          value_parser = parse::seconds)]
    pub time_limit: Duration,

    /// Stop after N high-level expansions (exit 5)
    #[arg(long, value_name = "N", allow_negative_numbers = true, value_parser = parse::count_u64)]
    pub max_expansions: Option<u64>,

    /// Stop (exit 5) before the process's memory passes N MiB
    #[arg(long, value_name = "N", allow_negative_numbers = true, value_parser = parse::count_u64)]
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

    /// Show what the solver has got to while it runs, also when standard error is not a
    /// terminal (a line a second); on a terminal it is shown unless --quiet
    #[arg(long, conflicts_with = "quiet")]
    pub progress: bool,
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
    /// Why the run has no solution: an infeasible instance's reason, or which resource
    /// limit it hit (`expansions: ...`, `memory: ...`).
    reason: Option<String>,
    /// Whether a signal stopped the run early: the search (status `interrupted`) or the
    /// improvement of its plan (status `solved`, a plan improved less than asked).
    interrupted: bool,
    /// Which signal: `SIGINT` or `SIGTERM`.
    signal: Option<&'static str>,
}

pub fn run(args: &SolveArgs) -> CliResult<Code> {
    let mut solver = args.solver.build().map_err(|e| Failure::input(e.to_string()))?;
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

    let outputs = [&args.output, &args.stats].into_iter().flatten().cloned().collect();
    let signals = Signals::new(outputs);
    if let Err(e) = signals.install() {
        say(format!("warning: Ctrl-C and SIGTERM will not stop the search cleanly: {e}"));
    }
    // The process ends with the search: the budget watches its resident size, so that
    // the search stops in time for the process to exit by the limit.
    let cap = args.memory_limit_mb.map(resident_cap_bytes);
    let mut budget = Budget::unlimited()
        .with_time_limit(args.time_limit)
        .with_cancel(signals.cancel_flag())
        .with_resident_watch(cap);
    if let Some(n) = args.max_expansions {
        budget = budget.with_expansions(n);
    }
    if let Some(mb) = args.memory_limit_mb {
        budget = budget.with_memory(search_budget_bytes(mb));
    }

    say(format!(
        "solving {} ({}x{} map, {} free cells) with {}, time limit {} s",
        instance.name,
        instance.grid.width(),
        instance.grid.height(),
        instance.grid.num_cells(),
        args.solver.describe(),
        args.time_limit.as_secs_f64()
    ));
    let terminal = std::io::stderr().is_terminal();
    let report = match !args.quiet && (args.progress || terminal) {
        true => crate::progress::showing(instance.num_agents(), terminal, |p| {
            solver.solve(instance, &budget.clone().with_progress(p))
        }),
        false => solver.solve(instance, &budget),
    };
    // A signal during the search or the improvement that followed it.
    let signal = signals.received_name();
    let SolveReport { outcome, stats } = &report;
    if let Some(auto) = &stats.auto {
        let s = if auto.threads == 1 { "" } else { "s" };
        say(format!("auto picked {} on {} thread{s}: {}", auto.solver, auto.threads, auto.reason));
    }
    say(summary(&report));
    if args.solver.improve > 0.0 && outcome.solution().is_some() && stats.improve.is_none() {
        say("note: --improve skipped: its tables would not fit the memory limit".into());
    }
    if let (Some(imp), Some(soc)) = (&stats.improve, stats.soc) {
        let ms = stats.phase_ms.improve.unwrap_or(0.0);
        // Cheaper groups that met a group committed before them in a parallel round.
        let clashed =
            if imp.clashed > 0 { format!(", {} clashed with another group", imp.clashed) } else { String::new() };
        // Groups committed at their old cost.
        let moved = if imp.moved > 0 { format!(", {} moved at the same cost", imp.moved) } else { String::new() };
        let cut = if signal.is_some() { " (interrupted)" } else { "" };
        // How far from optimal it can be at most: no plan costs less than the distances.
        let ratio = if imp.sum_dist > 0 {
            format!(" ({:.4} x the sum of distances)", soc as f64 / imp.sum_dist as f64)
        } else {
            String::new()
        };
        say(format!(
            "improved: SOC {} -> {soc}{ratio} in {:.3} s on {} thread{} ({} of {} replanning attempts kept{moved}{clashed}){cut}",
            imp.soc_before,
            ms / 1e3,
            imp.threads,
            if imp.threads == 1 { "" } else { "s" },
            imp.kept,
            imp.tried
        ));
    }
    if let Some(imp) = &stats.improve {
        let asked = args.solver.improve_threads.unwrap_or(args.solver.threads());
        if imp.threads < asked as u64 {
            say(format!("note: the system would not start {asked} improvement threads; the improvement ran on 1"));
        }
    }
    let reason = match outcome {
        Outcome::Infeasible(why) => {
            say(format!("infeasible: {why}"));
            Some(why.to_string())
        }
        Outcome::ResourceLimit(limit) => {
            let why = limit_reason(*limit, args);
            say(format!("resource limit: {why}"));
            Some(why)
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
            peak_rss_kb: mapf_core::resident::peak_resident_kb(),
            instance: &instance.name,
            map: loaded.map.as_ref().map(|p| p.display().to_string()),
            scen: loaded.scen.as_ref().map(|p| p.display().to_string()),
            seed: args.solver.seed,
            time_limit_s: args.time_limit.as_secs_f64(),
            reason,
            interrupted: signal.is_some(),
            signal,
        };
        let json = serde_json::to_string_pretty(&file).context("serializing the stats").code(Code::Internal)?;
        signals.write(path, &(json + "\n"))?;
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
        file.extra.push(("seed".into(), args.solver.seed.to_string()));
        signals.write(path, &solution_file::write(&file))?;
    }
    Ok(match Code::of_status(outcome.status()) {
        Code::Interrupted if signals.received() == Some(SIGTERM) => Code::Terminated,
        code => code,
    })
}

/// Which limit a `resource_limit` run hit, starting with its name (`expansions`,
/// `memory`), as the summary prints it and the stats file's `reason` carries it.
fn limit_reason(limit: Limit, args: &SolveArgs) -> String {
    let given = |v: Option<u64>| v.map_or("-".to_string(), |v| v.to_string());
    match limit {
        Limit::Expansions => {
            format!("expansions: --max-expansions {} high-level expansions reached", given(args.max_expansions))
        }
        Limit::Memory => match args.memory_limit_mb {
            Some(mb) => format!("memory: the search would pass its share of --memory-limit-mb {mb} MiB"),
            None => "memory: the system could not give the search the memory it asked for".to_string(),
        },
        Limit::Threads { asked } => {
            format!("threads: the system would not start {asked} threads; ask for fewer with --threads")
        }
    }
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
        "{}: {}, SOC {}, LB {}, SOC/LB {ratio}, {:.3} s, HL {} / LL {} expansions",
        report.outcome.status(),
        mapf_core::agents(s.agents),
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

/// Fails early, before a long search, when `path` cannot be a file we write: it must
/// not be a folder, and a file must be creatable beside it (what [`write_file`] does:
/// a temporary file, renamed over the target). A read-only folder, or one under /proc,
/// fails here, naming the file and the reason, instead of after the search.
fn check_writable(path: &Path) -> CliResult<()> {
    if path.is_dir() {
        return Err(Failure::input(format!("{}: is a directory, not a file", path.display())));
    }
    let dir = folder_of(path);
    if !dir.is_dir() {
        return Err(Failure::input(format!("{}: the folder {} does not exist", path.display(), dir.display())));
    }
    let probe = temp_beside(path);
    match std::fs::OpenOptions::new().write(true).create_new(true).open(&probe) {
        Ok(_) => {
            let _ = std::fs::remove_file(&probe);
            Ok(())
        }
        Err(e) => Err(Failure::input(format!(
            "{}: cannot create a file in the folder {}: {e}",
            path.display(),
            dir.display()
        ))),
    }
}

/// The folder `path` is in (`.` for a bare file name).
fn folder_of(path: &Path) -> &Path {
    path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."))
}

/// `.NAME.tmp-PID` beside `path`: where [`write_file`] writes before renaming.
pub(crate) fn temp_beside(path: &Path) -> PathBuf {
    let name = path.file_name().map_or_else(|| "out".into(), |n| n.to_string_lossy().into_owned());
    folder_of(path).join(format!(".{name}.tmp-{}", std::process::id()))
}

/// Writes `text` to `path` whole or not at all: into a temporary file beside it, then
/// renamed over it, so an existing file is replaced only once the new one is complete.
pub fn write_file(path: &Path, text: &str) -> CliResult<()> {
    let temp = temp_beside(path);
    let written = std::fs::write(&temp, text).and_then(|()| std::fs::rename(&temp, path));
    if written.is_err() {
        let _ = std::fs::remove_file(&temp);
    }
    written.with_context(|| format!("cannot write {}", path.display())).bad_input()
}

/// `VmHWM` of /proc/self/status in kB, where it exists (Linux).
/// What `--memory-limit-mb` leaves the search's own estimate
/// ([`mapf_core::Budget::max_memory_bytes`]): 16 MiB less for the program, its instance
/// and its threads, and a tenth less for what the estimate leaves out (short-lived lists,
/// buffers being moved). The estimate counts the allocator's chunks; the resident cap
/// ([`resident_cap_bytes`]) checks the real figure beside it.
pub fn search_budget_bytes(limit_mb: u64) -> u64 {
    const PROGRAM_BYTES: u64 = 16 << 20;
    limit_mb.saturating_mul(1 << 20).saturating_sub(PROGRAM_BYTES) / 10 * 9
}

/// The resident size at which a run with `--memory-limit-mb` stops: the limit less a
/// margin (a twentieth of it, 4 MiB at least) for what the process still allocates
/// after the stop (the summary, the stats, the plan) and for the growth between two
/// reads of the resident size.
pub fn resident_cap_bytes(limit_mb: u64) -> u64 {
    let limit = limit_mb.saturating_mul(1 << 20);
    limit.saturating_sub((limit / 20).max(4 << 20))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `--help` lists the user's flags first and the tuning knobs after them under their
    /// own heading, each flag with a one-line help.
    #[test]
    fn the_help_puts_tuning_knobs_apart_with_one_line_each() {
        let help = SolveArgs::augment_args(clap::Command::new("solve")).term_width(200).render_help().to_string();
        let tuning = help.find(mapf_solvers::TUNING).expect("a tuning heading");
        for user in
            ["--map", "--scen", "--agents", "--algo", "--w", "--threads", "--time-limit", "--improve <", "--output"]
        {
            let at = help.find(user).unwrap_or_else(|| panic!("{user} not in {help}"));
            assert!(at < tuning, "{user} is not among the user's flags");
        }
        for knob in [
            "--alpha",
            "--root-batch",
            "--root-cap",
            "--min-yield",
            "--root-order",
            "--root-penalty",
            "--root-safe",
            "--repair-group",
            "--repair-window",
            "--ll-cap",
            "--ll-greed",
            "--improve-threads",
            "--distribution",
            "--helper-heuristic",
            "--no-bypass",
        ] {
            let at = help.find(knob).unwrap_or_else(|| panic!("{knob} not in {help}"));
            assert!(at > tuning, "{knob} is not under the tuning heading");
        }
        for line in help.lines().filter(|l| l.trim_start().starts_with('-')) {
            assert!(line.len() <= 200 && !line.trim_end().ends_with(','), "a help wraps: {line}");
        }
        // an indented line that is not a flag would be a flag's help going on
        let wrapped = help.lines().filter(|l| l.starts_with(' ') && !l.trim_start().starts_with('-')).count();
        assert_eq!(wrapped, 0, "every flag's help is one line:\n{help}");
        // the defaults the help states by hand are the solvers'
        let help = help.split_whitespace().collect::<Vec<_>>().join(" ");
        for default in [
            pb_ecbs::DEFAULT_ALPHA.to_string(),
            pb_ecbs::DEFAULT_ROOT_BATCH.to_string(),
            pb_ecbs::DEFAULT_ROOT_EFFORT_CAP.unwrap_or(0).to_string(),
            pb_ecbs::DEFAULT_MIN_YIELD.to_string(),
            pb_ecbs::DEFAULT_ROOT_ORDER.name().to_string(),
            pb_ecbs::DEFAULT_ROOT_PENALTY.to_string(),
            pb_ecbs::DEFAULT_ROOT_SAFE.to_string(),
            ecbs_serial::ecbs::DEFAULT_LL_EFFORT_CAP.to_string(),
            dp_ecbs::Distribution::default().name().to_string(),
        ] {
            assert!(help.contains(&format!("[default: {default}]")), "no [default: {default}] in {help}");
        }
        let helper = dp_ecbs::default_helper_heuristic(ecbs_serial::HighLevel::Ees).name();
        let helper = format!("[default: --hl-heuristic's, else {helper} for dp-eecbs]");
        assert!(help.contains(&helper), "no {helper} in {help}");
        let greed = format!("[default: {} with pb-ecbs and pb-eecbs, else 0]", pb_ecbs::DEFAULT_GREED);
        assert!(help.contains(&greed), "no {greed} in {help}");
    }

    #[test]
    fn one_agent_is_one_agent() {
        let stats = Stats { agents: 1, ..Stats::default() };
        let report = SolveReport { outcome: Outcome::Timeout, stats };
        assert!(summary(&report).starts_with("timeout: 1 agent, SOC -"), "{}", summary(&report));
        assert_eq!(mapf_core::agents(2), "2 agents");
    }

    #[test]
    fn summary_reads_well_without_a_solution() {
        let stats = Stats { agents: 3, runtime_ms: 1500.0, hl_expanded: 2, ll_expanded: 40, ..Stats::default() };
        let report = SolveReport { outcome: Outcome::Timeout, stats };
        assert_eq!(summary(&report), "timeout: 3 agents, SOC -, LB -, SOC/LB -, 1.500 s, HL 2 / LL 40 expansions");
    }

    #[test]
    fn the_memory_limit_leaves_room_for_the_program() {
        assert_eq!(search_budget_bytes(16), 0);
        assert_eq!(search_budget_bytes(1), 0);
        assert_eq!(search_budget_bytes(116), 90 << 20);
        assert!(search_budget_bytes(u64::MAX) > u64::MAX / 10 * 8);
        // the resident cap: a twentieth below the limit, 4 MiB at least
        assert_eq!(resident_cap_bytes(1000), (1000 << 20) - (1000 << 20) / 20);
        assert_eq!(resident_cap_bytes(40), 36 << 20);
        assert_eq!(resident_cap_bytes(2), 0);
    }
}

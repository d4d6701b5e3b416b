//! `cargo xtask sweep report`: an experiment's records aggregated per point (family,
//! agent count, solver), drawn as plots (SVG and PNG) and written as Markdown tables.
//!
//! The rules of the numbers (docs/sweeps.md): a run that did not solve its
//! instance counts at the time limit in the mean run time, and SOC / LB is averaged
//! over the solved runs that report both. When a task was run more than once, the
//! latest record counts.

use crate::sweep::plot::{self, Chart, Series, Ticks};
use crate::sweep::record::{Record, RunStatus, latest_per_task};
use crate::sweep::spec::Experiment;
use crate::sweep::spec::Run;
use anyhow::{Context, Result};
use std::collections::HashMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Every status but `solved`, in the order the report lists them.
const UNSOLVED: [RunStatus; 8] = [
    RunStatus::Timeout,
    RunStatus::Infeasible,
    RunStatus::ResourceLimit,
    RunStatus::Failed,
    RunStatus::Killed,
    RunStatus::OutOfMemory,
    RunStatus::Crashed,
    RunStatus::Invalid,
];

/// The aggregate of one (family, agent count, solver): a row of the tables, a point of
/// the plots. A point the experiment names but no record reaches has zero runs.
#[derive(Clone, Debug, PartialEq)]
struct Point {
    family: String,
    agents: usize,
    solver: String,
    runs: usize,
    solved: usize,
    /// Mean of [`Record::time_for_mean`]: failures count at the time limit.
    mean_time_s: Option<f64>,
    /// Mean SOC / LB over the solved runs that report both.
    soc_over_lb: Option<f64>,
    /// Mean SOC / the sum of the start-goal distances over the solved runs that report it.
    soc_over_dist: Option<f64>,
    /// The same for the search's own plans, over the solved runs that were improved
    /// after the search.
    soc_over_lb_before_improve: Option<f64>,
    /// Means over the runs that report them (whatever their status).
    hl_expanded: Option<f64>,
    ll_expanded: Option<f64>,
    hl_per_s: Option<f64>,
    /// Mean root time, and mean HL expansions per second after the root, over the runs
    /// that report the root's time.
    root_s: Option<f64>,
    hl_per_s_after_root: Option<f64>,
    peak_rss_kb: Option<u64>,
}

impl Point {
    fn success(&self) -> Option<f64> {
        (self.runs > 0).then(|| self.solved as f64 / self.runs as f64)
    }
}

/// The records of a report, deduplicated, in order, and aggregated.
#[derive(Debug)]
struct Aggregate<'a> {
    /// The latest record of each task, in the order of the input.
    records: Vec<&'a Record>,
    /// The experiment's families in file order, then any others the records name.
    families: Vec<String>,
    /// The experiment's solvers in file order, then any others the records name.
    solvers: Vec<String>,
    /// Each solver's parameters: from its records, or else from the experiment.
    params: Vec<Option<Run>>,
    /// Ordered by family, then agent count (ascending), then solver.
    points: Vec<Point>,
}

fn push_new(list: &mut Vec<String>, name: &str) {
    if !list.iter().any(|n| n == name) {
        list.push(name.to_string());
    }
}

fn mean(values: impl IntoIterator<Item = f64>) -> Option<f64> {
    let (mut sum, mut n) = (0.0, 0usize);
    for v in values {
        sum += v;
        n += 1;
    }
    (n > 0).then(|| sum / n as f64)
}

fn aggregate<'a>(experiment: &Experiment, records: &'a [Record]) -> Aggregate<'a> {
    let records = latest_per_task(records);
    let mut families: Vec<String> = Vec::new();
    for f in &experiment.families {
        push_new(&mut families, &f.name());
    }
    let mut solvers: Vec<String> = Vec::new();
    for s in &experiment.solvers {
        push_new(&mut solvers, &s.name);
    }
    for r in &records {
        push_new(&mut families, &r.family);
        push_new(&mut solvers, &r.solver);
    }
    let params = solvers
        .iter()
        .map(|name| {
            records
                .iter()
                .find(|r| &r.solver == name)
                .map(|r| r.params.clone())
                .or_else(|| experiment.solvers.iter().find(|s| &s.name == name).map(|s| s.run.clone()))
        })
        .collect();

    let mut groups: HashMap<(&str, usize, &str), Vec<&Record>> = HashMap::new();
    for r in &records {
        groups.entry((r.family.as_str(), r.agents, r.solver.as_str())).or_default().push(r);
    }
    let mut points = Vec::new();
    for family in &families {
        let mut agents: Vec<usize> = experiment
            .families
            .iter()
            .filter(|f| &f.name() == family)
            .flat_map(|f| f.agents.iter().copied())
            .chain(records.iter().filter(|r| &r.family == family).map(|r| r.agents))
            .collect();
        agents.sort_unstable();
        agents.dedup();
        for &n in &agents {
            for solver in &solvers {
                let runs = groups.get(&(family.as_str(), n, solver.as_str())).map(Vec::as_slice).unwrap_or_default();
                points.push(Point {
                    family: family.clone(),
                    agents: n,
                    solver: solver.clone(),
                    runs: runs.len(),
                    solved: runs.iter().filter(|r| r.status.is_solved()).count(),
                    mean_time_s: mean(runs.iter().map(|r| r.time_for_mean())),
                    soc_over_lb: mean(runs.iter().filter_map(|r| r.soc_over_lb())),
                    soc_over_dist: mean(runs.iter().filter_map(|r| r.soc_over_dist())),
                    soc_over_lb_before_improve: mean(runs.iter().filter_map(|r| r.soc_over_lb_before_improve())),
                    hl_expanded: mean(runs.iter().filter_map(|r| r.hl_expanded).map(|v| v as f64)),
                    ll_expanded: mean(runs.iter().filter_map(|r| r.ll_expanded).map(|v| v as f64)),
                    hl_per_s: mean(runs.iter().filter_map(|r| r.hl_per_s())),
                    root_s: mean(runs.iter().filter_map(|r| r.root_s)),
                    hl_per_s_after_root: mean(runs.iter().filter_map(|r| r.hl_per_s_after_root())),
                    peak_rss_kb: runs.iter().filter_map(|r| r.peak_rss_kb).max(),
                });
            }
        }
    }
    Aggregate { records, families, solvers, params, points }
}

impl Aggregate<'_> {
    fn family_points<'s>(&'s self, family: &'s str) -> impl Iterator<Item = &'s Point> + 's {
        self.points.iter().filter(move |p| p.family == family)
    }

    /// The solvers (by index) with at least one run in `family`.
    fn solvers_in(&self, family: &str) -> Vec<usize> {
        (0..self.solvers.len())
            .filter(|&s| self.family_points(family).any(|p| p.solver == self.solvers[s] && p.runs > 0))
            .collect()
    }

    /// The time limit of `family`'s plots: the experiment's, or a longer one a record ran with.
    fn time_limit(&self, experiment: &Experiment, family: &str) -> f64 {
        self.records
            .iter()
            .filter(|r| r.family == family)
            .map(|r| r.time_limit_s)
            .filter(|t| t.is_finite())
            .fold(experiment.time_limit_s, f64::max)
    }
}

/// (threads, runs, solved) of a point of the thread plot.
type ThreadPoint = (usize, usize, usize);

/// A line of the thread plot: solvers that differ only in their thread count.
#[derive(Clone, Debug, PartialEq)]
struct ThreadLine {
    label: String,
    /// By threads ascending.
    points: Vec<ThreadPoint>,
}

/// The lines of `family`'s thread plot: solvers grouped by all their parameters but the
/// thread count; a group with at least two thread counts is a line, its y the success
/// rate over all the family's runs of that solver.
fn thread_lines(agg: &Aggregate, family: &str) -> Vec<ThreadLine> {
    let mut groups: Vec<(Run, Vec<ThreadPoint>)> = Vec::new();
    for s in agg.solvers_in(family) {
        let Some(params) = &agg.params[s] else { continue };
        let (runs, solved) = agg
            .family_points(family)
            .filter(|p| p.solver == agg.solvers[s])
            .fold((0, 0), |(r, k), p| (r + p.runs, k + p.solved));
        let key = params.without_threads();
        let at = match groups.iter().position(|(k, _)| *k == key) {
            Some(i) => i,
            None => {
                groups.push((key, Vec::new()));
                groups.len() - 1
            }
        };
        let points = &mut groups[at].1;
        let threads = params.threads();
        match points.iter_mut().find(|(t, _, _)| *t == threads) {
            Some(p) => {
                p.1 += runs;
                p.2 += solved;
            }
            None => points.push((threads, runs, solved)),
        }
    }
    let mut lines = Vec::new();
    for (key, mut points) in groups.iter().cloned() {
        if points.len() < 2 {
            continue;
        }
        points.sort_unstable();
        let label = key.describe_without_threads();
        lines.push(ThreadLine { label, points });
    }
    lines
}

/// The plots of `family`: (file stem, chart). The SOC / LB plot is left out when no run
/// was solved with a bound, the thread plot when no solver comes in two thread counts.
fn family_charts(experiment: &Experiment, agg: &Aggregate, family: &str) -> Vec<(String, Chart)> {
    let solvers = agg.solvers_in(family);
    let title = |what: &str| format!("{}: {family}: {what}", experiment.name);
    let agents_range = plot::padded_range(agg.family_points(family).map(|p| p.agents as f64));
    let series = |value: &dyn Fn(&Point) -> Option<f64>| -> Vec<Series> {
        solvers
            .iter()
            .map(|&s| Series {
                label: agg.solvers[s].clone(),
                style: s,
                points: agg
                    .family_points(family)
                    .filter(|p| p.solver == agg.solvers[s])
                    .filter_map(|p| value(p).map(|v| (p.agents as f64, v)))
                    .collect(),
            })
            .collect()
    };
    let stem = plot::sanitize(family);
    let mut charts = Vec::new();

    let limit = agg.time_limit(experiment, family);
    charts.push((
        format!("{stem}-runtime"),
        Chart {
            title: title("mean runtime"),
            x_desc: "agents".into(),
            y_desc: "mean runtime (s; failures at the limit)".into(),
            x_range: agents_range.clone(),
            y_range: 0.0..limit * 1.04,
            x_ticks: Ticks::Integer,
            y_ticks: Ticks::Number,
            reference: Some((limit, format!("time limit ({} s)", plot_number(limit)))),
            series: series(&|p| p.mean_time_s),
        },
    ));
    charts.push((
        format!("{stem}-success"),
        Chart {
            title: title("success rate"),
            x_desc: "agents".into(),
            y_desc: "instances solved (%)".into(),
            x_range: agents_range.clone(),
            y_range: -0.02..1.02,
            x_ticks: Ticks::Integer,
            y_ticks: Ticks::Percent,
            reference: None,
            series: series(&Point::success),
        },
    ));
    let mut soc = series(&|p| p.soc_over_lb);
    if soc.iter().any(|s| !s.points.is_empty()) {
        for s in soc.iter_mut().filter(|s| s.points.is_empty()) {
            s.label.push_str(" (none solved)");
        }
        let values = soc.iter().flat_map(|s| s.points.iter().map(|&(_, y)| y));
        charts.push((
            format!("{stem}-soc-lb"),
            Chart {
                title: title("solution quality"),
                x_desc: "agents".into(),
                y_desc: "mean SOC / LB (solved runs)".into(),
                x_range: agents_range,
                y_range: plot::padded_range(values.chain([1.0])),
                x_ticks: Ticks::Integer,
                y_ticks: Ticks::Number,
                reference: None,
                series: soc,
            },
        ));
    }
    let lines = thread_lines(agg, family);
    if !lines.is_empty() {
        let threads = lines.iter().flat_map(|l| l.points.iter().map(|&(t, _, _)| t as f64));
        charts.push((
            format!("{stem}-threads"),
            Chart {
                title: title("success by thread count"),
                x_desc: "threads".into(),
                y_desc: "instances solved, all agent counts (%)".into(),
                x_range: plot::padded_range(threads),
                y_range: -0.02..1.02,
                x_ticks: Ticks::Integer,
                y_ticks: Ticks::Percent,
                reference: None,
                series: lines
                    .iter()
                    .enumerate()
                    .map(|(i, l)| Series {
                        label: l.label.clone(),
                        style: i,
                        points: l
                            .points
                            .iter()
                            .filter(|&&(_, runs, _)| runs > 0)
                            .map(|&(t, runs, solved)| (t as f64, solved as f64 / runs as f64))
                            .collect(),
                    })
                    .collect(),
            },
        ));
    }
    charts
}

/// A number without trailing zeros (`60`, `0.5`, `2.25`).
fn plot_number(v: f64) -> String {
    let s = format!("{v:.3}");
    s.trim_end_matches('0').trim_end_matches('.').to_string()
}

fn percent(v: f64) -> String {
    format!("{}%", plot_number((v * 1000.0).round() / 10.0))
}

/// A mean count: whole above 100, one decimal below.
fn count(v: f64) -> String {
    if v.abs() >= 100.0 { format!("{v:.0}") } else { format!("{v:.1}") }
}

fn or_dash(v: Option<String>) -> String {
    v.unwrap_or_else(|| "-".to_string())
}

/// Text for a Markdown table cell or a list item: one line, no table separators.
fn cell(text: &str) -> String {
    text.replace('\n', " ").replace('\r', "").replace('|', "\\|")
}

fn family_table(agg: &Aggregate, family: &str) -> String {
    // The search's own SOC/LB, only for families with improved runs.
    let improved = agg.family_points(family).any(|p| p.soc_over_lb_before_improve.is_some());
    let (head, rule) = if improved { (" SOC/LB before improving |", "---:|") } else { ("", "") };
    // SOC over the sum of distances, only for families whose runs report it.
    let by_dist = agg.family_points(family).any(|p| p.soc_over_dist.is_some());
    let head = format!("{}{head}", if by_dist { " SOC/dist |" } else { "" });
    let rule = format!("{}{rule}", if by_dist { "---:|" } else { "" });
    let mut out = String::new();
    let _ = writeln!(
        out,
        "| agents | solver | runs | solved | success | mean time (s) | SOC/LB |{head} HL exp | HL/s | root (s) | HL/s after root | peak RSS (MB) |"
    );
    let _ = writeln!(out, "|---:|:---|---:|---:|---:|---:|---:|{rule}---:|---:|---:|---:|---:|");
    for p in agg.family_points(family) {
        let mut before = match improved {
            true => format!(" {} |", or_dash(p.soc_over_lb_before_improve.map(|r| format!("{r:.4}")))),
            false => String::new(),
        };
        if by_dist {
            before = format!(" {} |{before}", or_dash(p.soc_over_dist.map(|r| format!("{r:.4}"))));
        }
        let _ = writeln!(
            out,
            "| {} | {} | {} | {} | {} | {} | {} |{before} {} | {} | {} | {} | {} |",
            p.agents,
            cell(&p.solver),
            p.runs,
            p.solved,
            or_dash(p.success().map(percent)),
            or_dash(p.mean_time_s.map(|t| format!("{t:.3}"))),
            or_dash(p.soc_over_lb.map(|r| format!("{r:.4}"))),
            or_dash(p.hl_expanded.map(count)),
            or_dash(p.hl_per_s.map(|v| format!("{v:.0}"))),
            or_dash(p.root_s.map(|t| format!("{t:.2}"))),
            or_dash(p.hl_per_s_after_root.map(|v| format!("{v:.0}"))),
            or_dash(p.peak_rss_kb.map(|kb| format!("{:.1}", kb as f64 / 1024.0))),
        );
    }
    out
}

fn tables(agg: &Aggregate) -> String {
    let mut out = String::new();
    for family in &agg.families {
        let _ = writeln!(out, "### {}\n", cell(family));
        out.push_str(&family_table(agg, family));
        out.push('\n');
    }
    out
}

/// The per-family Markdown tables of the report (a `###` heading and a table each):
/// agents, solver, runs, solved, success, mean time, SOC/LB, HL expansions, HL/s, peak RSS.
pub fn summary_tables(experiment: &Experiment, records: &[Record]) -> String {
    tables(&aggregate(experiment, records))
}

/// The table of mean high-level expansions: a row per (family, agents), a column per
/// solver (with its thread count), each cell `mean (rate/s)`.
fn expansions_table(agg: &Aggregate) -> String {
    let mut out = String::from("| family | agents |");
    for (name, params) in agg.solvers.iter().zip(&agg.params) {
        match params {
            Some(p) => {
                let _ = write!(out, " {} ({} thr) |", cell(name), p.threads());
            }
            None => {
                let _ = write!(out, " {} |", cell(name));
            }
        }
    }
    out.push_str("\n|:---|---:|");
    out.push_str(&"---:|".repeat(agg.solvers.len()));
    out.push('\n');
    for family in &agg.families {
        let points: Vec<&Point> = agg.family_points(family).collect();
        for row in points.chunk_by(|a, b| a.agents == b.agents) {
            let Some(first) = row.first() else { continue };
            let _ = write!(out, "| {} | {} |", cell(family), first.agents);
            for p in row {
                let text = match (p.hl_expanded, p.hl_per_s) {
                    (Some(hl), Some(rate)) => format!("{} ({:.0}/s)", count(hl), rate),
                    (Some(hl), None) => count(hl),
                    _ => "-".to_string(),
                };
                let _ = write!(out, " {text} |");
            }
            out.push('\n');
        }
    }
    out
}

fn expansions_md(experiment: &Experiment, agg: &Aggregate) -> String {
    let mut out = format!("# High-level expansions: {}\n\n", experiment.name);
    out.push_str(
        "Mean high-level expansions per run, and in parentheses the mean expansions per second of \
         run time, over the runs that report them (whatever their status: a timeout counts what it \
         expanded before the limit).\n\n",
    );
    out.push_str(&expansions_table(agg));
    out
}

/// `value (n runs)` for each distinct value, in order of first appearance.
fn distinct<T: PartialEq + Clone>(values: impl IntoIterator<Item = T>) -> Vec<(T, usize)> {
    let mut out: Vec<(T, usize)> = Vec::new();
    for v in values {
        match out.iter_mut().find(|(u, _)| *u == v) {
            Some(entry) => entry.1 += 1,
            None => out.push((v, 1)),
        }
    }
    out
}

fn summary_md(experiment: &Experiment, agg: &Aggregate, total: usize, plots: &[(String, Vec<String>)]) -> String {
    let mut out = format!("# Sweep report: {}\n\n", experiment.name);
    if !experiment.description.trim().is_empty() {
        let _ = writeln!(out, "{}\n", experiment.description.trim());
    }
    let _ = writeln!(out, "- Records: {total} ({} tasks, the latest record of each counts)", agg.records.len());
    let _ = writeln!(out, "- Time limit: {} s per run", plot_number(experiment.time_limit_s));
    let revisions: Vec<String> = distinct(agg.records.iter().map(|r| (r.git_rev.clone(), r.git_dirty == Some(true))))
        .into_iter()
        .map(|((rev, dirty), n)| {
            format!("`{}`{} ({n} runs)", rev.as_deref().unwrap_or("unknown"), if dirty { " dirty" } else { "" })
        })
        .collect();
    let _ = writeln!(out, "- Revisions: {}", if revisions.is_empty() { "none".into() } else { revisions.join(", ") });
    let cores: Vec<String> =
        distinct(agg.records.iter().map(|r| r.cores)).into_iter().map(|(c, n)| format!("{c} ({n} runs)")).collect();
    let _ = writeln!(out, "- Cores: {}", if cores.is_empty() { "none".into() } else { cores.join(", ") });
    out.push('\n');

    let bad: Vec<&&Record> = agg.records.iter().filter(|r| r.status.is_failure()).collect();
    if !bad.is_empty() {
        let _ = writeln!(out, "## WARNING: {} invalid or crashed runs\n", bad.len());
        out.push_str("> **These runs point at a bug in a solver (or the sweep); do not trust the numbers until they are explained.**\n\n");
        for r in bad {
            let problem = r.problem.as_deref().map(cell).unwrap_or_else(|| "no details".to_string());
            let _ = writeln!(out, "- **{}** `{}`: {problem}", r.status.name(), r.task);
        }
        out.push('\n');
    }

    out.push_str("## Results\n\n");
    out.push_str(
        "Mean time counts every run that did not solve its instance at the time limit; SOC/LB is the \
         mean over solved runs that report both; HL exp and HL/s are means over the runs that report them; \
         root is the time our solvers spend building the root node (inside the run time; runs stopped \
         before the root was built report none), and HL/s after root the rate over the run time left \
         after the distance tables and the root (over the runs that report the root); peak RSS is the \
         largest of the runs.",
    );
    if agg.points.iter().any(|p| p.soc_over_lb_before_improve.is_some()) {
        out.push_str(
            " Solvers with an improvement after the search report the improved plan's SOC/LB, and \
             SOC/LB before improving is the search's own plan; their mean time includes the improvement, \
             their HL/s counts the search's time only.",
        );
    }
    out.push_str("\n\n");
    out.push_str(&tables(agg));

    if !experiment.checkpoints_s.is_empty() {
        out.push_str("## Anytime\n\n");
        out.push_str(
            "The best plan each run had at each checkpoint (seconds into its solve): an improved run's \
             from its SOC trace, any other run's when it ended by then (an external solver told to stop at \
             the checkpoint counts when it ended within 5% past it). SOC/dist is the mean SOC over the sum \
             of the agents' start-goal distances, over the runs with a plan then; first plan is the mean \
             time to the search's plan over the solved runs.\n\n",
        );
        for family in &agg.families {
            let _ = writeln!(out, "### {}\n", cell(family));
            out.push_str(&anytime_table(experiment, agg, family));
            out.push('\n');
        }
    }

    out.push_str("## Runs not solved\n\n");
    let mut any = false;
    for solver in &agg.solvers {
        let counts: Vec<String> = UNSOLVED
            .iter()
            .filter_map(|&status| {
                let n = agg.records.iter().filter(|r| &r.solver == solver && r.status == status).count();
                (n > 0).then(|| format!("{n} {}", status.name()))
            })
            .collect();
        if !counts.is_empty() {
            any = true;
            let _ = writeln!(out, "- {}: {}", cell(solver), counts.join(", "));
        }
    }
    if !any {
        out.push_str("Every run solved its instance.\n");
    }
    out.push('\n');

    out.push_str("## Plots\n\n");
    for (family, files) in plots {
        let _ = writeln!(out, "### {}\n", cell(family));
        for file in files {
            let _ = writeln!(out, "![{file}]({file})\n");
        }
    }

    out.push_str("## High-level expansions\n\n");
    out.push_str("Mean high-level expansions per run (mean expansions per second in parentheses).\n\n");
    out.push_str(&expansions_table(agg));
    out
}

/// The runs of one (family, agent count, solver).
fn runs_of<'r>(agg: &'r Aggregate, family: &str, agents: usize, solver: &str) -> Vec<&'r Record> {
    agg.records.iter().filter(|r| r.family == family && r.agents == agents && r.solver == solver).copied().collect()
}

/// How many of `runs` had a plan `at_s` seconds into their solve, and their mean SOC /
/// sum of distances then.
fn soc_over_dist_at(runs: &[&Record], at_s: f64) -> (usize, Option<f64>) {
    let values: Vec<f64> = runs.iter().filter_map(|r| r.soc_over_dist_at(at_s)).collect();
    (values.len(), mean(values))
}

/// When a solved run had its first plan: its trace's first point, else its run time.
fn first_plan_s(r: &Record) -> Option<f64> {
    if !r.status.is_solved() {
        return None;
    }
    Some(r.soc_trace.as_ref().and_then(|t| t.first()).map_or(r.runtime_s, |p| p.0))
}

/// The "Anytime" table of `family`: per agent count and solver, the mean time to the first
/// plan, and at every checkpoint the runs with a plan by then and their mean SOC / sum
/// of distances.
fn anytime_table(experiment: &Experiment, agg: &Aggregate, family: &str) -> String {
    let mut out = String::from("| agents | solver | runs | first plan (s) |");
    let mut rule = String::from("|---:|:---|---:|---:|");
    for c in &experiment.checkpoints_s {
        let _ = write!(out, " plans at {0} s | SOC/dist at {0} s |", plot_number(*c));
        rule.push_str("---:|---:|");
    }
    let _ = writeln!(out, "\n{rule}");
    for p in agg.family_points(family).filter(|p| p.runs > 0) {
        let runs = runs_of(agg, family, p.agents, &p.solver);
        let first = mean(runs.iter().filter_map(|r| first_plan_s(r)));
        let _ = write!(
            out,
            "| {} | {} | {} | {} |",
            p.agents,
            cell(&p.solver),
            p.runs,
            or_dash(first.map(|t| format!("{t:.2}")))
        );
        for &c in &experiment.checkpoints_s {
            let (plans, ratio) = soc_over_dist_at(&runs, c);
            let _ = write!(out, " {plans} | {} |", or_dash(ratio.map(|r| format!("{r:.4}"))));
        }
        out.push('\n');
    }
    out
}

/// The times at which a solver with traces is drawn in the SOC-over-time plots.
const ANYTIME_STEPS: usize = 60;

/// Per agent count of `family` whose runs report their sum of distances: mean SOC / sum
/// of distances over time, a line per solver (from the runs' traces, over the runs with a
/// plan by then; a solver without traces is drawn at the checkpoints).
fn anytime_charts(experiment: &Experiment, agg: &Aggregate, family: &str) -> Vec<(String, Chart)> {
    let limit = agg.time_limit(experiment, family);
    let mut agents: Vec<usize> =
        agg.family_points(family).filter(|p| p.soc_over_dist.is_some()).map(|p| p.agents).collect();
    agents.dedup();
    let mut charts = Vec::new();
    for n in agents {
        let mut series = Vec::new();
        for s in agg.solvers_in(family) {
            let runs = runs_of(agg, family, n, &agg.solvers[s]);
            let traced = runs.iter().any(|r| r.soc_trace.is_some());
            let times: Vec<f64> = match traced {
                true => (1..=ANYTIME_STEPS).map(|i| limit * i as f64 / ANYTIME_STEPS as f64).collect(),
                false => experiment.checkpoints_s.clone(),
            };
            let points: Vec<(f64, f64)> =
                times.into_iter().filter_map(|t| soc_over_dist_at(&runs, t).1.map(|v| (t, v))).collect();
            if !points.is_empty() {
                series.push(Series { label: agg.solvers[s].clone(), style: s, points });
            }
        }
        if series.is_empty() {
            continue;
        }
        let values = series.iter().flat_map(|s| s.points.iter().map(|&(_, y)| y));
        charts.push((
            format!("{}-{n}-anytime", plot::sanitize(family)),
            Chart {
                title: format!("{}: {family}, {n} agents: SOC over time", experiment.name),
                x_desc: "seconds into the run".into(),
                y_desc: "mean SOC / sum of distances (runs with a plan)".into(),
                x_range: 0.0..limit * 1.02,
                y_range: plot::padded_range(values.chain([1.0])),
                x_ticks: Ticks::Number,
                y_ticks: Ticks::Number,
                reference: None,
                series,
            },
        ));
    }
    charts
}

/// Writes the report of `experiment` from `records` into `dir` (created if missing) and returns the files written.
///
/// The files: `summary.md`, `expansions.md`, and per family `{family}-runtime`,
/// `{family}-success`, `{family}-soc-lb` (when a run was solved with a bound) and
/// `{family}-threads` (when solvers differ only in their thread count), each as `.svg`
/// and `.png`.
pub fn write_report(experiment: &Experiment, records: &[Record], dir: &Path) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let agg = aggregate(experiment, records);
    let mut written = Vec::new();
    let mut plots = Vec::new();
    for family in &agg.families {
        let mut svgs = Vec::new();
        let mut charts = family_charts(experiment, &agg, family);
        if !experiment.checkpoints_s.is_empty() {
            charts.extend(anytime_charts(experiment, &agg, family));
        }
        for (stem, chart) in charts {
            let files = plot::write_chart(&chart, dir, &stem)?;
            svgs.extend(
                files
                    .iter()
                    .filter(|f| f.extension().is_some_and(|e| e == "svg"))
                    .filter_map(|f| f.file_name().map(|n| n.to_string_lossy().into_owned())),
            );
            written.extend(files);
        }
        plots.push((family.clone(), svgs));
    }
    let write = |name: &str, text: String, written: &mut Vec<PathBuf>| -> Result<()> {
        let path = dir.join(name);
        std::fs::write(&path, text).with_context(|| format!("cannot write {}", path.display()))?;
        written.push(path);
        Ok(())
    };
    write("summary.md", summary_md(experiment, &agg, records.len(), &plots), &mut written)?;
    write("expansions.md", expansions_md(experiment, &agg), &mut written)?;
    Ok(written)
}

#[cfg(test)]
mod tests {
    use super::*;

    const TOML: &str = r#"
name = "unit"
description = "A small experiment for the report's tests."
time_limit_s = 10.0
instances_per_point = 2

[[families]]
name = "room"
map = "room-32-32-4.map"
source = "random"
agents = [10, 20]

[[solvers]]
name = "ecbs"
algo = "ecbs"

[[solvers]]
name = "dp-t1"
algo = "dp-ecbs"
threads = 1

[[solvers]]
name = "dp-t2"
algo = "dp-ecbs"
threads = 2
"#;

    fn experiment() -> Experiment {
        Experiment::parse(TOML, Path::new("x.toml")).expect("the test experiment parses")
    }

    /// A record of `solver` on instance `seed` of `room` with `agents` agents.
    fn record(solver: &str, agents: usize, seed: u64, status: RunStatus, runtime_s: f64) -> Record {
        let threads = if solver == "dp-t2" { 2 } else { 1 };
        let algo = if solver == "ecbs" { mapf_solvers::Algo::Ecbs } else { mapf_solvers::Algo::DpEcbs };
        let solved = status.is_solved();
        Record {
            task: format!("{solver}|room-32-32-4-seed{seed}:{agents}"),
            experiment: "unit".into(),
            index: 0,
            family: "room".into(),
            map: "room-32-32-4.map".into(),
            instance: format!("room-32-32-4-seed{seed}"),
            agents,
            solver: solver.into(),
            params: Run::Ours(mapf_solvers::SolverSpec {
                algo,
                threads: (algo == mapf_solvers::Algo::DpEcbs).then_some(threads),
                distribution: (algo == mapf_solvers::Algo::DpEcbs).then_some(dp_ecbs::Distribution::Random),
                ..mapf_solvers::SolverSpec::default()
            }),
            time_limit_s: 10.0,
            status,
            problem: (!solved).then(|| format!("{} on purpose", status.name())),
            runtime_s,
            wall_s: runtime_s + 0.1,
            soc: solved.then_some(110),
            lb: solved.then_some(100),
            makespan: solved.then_some(20),
            hl_expanded: Some(100),
            root_s: None,
            distances_s: None,
            improve_s: None,
            soc_before_improve: None,
            sum_dist: None,
            soc_trace: None,
            ll_expanded: Some(1000),
            target_splits: None,
            corridor_splits: None,
            rectangle_splits: None,
            peak_rss_kb: Some(2048),
            git_rev: Some("abc1234".into()),
            git_dirty: Some(false),
            cores: 2,
            host: None,
            unix_time: 1000,
        }
    }

    fn point<'a>(agg: &'a Aggregate, agents: usize, solver: &str) -> &'a Point {
        agg.points.iter().find(|p| p.agents == agents && p.solver == solver).expect("the point exists")
    }

    /// A fresh directory under the system's temp directory.
    fn temp_dir(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("xtask-report-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        dir
    }

    #[test]
    fn aggregates_per_point() {
        let e = experiment();
        let mut a = record("ecbs", 10, 0, RunStatus::Solved, 1.0);
        a.soc = Some(120);
        let records =
            vec![a, record("ecbs", 10, 1, RunStatus::Timeout, 10.5), record("dp-t2", 20, 0, RunStatus::Solved, 3.0)];
        let agg = aggregate(&e, &records);
        // Every (agents, solver) of the experiment is a point, in file order, agents ascending.
        let order: Vec<(usize, &str)> = agg.points.iter().map(|p| (p.agents, p.solver.as_str())).collect();
        assert_eq!(order, [(10, "ecbs"), (10, "dp-t1"), (10, "dp-t2"), (20, "ecbs"), (20, "dp-t1"), (20, "dp-t2")]);
        let p = point(&agg, 10, "ecbs");
        assert_eq!((p.runs, p.solved), (2, 1));
        assert_eq!(p.success(), Some(0.5));
        // The timeout counts at the limit (10 s, not its 10.5 s): (1 + 10) / 2.
        assert_eq!(p.mean_time_s, Some(5.5));
        // SOC/LB only over the solved run.
        assert_eq!(p.soc_over_lb, Some(1.2));
        assert_eq!(p.hl_expanded, Some(100.0));
        assert_eq!(p.peak_rss_kb, Some(2048));
        let empty = point(&agg, 10, "dp-t1");
        assert_eq!((empty.runs, empty.success(), empty.mean_time_s, empty.soc_over_lb), (0, None, None, None));
        let p = point(&agg, 20, "dp-t2");
        assert_eq!((p.success(), p.mean_time_s, p.hl_per_s), (Some(1.0), Some(3.0), Some(100.0 / 3.0)));
        // no record here reports its root: no root figures
        assert_eq!((p.root_s, p.hl_per_s_after_root), (None, None));
    }

    #[test]
    fn root_time_gives_the_rate_after_the_root() {
        let e = experiment();
        let mut a = record("ecbs", 10, 0, RunStatus::Solved, 3.0);
        a.root_s = Some(1.0);
        let mut b = record("ecbs", 10, 1, RunStatus::Timeout, 10.0);
        (b.root_s, b.distances_s) = (Some(4.0), Some(1.0));
        // a record without the root's time (an old one, or another solver's) is left out
        let c = record("ecbs", 10, 2, RunStatus::Solved, 2.0);
        let records = [a, b, c];
        let agg = aggregate(&e, &records);
        let p = point(&agg, 10, "ecbs");
        assert_eq!(p.root_s, Some(2.5));
        // 100 expansions in 3 - 1 = 2 s and in 10 - 4 - 1 = 5 s: 50 and 20 per second
        assert_eq!(p.hl_per_s_after_root, Some(35.0));
        let table = family_table(&agg, "room");
        assert!(table.contains("| 2.50 | 35 |"), "{table}");
        // a root that took the whole run leaves no rate
        let mut d = record("ecbs", 10, 3, RunStatus::Timeout, 10.0);
        d.root_s = Some(10.0);
        assert_eq!(d.hl_per_s_after_root(), None);
    }

    #[test]
    fn improved_runs_show_the_searchs_own_soc_and_rate() {
        let e = experiment();
        let mut a = record("ecbs", 10, 0, RunStatus::Solved, 3.0);
        (a.improve_s, a.soc_before_improve) = (Some(1.0), Some(130));
        let b = record("ecbs", 10, 1, RunStatus::Solved, 2.0);
        // 100 expansions in the 3 - 1 = 2 s of search, and in 2 s
        assert_eq!(a.hl_per_s(), Some(50.0));
        let records = [a, b];
        let agg = aggregate(&e, &records);
        let p = point(&agg, 10, "ecbs");
        // SOC/LB 1.1 for both; before the improvement 1.3, for the improved run only
        assert_eq!(p.soc_over_lb_before_improve, Some(1.3));
        let table = family_table(&agg, "room");
        assert!(table.contains("| SOC/LB | SOC/LB before improving | HL exp |"), "{table}");
        assert!(table.contains("| 1.1000 | 1.3000 | 100 |"), "{table}");
        // without improved runs the column is not there
        let plain = [record("ecbs", 10, 1, RunStatus::Solved, 2.0)];
        assert!(!family_table(&aggregate(&e, &plain), "room").contains("before improving"));
    }

    /// The anytime section: an improved run counts from its trace, another run when it
    /// ended by the checkpoint (an external one told to stop there within 5% past it).
    #[test]
    fn anytime_tables_read_traces_and_plans_by_each_checkpoint() {
        let e = Experiment { checkpoints_s: vec![2.0, 5.0], ..experiment() };
        // ecbs seed 0: a plan of 130 at 1 s, improved to 120 at 3 s and 110 at 6 s
        let mut a = record("ecbs", 10, 0, RunStatus::Solved, 8.0);
        (a.sum_dist, a.soc_trace) = (Some(100), Some(vec![(1.0, 130), (3.0, 120), (6.0, 110)]));
        // ecbs seed 1: no plan until its search ends at 4 s
        let mut b = record("ecbs", 10, 1, RunStatus::Solved, 4.0);
        (b.sum_dist, b.soc_trace) = (Some(100), Some(vec![(4.0, 150)]));
        // dp-t1: runs without traces that ended at 2.05 s (counts at 2 s) and 5.5 s (not at 5 s)
        let mut c = record("dp-t1", 10, 0, RunStatus::Solved, 2.05);
        c.sum_dist = Some(100);
        let mut d = record("dp-t1", 10, 1, RunStatus::Solved, 5.5);
        d.sum_dist = Some(50);
        assert_eq!(
            (a.soc_at(0.5), a.soc_at(2.0), a.soc_at(5.0), a.soc_at(9.0)),
            (None, Some(130), Some(120), Some(110))
        );
        assert_eq!((c.soc_at(2.0), d.soc_at(5.0), d.soc_at(6.0)), (Some(110), None, Some(110)));
        let records = [a, b, c, d];
        let agg = aggregate(&e, &records);
        let table = anytime_table(&e, &agg, "room");
        assert!(table.contains("| agents | solver | runs | first plan (s) | plans at 2 s | SOC/dist at 2 s | plans at 5 s | SOC/dist at 5 s |"), "{table}");
        // ecbs: first plans at 1 and 4 s; at 2 s only seed 0 (1.3); at 5 s both (1.2, 1.5)
        assert!(table.contains("| 10 | ecbs | 2 | 2.50 | 1 | 1.3000 | 2 | 1.3500 |"), "{table}");
        assert!(table.contains("| 10 | dp-t1 | 2 | 3.77 | 1 | 1.1000 | 1 | 1.1000 |"), "{table}");
        // the family table's SOC over the sum of distances: ecbs's final 1.1 and 1.1
        assert!(family_table(&agg, "room").contains("| SOC/dist |"));
        assert_eq!(point(&agg, 10, "dp-t1").soc_over_dist, Some((1.1 + 2.2) / 2.0));
        let charts = anytime_charts(&e, &agg, "room");
        assert_eq!(charts.len(), 1, "one chart per agent count with distances");
        let (stem, chart) = &charts[0];
        assert_eq!(stem, "room-10-anytime");
        let ecbs = chart.series.iter().find(|s| s.label == "ecbs").expect("an ecbs line");
        assert_eq!(ecbs.points.len(), ANYTIME_STEPS - ANYTIME_STEPS / 10 + 1, "from 1 s of 10 on: {:?}", ecbs.points);
        let dp = chart.series.iter().find(|s| s.label == "dp-t1").expect("a dp-t1 line");
        assert_eq!(dp.points, vec![(2.0, 1.1), (5.0, 1.1)], "drawn at the checkpoints");
    }

    #[test]
    fn a_repeated_task_keeps_its_latest_record() {
        let e = experiment();
        let mut old = record("ecbs", 10, 0, RunStatus::Solved, 1.0);
        old.unix_time = 2000;
        let mut new = record("ecbs", 10, 0, RunStatus::Timeout, 10.0);
        new.unix_time = 3000;
        // Later in the file but earlier in time: it does not count.
        let mut stale = record("ecbs", 10, 0, RunStatus::Solved, 2.0);
        stale.unix_time = 1000;
        // Same time as `new` and later in the file: it counts.
        let mut tie = record("ecbs", 10, 1, RunStatus::Solved, 1.0);
        tie.unix_time = 5;
        let mut tie_later = record("ecbs", 10, 1, RunStatus::Solved, 3.0);
        tie_later.unix_time = 5;
        let records = vec![old, new, stale, tie, tie_later];
        let agg = aggregate(&e, &records);
        assert_eq!(agg.records.len(), 2);
        let p = point(&agg, 10, "ecbs");
        assert_eq!((p.runs, p.solved), (2, 1));
        assert_eq!(p.mean_time_s, Some((10.0 + 3.0) / 2.0));
    }

    #[test]
    fn solvers_that_differ_in_threads_make_a_thread_line() {
        let e = experiment();
        let records = vec![
            record("ecbs", 10, 0, RunStatus::Solved, 1.0),
            record("dp-t1", 10, 0, RunStatus::Timeout, 10.0),
            record("dp-t1", 20, 0, RunStatus::Solved, 1.0),
            record("dp-t2", 10, 0, RunStatus::Solved, 1.0),
            record("dp-t2", 20, 0, RunStatus::Solved, 1.0),
        ];
        let agg = aggregate(&e, &records);
        let lines = thread_lines(&agg, "room");
        assert_eq!(lines.len(), 1, "{lines:?}");
        assert_eq!(lines[0].label, "dp-ecbs, w = 2, --distribution random");
        assert_eq!(lines[0].points, [(1, 2, 1), (2, 2, 2)]);
    }

    #[test]
    fn writes_plots_and_markdown() {
        let e = experiment();
        let mut records = Vec::new();
        for solver in ["ecbs", "dp-t1", "dp-t2"] {
            for agents in [10, 20] {
                for seed in 0..2 {
                    let status = if agents == 20 && seed == 1 { RunStatus::Timeout } else { RunStatus::Solved };
                    records.push(record(solver, agents, seed, status, 0.5 * agents as f64 / 10.0));
                }
            }
        }
        let mut bad = record("dp-t2", 20, 0, RunStatus::Invalid, 1.0);
        bad.problem = Some("agents 3 and 7 collide at t=4".into());
        bad.unix_time = 9999;
        records.push(bad);
        records.push(record("ecbs", 20, 3, RunStatus::Crashed, 0.1));

        let dir = temp_dir("full");
        let files = write_report(&e, &records, &dir).expect("the report is written");
        for stem in ["room-runtime", "room-success", "room-soc-lb", "room-threads"] {
            let svg = dir.join(format!("{stem}.svg"));
            let png = dir.join(format!("{stem}.png"));
            assert!(files.contains(&svg) && files.contains(&png), "{stem} missing from {files:?}");
            let text = std::fs::read_to_string(&svg).expect("the svg is readable");
            assert!(text.contains("<svg"), "{stem}.svg is not an SVG");
            let bytes = std::fs::read(&png).expect("the png is readable");
            assert!(bytes.starts_with(b"\x89PNG\r\n\x1a\n"), "{stem}.png is not a PNG");
            if stem != "room-threads" {
                for solver in ["ecbs", "dp-t1", "dp-t2"] {
                    assert!(text.contains(solver), "{stem}.svg does not name {solver}");
                }
            } else {
                assert!(text.contains("dp-ecbs, w = 2"), "the thread plot has no dp-ecbs line");
            }
            assert!(text.contains("unit: room"), "{stem}.svg has no title");
        }

        let summary = std::fs::read_to_string(dir.join("summary.md")).expect("summary.md is written");
        assert!(files.contains(&dir.join("summary.md")) && files.contains(&dir.join("expansions.md")));
        assert!(summary.contains("# Sweep report: unit"));
        assert!(summary.contains("A small experiment for the report's tests."));
        assert!(summary.contains("Records: 14"), "{summary}");
        assert!(summary.contains("`abc1234` (13 runs)"), "{summary}");
        assert!(summary.contains("WARNING: 2 invalid or crashed runs"), "{summary}");
        assert!(summary.contains("- **invalid** `dp-t2|room-32-32-4-seed0:20`: agents 3 and 7 collide at t=4"));
        assert!(summary.contains("- **crashed** `ecbs|room-32-32-4-seed3:20`"));
        assert!(summary.contains("- ecbs: 1 timeout, 1 crashed"), "{summary}");
        assert!(summary.contains("- dp-t2: 1 timeout, 1 invalid"), "{summary}");
        assert!(summary.contains("![room-runtime.svg](room-runtime.svg)"));
        assert!(summary.contains("![room-threads.svg](room-threads.svg)"));
        // ecbs at 20 agents: 3 runs, 1 solved; times 1 (solved), 10 (timeout), 10 (crashed).
        assert!(
            summary.contains("| 20 | ecbs | 3 | 1 | 33.3% | 7.000 | 1.1000 | 100 | 400 | - | - | 2.0 |"),
            "{summary}"
        );
        assert!(summary.contains("| family | agents | ecbs (1 thr) | dp-t1 (1 thr) | dp-t2 (2 thr) |"));

        let expansions = std::fs::read_to_string(dir.join("expansions.md")).expect("expansions.md is written");
        assert!(expansions.contains("| room | 10 | 100 (200/s) | 100 (200/s) | 100 (200/s) |"), "{expansions}");
        std::fs::remove_dir_all(&dir).expect("the test directory is removed");
    }

    #[test]
    fn summary_tables_list_every_point() {
        let e = experiment();
        let records = vec![record("dp-t1", 10, 0, RunStatus::Solved, 2.0)];
        let tables = summary_tables(&e, &records);
        assert!(tables.starts_with("### room\n"));
        assert!(tables.contains("| 10 | dp-t1 | 1 | 1 | 100% | 2.000 | 1.1000 | 100 | 50 | - | - | 2.0 |"), "{tables}");
        assert!(tables.contains("| 20 | dp-t2 | 0 | 0 | - | - | - | - | - | - | - | - |"), "{tables}");
        assert_eq!(tables.lines().filter(|l| l.starts_with("| 10 ") || l.starts_with("| 20 ")).count(), 6);
    }

    #[test]
    fn degenerate_data_still_makes_a_report() {
        let e = experiment();
        // No records: the runtime and success plots (empty), no SOC/LB plot, no thread plot.
        let dir = temp_dir("empty");
        let files = write_report(&e, &[], &dir).expect("an empty report is written");
        assert!(files.contains(&dir.join("room-runtime.png")));
        assert!(!dir.join("room-soc-lb.svg").exists());
        assert!(!dir.join("room-threads.svg").exists());
        let summary = std::fs::read_to_string(dir.join("summary.md")).expect("summary.md is written");
        assert!(summary.contains("Records: 0") && !summary.contains("WARNING"), "{summary}");
        std::fs::remove_dir_all(&dir).expect("the test directory is removed");

        // All failures at one agent count, in a family the experiment does not name.
        let records: Vec<Record> = ["ecbs", "dp-t1", "dp-t2"]
            .iter()
            .map(|s| {
                let mut r = record(s, 7, 0, RunStatus::Timeout, 10.0);
                r.family = "odd family/name".into();
                r.hl_expanded = None;
                r
            })
            .collect();
        let dir = temp_dir("failures");
        let files = write_report(&e, &records, &dir).expect("a report of failures is written");
        assert!(files.contains(&dir.join("odd_family_name-runtime.svg")), "{files:?}");
        assert!(files.contains(&dir.join("odd_family_name-threads.png")), "{files:?}");
        assert!(!dir.join("odd_family_name-soc-lb.svg").exists());
        let summary = std::fs::read_to_string(dir.join("summary.md")).expect("summary.md is written");
        assert!(summary.contains("| 7 | ecbs | 1 | 0 | 0% | 10.000 | - | - | - | - | - | 2.0 |"), "{summary}");
        let expansions = std::fs::read_to_string(dir.join("expansions.md")).expect("expansions.md is written");
        assert!(expansions.contains("| odd family/name | 7 | - | - | - |"), "{expansions}");
        std::fs::remove_dir_all(&dir).expect("the test directory is removed");
    }
}

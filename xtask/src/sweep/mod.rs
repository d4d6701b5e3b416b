//! `cargo xtask sweep`: the paper's experiments as data files (`data/experiments/`), one
//! child process per run, resumable and shardable, then merged and reported as plots and
//! tables. See `docs/sweeps.md`.

pub mod plot;
pub mod record;
pub mod report;
pub mod run;
pub mod spec;

use anyhow::{Context, Result, bail};
use record::Record;
use spec::{Experiment, Selection, Shard};
use std::io::Write;
use std::path::{Path, PathBuf};

#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(subcommand)]
    command: SweepCommand,
}

#[derive(Debug, clap::Subcommand)]
enum SweepCommand {
    /// Run an experiment's runs not yet recorded, one child process each, and write the
    /// report when every run is in.
    Run(RunArgs),
    /// Join the shards' results files into `runs.jsonl`.
    Merge(DirArgs),
    /// Write the plots and tables of the recorded runs to `OUT/report/`.
    Report(DirArgs),
    /// List the shipped experiments, or the task list of one.
    List {
        /// An experiment: list its tasks in order.
        experiment: Option<String>,
    },
}

#[derive(Debug, clap::Args)]
struct DirArgs {
    /// The experiment: a name from `data/experiments/` or a path to a `.toml` file.
    experiment: String,
    /// Where the results files are (default: `target/sweeps/NAME`).
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// At most N instances per point (the first N: a prefix of the full task list's
    /// instances, so a later run with more resumes).
    #[arg(long, value_name = "N")]
    instances: Option<usize>,
    /// Only this solver of the experiment (repeat for more): a subset of the task list,
    /// which a later run without it completes.
    #[arg(long = "solver", value_name = "NAME")]
    solvers: Vec<String>,
    /// Only the points with N agents (repeat for more): a subset of the task list, which
    /// a later run without it completes.
    #[arg(long = "agents", value_name = "N")]
    agents: Vec<usize>,
}

#[derive(Debug, clap::Args)]
struct RunArgs {
    #[command(flatten)]
    dir: DirArgs,
    /// Run only the tasks whose index is I modulo N (`I/N`, 0 <= I < N). Default: from
    /// `SLURM_ARRAY_TASK_ID` / `SLURM_ARRAY_TASK_COUNT` or `JOB_COMPLETION_INDEX` /
    /// `JOB_COMPLETIONS` when set, else the whole list.
    #[arg(long, value_name = "I/N")]
    shard: Option<String>,
    /// The benchmark data (default: `$MAPF_BENCHMARKS`, else `data/benchmarks`).
    #[arg(long, value_name = "DIR")]
    bench_dir: Option<PathBuf>,
    /// Print what would run and exit.
    #[arg(long)]
    dry_run: bool,
    /// Run the selected tasks again even where they are recorded (a run disturbed by other
    /// work on the machine, say); the new records are added, and the latest record of
    /// each task is the one that counts.
    #[arg(long)]
    again: bool,
}

pub fn run(args: Args) -> Result<()> {
    match args.command {
        SweepCommand::Run(a) => run_cmd(a),
        SweepCommand::Merge(a) => {
            let (experiment, selection, out) = resolve(&a)?;
            merge(&experiment, &selection, &out)
        }
        SweepCommand::Report(a) => {
            let (experiment, selection, out) = resolve(&a)?;
            report(&experiment, &selection, &out).map(|_| ())
        }
        SweepCommand::List { experiment: None } => {
            let mut out = std::io::stdout().lock();
            for (name, e) in shipped()? {
                listed(writeln!(out, "{name:16} {:5} runs  {}", e.tasks().len(), e.description))?;
            }
            Ok(())
        }
        SweepCommand::List { experiment: Some(name) } => {
            let e = Experiment::read(&experiment_path(&name)?)?;
            let mut out = std::io::stdout().lock();
            for t in e.tasks() {
                listed(writeln!(out, "{:6} {}", t.index, t.id))?;
            }
            Ok(())
        }
    }
}

/// A listing's line written; a reader that has gone (`sweep list | head`) ends the
/// listing quietly.
fn listed(written: std::io::Result<()>) -> Result<()> {
    match written {
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => std::process::exit(0),
        other => Ok(other?),
    }
}

/// The folder of the shipped experiment files.
pub fn experiments_dir() -> PathBuf {
    crate::repo_root().join("data").join("experiments")
}

/// The shipped experiments, by name.
fn shipped() -> Result<Vec<(String, Experiment)>> {
    let dir = experiments_dir();
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .with_context(|| format!("cannot list {}", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    files.sort();
    files.into_iter().map(|f| Ok((stem(&f), Experiment::read(&f)?))).collect()
}

fn stem(p: &Path) -> String {
    p.file_stem().map_or(String::new(), |s| s.to_string_lossy().into_owned())
}

/// A name from `data/experiments/`, or a path.
fn experiment_path(name: &str) -> Result<PathBuf> {
    let as_path = Path::new(name);
    if as_path.extension().is_some_and(|x| x == "toml") || name.contains('/') {
        return Ok(as_path.to_path_buf());
    }
    let p = experiments_dir().join(format!("{name}.toml"));
    if !p.is_file() {
        let names: Vec<String> = shipped().map(|v| v.into_iter().map(|(n, _)| n).collect()).unwrap_or_default();
        bail!("no experiment named {name:?} in {} (there are: {})", experiments_dir().display(), names.join(", "));
    }
    Ok(p)
}

fn resolve(a: &DirArgs) -> Result<(Experiment, Selection, PathBuf)> {
    let experiment = Experiment::read(&experiment_path(&a.experiment)?)?;
    let selection = Selection { instances: a.instances, solvers: a.solvers.clone(), agents: a.agents.clone() };
    selection.check(&experiment)?;
    let out = a.out.clone().unwrap_or_else(|| crate::repo_root().join("target").join("sweeps").join(&experiment.name));
    Ok((experiment, selection, out))
}

fn run_cmd(a: RunArgs) -> Result<()> {
    let (experiment, selection, out) = resolve(&a.dir)?;
    let shard = match &a.shard {
        Some(s) => Shard::parse(s)?,
        None => Shard::from_env(|v| std::env::var(v).ok())?.unwrap_or(Shard::ALL),
    };
    let tasks = selection.tasks(&experiment);
    let needs_files = tasks.iter().any(|t| !t.instance.files(Path::new("")).is_empty());
    let bench_dir = match crate::bench_dir(a.bench_dir.as_deref()) {
        Ok(d) => Some(d),
        Err(e) if needs_files => return Err(e),
        Err(_) => None,
    };
    let in_shard = tasks.iter().filter(|t| shard.contains(t)).count();
    eprintln!(
        "experiment {}: {} runs selected, {in_shard} in shard {}/{}, results in {}",
        experiment.name,
        tasks.len(),
        shard.index,
        shard.count,
        out.display()
    );
    if a.dry_run {
        let records = run::done_records(&out, a.again)?;
        let mut out = std::io::stdout().lock();
        for t in run::pending(&experiment, &tasks, shard, &records) {
            writeln!(out, "{:6} {}", t.index, t.id)?;
        }
        return Ok(());
    }
    let ctx = run::RunContext {
        exe: std::env::current_exe().context("cannot find the xtask executable to run children")?,
        bench_dir,
        out_dir: out.clone(),
        machine: crate::child::Environment::probe(&crate::repo_root()),
        again: a.again,
    };
    let summary = run::run(&experiment, &tasks, shard, &ctx)?;
    eprintln!("{} runs done, {} skipped (already recorded)", summary.ran, summary.skipped);
    if shard.count == 1 {
        report(&experiment, &selection, &out)?;
    } else {
        eprintln!(
            "shard done; when every shard is: cargo xtask sweep merge {0}, then sweep report {0}",
            experiment.name
        );
    }
    if !summary.failures.is_empty() {
        for (task, problem) in &summary.failures {
            eprintln!("!! {task}: {problem}");
        }
        bail!("{} runs crashed or returned an invalid plan", summary.failures.len());
    }
    Ok(())
}

/// Joins every results file in `out` into `out/runs.jsonl`: the latest record of each
/// current task, in task order.
pub fn merge(experiment: &Experiment, selection: &Selection, out: &Path) -> Result<()> {
    let all = run::read_dir_records(out)?;
    let current = run::current_records(experiment, &experiment.tasks(), &all);
    let selected_tasks = selection.tasks(experiment);
    let total = selected_tasks.len();
    let ids: std::collections::HashSet<&str> = selected_tasks.iter().map(|t| t.id.as_str()).collect();
    let selected = current.iter().filter(|r| ids.contains(r.task.as_str())).count();
    let path = out.join("runs.jsonl");
    let tmp = out.join("runs.jsonl.tmp");
    let mut text = String::new();
    for r in &current {
        text.push_str(&serde_json::to_string(r)?);
        text.push('\n');
    }
    std::fs::write(&tmp, text).with_context(|| format!("cannot write {}", tmp.display()))?;
    std::fs::rename(&tmp, &path).with_context(|| format!("cannot write {}", path.display()))?;
    eprintln!("{} runs recorded in {}: {selected} of the {total} selected", current.len(), path.display());
    if selected < total {
        eprintln!("{} runs are missing: run the shards again to finish them", total - selected);
    }
    Ok(())
}

/// Writes the report of the runs recorded in `out` to `out/report/`.
pub fn report(experiment: &Experiment, selection: &Selection, out: &Path) -> Result<Vec<PathBuf>> {
    let all = run::read_dir_records(out)?;
    let tasks = selection.tasks(experiment);
    let current: Vec<Record> = run::current_records(experiment, &tasks, &all);
    if current.is_empty() {
        bail!("no runs of {} recorded in {}", experiment.name, out.display());
    }
    let dir = out.join("report");
    // the report shows the selected solvers only
    let mut shown = experiment.clone();
    shown.solvers.retain(|s| selection.solvers.is_empty() || selection.solvers.contains(&s.name));
    let files = report::write_report(&shown, &current, &dir)?;
    writeln!(std::io::stdout().lock(), "{}", report::summary_tables(&shown, &current))?;
    eprintln!("report of {} of {} runs: {}", current.len(), tasks.len(), dir.join("summary.md").display());
    Ok(files)
}

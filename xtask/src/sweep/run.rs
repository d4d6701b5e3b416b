//! `sweep run`: every task of a shard, each in a child process under a hard time limit
//! and a memory limit, appended as one [`Record`] line as soon as it ends. A task already
//! recorded (same id, same parameters, same time limit) is skipped, so a rerun resumes.
//! A run that a signal from outside stops (a scheduler ending the job) is not recorded:
//! the sweep stops there, and the next run of the same command does it again.

use crate::bench_one::{Validation, spec_args};
use crate::child::{self, ChildOutcome, Environment, Supervised, describe_exit, tail};
use crate::sweep::record::{Appender, Record, RunStatus, latest_per_task, read_records};
use crate::sweep::spec::{Experiment, InstanceRef, InstanceSource, Run, Shard, SolverEntry, Task};
use anyhow::{Context, Result, bail};
use mapf_core::{Instance, Status, movingai, solution_file, validate};
use mapf_solvers::SolverSpec;
use std::collections::HashMap;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::time::{Duration, SystemTime};

/// The records that make a task count as done for a run into `dir`: every record there,
/// or none with `again` (`sweep run --again` runs the selected tasks whatever is recorded).
pub fn done_records(dir: &Path, again: bool) -> Result<Vec<Record>> {
    if again { Ok(Vec::new()) } else { read_dir_records(dir) }
}

/// The records of every results file in `dir` (`runs.jsonl` and the shards' files), in
/// file-name order, then line order.
pub fn read_dir_records(dir: &Path) -> Result<Vec<Record>> {
    let mut files: Vec<PathBuf> = match std::fs::read_dir(dir) {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => return Err(e).with_context(|| format!("cannot list {}", dir.display())),
        Ok(entries) => entries
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| {
                let name = p.file_name().and_then(|n| n.to_str()).unwrap_or_default();
                name.starts_with("runs") && name.ends_with(".jsonl")
            })
            .collect(),
    };
    files.sort();
    let mut out = Vec::new();
    for f in files {
        out.extend(read_records(&f)?);
    }
    Ok(out)
}

/// Whether `record` is a finished run of `task` as the experiment now defines it (a
/// record made with other parameters or another time limit does not count).
pub fn records_task(record: &Record, task: &Task, experiment: &Experiment) -> bool {
    let spec = &experiment.solvers[task.solver];
    record.task == task.id && record.params == spec.run && record.time_limit_s == experiment.time_limit_s
}

/// The records of `records` that are current runs of the experiment's tasks, the latest
/// for each task, in task order.
pub fn current_records(experiment: &Experiment, tasks: &[Task], records: &[Record]) -> Vec<Record> {
    let by_id: HashMap<&str, &Task> = tasks.iter().map(|t| (t.id.as_str(), t)).collect();
    let current = records.iter().filter(|r| by_id.get(r.task.as_str()).is_some_and(|t| records_task(r, t, experiment)));
    let mut out: Vec<Record> = latest_per_task(current).into_iter().cloned().collect();
    out.sort_by_key(|r| by_id.get(r.task.as_str()).map_or(usize::MAX, |t| t.index));
    out
}

/// The tasks of `shard` not yet recorded in `records`.
pub fn pending<'a>(experiment: &Experiment, tasks: &'a [Task], shard: Shard, records: &[Record]) -> Vec<&'a Task> {
    let done: HashMap<&str, Vec<&Record>> = records.iter().fold(HashMap::new(), |mut m, r| {
        m.entry(r.task.as_str()).or_default().push(r);
        m
    });
    tasks
        .iter()
        .filter(|t| shard.contains(t))
        .filter(|t| !done.get(t.id.as_str()).is_some_and(|rs| rs.iter().any(|r| records_task(r, t, experiment))))
        .collect()
}

/// Where to find things during a run.
pub struct RunContext {
    pub exe: PathBuf,
    pub bench_dir: Option<PathBuf>,
    pub out_dir: PathBuf,
    pub machine: Environment,
    /// Run every selected task, recorded or not (`sweep run --again`).
    pub again: bool,
}

/// What `run` did.
#[derive(Debug, Default)]
pub struct RunSummary {
    pub ran: usize,
    pub skipped: usize,
    /// Task ids and problems of the runs that crashed or returned an invalid plan.
    pub failures: Vec<(String, String)>,
}

/// Runs the pending tasks of `shard`, appending to the shard's results file in
/// `ctx.out_dir`.
pub fn run(experiment: &Experiment, tasks: &[Task], shard: Shard, ctx: &RunContext) -> Result<RunSummary> {
    std::fs::create_dir_all(&ctx.out_dir).with_context(|| format!("cannot create {}", ctx.out_dir.display()))?;
    let records = done_records(&ctx.out_dir, ctx.again)?;
    let todo = pending(experiment, tasks, shard, &records);
    let in_shard = tasks.iter().filter(|t| shard.contains(t)).count();
    let mut summary = RunSummary { skipped: in_shard - todo.len(), ..RunSummary::default() };
    if todo.is_empty() {
        return Ok(summary);
    }
    check_files(&todo, ctx.bench_dir.as_deref())?;
    check_env(experiment, &todo, |name| std::env::var(name).ok())?;
    let mut file = Appender::open(&ctx.out_dir.join(shard.file_name()))?;
    let mut progress = Progress::new(todo.len() as u64, summary.skipped);
    for task in todo {
        let spec = &experiment.solvers[task.solver];
        progress.start(&task.id);
        let record = match run_task(experiment, task, spec, ctx) {
            Ok(record) => record,
            Err(Interrupted(how)) => {
                progress.done();
                bail!(
                    "{}: stopped from outside ({how}), not recorded; {} runs recorded before it; \
                     the same command resumes",
                    task.id,
                    summary.ran
                );
            }
        };
        file.append(&record)?;
        summary.ran += 1;
        if record.status.is_failure() {
            summary.failures.push((record.task.clone(), record.problem.clone().unwrap_or_default()));
        }
        progress.finish(&record);
    }
    progress.done();
    Ok(summary)
}

/// Every benchmark file the tasks read must exist, before hours of running start.
fn check_files(tasks: &[&Task], bench_dir: Option<&Path>) -> Result<()> {
    let dir = bench_dir.unwrap_or(Path::new("."));
    let mut missing: Vec<String> = tasks
        .iter()
        .flat_map(|t| t.instance.files(dir))
        .filter(|f| !f.is_file())
        .map(|f| f.display().to_string())
        .collect();
    missing.sort();
    missing.dedup();
    if !missing.is_empty() {
        bail!("benchmark files missing: {}", missing.join(", "));
    }
    Ok(())
}

/// Every `{env:NAME}` an external solver of the tasks names must be set, before the
/// runs start (an experiment file names the solver's binary this way, not by a path of
/// one machine).
fn check_env(experiment: &Experiment, tasks: &[&Task], lookup: impl Fn(&str) -> Option<String>) -> Result<()> {
    for (i, spec) in experiment.solvers.iter().enumerate() {
        if let Run::External { command, .. } = &spec.run
            && tasks.iter().any(|t| t.solver == i)
        {
            expand_env(command, &lookup).map_err(|e| anyhow::anyhow!("solver {}: {e}", spec.name))?;
        }
    }
    Ok(())
}

/// `template` with every `{env:NAME}` replaced by the variable's value.
pub fn expand_env(template: &str, lookup: impl Fn(&str) -> Option<String>) -> Result<String> {
    let mut out = String::new();
    let mut rest = template;
    while let Some(at) = rest.find("{env:") {
        out.push_str(&rest[..at]);
        let tail = &rest[at + 5..];
        let end = tail.find('}').with_context(|| format!("`{{env:` without its `}}` in {template:?}"))?;
        let name = &tail[..end];
        let value = lookup(name).with_context(|| {
            format!("its command needs the environment variable {name} (`{{env:{name}}}`), which is not set")
        })?;
        out.push_str(&value);
        rest = &tail[end + 1..];
    }
    out.push_str(rest);
    Ok(out)
}

/// Progress on standard error: a bar with ETA on a terminal, a line per run otherwise.
struct Progress {
    bar: Option<indicatif::ProgressBar>,
    total: u64,
    step: u64,
}

impl Progress {
    fn new(total: u64, skipped: usize) -> Progress {
        if skipped > 0 {
            eprintln!("{skipped} runs already recorded: skipped");
        }
        let bar = std::io::stderr().is_terminal().then(|| {
            let bar = indicatif::ProgressBar::new(total);
            let style = indicatif::ProgressStyle::with_template(
                "{elapsed_precise} [{bar:30}] {pos}/{len} runs, ETA {eta} {wide_msg}",
            )
            .map(|s| s.progress_chars("=> "))
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar());
            bar.set_style(style);
            bar
        });
        Progress { bar, total, step: 0 }
    }

    fn start(&mut self, id: &str) {
        self.step += 1;
        match &self.bar {
            Some(bar) => bar.set_message(id.to_string()),
            None => eprintln!("[{}/{}] {id} ...", self.step, self.total),
        }
    }

    fn finish(&self, r: &Record) {
        let mut line = format!("{} in {:.2} s", r.status.name(), r.runtime_s);
        if let Some(ratio) = r.soc_over_lb() {
            line.push_str(&format!(", SOC/LB {ratio:.3}"));
        }
        if let Some(p) = &r.problem {
            line.push_str(&format!(": {p}"));
        }
        match &self.bar {
            Some(bar) => {
                if !r.status.is_solved() && !matches!(r.status, RunStatus::Timeout) {
                    bar.println(format!("{}: {line}", r.task));
                }
                bar.inc(1);
            }
            None => eprintln!("      {line}"),
        }
    }

    fn done(&self) {
        if let Some(bar) = &self.bar {
            bar.finish_and_clear();
        }
    }
}

/// The record of a run that produced nothing to read.
pub(crate) fn empty_record(experiment: &Experiment, task: &Task, spec: &SolverEntry, machine: &Environment) -> Record {
    let i = &task.instance;
    Record {
        task: task.id.clone(),
        experiment: experiment.name.clone(),
        index: task.index,
        family: i.family.clone(),
        map: i.map.clone(),
        instance: i.key(),
        agents: i.agents,
        solver: spec.name.clone(),
        params: spec.run.clone(),
        time_limit_s: experiment.time_limit_s,
        status: RunStatus::Crashed,
        problem: None,
        runtime_s: 0.0,
        wall_s: 0.0,
        soc: None,
        lb: None,
        makespan: None,
        hl_expanded: None,
        root_s: None,
        distances_s: None,
        improve_s: None,
        soc_before_improve: None,
        sum_dist: None,
        soc_trace: None,
        ll_expanded: None,
        target_splits: None,
        corridor_splits: None,
        rectangle_splits: None,
        peak_rss_kb: None,
        git_rev: machine.git_rev.clone(),
        git_dirty: machine.git_dirty,
        cores: machine.nproc,
        host: machine.host.clone(),
        unix_time: 0,
    }
}

fn now() -> u64 {
    SystemTime::now().duration_since(SystemTime::UNIX_EPOCH).map_or(0, |d| d.as_secs())
}

/// A run that a signal from outside the sweep stopped ([`child::interrupted`]): how its
/// process ended.
#[derive(Debug)]
pub struct Interrupted(pub String);

impl std::fmt::Display for Interrupted {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "interrupted: {}", self.0)
    }
}

impl std::error::Error for Interrupted {}

/// Runs one task and turns whatever happened into its record, unless a signal from
/// outside stopped it.
pub fn run_task(
    experiment: &Experiment,
    task: &Task,
    entry: &SolverEntry,
    ctx: &RunContext,
) -> Result<Record, Interrupted> {
    let mut r = empty_record(experiment, task, entry, &ctx.machine);
    let kill_after = Duration::from_secs_f64(experiment.time_limit_s + experiment.kill_grace_s);
    let memory_kb = Some(experiment.memory_limit_mb * 1024);
    match &entry.run {
        Run::External { .. } => {
            if let Err(e) = external(&mut r, experiment, task, &entry.run, ctx, kill_after, memory_kb) {
                if let Some(stop) = e.downcast_ref::<Interrupted>() {
                    return Err(Interrupted(stop.0.clone()));
                }
                r.status = RunStatus::Crashed;
                r.problem = Some(format!("{e:#}"));
            }
        }
        Run::Ours(spec) => {
            let started = std::time::Instant::now();
            let args = child_args(&task.instance, ctx.bench_dir.as_deref(), spec, experiment.time_limit_s);
            let outcome = child::run_child(&ctx.exe, &args, kill_after, memory_kb);
            r.wall_s = started.elapsed().as_secs_f64();
            ours(&mut r, outcome)?;
        }
    }
    r.unix_time = now();
    Ok(r)
}

/// The `xtask bench-one` command line of a task.
pub fn child_args(
    instance: &InstanceRef,
    bench_dir: Option<&Path>,
    spec: &SolverSpec,
    time_limit_s: f64,
) -> Vec<String> {
    let (map, scen) = instance.paths(bench_dir);
    let mut v = vec!["bench-one".to_string()];
    v.extend(instance.source_of(&map, &scen).args(instance.agents));
    v.extend(spec_args(spec, time_limit_s));
    v
}

/// Fills `r` from what one of our solvers' children did.
fn ours(r: &mut Record, outcome: ChildOutcome) -> Result<(), Interrupted> {
    match outcome {
        ChildOutcome::Report(report) => {
            let s = &report.stats;
            r.runtime_s = s.runtime_ms / 1e3;
            r.hl_expanded = Some(s.hl_expanded);
            r.ll_expanded = Some(s.ll_expanded);
            r.target_splits = (s.target_splits > 0).then_some(s.target_splits);
            r.corridor_splits = (s.corridor_splits > 0).then_some(s.corridor_splits);
            r.rectangle_splits = (s.rectangle_splits > 0).then_some(s.rectangle_splits);
            r.root_s = s.phase_ms.root.map(|ms| ms / 1e3);
            r.distances_s = s.phase_ms.distances.map(|ms| ms / 1e3);
            r.improve_s = s.phase_ms.improve.map(|ms| ms / 1e3);
            r.soc_before_improve = s.improve.as_ref().map(|i| i.soc_before);
            r.peak_rss_kb = report.peak_rss_kb;
            r.status = match s.status {
                Some(Status::Solved) => RunStatus::Solved,
                Some(Status::Timeout) => RunStatus::Timeout,
                Some(Status::Infeasible) => RunStatus::Infeasible,
                Some(Status::ResourceLimit) => RunStatus::ResourceLimit,
                Some(Status::Interrupted) | None => RunStatus::Failed,
            };
            if r.status.is_solved() {
                (r.soc, r.lb, r.makespan) = (s.soc, s.lb, s.makespan);
                r.sum_dist = report.sum_dist;
                r.soc_trace = s
                    .improve
                    .as_ref()
                    .filter(|i| !i.trace.is_empty())
                    .map(|i| i.trace.iter().map(|&(ms, soc)| (ms as f64 / 1e3, soc)).collect());
            }
            match &report.validation {
                Validation::Invalid { message } => {
                    r.status = RunStatus::Invalid;
                    r.problem = Some(message.clone());
                }
                Validation::NotSolved if r.status.is_solved() => {
                    r.status = RunStatus::Invalid;
                    r.problem = Some("solved without a plan to check".into());
                }
                _ => {}
            }
        }
        ChildOutcome::Killed { after_s, peak_rss_kb } => {
            r.status = RunStatus::Killed;
            r.problem = Some(format!("killed after {after_s:.1} s (hard limit)"));
            (r.runtime_s, r.peak_rss_kb) = (after_s, peak_rss_kb);
        }
        ChildOutcome::OutOfMemory { after_s, peak_rss_kb } => {
            r.status = RunStatus::OutOfMemory;
            r.problem = Some(format!("killed after {after_s:.1} s at {} MB resident", peak_rss_kb / 1024));
            (r.runtime_s, r.peak_rss_kb) = (after_s, Some(peak_rss_kb));
        }
        ChildOutcome::Died { how, message, peak_rss_kb } => {
            r.status = RunStatus::Crashed;
            r.problem = Some(format!("{how}: {message}"));
            r.peak_rss_kb = peak_rss_kb;
        }
        ChildOutcome::Interrupted { how } => return Err(Interrupted(how)),
    }
    Ok(())
}

/// Loads or generates a task's instance in this process (for external solvers, whose
/// plans the sweep validates itself).
pub fn load_instance(i: &InstanceRef, bench_dir: Option<&Path>) -> Result<Instance> {
    let (map, scen) = i.paths(bench_dir);
    i.source_of(&map, &scen).load(i.agents)
}

/// The map and scenario files an external solver reads for `i`: the benchmark's own
/// for a scenario, files written under `out_dir/instances/` for a generated instance.
fn instance_files(i: &InstanceRef, instance: &Instance, ctx: &RunContext) -> Result<(PathBuf, PathBuf)> {
    let (map, scen) = i.paths(ctx.bench_dir.as_deref());
    if let InstanceSource::Scen(_) = &i.source {
        return Ok((map, scen));
    }
    let inst_dir = ctx.out_dir.join("instances");
    std::fs::create_dir_all(&inst_dir).with_context(|| format!("cannot create {}", inst_dir.display()))?;
    let map = match &i.source {
        InstanceSource::Corner { .. } => {
            // the generated map's own name, which the instance (and so the check of the
            // solution file's `map_file`) knows it by
            let map = inst_dir.join(&instance.map_file);
            std::fs::write(&map, movingai::write_map(&instance.grid))
                .with_context(|| format!("cannot write {}", map.display()))?;
            map
        }
        _ => map,
    };
    let map_name = map.file_name().map_or(String::new(), |n| n.to_string_lossy().into_owned());
    let scen = inst_dir.join(format!("{}-{}.scen", i.key(), i.agents));
    let text = movingai::write_scen(&map_name, &instance.grid, &instance.starts, &instance.goals);
    std::fs::write(&scen, text).with_context(|| format!("cannot write {}", scen.display()))?;
    Ok((map, scen))
}

/// The command line of an external solver: the template split on white space, each
/// word with its placeholders replaced.
pub fn external_args(template: &str, values: &[(&str, String)]) -> Vec<String> {
    template
        .split_whitespace()
        .map(|word| values.iter().fold(word.to_string(), |w, (key, value)| w.replace(&format!("{{{key}}}"), value)))
        .collect()
}

/// Runs an external solver's command and validates the solution file it writes. An
/// error is a fault of the sweep's own (an instance it cannot write, say).
fn external(
    r: &mut Record,
    experiment: &Experiment,
    task: &Task,
    run: &Run,
    ctx: &RunContext,
    kill_after: Duration,
    memory_kb: Option<u64>,
) -> Result<()> {
    let Run::External { command, w, threads } = run else { bail!("not an external solver") };
    let instance = load_instance(&task.instance, ctx.bench_dir.as_deref())?;
    let (map, scen) = instance_files(&task.instance, &instance, ctx)?;
    let tmp = ctx.out_dir.join("solutions");
    std::fs::create_dir_all(&tmp).with_context(|| format!("cannot create {}", tmp.display()))?;
    let output = tmp.join(format!("task-{}.txt", task.index));
    let _ = std::fs::remove_file(&output);
    let path = |p: &Path| p.to_string_lossy().into_owned();
    let values = [
        ("map", path(&map)),
        ("scen", path(&scen)),
        ("agents", task.instance.agents.to_string()),
        ("output", path(&output)),
        ("time_limit", experiment.time_limit_s.to_string()),
        ("seed", task.instance.seed().unwrap_or(0).to_string()),
        ("w", w.to_string()),
        ("threads", threads.to_string()),
    ];
    let words = external_args(&expand_env(command, |name| std::env::var(name).ok())?, &values);
    let (exe, args) = words.split_first().context("the command is empty")?;
    let finished = match child::supervise(Path::new(exe), args, kill_after, memory_kb, false) {
        Supervised::NotStarted(message) => bail!(message),
        Supervised::Interrupted { how } => return Err(Interrupted(how).into()),
        Supervised::Killed { after_s, peak_rss_kb } => {
            r.status = RunStatus::Killed;
            r.problem = Some(format!("killed after {after_s:.1} s (hard limit)"));
            (r.runtime_s, r.wall_s, r.peak_rss_kb) = (after_s, after_s, peak_rss_kb);
            return Ok(());
        }
        Supervised::OutOfMemory { after_s, peak_rss_kb } => {
            r.status = RunStatus::OutOfMemory;
            r.problem = Some(format!("killed after {after_s:.1} s at {} MB resident", peak_rss_kb / 1024));
            (r.runtime_s, r.wall_s, r.peak_rss_kb) = (after_s, after_s, Some(peak_rss_kb));
            return Ok(());
        }
        Supervised::Exited(f) => f,
    };
    (r.runtime_s, r.wall_s, r.peak_rss_kb) = (finished.wall_s, finished.wall_s, finished.peak_rss_kb);
    let exit = describe_exit(finished.status);
    if !output.is_file() {
        r.status = RunStatus::Failed;
        r.problem = Some(format!("{exit}, no solution file: {}", tail(&finished.stderr, 3)));
        return Ok(());
    }
    let file = solution_file::read(&output)?;
    if let Some(ms) = file.comp_time_ms.filter(|ms| ms.is_finite() && *ms >= 0.0) {
        r.runtime_s = ms / 1e3;
    }
    if !file.solved {
        r.status = if r.runtime_s >= experiment.time_limit_s { RunStatus::Timeout } else { RunStatus::Failed };
        r.problem = Some(format!("{exit}, solved=0 in the solution file"));
        return Ok(());
    }
    let mismatches = file.check_against(&instance);
    if let Some(m) = mismatches.first() {
        r.status = RunStatus::Invalid;
        r.problem = Some(format!("the solution file does not match the instance: {m}"));
        return Ok(());
    }
    let solution = match file.to_solution(&instance.grid) {
        Ok(s) => s,
        Err(e) => {
            r.status = RunStatus::Invalid;
            r.problem = Some(e.to_string());
            return Ok(());
        }
    };
    if let Err(e) = validate::check(&instance, &solution) {
        r.status = RunStatus::Invalid;
        r.problem = Some(e.to_string());
        return Ok(());
    }
    r.status = RunStatus::Solved;
    r.soc = solution.soc(&instance.goals);
    r.makespan = solution.makespan(&instance.goals);
    r.lb = file.soc_lb.filter(|&lb| lb > 0);
    r.sum_dist = lowlevel::sum_of_distances(&instance.grid, &instance.starts, &instance.goals);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    const EXP: &str = r#"
name = "t"
time_limit_s = 3
instances_per_point = 2

[[families]]
source = "corner"
agents = [20, 30]

[[solvers]]
name = "ecbs"
algo = "ecbs"

[[solvers]]
name = "pb"
algo = "pb-ecbs"
threads = 2
"#;

    fn experiment() -> Experiment {
        Experiment::parse(EXP, Path::new("t.toml")).unwrap()
    }

    fn record_of(e: &Experiment, task: &Task, unix_time: u64) -> Record {
        let mut r = empty_record(e, task, &e.solvers[task.solver], &Environment::default());
        r.status = RunStatus::Solved;
        r.unix_time = unix_time;
        r
    }

    #[test]
    fn resume_skips_exactly_the_recorded_runs() {
        let e = experiment();
        let tasks = e.tasks();
        assert_eq!(tasks.len(), 8);
        let recorded: Vec<Record> = [0, 3, 4].iter().map(|&i| record_of(&e, &tasks[i], 1)).collect();
        let todo: Vec<usize> = pending(&e, &tasks, Shard::ALL, &recorded).iter().map(|t| t.index).collect();
        assert_eq!(todo, [1, 2, 5, 6, 7]);
        // a record made with another time limit or other parameters is not this run
        let mut stale = record_of(&e, &tasks[1], 1);
        stale.time_limit_s = 60.0;
        let mut other = record_of(&e, &tasks[2], 1);
        let Run::Ours(spec) = &mut other.params else { panic!("ours") };
        spec.threads = Some(8);
        let with_stale = [recorded.clone(), vec![stale, other]].concat();
        let todo: Vec<usize> = pending(&e, &tasks, Shard::ALL, &with_stale).iter().map(|t| t.index).collect();
        assert_eq!(todo, [1, 2, 5, 6, 7]);
        // a shard sees only its own tasks
        let odd = Shard::new(1, 2).unwrap();
        let todo: Vec<usize> = pending(&e, &tasks, odd, &recorded).iter().map(|t| t.index).collect();
        assert_eq!(todo, [1, 5, 7]);
        // every run recorded: nothing to do
        let all: Vec<Record> = tasks.iter().map(|t| record_of(&e, t, 1)).collect();
        assert!(pending(&e, &tasks, Shard::ALL, &all).is_empty());
    }

    /// The experiment, its tasks and an empty folder of the test's own.
    fn fixture(name: &str) -> (Experiment, Vec<Task>, PathBuf) {
        let dir = std::env::temp_dir().join(format!("xtask-sweep-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let e = experiment();
        let tasks = e.tasks();
        (e, tasks, dir)
    }

    #[test]
    fn appending_after_a_kill_keeps_every_whole_record() {
        let (e, tasks, dir) = fixture("append");
        let path = dir.join("runs.jsonl");
        let (a, b) = (record_of(&e, &tasks[0], 1), record_of(&e, &tasks[1], 2));
        let line = |r: &Record| serde_json::to_string(r).unwrap();
        let cases = [
            // killed in the middle of writing a line: the fragment goes
            (format!("{}\n{{\"task\": \"ecbs|cor", line(&a)), vec![a.clone(), b.clone()]),
            // killed between a record and its newline: the record stays
            (line(&a), vec![a.clone(), b.clone()]),
            // nothing recorded but a fragment
            ("{\"task\"".to_string(), vec![b.clone()]),
            (String::new(), vec![b.clone()]),
        ];
        for (before, after) in cases {
            std::fs::write(&path, &before).unwrap();
            Appender::open(&path).unwrap().append(&b).unwrap();
            assert_eq!(read_records(&path).unwrap(), after, "after {before:?}");
            let text = std::fs::read_to_string(&path).unwrap();
            assert_eq!(text.lines().count(), after.len(), "{text:?}");
            assert!(text.ends_with('\n'));
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[cfg(unix)]
    #[test]
    fn a_run_stopped_from_outside_is_not_recorded_and_resumes() {
        use std::os::unix::fs::PermissionsExt;
        let (e, tasks, dir) = fixture("interrupted");
        // a child that crashes on its first run and is sent SIGTERM on its second
        let exe = dir.join("child.sh");
        let once = dir.join("once");
        let script = format!("#!/bin/sh\nif [ -e {0} ]; then kill -TERM $$; fi\ntouch {0}\nexit 3\n", once.display());
        std::fs::write(&exe, script).unwrap();
        std::fs::set_permissions(&exe, std::fs::Permissions::from_mode(0o755)).unwrap();
        let out_dir = dir.join("out");
        std::fs::create_dir_all(&out_dir).unwrap();
        let first = record_of(&e, &tasks[0], 1);
        let cut = format!("{}\n{{\"task\": \"pb|cor", serde_json::to_string(&first).unwrap());
        std::fs::write(out_dir.join("runs.jsonl"), cut).unwrap();
        let ctx = RunContext {
            exe,
            bench_dir: None,
            out_dir: out_dir.clone(),
            machine: Environment::default(),
            again: false,
        };
        let err = run(&e, &tasks, Shard::ALL, &ctx).unwrap_err().to_string();
        assert!(err.starts_with(&format!("{}: stopped from outside (signal 15", tasks[2].id)), "{err}");
        assert!(err.contains("1 runs recorded before it"), "{err}");
        let records = read_dir_records(&out_dir).unwrap();
        assert_eq!(records.len(), 2, "{records:?}");
        assert_eq!(records[0], first);
        assert_eq!((records[1].task.as_str(), records[1].status), (tasks[1].id.as_str(), RunStatus::Crashed));
        let todo: Vec<usize> = pending(&e, &tasks, Shard::ALL, &records).iter().map(|t| t.index).collect();
        assert_eq!(todo, [2, 3, 4, 5, 6, 7], "the interrupted run is the next to run");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn current_records_keep_the_latest_current_run_of_each_task() {
        let e = experiment();
        let tasks = e.tasks();
        let mut old = record_of(&e, &tasks[2], 10);
        old.status = RunStatus::Timeout;
        let new = record_of(&e, &tasks[2], 20);
        let mut stale = record_of(&e, &tasks[0], 30);
        let Run::Ours(spec) = &mut stale.params else { panic!("ours") };
        spec.w = 1.5;
        let mut foreign = record_of(&e, &tasks[1], 5);
        foreign.task = "gone|x:1".into();
        let kept = current_records(&e, &tasks, &[new.clone(), stale, record_of(&e, &tasks[5], 1), old, foreign]);
        assert_eq!(kept.len(), 2);
        assert_eq!(kept[0], new);
        assert_eq!(kept[1].index, 5);
    }

    #[test]
    fn records_round_trip_through_a_results_file() {
        let e = experiment();
        let tasks = e.tasks();
        let dir = std::env::temp_dir().join(format!("xtask-sweep-rt-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let a = record_of(&e, &tasks[0], 1);
        let b = Record { soc: Some(100), lb: Some(90), ..record_of(&e, &tasks[1], 2) };
        let text = format!(
            "{}\n{}\n{{\"task\": \"cut sh",
            serde_json::to_string(&a).unwrap(),
            serde_json::to_string(&b).unwrap()
        );
        std::fs::write(dir.join("runs.shard-0-of-2.jsonl"), text).unwrap();
        std::fs::write(dir.join("notes.txt"), "not a results file").unwrap();
        let read = read_dir_records(&dir).unwrap();
        assert_eq!(read, [a, b], "the cut last line is skipped");
        std::fs::write(dir.join("runs.jsonl"), "{\"task\": 3}\n{}\n").unwrap();
        let err = read_dir_records(&dir).unwrap_err().to_string();
        assert!(err.contains("runs.jsonl:1"), "{err}");
        std::fs::remove_dir_all(&dir).unwrap();
        assert!(read_dir_records(&dir).unwrap().is_empty(), "a missing folder has no records");
    }

    #[test]
    fn child_and_external_command_lines() {
        let e = experiment();
        let tasks = e.tasks();
        let pb = &tasks[1];
        let Run::Ours(spec) = &e.solvers[1].run else { panic!("ours") };
        let args = child_args(&pb.instance, None, spec, 3.0);
        assert_eq!(args[..5], ["bench-one", "--corner", "20", "--seed", "0"]);
        assert_eq!(args[5..], ["--spec", r#"{"algo":"pb-ecbs","w":2.0,"threads":2}"#, "--time-limit", "3"]);
        // the child parses it back to the same specification
        let cli = <crate::Cli as clap::Parser>::try_parse_from(std::iter::once("xtask".to_string()).chain(args));
        assert!(matches!(cli, Ok(crate::Cli { command: crate::Command::BenchOne(_) })));
        let scen = InstanceRef {
            family: "r".into(),
            number: 2,
            map: "m.map".into(),
            source: InstanceSource::Scen("m-random-3.scen".into()),
            agents: 7,
        };
        let args = child_args(&scen, Some(Path::new("/b")), &SolverSpec::default(), 3.0);
        assert_eq!(
            args[..7],
            ["bench-one", "--map", "/b/maps/m.map", "--scen", "/b/scens/m-random-3.scen", "--agents", "7"]
        );
        let values = [("map", "/m.map".to_string()), ("output", "/o.txt".into()), ("agents", "7".into())];
        assert_eq!(
            external_args("lacam -m {map}  -N {agents} -o {output} --x={agents}x", &values),
            ["lacam", "-m", "/m.map", "-N", "7", "-o", "/o.txt", "--x=7x"]
        );
    }

    #[test]
    fn external_commands_take_binaries_from_the_environment() {
        let lookup = |name: &str| (name == "LACAM3").then(|| "/opt/lacam3/main".to_string());
        let command = expand_env("{env:LACAM3} -m {map} -o {output}", lookup).unwrap();
        assert_eq!(command, "/opt/lacam3/main -m {map} -o {output}");
        assert_eq!(expand_env("no variables {map}", lookup).unwrap(), "no variables {map}");
        let unset = expand_env("{env:EECBS} -m {map}", lookup).unwrap_err().to_string();
        assert!(unset.contains("EECBS") && unset.contains("not set"), "{unset}");
        assert!(expand_env("{env:LACAM3", lookup).is_err(), "an unclosed placeholder");
        // checked before anything runs, for the solvers of the tasks only
        let text = format!(
            "{EXP}\n[[solvers]]\nname = \"eecbs\"\nalgo = \"external\"\ncommand = \"{{env:EECBS}} -o {{output}}\"\n"
        );
        let e = Experiment::parse(&text, Path::new("t.toml")).unwrap();
        let tasks = e.tasks();
        let all: Vec<&Task> = tasks.iter().collect();
        let err = check_env(&e, &all, lookup).unwrap_err().to_string();
        assert!(err.starts_with("solver eecbs:"), "{err}");
        let ours: Vec<&Task> = tasks.iter().filter(|t| t.solver < 2).collect();
        assert!(check_env(&e, &ours, lookup).is_ok());
    }
}

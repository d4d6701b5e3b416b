//! `cargo xtask cluster-test`: runs the shipped `docs/cluster/sweep.slurm` on a real,
//! one-node Slurm on localhost ([`slurm`]) and checks what users of a cluster rely on
//! (docs/sweeps.md, "Slurm"): an array's shards merge into the same runs as a local
//! sweep; a task cancelled mid-run (`scancel`) keeps its finished runs, and submitting
//! the array again runs only the missing ones; a job killed at its time limit (SIGTERM,
//! then SIGKILL after `KillWait`) leaves every finished record whole and resumable.

mod slurm;

use crate::sweep::record::Record;
use crate::sweep::spec::{Experiment, Shard};
use anyhow::{Context, Result, bail};
use slurm::Cluster;
use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

/// The experiments of the test (`data/experiments/`): runs of about a second, each with
/// the same outcome wherever it runs; and a few short runs before one that outlasts a
/// one-minute job.
const EXPERIMENT: &str = "cluster-test";
const LIMITED: &str = "cluster-limit";

#[derive(Debug, clap::Args)]
pub struct Args {
    /// The folder of the cluster's configuration, logs and results, emptied first
    /// (default: `cluster-test` in the target folder of this xtask).
    #[arg(long, value_name = "DIR")]
    work: Option<PathBuf>,
    /// Tasks of the job array (at least 2).
    #[arg(long, value_name = "N", default_value_t = 4, value_parser = clap::value_parser!(u16).range(2..))]
    shards: u16,
}

/// Prints the test's steps, each with the seconds since it began.
struct Log(Instant);

impl Log {
    fn say(&self, text: impl std::fmt::Display) {
        let _ = writeln!(std::io::stdout().lock(), "[{:6.1} s] {text}", self.0.elapsed().as_secs_f64());
    }
}

pub fn run(args: Args) -> Result<()> {
    let log = Log(Instant::now());
    let uid = std::os::unix::fs::MetadataExt::uid(&std::fs::metadata("/proc/self")?);
    if uid != 0 {
        bail!("cargo xtask cluster-test installs packages and starts Slurm's daemons: run it as root");
    }
    log.say(if slurm::install()? { "installed slurm-wlm and munge" } else { "slurm-wlm and munge are installed" });
    let xtask = std::env::current_exe().context("cannot find the xtask executable")?;
    let work = match args.work {
        Some(dir) => dir,
        None => {
            xtask.ancestors().nth(2).context("the xtask executable is not in a target folder")?.join("cluster-test")
        }
    };
    let work = &work;
    let cluster = Cluster::start(&work.join("slurm"))?;
    log.say(format!("one-node Slurm up: {}", cluster.node));
    // an earlier test's results would leave this one nothing to run
    for dir in ["local", "array", "limit"].map(|d| work.join(d)).iter().filter(|d| d.exists()) {
        std::fs::remove_dir_all(dir).with_context(|| format!("cannot clear {}", dir.display()))?;
    }
    let test = Test::new(&log, cluster, work, usize::from(args.shards), xtask)?;
    let result = test.all();
    drop(test);
    log.say("Slurm's daemons stopped");
    result?;
    log.say("cluster test passed");
    Ok(())
}

struct Test<'a> {
    log: &'a Log,
    cluster: Cluster,
    work: PathBuf,
    shards: usize,
    experiment: Experiment,
    limited: Experiment,
    xtask: PathBuf,
}

impl Test<'_> {
    fn new<'a>(log: &'a Log, cluster: Cluster, work: &Path, shards: usize, xtask: PathBuf) -> Result<Test<'a>> {
        let read = |name: &str| Experiment::read(&crate::sweep::experiments_dir().join(format!("{name}.toml")));
        let (experiment, limited) = (read(EXPERIMENT)?, read(LIMITED)?);
        Ok(Test { log, cluster, work: work.to_path_buf(), shards, experiment, limited, xtask })
    }

    fn all(&self) -> Result<()> {
        // the job that runs into its time limit first, so that it runs beside the rest
        let limited = self.submit("limit", &["--time=1"], LIMITED)?;
        self.log.say(format!("job {limited}: sweep.slurm {LIMITED}, with a time limit of 1 minute"));
        self.local()?;
        self.array()?;
        self.time_limit(limited)
    }

    /// The experiment run locally, as the reference.
    fn local(&self) -> Result<()> {
        let out = self.work.join("local");
        let mut c = Command::new(&self.xtask);
        c.args(["sweep", "run", EXPERIMENT, "--out"]).arg(&out);
        for var in ["SLURM_ARRAY_TASK_ID", "SLURM_ARRAY_TASK_COUNT", "SLURM_ARRAY_TASK_MIN", "JOB_COMPLETION_INDEX"] {
            c.env_remove(var);
        }
        let done = c.output().context("cannot run xtask sweep run")?;
        if !done.status.success() {
            bail!("the local sweep failed: {}", crate::child::tail(&String::from_utf8_lossy(&done.stderr), 5));
        }
        let n = whole_records(&out.join("runs.jsonl"))?.len();
        self.log.say(format!("local sweep of {EXPERIMENT}: {n} runs in {}", out.display()));
        Ok(())
    }

    /// The array: its shards, one cancelled mid-run, the array submitted again, merged
    /// and compared with the local sweep.
    fn array(&self) -> Result<()> {
        let out = self.work.join("array");
        let array = format!("--array=0-{}", self.shards - 1);
        let job = self.submit("array", &[&array], EXPERIMENT)?;
        self.log.say(format!("job {job}: sweep.slurm {EXPERIMENT} as an array of {} tasks", self.shards));
        let tasks = self.experiment.tasks();
        let shard_size = |i: usize| tasks.iter().filter(|t| Shard { index: i, count: self.shards }.contains(t)).count();
        let file = |i: usize| out.join(Shard { index: i, count: self.shards }.file_name());
        let cancelled = self.cancel_midway(&job, &shard_size, &file)?;
        self.wait(&job, Duration::from_secs(600))?;
        self.log.say(format!("job {job} ended: {}", self.states(&job)?));
        let said = self.said(&out, &job, cancelled, "CANCELLED");
        self.log.say(format!("task {cancelled}'s log: {said}"));
        let kept = whole_records(&file(cancelled))?;
        let missing = shard_size(cancelled) - kept.len();
        if missing == 0 {
            bail!("task {cancelled} finished every run before scancel reached it");
        }
        self.log.say(format!("shard {cancelled} kept {} whole records; {missing} runs missing", kept.len()));
        let merged = self.merge(EXPERIMENT, &out)?;
        if merged.len() + missing != tasks.len() {
            bail!("merge found {} of {} runs, with {missing} missing", merged.len(), tasks.len());
        }
        let before: Vec<Vec<u8>> = (0..self.shards).map(|i| std::fs::read(file(i)).unwrap_or_default()).collect();
        let again = self.submit("array", &[&array], EXPERIMENT)?;
        self.log.say(format!("job {again}: the same array again"));
        self.wait(&again, Duration::from_secs(600))?;
        self.log.say(format!("job {again} ended: {}", self.states(&again)?));
        for i in 0..self.shards {
            self.log.say(format!("task {i}'s log: {}", self.said(&out, &again, i, "runs done")));
        }
        for (i, old) in before.iter().enumerate().filter(|&(i, _)| i != cancelled) {
            if std::fs::read(file(i))? != *old {
                bail!("shard {i} was complete, yet its results file changed when the array ran again");
            }
        }
        let resumed = whole_records(&file(cancelled))?;
        if resumed.get(..kept.len()) != Some(&kept[..]) || resumed.len() != shard_size(cancelled) {
            bail!("shard {cancelled} holds {} records, not its {} kept and {missing} new", resumed.len(), kept.len());
        }
        self.log.say(format!(
            "shard {cancelled} ran only its {missing} missing runs; the other {} shards ran none",
            self.shards - 1
        ));
        let merged = self.merge(EXPERIMENT, &out)?;
        let local = whole_records(&self.work.join("local").join("runs.jsonl"))?;
        let n = same_runs(&local, &merged)?;
        self.log.say(format!("merged: {n} runs, the same ids, parameters, statuses and SOCs as the local sweep"));
        Ok(())
    }

    /// Cancels the first task of the array `job` seen running with some of its runs
    /// recorded and not all; returns its index.
    fn cancel_midway(
        &self,
        job: &str,
        size: &dyn Fn(usize) -> usize,
        file: &dyn Fn(usize) -> PathBuf,
    ) -> Result<usize> {
        while !self.queue(job)?.is_empty() {
            for (task, state) in self.queue(job)? {
                let Some(i) = task.strip_prefix(&format!("{job}_")).and_then(|i| i.parse::<usize>().ok()) else {
                    continue;
                };
                let recorded = count_lines(&file(i));
                if state == "RUNNING" && recorded >= 1 && recorded < size(i) {
                    self.cluster.output("scancel", &[&task])?;
                    self.log.say(format!("scancel {task} after {recorded} of its {} runs", size(i)));
                    return Ok(i);
                }
            }
            std::thread::sleep(Duration::from_millis(100));
        }
        bail!("every task of job {job} ended before one could be cancelled")
    }

    /// The job with the 1-minute limit: killed with runs left, its records whole, and
    /// a dry run of the same sweep lists exactly the runs it did not record.
    fn time_limit(&self, job: String) -> Result<()> {
        self.wait(&job, Duration::from_secs(300))?;
        let states = self.states(&job)?;
        self.log.say(format!("job {job} ended: {states}"));
        if states != "TIMEOUT" {
            bail!("job {job} should have ended at its time limit, not as {states}");
        }
        let out = self.work.join("limit");
        let records = whole_records(&out.join("runs.jsonl"))?;
        let tasks = self.limited.tasks();
        let recorded: Vec<&str> = records.iter().map(|r| r.task.as_str()).collect();
        let first: Vec<&str> = tasks.iter().take(records.len()).map(|t| t.id.as_str()).collect();
        if records.is_empty() || recorded != first {
            bail!("job {job} should have recorded the first runs of the task list, not {recorded:?}");
        }
        let rest: Vec<&str> = tasks[records.len()..].iter().map(|t| t.id.as_str()).collect();
        let Some(resume_at) = rest.first() else {
            bail!("job {job} finished every run of {LIMITED}: its last run needs to be longer than the job's limit");
        };
        let pending = self.dry_run(&out)?;
        if pending != rest {
            bail!("after the time limit, the sweep would run {pending:?}, not the {} unrecorded runs", rest.len());
        }
        let slurm_log = std::fs::read_to_string(out.join(format!("slurm-{job}.log"))).unwrap_or_default();
        let said = slurm_log.lines().find(|l| l.contains("TIME LIMIT")).unwrap_or("(no word from Slurm in the log)");
        self.log.say(format!("job {job}'s log: {}", said.trim()));
        let left = solvers_of(&self.xtask, &out, self.limited.time_limit_s);
        if !left.is_empty() {
            bail!("job {job} left its solver running: processes {left:?}");
        }
        self.log.say(format!(
            "{} whole records of finished runs, and the sweep resumes at {resume_at} (the {} unrecorded runs)",
            records.len(),
            rest.len()
        ));
        Ok(())
    }

    /// `sbatch SBATCH_ARGS docs/cluster/sweep.slurm EXPERIMENT` with the sweep's results
    /// in `WORK/NAME`; returns the job's id.
    fn submit(&self, name: &str, sbatch: &[&str], experiment: &str) -> Result<String> {
        let out = self.work.join(name);
        std::fs::create_dir_all(&out).with_context(|| format!("cannot create {}", out.display()))?;
        let root = crate::repo_root();
        let mut c = self.cluster.command("sbatch");
        let log =
            out.join(if sbatch.iter().any(|a| a.starts_with("--array")) { "slurm-%A_%a.log" } else { "slurm-%j.log" });
        // the shipped script's requests, made to fit this node and these runs
        c.args(["--parsable", "--cpus-per-task=1", "--mem=2G"]).args(sbatch);
        c.arg(format!("--output={}", log.display()));
        c.arg(root.join("docs").join("cluster").join("sweep.slurm")).arg(experiment);
        c.env("REPO", &root).env("XTASK", &self.xtask).env("OUT", &out).current_dir(&out);
        let done = c.output().context("cannot run sbatch")?;
        if !done.status.success() {
            bail!("sbatch failed: {}", String::from_utf8_lossy(&done.stderr).trim());
        }
        let text = String::from_utf8_lossy(&done.stdout);
        let id = text.trim().split(';').next().unwrap_or_default().to_string();
        if id.is_empty() || !id.bytes().all(|b| b.is_ascii_digit()) {
            bail!("sbatch printed {text:?}, not a job id");
        }
        Ok(id)
    }

    /// The line of array task `i`'s log that holds `what`.
    fn said(&self, out: &Path, job: &str, i: usize, what: &str) -> String {
        let text = std::fs::read_to_string(out.join(format!("slurm-{job}_{i}.log"))).unwrap_or_default();
        text.lines().find(|l| l.contains(what)).map_or(format!("(no line with {what:?})"), |l| l.trim().to_string())
    }

    /// The tasks of `job` still queued or running, with their states.
    fn queue(&self, job: &str) -> Result<Vec<(String, String)>> {
        let text = self.cluster.output("squeue", &["-h", "-j", job, "-o", "%i %T"])?;
        Ok(text.lines().filter_map(|l| l.split_once(' ')).map(|(a, b)| (a.to_string(), b.to_string())).collect())
    }

    fn wait(&self, job: &str, limit: Duration) -> Result<()> {
        let started = Instant::now();
        while !self.queue(job)?.is_empty() {
            if started.elapsed() > limit {
                bail!("job {job} still queued or running after {} s", limit.as_secs());
            }
            std::thread::sleep(Duration::from_millis(250));
        }
        Ok(())
    }

    /// How the tasks of a finished job ended, `COMPLETED` or `0 COMPLETED, 1 CANCELLED ...`.
    fn states(&self, job: &str) -> Result<String> {
        let text = self.cluster.output("scontrol", &["-o", "show", "job", job])?;
        let mut states: Vec<(String, String)> = Vec::new();
        for line in text.lines() {
            let field =
                |key: &str| line.split_whitespace().find_map(|w| w.strip_prefix(key)).unwrap_or_default().to_string();
            states.push((field("ArrayTaskId="), field("JobState=")));
        }
        states.sort_by_key(|(task, _)| task.parse::<usize>().unwrap_or(0));
        if states.iter().all(|(task, _)| task.is_empty()) {
            return Ok(states.into_iter().map(|(_, s)| s).collect::<Vec<_>>().join(", "));
        }
        Ok(states.into_iter().map(|(task, s)| format!("{task} {s}")).collect::<Vec<_>>().join(", "))
    }

    /// `xtask sweep merge` of the runs in `out`; returns the merged records.
    fn merge(&self, experiment: &str, out: &Path) -> Result<Vec<Record>> {
        let done = Command::new(&self.xtask)
            .args(["sweep", "merge", experiment, "--out"])
            .arg(out)
            .output()
            .context("cannot run xtask sweep merge")?;
        let said = String::from_utf8_lossy(&done.stderr);
        if !done.status.success() {
            bail!("sweep merge failed: {}", said.trim());
        }
        self.log.say(format!("sweep merge: {}", said.trim().replace('\n', "; ")));
        whole_records(&out.join("runs.jsonl"))
    }

    /// The task ids `xtask sweep run --dry-run` lists for the time-limit experiment in
    /// `out`.
    fn dry_run(&self, out: &Path) -> Result<Vec<String>> {
        let done = Command::new(&self.xtask)
            .args(["sweep", "run", LIMITED, "--dry-run", "--out"])
            .arg(out)
            .output()
            .context("cannot run xtask sweep run --dry-run")?;
        if !done.status.success() {
            bail!("sweep run --dry-run failed: {}", String::from_utf8_lossy(&done.stderr).trim());
        }
        let text = String::from_utf8_lossy(&done.stdout);
        Ok(text.lines().filter_map(|l| l.split_whitespace().nth(1)).map(str::to_string).collect())
    }
}

/// The processes still running this `xtask` with results in `out`, or a child of one
/// (`bench-one` with the time-limit experiment's `limit_s`); another test's, in another
/// checkout, runs another `xtask`.
fn solvers_of(xtask: &Path, out: &Path, limit_s: f64) -> Vec<String> {
    let (xtask, out) = (xtask.to_string_lossy(), out.to_string_lossy());
    let limit = format!("--time-limit {limit_s}");
    let Ok(procs) = std::fs::read_dir("/proc") else { return Vec::new() };
    procs
        .filter_map(|p| p.ok())
        .filter_map(|p| {
            let args = std::fs::read(p.path().join("cmdline")).ok()?;
            let args = String::from_utf8_lossy(&args).replace('\0', " ");
            let ours = args.starts_with(&*xtask)
                && (args.contains(&*out) || (args.contains(" bench-one ") && args.contains(&limit)));
            ours.then(|| p.file_name().to_string_lossy().into_owned())
        })
        .collect()
}

/// The lines of a results file so far (0 when it does not exist yet).
fn count_lines(path: &Path) -> usize {
    std::fs::read(path).map_or(0, |text| text.iter().filter(|&&b| b == b'\n').count())
}

/// Every record of a results file, which must be whole: each line a record, the last
/// one ended by its newline.
fn whole_records(path: &Path) -> Result<Vec<Record>> {
    let text = std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    if !text.is_empty() && !text.ends_with('\n') {
        bail!("{}: the last line is cut short", path.display());
    }
    text.lines()
        .enumerate()
        .map(|(i, line)| {
            serde_json::from_str(line).with_context(|| format!("{}:{}: not a whole record", path.display(), i + 1))
        })
        .collect()
}

/// What must agree between two sweeps of deterministic runs: per task id, the solver's
/// parameters, the status and the SOC (times and hosts may differ).
type Outcomes = BTreeMap<String, (String, &'static str, Option<u64>)>;

fn outcomes(records: &[Record]) -> Outcomes {
    let params = |r: &Record| serde_json::to_string(&r.params).unwrap_or_default();
    records.iter().map(|r| (r.task.clone(), (params(r), r.status.name(), r.soc))).collect()
}

/// The number of runs, when `a` and `b` hold the same runs with the same outcomes.
fn same_runs(a: &[Record], b: &[Record]) -> Result<usize> {
    let (a, b) = (outcomes(a), outcomes(b));
    if a == b {
        return Ok(a.len());
    }
    let keys: std::collections::BTreeSet<&String> = a.keys().chain(b.keys()).collect();
    let differ: Vec<String> = keys
        .into_iter()
        .filter(|k| a.get(*k) != b.get(*k))
        .take(10)
        .map(|k| format!("{k}: local {:?}, cluster {:?}", a.get(k), b.get(k)))
        .collect();
    bail!("the cluster's runs differ from the local ones: {}", differ.join("; "))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sweep::run;

    fn records() -> Vec<Record> {
        let e = Experiment::read(&crate::sweep::experiments_dir().join(format!("{EXPERIMENT}.toml"))).unwrap();
        let machine = crate::child::Environment::default();
        let record = |t: &crate::sweep::spec::Task| run::empty_record(&e, t, &e.solvers[t.solver], &machine);
        e.tasks().iter().take(3).map(record).collect()
    }

    /// What `sweep.slurm` runs, with `echo` as the xtask, in the environment `env`.
    fn script(env: &[(&str, &str)]) -> String {
        let script = crate::repo_root().join("docs").join("cluster").join("sweep.slurm");
        let mut c = Command::new("bash");
        c.arg(script).args(["dense", "--instances", "5"]).env("XTASK", "echo").env("REPO", "/r");
        for var in ["SHARDS", "OUT", "MAPF_BENCHMARKS", "SLURM_ARRAY_TASK_ID"] {
            c.env_remove(var);
        }
        let out = c.envs(env.iter().copied()).output().unwrap();
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        String::from_utf8(out.stdout).unwrap().trim().to_string()
    }

    #[test]
    fn the_slurm_script_passes_its_options_and_shards_to_the_sweep() {
        let run = "sweep run dense --out /r/target/sweeps/dense --bench-dir /r/data/benchmarks";
        assert_eq!(script(&[("SLURM_ARRAY_TASK_ID", "3")]), format!("{run} --instances 5"));
        // a resubmission of some tasks names the first submission's count
        let again = [("SLURM_ARRAY_TASK_ID", "3"), ("SHARDS", "16")];
        assert_eq!(script(&again), format!("{run} --shard 3/16 --instances 5"));
        let elsewhere = [("OUT", "/o"), ("MAPF_BENCHMARKS", "/b")];
        assert_eq!(script(&elsewhere), "sweep run dense --out /o --bench-dir /b --instances 5");
    }

    #[test]
    fn outcomes_compare_ids_parameters_statuses_and_socs_only() {
        let a = records();
        let mut b = a.clone();
        b[0].runtime_s = 9.0;
        b[1].host = Some("node-7".into());
        assert_eq!(same_runs(&a, &b).unwrap(), 3);
        b[2].soc = Some(1);
        let err = same_runs(&a, &b).unwrap_err().to_string();
        assert!(err.contains(&a[2].task), "{err}");
        assert!(same_runs(&a, &a[..2]).is_err(), "a missing run differs");
    }
}

//! One line of a sweep's results file: what one run of one solver on one instance did,
//! with the facts that make it comparable later (revision, threads, cores). The report
//! reads nothing else, so a results file is the whole experiment's record.

use crate::sweep::spec::Run;
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::fs::File;
use std::io::{BufRead, Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

/// How a run ended. The first four are the solver's own verdicts; the rest are what
/// the sweep saw from outside (a kill, a crash, a plan that failed validation).
#[derive(Copy, Clone, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RunStatus {
    /// A plan that passed the validator (and, for our solvers, its w bound).
    Solved,
    /// The solver's time limit ended the search.
    Timeout,
    /// The solver proved there is no plan.
    Infeasible,
    /// The solver stopped at its own resource budget.
    ResourceLimit,
    /// An external solver ended without a plan, for a reason of its own.
    Failed,
    /// The sweep killed the run at its hard limit (time limit plus grace).
    Killed,
    /// The sweep killed the run for passing the experiment's memory limit.
    OutOfMemory,
    /// The run died: a panic, an error exit, a signal.
    Crashed,
    /// The run returned a plan that collides, breaks the map or breaks its bound.
    Invalid,
}

impl RunStatus {
    pub fn is_solved(self) -> bool {
        self == RunStatus::Solved
    }

    /// Statuses that mean something is wrong with a solver, not with the instance:
    /// the sweep lists them at the end and exits non-zero.
    pub fn is_failure(self) -> bool {
        matches!(self, RunStatus::Crashed | RunStatus::Invalid)
    }

    pub fn name(self) -> &'static str {
        match self {
            RunStatus::Solved => "solved",
            RunStatus::Timeout => "timeout",
            RunStatus::Infeasible => "infeasible",
            RunStatus::ResourceLimit => "resource_limit",
            RunStatus::Failed => "failed",
            RunStatus::Killed => "killed",
            RunStatus::OutOfMemory => "out_of_memory",
            RunStatus::Crashed => "crashed",
            RunStatus::Invalid => "invalid",
        }
    }
}

/// One run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Record {
    /// The task's id, unique in its experiment: `solver|instance`. Resume keys on it.
    pub task: String,
    pub experiment: String,
    /// The task's position in the experiment's (deterministic) task list.
    pub index: usize,
    /// The family's name in the experiment file (one plot per family).
    pub family: String,
    /// The map's file name (`random-32-32-20.map`), or `corner-60-60` when generated.
    pub map: String,
    /// The instance without its agent count: a scenario stem
    /// (`random-32-32-20-random-3`), `{map}-seed{n}` or `corner-60-60-seed{n}`.
    pub instance: String,
    pub agents: usize,
    /// The solver's name in the experiment file (one line per solver in the plots).
    pub solver: String,
    /// How the solver ran: its specification as the experiment file gave it.
    pub params: Run,
    pub time_limit_s: f64,
    pub status: RunStatus,
    /// What went wrong, for every status but `solved`, when known.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub problem: Option<String>,
    /// The solver's own run time (the child's wall time for external solvers), seconds.
    pub runtime_s: f64,
    /// The child process's wall time, seconds.
    pub wall_s: f64,
    #[serde(default)]
    pub soc: Option<u64>,
    /// The lower bound that certifies the plan (our solvers; an external solver's
    /// `soc_lb` when its file gives one).
    #[serde(default)]
    pub lb: Option<u64>,
    #[serde(default)]
    pub makespan: Option<u64>,
    #[serde(default)]
    pub hl_expanded: Option<u64>,
    /// Time spent building the root (our solvers, when the root was built; part of
    /// `runtime_s`), seconds.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub root_s: Option<f64>,
    /// Time spent on the distance tables before the root (our solvers; part of
    /// `runtime_s`), seconds.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub distances_s: Option<f64>,
    /// Time spent improving the plan after the search (part of `runtime_s`), seconds,
    /// and the search's own SOC before it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub improve_s: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub soc_before_improve: Option<u64>,
    /// The agents' start-goal distances summed (solved runs): a bound below every
    /// plan's SOC that any checker computes, so `soc / sum_dist` compares solvers
    /// whatever lower bounds they prove.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sum_dist: Option<u64>,
    /// The SOC over time of a run improved after its search: `(seconds since the solve
    /// began, SOC)`, the search's plan first (`ImproveFigures::trace`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub soc_trace: Option<Vec<(f64, u64)>>,
    #[serde(default)]
    pub ll_expanded: Option<u64>,
    /// Splits made by target, corridor and rectangle reasoning (our solvers, when they
    /// made any).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub target_splits: Option<u64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub corridor_splits: Option<u64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rectangle_splits: Option<u64>,
    /// Peak resident set size of the child, kB.
    #[serde(default)]
    pub peak_rss_kb: Option<u64>,
    #[serde(default)]
    pub git_rev: Option<String>,
    #[serde(default)]
    pub git_dirty: Option<bool>,
    /// The machine's available cores.
    pub cores: usize,
    #[serde(default)]
    pub host: Option<String>,
    /// When the run ended, seconds since the Unix epoch.
    pub unix_time: u64,
}

impl Record {
    /// `soc / bound` for a solved run that knows both (and a positive bound).
    fn solved_ratio(&self, soc: Option<u64>, bound: Option<u64>) -> Option<f64> {
        match (self.status, soc, bound) {
            (RunStatus::Solved, Some(soc), Some(b)) if b > 0 => Some(soc as f64 / b as f64),
            _ => None,
        }
    }

    /// SOC / LB, for a solved run that reports both.
    pub fn soc_over_lb(&self) -> Option<f64> {
        self.solved_ratio(self.soc, self.lb)
    }

    /// The run time a mean counts: the solver's for a solved run, the time limit for
    /// any other (docs/sweeps.md: failures count at the limit).
    pub fn time_for_mean(&self) -> f64 {
        if self.status.is_solved() { self.runtime_s.min(self.time_limit_s) } else { self.time_limit_s }
    }

    /// SOC / the sum of the start-goal distances, for a solved run.
    pub fn soc_over_dist(&self) -> Option<f64> {
        self.solved_ratio(self.soc, self.sum_dist)
    }

    /// [`Record::soc_at`] over the sum of the start-goal distances.
    pub fn soc_over_dist_at(&self, at_s: f64) -> Option<f64> {
        self.solved_ratio(self.soc_at(at_s), self.sum_dist)
    }

    /// The SOC of the best plan the run had `at_s` seconds into its solve: from its trace
    /// when it has one, else its plan's when it ended by then (a run with a limit of its
    /// own, such as an external anytime solver told to stop at `at_s`, is counted when it
    /// ended within 5% past it). `None` when it had no plan then.
    pub fn soc_at(&self, at_s: f64) -> Option<u64> {
        if !self.status.is_solved() {
            return None;
        }
        match &self.soc_trace {
            Some(trace) if !trace.is_empty() => trace.iter().take_while(|&&(s, _)| s <= at_s).last().map(|p| p.1),
            _ => (self.runtime_s <= at_s * 1.05).then_some(self.soc?),
        }
    }

    /// SOC / LB of the search's own plan, before the improvement after it (solved runs
    /// that were improved).
    pub fn soc_over_lb_before_improve(&self) -> Option<f64> {
        self.solved_ratio(self.soc_before_improve, self.lb)
    }

    /// The search's run time: `runtime_s` without the improvement after it.
    fn search_s(&self) -> f64 {
        self.runtime_s - self.improve_s.unwrap_or(0.0)
    }

    /// High-level expansions per second of the search's run time, when both are known.
    pub fn hl_per_s(&self) -> Option<f64> {
        let hl = self.hl_expanded?;
        (self.search_s() > 0.0).then(|| hl as f64 / self.search_s())
    }

    /// High-level expansions per second of the search's run time left after the
    /// distance tables and the root, when the root's time is known: the rate of the
    /// tree search.
    pub fn hl_per_s_after_root(&self) -> Option<f64> {
        let setup = self.root_s? + self.distances_s.unwrap_or(0.0);
        let (hl, after) = (self.hl_expanded?, self.search_s() - setup);
        (after > 0.0).then(|| hl as f64 / after)
    }
}

/// The latest record of each task (by `unix_time`, then position), in input order.
pub fn latest_per_task<'a>(records: impl IntoIterator<Item = &'a Record>) -> Vec<&'a Record> {
    let records: Vec<&Record> = records.into_iter().collect();
    let mut best: HashMap<&str, (u64, usize)> = HashMap::new();
    for (i, r) in records.iter().enumerate() {
        let entry = best.entry(r.task.as_str()).or_insert((r.unix_time, i));
        if (r.unix_time, i) >= *entry {
            *entry = (r.unix_time, i);
        }
    }
    records
        .iter()
        .enumerate()
        .filter(|(i, r)| best.get(r.task.as_str()).is_some_and(|&(_, j)| j == *i))
        .map(|(_, r)| *r)
        .collect()
}

/// The records of a JSON-lines file, with the line of each bad line in the error. A
/// last line cut short (a run killed while writing) is skipped, not an error.
pub fn read_records(path: &Path) -> anyhow::Result<Vec<Record>> {
    use anyhow::Context;
    let file = std::fs::File::open(path).with_context(|| format!("cannot open {}", path.display()))?;
    let lines: Vec<String> = std::io::BufReader::new(file)
        .lines()
        .collect::<Result<_, _>>()
        .with_context(|| format!("cannot read {}", path.display()))?;
    let last = lines.iter().rposition(|l| !l.trim().is_empty());
    let mut out = Vec::new();
    for (i, line) in lines.iter().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        match serde_json::from_str::<Record>(line) {
            Ok(r) => out.push(r),
            Err(_) if Some(i) == last && !line.trim_end().ends_with('}') => {}
            Err(e) => anyhow::bail!("{}:{}: not a sweep record: {e}", path.display(), i + 1),
        }
    }
    Ok(out)
}

/// A results file open for appending, one whole line per record. A kill at any moment
/// (Slurm's SIGKILL after the grace, a node going down) leaves every record appended
/// before it whole: each line is one `write` of the record and its newline, synced to
/// the disk before the next run starts, and a line cut short by a kill during that
/// write is mended when the file is opened again ([`Appender::open`]).
pub struct Appender {
    file: File,
    path: PathBuf,
}

impl Appender {
    /// Opens `path` for appending (creating it), first mending its end: a last line
    /// without its newline is completed when it is a whole record, and cut off when it
    /// is a fragment, so that the next record starts a line of its own.
    pub fn open(path: &Path) -> anyhow::Result<Appender> {
        use anyhow::Context;
        let mut file = std::fs::OpenOptions::new()
            .create(true)
            .read(true)
            .append(true)
            .open(path)
            .with_context(|| format!("cannot open {} for appending", path.display()))?;
        let mut text = Vec::new();
        file.seek(SeekFrom::Start(0))
            .and_then(|_| file.read_to_end(&mut text))
            .with_context(|| format!("cannot read {}", path.display()))?;
        if text.last().is_some_and(|&b| b != b'\n') {
            let start = text.iter().rposition(|&b| b == b'\n').map_or(0, |i| i + 1);
            let mended = if serde_json::from_slice::<Record>(&text[start..]).is_ok() {
                file.write_all(b"\n")
            } else {
                file.set_len(start as u64)
            };
            mended
                .and_then(|()| file.sync_data())
                .with_context(|| format!("cannot mend the end of {}", path.display()))?;
        }
        Ok(Appender { file, path: path.to_path_buf() })
    }

    /// Appends `record` as one line and syncs it to the disk.
    pub fn append(&mut self, record: &Record) -> anyhow::Result<()> {
        use anyhow::Context;
        let mut line = serde_json::to_string(record)?;
        line.push('\n');
        self.file
            .write_all(line.as_bytes())
            .and_then(|()| self.file.sync_data())
            .with_context(|| format!("cannot write {}", self.path.display()))
    }
}

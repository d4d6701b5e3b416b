//! Experiment files (`data/experiments/NAME.toml`): which instances, which solvers, how
//! many instances per point, the limits. [`Experiment::tasks`] turns one into the
//! deterministic task list that `run`, `--shard` and resume all agree on.

use crate::bench_one::Source;
use anyhow::{Context, Result, bail};
use mapf_solvers::SolverSpec;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// One experiment file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Experiment {
    pub name: String,
    #[serde(default)]
    pub description: String,
    /// The solvers' time limit per run, seconds.
    pub time_limit_s: f64,
    /// Instances per (family, agent count): scenarios `{i}` = 1..=n, or seeds 0..n.
    pub instances_per_point: usize,
    /// A run whose resident memory passes this is killed and recorded as
    /// `out_of_memory`.
    #[serde(default = "default_memory_limit_mb")]
    pub memory_limit_mb: u64,
    /// How long past its time limit a run may go before it is killed, seconds.
    #[serde(default = "default_kill_grace_s")]
    pub kill_grace_s: f64,
    pub families: Vec<Family>,
    pub solvers: Vec<SolverEntry>,
    /// Runs of every task (1: each once). With more, the task list runs the whole
    /// experiment once, then again, so that repetitions of a solver interleave with the
    /// other solvers' (for A/B timing on a noisy machine).
    #[serde(default = "one", skip_serializing_if = "is_one")]
    pub repetitions: usize,
    /// Times into each run, seconds, at which the report compares the solvers' best
    /// plans (the "Anytime" section: an improved run's SOC over time, an external
    /// solver's plan when it ended by then). Empty: no such section.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub checkpoints_s: Vec<f64>,
}

fn one() -> usize {
    1
}

fn is_one(n: &usize) -> bool {
    *n == 1
}

fn default_memory_limit_mb() -> u64 {
    8192
}

fn default_kill_grace_s() -> f64 {
    15.0
}

/// Where a family's agents come from.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SourceKind {
    /// The first K rows of the scenario files `scen` (with `{i}` replaced by 1..=n).
    Scen,
    /// Uniformly random starts and goals on the map's largest component, seeds 0..n
    /// (`mapf_core::generate::random_instance`).
    Random,
    /// The generated 60x60 corner rearrangement, seeds 0..n (no map file).
    Corner,
}

/// A set of instances: one map, one source, several agent counts.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Family {
    /// The name in plots and tables (default: the map's stem, or `corner-60-60`).
    #[serde(default)]
    pub name: Option<String>,
    /// The map's file name under `maps/` (not for `corner`).
    #[serde(default)]
    pub map: Option<String>,
    pub source: SourceKind,
    /// The scenario file name pattern under `scens/`, with `{i}` for the instance number.
    #[serde(default)]
    pub scen: Option<String>,
    pub agents: Vec<usize>,
    /// Overrides the experiment's `instances_per_point` for this family.
    #[serde(default)]
    pub instances: Option<usize>,
}

/// The name of the generated corner map.
pub const CORNER_MAP: &str = "corner-60-60";

impl Family {
    pub fn name(&self) -> String {
        match (&self.name, &self.map) {
            (Some(n), _) => n.clone(),
            (None, Some(m)) => stem(m).to_string(),
            (None, None) => CORNER_MAP.to_string(),
        }
    }
}

/// One solver of an experiment: a name (unique in the experiment) and how it runs. In
/// the file, `name` beside the keys of a [`SolverSpec`] (`algo`, `w`, `threads`, ...), or
/// beside `command` for an external solver.
#[derive(Clone, Debug, PartialEq)]
pub struct SolverEntry {
    /// The name in plots, tables and task ids.
    pub name: String,
    pub run: Run,
}

/// How a solver runs: one of ours by its specification, or an external command that
/// writes a LaCAM-format solution file.
#[derive(Clone, Debug, PartialEq)]
pub enum Run {
    Ours(SolverSpec),
    /// The command line, split on spaces after substitution of
    /// `{map} {scen} {agents} {output} {time_limit} {w} {threads} {seed}`; `w` (default
    /// 2) and `threads` (default 1) are what the file gives for them.
    External {
        command: String,
        w: f64,
        threads: usize,
    },
}

impl Run {
    /// The threads it runs on (an external solver's as the file does not say: 1).
    pub fn threads(&self) -> usize {
        match self {
            Run::Ours(spec) => spec.threads(),
            Run::External { threads, .. } => *threads,
        }
    }

    /// The same run with its thread count left to the default: what solvers that differ
    /// only in their threads share.
    pub fn without_threads(&self) -> Run {
        match self {
            Run::Ours(spec) => Run::Ours(SolverSpec { threads: None, ..spec.clone() }),
            external => external.clone(),
        }
    }

    /// The solver without its thread count: `dp-ecbs, w = 2, --distribution random`, or
    /// `external: COMMAND`.
    pub fn describe_without_threads(&self) -> String {
        match self {
            Run::Ours(spec) => format!("{}, {}", spec.algo, spec.options()),
            Run::External { command, .. } => format!("external: {command}"),
        }
    }

    /// The keys of the run in a file.
    fn to_table(&self) -> toml::Table {
        match self {
            Run::Ours(spec) => match toml::Table::try_from(spec) {
                Ok(t) => t,
                Err(e) => unreachable!("a specification is a table: {e}"),
            },
            Run::External { command, w, threads } => {
                let mut t = toml::Table::new();
                t.insert("algo".into(), "external".into());
                t.insert("command".into(), command.clone().into());
                t.insert("w".into(), (*w).into());
                t.insert("threads".into(), (*threads as i64).into());
                t
            }
        }
    }

    /// The run of a file's keys (without the entry's `name`).
    fn from_table(mut t: toml::Table) -> std::result::Result<Run, String> {
        let Some(command) = t.remove("command") else {
            return t.try_into().map(Run::Ours).map_err(|e| e.message().to_string());
        };
        let command = command.as_str().ok_or("command must be a string")?.to_string();
        if t.remove("algo").is_some_and(|a| a.as_str() != Some("external")) {
            return Err("command is for algo = \"external\"".into());
        }
        let w = match t.remove("w") {
            None => 2.0,
            Some(v) => v.as_float().or(v.as_integer().map(|i| i as f64)).ok_or("w must be a number")?,
        };
        let threads = match t.remove("threads") {
            None => 1,
            Some(v) => v.as_integer().and_then(|n| usize::try_from(n).ok()).ok_or("threads must be a count")?,
        };
        if let Some(key) = t.keys().next() {
            return Err(format!("{key} is not for an external solver (it takes name, command, w and threads)"));
        }
        Ok(Run::External { command, w, threads })
    }
}

impl Serialize for Run {
    fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        self.to_table().serialize(s)
    }
}

impl<'de> Deserialize<'de> for Run {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Run, D::Error> {
        Run::from_table(toml::Table::deserialize(d)?).map_err(serde::de::Error::custom)
    }
}

impl Serialize for SolverEntry {
    fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        let mut t = self.run.to_table();
        t.insert("name".into(), self.name.clone().into());
        t.serialize(s)
    }
}

impl<'de> Deserialize<'de> for SolverEntry {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<SolverEntry, D::Error> {
        let mut t = toml::Table::deserialize(d)?;
        let name = match t.remove("name") {
            Some(toml::Value::String(n)) => n,
            _ => return Err(serde::de::Error::custom("a solver needs name = \"...\"")),
        };
        let run = Run::from_table(t).map_err(|e| serde::de::Error::custom(format!("solver {name}: {e}")))?;
        Ok(SolverEntry { name, run })
    }
}

impl SolverEntry {
    fn check(&self) -> Result<()> {
        let name = &self.name;
        if name.is_empty() || name.contains(['|', '/', ' ', '#']) {
            bail!("solver name {name:?}: give a non-empty name without '|', '/', '#' or spaces");
        }
        match &self.run {
            Run::Ours(spec) => spec.check().with_context(|| format!("solver {name}"))?,
            Run::External { command, .. } if !command.contains("{output}") => {
                bail!("solver {name}: the command must write its solution to {{output}}")
            }
            Run::External { .. } => {}
        }
        Ok(())
    }
}

/// The instance of one task.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct InstanceRef {
    pub family: String,
    /// The instance's number in its point, from 0 (scenario `{i}` = number + 1).
    pub number: usize,
    /// Map file name, or [`CORNER_MAP`].
    pub map: String,
    pub source: InstanceSource,
    pub agents: usize,
}

#[derive(Clone, Debug, PartialEq, Eq)]
pub enum InstanceSource {
    /// A scenario file name under `scens/`.
    Scen(String),
    Random {
        seed: u64,
    },
    Corner {
        seed: u64,
    },
}

impl InstanceRef {
    /// The instance without the agent count (see [`crate::sweep::record::Record::instance`]).
    pub fn key(&self) -> String {
        match &self.source {
            InstanceSource::Scen(s) => stem(s).to_string(),
            InstanceSource::Random { seed } => format!("{}-seed{seed}", stem(&self.map)),
            InstanceSource::Corner { seed } => format!("{CORNER_MAP}-seed{seed}"),
        }
    }

    /// `key:agents`.
    pub fn id(&self) -> String {
        format!("{}:{}", self.key(), self.agents)
    }

    /// The seed of a generated instance.
    pub fn seed(&self) -> Option<u64> {
        match self.source {
            InstanceSource::Scen(_) => None,
            InstanceSource::Random { seed } | InstanceSource::Corner { seed } => Some(seed),
        }
    }

    /// The map's and the scenario's paths under `bench_dir` (`.` when none; the scenario
    /// path is empty unless the source is a scenario).
    pub fn paths(&self, bench_dir: Option<&Path>) -> (PathBuf, PathBuf) {
        let dir = bench_dir.unwrap_or(Path::new("."));
        let scen = match &self.source {
            InstanceSource::Scen(s) => dir.join("scens").join(s),
            _ => PathBuf::new(),
        };
        (dir.join("maps").join(&self.map), scen)
    }

    /// The child's source, over the paths [`InstanceRef::paths`] gave.
    pub fn source_of<'a>(&self, map: &'a Path, scen: &'a Path) -> Source<'a> {
        match self.source {
            InstanceSource::Scen(_) => Source::Scen { map, scen },
            InstanceSource::Random { seed } => Source::Random { map, seed },
            InstanceSource::Corner { seed } => Source::Corner { seed },
        }
    }

    /// The benchmark files the instance reads.
    pub fn files(&self, bench_dir: &Path) -> Vec<PathBuf> {
        let (map, scen) = self.paths(Some(bench_dir));
        match &self.source {
            InstanceSource::Scen(_) => vec![map, scen],
            InstanceSource::Random { .. } => vec![map],
            InstanceSource::Corner { .. } => vec![],
        }
    }
}

/// One run to do: a solver on an instance.
#[derive(Clone, Debug)]
pub struct Task {
    /// The position in the task list.
    pub index: usize,
    pub instance: InstanceRef,
    /// Index into [`Experiment::solvers`].
    pub solver: usize,
    /// `solver|key:agents`: unique in the experiment.
    pub id: String,
}

fn stem(file: &str) -> &str {
    file.rsplit_once('.').map_or(file, |(s, _)| s)
}

impl Experiment {
    /// Parses and checks an experiment file.
    pub fn parse(text: &str, file: &Path) -> Result<Experiment> {
        let e: Experiment = toml::from_str(text).map_err(|err| {
            let at = err.span().map(|s| format!(":{}", 1 + text[..s.start].matches('\n').count())).unwrap_or_default();
            anyhow::anyhow!("{}{at}: {}", file.display(), err.message())
        })?;
        e.check().with_context(|| format!("{}: bad experiment", file.display()))?;
        Ok(e)
    }

    pub fn read(path: &Path) -> Result<Experiment> {
        let text = std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
        Experiment::parse(&text, path)
    }

    fn check(&self) -> Result<()> {
        if self.name.is_empty() || self.name.contains(['/', ' ']) {
            bail!("name {:?}: give a non-empty name without '/' or spaces", self.name);
        }
        if !(self.time_limit_s > 0.0 && self.time_limit_s.is_finite()) {
            bail!("time_limit_s must be a positive number of seconds, not {}", self.time_limit_s);
        }
        if !(self.kill_grace_s >= 0.0 && self.kill_grace_s.is_finite()) {
            bail!("kill_grace_s must be a number of seconds >= 0, not {}", self.kill_grace_s);
        }
        if self.repetitions == 0 {
            bail!("repetitions must be at least 1");
        }
        if self.memory_limit_mb == 0 {
            bail!("memory_limit_mb must be positive");
        }
        if let Some(c) = self.checkpoints_s.iter().find(|c| !(**c > 0.0 && c.is_finite())) {
            bail!("checkpoints_s: {c} is not a positive number of seconds");
        }
        if !self.checkpoints_s.is_sorted_by(|a, b| a < b) {
            bail!("checkpoints_s must rise: {:?}", self.checkpoints_s);
        }
        if self.families.is_empty() || self.solvers.is_empty() {
            bail!("an experiment needs at least one [[families]] and one [[solvers]]");
        }
        for s in &self.solvers {
            s.check()?;
        }
        for (i, s) in self.solvers.iter().enumerate() {
            if self.solvers[..i].iter().any(|t| t.name == s.name) {
                bail!("two solvers are named {:?}", s.name);
            }
        }
        for f in &self.families {
            let name = f.name();
            let n = f.instances.unwrap_or(self.instances_per_point);
            if n == 0 {
                bail!("family {name}: no instances per point");
            }
            if f.agents.is_empty() || f.agents.contains(&0) {
                bail!("family {name}: give agent counts, all at least 1");
            }
            match f.source {
                SourceKind::Scen => {
                    let Some(pattern) = &f.scen else { bail!("family {name}: source = \"scen\" needs scen = \"...\"") };
                    if n > 1 && !pattern.contains("{i}") {
                        bail!("family {name}: {n} instances per point need {{i}} in the scen pattern");
                    }
                    if f.map.is_none() {
                        bail!("family {name}: source = \"scen\" needs a map");
                    }
                }
                SourceKind::Random if f.map.is_none() => bail!("family {name}: source = \"random\" needs a map"),
                SourceKind::Corner if f.map.is_some() || f.scen.is_some() => {
                    bail!("family {name}: the corner map is generated; give no map or scen")
                }
                _ if f.scen.is_some() => bail!("family {name}: scen is for source = \"scen\""),
                _ => {}
            }
        }
        let names: Vec<String> = self.families.iter().map(Family::name).collect();
        for (i, n) in names.iter().enumerate() {
            if names[..i].contains(n) {
                bail!("two families are named {n:?}; give one a name");
            }
        }
        Ok(())
    }

    /// Every instance, in order: family, then agent count, then instance number.
    pub fn instances(&self) -> Vec<InstanceRef> {
        let mut out = Vec::new();
        for f in &self.families {
            let n = f.instances.unwrap_or(self.instances_per_point);
            for &agents in &f.agents {
                for i in 0..n {
                    let (map, source) = match f.source {
                        SourceKind::Scen => {
                            let scen = f.scen.as_deref().unwrap_or_default().replace("{i}", &(i + 1).to_string());
                            (f.map.clone().unwrap_or_default(), InstanceSource::Scen(scen))
                        }
                        SourceKind::Random => {
                            (f.map.clone().unwrap_or_default(), InstanceSource::Random { seed: i as u64 })
                        }
                        SourceKind::Corner => (CORNER_MAP.to_string(), InstanceSource::Corner { seed: i as u64 }),
                    };
                    out.push(InstanceRef { family: f.name(), number: i, map, source, agents });
                }
            }
        }
        out
    }

    /// The task list: every instance (in [`Experiment::instances`] order) with every
    /// solver (in file order). The same file always gives the same list.
    pub fn tasks(&self) -> Vec<Task> {
        let mut out = Vec::new();
        for rep in 0..self.repetitions {
            for instance in self.instances() {
                for (s, solver) in self.solvers.iter().enumerate() {
                    let mut id = format!("{}|{}", solver.name, instance.id());
                    if self.repetitions > 1 {
                        id.push_str(&format!("#{rep}"));
                    }
                    out.push(Task { index: out.len(), instance: instance.clone(), solver: s, id });
                }
            }
        }
        out
    }
}

/// A part of an experiment to run or report: the first instances of every point, some
/// of its solvers. Tasks keep their ids and indices, so shards, resume and later runs of
/// the whole list agree with it.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Selection {
    /// At most this many instances per point.
    pub instances: Option<usize>,
    /// Only these solvers (all when empty).
    pub solvers: Vec<String>,
    /// Only the points with these agent counts (all when empty).
    pub agents: Vec<usize>,
}

impl Selection {
    /// Checks the selection against the experiment.
    pub fn check(&self, experiment: &Experiment) -> Result<()> {
        if self.instances == Some(0) {
            bail!("--instances must be at least 1");
        }
        if let Some(unknown) = self.solvers.iter().find(|n| !experiment.solvers.iter().any(|s| &s.name == *n)) {
            let known: Vec<&str> = experiment.solvers.iter().map(|s| s.name.as_str()).collect();
            bail!("no solver {unknown:?} in {} (there are: {})", experiment.name, known.join(", "));
        }
        let counts = || experiment.families.iter().flat_map(|f| f.agents.iter().copied());
        if let Some(n) = self.agents.iter().find(|&&n| !counts().any(|k| k == n)) {
            let mut known: Vec<usize> = counts().collect();
            known.sort_unstable();
            known.dedup();
            let known: Vec<String> = known.iter().map(|k| k.to_string()).collect();
            bail!("no point with {n} agents in {} (there are: {})", experiment.name, known.join(", "));
        }
        Ok(())
    }

    pub fn contains(&self, task: &Task, experiment: &Experiment) -> bool {
        self.instances.is_none_or(|n| task.instance.number < n)
            && (self.solvers.is_empty() || self.solvers.contains(&experiment.solvers[task.solver].name))
            && (self.agents.is_empty() || self.agents.contains(&task.instance.agents))
    }

    /// The selected tasks of the experiment's task list.
    pub fn tasks(&self, experiment: &Experiment) -> Vec<Task> {
        experiment.tasks().into_iter().filter(|t| self.contains(t, experiment)).collect()
    }
}

/// Which part of a task list one process runs: tasks whose index is `index` mod `count`.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub struct Shard {
    pub index: usize,
    pub count: usize,
}

impl Shard {
    pub const ALL: Shard = Shard { index: 0, count: 1 };

    /// `i/n`, with 0 <= i < n.
    pub fn parse(s: &str) -> Result<Shard> {
        let (i, n) = s.split_once('/').with_context(|| format!("shard {s:?}: write it as i/n, as 0/4"))?;
        let index: usize = i.trim().parse().with_context(|| format!("shard {s:?}: {i:?} is not a number"))?;
        let count: usize = n.trim().parse().with_context(|| format!("shard {s:?}: {n:?} is not a number"))?;
        Shard::new(index, count).with_context(|| format!("shard {s:?}"))
    }

    pub fn new(index: usize, count: usize) -> Result<Shard> {
        if count == 0 || index >= count {
            bail!("the shard index must be in 0..{count} and the count at least 1");
        }
        Ok(Shard { index, count })
    }

    /// The shard given by a cluster scheduler's environment: a Slurm job array
    /// (`SLURM_ARRAY_TASK_ID`, `SLURM_ARRAY_TASK_COUNT`, and `SLURM_ARRAY_TASK_MIN` when
    /// the array does not start at 0) or a Kubernetes Indexed Job (`JOB_COMPLETION_INDEX`
    /// with the count from `JOB_COMPLETIONS`, which the Job's manifest sets). `None` when
    /// none is set.
    pub fn from_env(get: impl Fn(&str) -> Option<String>) -> Result<Option<Shard>> {
        let num = |var: &str| -> Result<Option<usize>> {
            match get(var) {
                None => Ok(None),
                Some(v) if v.trim().is_empty() => Ok(None),
                Some(v) => v.trim().parse().map(Some).with_context(|| format!("{var}={v:?} is not a number")),
            }
        };
        if let Some(id) = num("SLURM_ARRAY_TASK_ID")? {
            let count = num("SLURM_ARRAY_TASK_COUNT")?
                .context("SLURM_ARRAY_TASK_ID is set but SLURM_ARRAY_TASK_COUNT is not")?;
            let min = num("SLURM_ARRAY_TASK_MIN")?.unwrap_or(0);
            let index = id.checked_sub(min).context("SLURM_ARRAY_TASK_ID is below SLURM_ARRAY_TASK_MIN")?;
            return Shard::new(index, count).map(Some).context("the Slurm array's shard");
        }
        if let Some(index) = num("JOB_COMPLETION_INDEX")? {
            let count = num("JOB_COMPLETIONS")?.context(
                "JOB_COMPLETION_INDEX is set but JOB_COMPLETIONS is not: set it in the Job's env to spec.completions",
            )?;
            return Shard::new(index, count).map(Some).context("the Indexed Job's shard");
        }
        Ok(None)
    }

    pub fn contains(&self, task: &Task) -> bool {
        task.index % self.count == self.index
    }

    /// The results file name of this shard: `runs.jsonl`, or `runs.shard-2-of-8.jsonl`.
    pub fn file_name(&self) -> String {
        if self.count == 1 { "runs.jsonl".into() } else { format!("runs.shard-{}-of-{}.jsonl", self.index, self.count) }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::HashSet;

    const SMALL: &str = r#"
name = "t"
time_limit_s = 2.5
instances_per_point = 3

[[families]]
map = "random-32-32-20.map"
source = "scen"
scen = "random-32-32-20-random-{i}.scen"
agents = [10, 20]

[[families]]
source = "corner"
agents = [50]
instances = 2

[[families]]
name = "orz"
map = "orz201d.map"
source = "random"
agents = [5]

[[solvers]]
name = "ecbs"
algo = "ecbs"

[[solvers]]
name = "dp2"
algo = "dp-ecbs"
threads = 2
distribution = "deterministic"

[[solvers]]
name = "pb"
algo = "pb-ecbs"
threads = 2
alpha = 4
"#;

    fn small() -> Experiment {
        Experiment::parse(SMALL, Path::new("t.toml")).unwrap()
    }

    #[test]
    fn the_task_list_is_deterministic_and_complete() {
        let e = small();
        let tasks = e.tasks();
        // (2 counts x 3 scenarios + 1 x 2 corner seeds + 1 x 3 seeds) x 3 solvers
        assert_eq!(tasks.len(), (6 + 2 + 3) * 3);
        let ids: Vec<&str> = tasks.iter().map(|t| t.id.as_str()).collect();
        assert_eq!(ids.iter().collect::<HashSet<_>>().len(), ids.len(), "ids are unique");
        assert_eq!(ids[0], "ecbs|random-32-32-20-random-1:10");
        assert_eq!(ids[1], "dp2|random-32-32-20-random-1:10");
        assert_eq!(ids[3], "ecbs|random-32-32-20-random-2:10");
        assert!(ids.contains(&"pb|corner-60-60-seed1:50"));
        assert!(ids.contains(&"ecbs|orz201d-seed2:5"));
        assert!(tasks.iter().enumerate().all(|(i, t)| t.index == i));
        // the same text always gives the same list
        let again: Vec<String> = small().tasks().into_iter().map(|t| t.id).collect();
        assert_eq!(again, ids);
        assert_eq!(e.instances()[8].family, "orz");
    }

    #[test]
    fn shards_partition_the_task_list() {
        let tasks = small().tasks();
        for count in [1, 2, 3, 7, 40, 100] {
            let mut seen = vec![0usize; tasks.len()];
            for index in 0..count {
                let shard = Shard::new(index, count).unwrap();
                for t in tasks.iter().filter(|t| shard.contains(t)) {
                    seen[t.index] += 1;
                }
            }
            assert!(seen.iter().all(|&n| n == 1), "{count} shards: {seen:?}");
        }
    }

    #[test]
    fn shards_parse_and_come_from_schedulers() {
        assert_eq!(Shard::parse("2/5").unwrap(), Shard { index: 2, count: 5 });
        for bad in ["5/5", "1/0", "x/2", "3", "-1/2"] {
            assert!(Shard::parse(bad).is_err(), "{bad}");
        }
        let env = |pairs: &'static [(&'static str, &'static str)]| {
            move |k: &str| pairs.iter().find(|(n, _)| *n == k).map(|(_, v)| v.to_string())
        };
        assert_eq!(Shard::from_env(env(&[])).unwrap(), None);
        let slurm = env(&[("SLURM_ARRAY_TASK_ID", "3"), ("SLURM_ARRAY_TASK_COUNT", "8")]);
        assert_eq!(Shard::from_env(slurm).unwrap(), Some(Shard { index: 3, count: 8 }));
        // an array 1-8 is shards 0-7
        let slurm1 =
            env(&[("SLURM_ARRAY_TASK_ID", "8"), ("SLURM_ARRAY_TASK_COUNT", "8"), ("SLURM_ARRAY_TASK_MIN", "1")]);
        assert_eq!(Shard::from_env(slurm1).unwrap(), Some(Shard { index: 7, count: 8 }));
        assert!(Shard::from_env(env(&[("SLURM_ARRAY_TASK_ID", "3")])).is_err());
        assert!(Shard::from_env(env(&[("SLURM_ARRAY_TASK_ID", "9"), ("SLURM_ARRAY_TASK_COUNT", "8")])).is_err());
        let k8s = env(&[("JOB_COMPLETION_INDEX", "0"), ("JOB_COMPLETIONS", "4")]);
        assert_eq!(Shard::from_env(k8s).unwrap(), Some(Shard { index: 0, count: 4 }));
        assert!(Shard::from_env(env(&[("JOB_COMPLETION_INDEX", "1")])).is_err());
        assert_eq!(Shard::ALL.file_name(), "runs.jsonl");
        assert_eq!(Shard { index: 2, count: 8 }.file_name(), "runs.shard-2-of-8.jsonl");
    }

    #[test]
    fn solvers_are_specifications_with_a_name() {
        let e = small();
        assert_eq!(e.solvers[0].run, Run::Ours(SolverSpec::of(mapf_solvers::Algo::Ecbs)));
        let Run::Ours(dp) = &e.solvers[1].run else { panic!("not ours") };
        assert_eq!((dp.threads, dp.distribution), (Some(2), Some(dp_ecbs::Distribution::Deterministic)));
        let Run::Ours(pb) = &e.solvers[2].run else { panic!("ours") };
        assert_eq!(pb.describe(), "pb-ecbs, 2 threads, w = 2, --alpha 4");
        assert_eq!(e.solvers[2].run.describe_without_threads(), "pb-ecbs, w = 2, --alpha 4");
        // an entry round-trips through a record's JSON
        for entry in &e.solvers {
            let json = serde_json::to_string(entry).unwrap();
            assert_eq!(&serde_json::from_str::<SolverEntry>(&json).unwrap(), entry, "{json}");
            let run: Run = serde_json::from_str(&serde_json::to_string(&entry.run).unwrap()).unwrap();
            assert_eq!(run, entry.run);
        }
        let ext: SolverEntry =
            toml::from_str("name = \"lacam\"\nalgo = \"external\"\ncommand = \"lacam -o {output}\"").unwrap();
        assert_eq!(ext.run, Run::External { command: "lacam -o {output}".into(), w: 2.0, threads: 1 });
        let json = serde_json::to_string(&ext).unwrap();
        assert_eq!(serde_json::from_str::<SolverEntry>(&json).unwrap(), ext);
    }

    #[test]
    fn repetitions_interleave() {
        let e = Experiment { repetitions: 3, ..small() };
        let tasks = e.tasks();
        let once = small().tasks();
        assert_eq!(tasks.len(), 3 * once.len());
        assert_eq!(tasks[0].id, format!("{}#0", once[0].id));
        assert_eq!(tasks[1].id, format!("{}#0", once[1].id));
        assert_eq!(tasks[once.len()].id, format!("{}#1", once[0].id));
        assert_eq!(tasks.iter().map(|t| &t.id).collect::<HashSet<_>>().len(), tasks.len());
    }

    #[test]
    fn selections_keep_ids_and_indices() {
        let e = small();
        let full = e.tasks();
        let sel = Selection { instances: Some(1), solvers: vec!["pb".into(), "ecbs".into()], agents: vec![] };
        sel.check(&e).unwrap();
        let kept = sel.tasks(&e);
        // 4 points with one instance each, 2 solvers
        assert_eq!(kept.len(), 4 * 2);
        for t in &kept {
            let f = &full[t.index];
            assert_eq!((f.id.as_str(), f.index), (t.id.as_str(), t.index));
            assert!(t.id.starts_with("pb|") || t.id.starts_with("ecbs|"), "{}", t.id);
            assert!(!t.id.contains("seed1") && !t.id.contains("random-2"), "{}", t.id);
        }
        assert_eq!(Selection::default().tasks(&e).len(), full.len());
        let unknown = Selection { solvers: vec!["lacam".into()], ..Selection::default() };
        assert!(unknown.check(&e).unwrap_err().to_string().contains("dp2"));
        assert!(Selection { instances: Some(0), ..Selection::default() }.check(&e).is_err());
        // by agent count: only the points with 10 agents, and a count no family has is refused
        let tens = Selection { agents: vec![10], ..Selection::default() };
        tens.check(&e).unwrap();
        let kept = tens.tasks(&e);
        assert!(!kept.is_empty() && kept.iter().all(|t| t.instance.agents == 10), "{kept:?}");
        assert!(kept.len() < full.len());
        let none = Selection { agents: vec![11], ..Selection::default() };
        assert!(none.check(&e).unwrap_err().to_string().contains("no point with 11 agents"));
    }

    #[test]
    fn bad_experiments_are_explained() {
        let cases: &[(&str, &str)] = &[
            ("name = \"x\"\ntime_limit_s = 1\ninstances_per_point = 1\nfamilies = []\nsolvers = []\n", "at least one"),
            ("name = \"x\"\ntime_limit_s = 1\n", "missing field"),
            ("name = \"x\"\ntime_limit_s = \"long\"\ninstances_per_point = 1\n", ":2"),
            ("name = \"x\"\ntime_limit_s = 1\ninstances_per_point = 1\nbogus = 1\n", "unknown field"),
        ];
        for (text, expect) in cases {
            let err = format!("{:#}", Experiment::parse(text, Path::new("bad.toml")).unwrap_err());
            assert!(err.contains("bad.toml") && err.contains(expect), "{text:?}: {err}");
        }
        let edit = |from: &str, to: &str| {
            let text = SMALL.replacen(from, to, 1);
            assert_ne!(text, SMALL, "{from}");
            format!("{:#}", Experiment::parse(&text, Path::new("bad.toml")).unwrap_err())
        };
        assert!(edit("time_limit_s = 2.5", "time_limit_s = 0").contains("time_limit_s"));
        assert!(edit("instances_per_point = 3", "instances_per_point = 0").contains("no instances"));
        assert!(edit("agents = [10, 20]", "agents = [0]").contains("agent counts"));
        assert!(edit("random-32-32-20-random-{i}.scen", "random-32-32-20-random-1.scen").contains("{i}"));
        assert!(edit("name = \"dp2\"", "name = \"ecbs\"").contains("two solvers"));
        assert!(edit("distribution = \"deterministic\"", "distribution = \"sideways\"").contains("sideways"));
        assert!(edit("threads = 2\ndistribution", "threads = 0\ndistribution").contains("threads"));
        let improve = |value: &str| {
            edit("name = \"ecbs\"\nalgo = \"ecbs\"", &format!("name = \"ecbs\"\nalgo = \"ecbs\"\nimprove_s = {value}"))
        };
        assert!(improve("-1.0").contains("--improve"));
        assert!(improve("inf").contains("--improve"));
        assert!(
            edit("name = \"ecbs\"\nalgo = \"ecbs\"", "name = \"ecbs\"\nalgo = \"ecbs\"\nthreads = 4")
                .contains("--threads 4: this option is for")
        );
        assert!(edit("algo = \"ecbs\"", "algo = \"external\"").contains("external"));
        assert!(edit("alpha = 4", "alpha = 4\nrepetitions = 2").contains("repetitions"));
        assert!(edit("algo = \"ecbs\"", "algo = \"external\"\ncommand = \"run {map}\"").contains("{output}"));
        assert!(edit("algo = \"ecbs\"", "algo = \"lacam\"").contains("bad.toml"));
        assert!(edit("source = \"corner\"", "source = \"corner\"\nmap = \"x.map\"").contains("generated"));
        assert!(edit("alpha = 4", "alpha = 4\nroot_order = \"random\"").contains("random"));
        assert!(
            edit("name = \"ecbs\"\nalgo = \"ecbs\"", "name = \"ecbs\"\nalgo = \"ecbs\"\nalpha = 3")
                .contains("for --algo pb-ecbs")
        );
    }

    #[test]
    fn shipped_experiments_parse() {
        let dir = crate::sweep::experiments_dir();
        let mut names = Vec::new();
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            if path.extension().is_some_and(|x| x == "toml") {
                let e = Experiment::read(&path).unwrap();
                assert_eq!(Some(e.name.as_str()), path.file_stem().and_then(|s| s.to_str()), "{}", path.display());
                assert!(!e.tasks().is_empty());
                names.push(e.name);
            }
        }
        names.sort();
        assert_eq!(
            names,
            [
                "auto",
                "city",
                "cluster-limit",
                "cluster-test",
                "corridor-reasoning",
                "dense",
                "dense-quick",
                "dense-threads",
                "dp-targets",
                "eecbs",
                "eecbs-quick",
                "improve",
                "improve-warehouse",
                "large",
                "large-quick",
                "ll-cap",
                "maze-reasoning",
                "pb-root-cap",
                "pb-safe-root",
                "pb-shanghai",
                "pb-shanghai-root",
                "pb-warehouse",
                "portfolio-mix",
                "portfolio-reasoning",
                "rectangle-reasoning",
                "symmetry-peers",
                "target-reasoning",
                "tight-maps",
                "tight-random",
                "warehouse-scale"
            ]
        );
    }
}

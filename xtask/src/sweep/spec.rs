//! Experiment files (`data/experiments/NAME.toml`): which instances, which solvers, how
//! many instances per point, the limits. [`Experiment::tasks`] turns one into the
//! deterministic task list that `run`, `--shard` and resume all agree on.

use crate::bench_one::{Rule, Source};
use crate::sweep::record::Params;
use anyhow::{Context, Result, bail};
use pb_ecbs::RootOrder;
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
    pub solvers: Vec<SolverSpec>,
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

/// One solver of an experiment.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SolverSpec {
    /// The name in plots, tables and task ids; unique in the experiment.
    pub name: String,
    pub algo: AlgoKind,
    #[serde(default = "default_w")]
    pub w: f64,
    #[serde(default = "default_true")]
    pub bypass: bool,
    #[serde(default)]
    pub threads: Option<usize>,
    /// DP-ECBS's rule: `portfolio` (default), `deterministic`, `random` or `leader`.
    #[serde(default)]
    pub distribution: Option<String>,
    /// PB-ECBS's alpha (default: the solver's).
    #[serde(default)]
    pub alpha: Option<usize>,
    /// PB-ECBS's low-level effort cap for the root (0: the same as `ll_cap`; default:
    /// the solver's).
    #[serde(default)]
    pub root_cap: Option<u64>,
    /// PB-ECBS's root batch (1: the root planned one agent at a time; default: the
    /// solver's).
    #[serde(default)]
    pub root_batch: Option<usize>,
    /// PB-ECBS's root order: `index` or `shortest` (default: the solver's, shortest).
    #[serde(default)]
    pub root_order: Option<String>,
    /// PB-ECBS's low-level FOCAL order (`mapf solve --ll-greed`; default: the solver's).
    #[serde(default)]
    pub ll_greed: Option<u32>,
    /// Low-level effort cap (0 = unlimited; default: the solver's).
    #[serde(default)]
    pub ll_cap: Option<u64>,
    /// Seconds of improvement after the search (`mapf solve --improve`; default: none).
    #[serde(default)]
    pub improve_s: Option<f64>,
    /// For `external`: the command line, split on spaces after substitution of
    /// `{map} {scen} {agents} {output} {time_limit} {w} {threads} {seed}`.
    #[serde(default)]
    pub command: Option<String>,
}

fn default_w() -> f64 {
    2.0
}

fn default_true() -> bool {
    true
}

#[derive(Copy, Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum AlgoKind {
    Ecbs,
    DpEcbs,
    PbEcbs,
    /// A command that writes a lacam-format solution file.
    External,
}

impl AlgoKind {
    pub fn name(self) -> &'static str {
        match self {
            AlgoKind::Ecbs => "ecbs",
            AlgoKind::DpEcbs => "dp-ecbs",
            AlgoKind::PbEcbs => "pb-ecbs",
            AlgoKind::External => "external",
        }
    }
}

impl SolverSpec {
    /// The parameters as recorded (defaults filled in).
    pub fn params(&self) -> Params {
        Params {
            algo: self.algo.name().to_string(),
            w: self.w,
            bypass: self.bypass,
            threads: self.threads.unwrap_or(1),
            distribution: match self.algo {
                AlgoKind::DpEcbs => Some(self.distribution.clone().unwrap_or_else(|| Rule::default().name().into())),
                _ => None,
            },
            alpha: match self.algo {
                AlgoKind::PbEcbs => Some(self.alpha.unwrap_or(pb_ecbs::DEFAULT_ALPHA)),
                _ => None,
            },
            ll_cap: match self.algo {
                AlgoKind::External => None,
                _ => match self.ll_cap {
                    None => Some(ecbs_serial::ecbs::DEFAULT_LL_EFFORT_CAP),
                    Some(0) => None,
                    Some(n) => Some(n),
                },
            },
            root_cap: self.root_cap,
            root_batch: self.root_batch,
            root_order: match self.algo {
                AlgoKind::PbEcbs => {
                    Some(self.root_order.clone().unwrap_or_else(|| pb_ecbs::DEFAULT_ROOT_ORDER.name().into()))
                }
                _ => None,
            },
            ll_greed: match self.algo {
                AlgoKind::PbEcbs => Some(self.ll_greed.unwrap_or(pb_ecbs::DEFAULT_GREED)),
                _ => None,
            },
            improve_s: self.improve_s.filter(|&t| t > 0.0),
            command: self.command.clone(),
        }
    }

    fn check(&self) -> Result<()> {
        let name = &self.name;
        if name.is_empty() || name.contains(['|', '/', ' ']) {
            bail!("solver name {name:?}: give a non-empty name without '|', '/' or spaces");
        }
        if !(self.w >= 1.0 && self.w.is_finite()) {
            bail!("solver {name}: w must be a finite number >= 1, not {}", self.w);
        }
        if self.threads == Some(0) {
            bail!("solver {name}: threads must be at least 1");
        }
        match self.algo {
            AlgoKind::Ecbs if self.threads.is_some_and(|t| t != 1) => {
                bail!("solver {name}: serial ECBS has one thread; use dp-ecbs or pb-ecbs for more")
            }
            AlgoKind::External if self.command.as_deref().is_none_or(|c| c.trim().is_empty()) => {
                bail!("solver {name}: an external solver needs a command")
            }
            AlgoKind::External => {
                let c = self.command.as_deref().unwrap_or_default();
                if !c.contains("{output}") {
                    bail!("solver {name}: the command must write its solution to {{output}}");
                }
            }
            _ if self.command.is_some() => bail!("solver {name}: command is for algo = \"external\""),
            _ => {}
        }
        if let Some(d) = &self.distribution
            && (self.algo != AlgoKind::DpEcbs || Rule::parse(d).is_none())
        {
            let names: Vec<&str> = Rule::ALL.iter().map(|r| r.name()).collect();
            bail!("solver {name}: distribution {d:?} is for dp-ecbs and is one of {}", names.join(", "));
        }
        if (self.alpha.is_some()
            || self.root_cap.is_some()
            || self.root_batch.is_some()
            || self.root_order.is_some()
            || self.ll_greed.is_some())
            && self.algo != AlgoKind::PbEcbs
        {
            bail!("solver {name}: alpha, root_cap, root_batch, root_order and ll_greed are for pb-ecbs");
        }
        if let Some(o) = &self.root_order
            && RootOrder::parse(o).is_none()
        {
            bail!("solver {name}: root_order {o:?} is index or shortest");
        }
        if self.root_batch == Some(0) {
            bail!("solver {name}: root_batch must be at least 1");
        }
        if let Some(t) = self.improve_s
            && (self.algo == AlgoKind::External || !(t >= 0.0 && t.is_finite()))
        {
            bail!("solver {name}: improve_s is a finite number of seconds >= 0, for our solvers only, not {t}");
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
        if self.memory_limit_mb == 0 {
            bail!("memory_limit_mb must be positive");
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
        for instance in self.instances() {
            for (s, solver) in self.solvers.iter().enumerate() {
                let id = format!("{}|{}", solver.name, instance.id());
                out.push(Task { index: out.len(), instance: instance.clone(), solver: s, id });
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
        Ok(())
    }

    pub fn contains(&self, task: &Task, experiment: &Experiment) -> bool {
        self.instances.is_none_or(|n| task.instance.number < n)
            && (self.solvers.is_empty() || self.solvers.contains(&experiment.solvers[task.solver].name))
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
    fn params_fill_in_defaults() {
        let e = small();
        let p = e.solvers[0].params();
        assert_eq!((p.algo.as_str(), p.w, p.bypass, p.threads), ("ecbs", 2.0, true, 1));
        assert_eq!(p.ll_cap, Some(ecbs_serial::ecbs::DEFAULT_LL_EFFORT_CAP));
        assert_eq!(e.solvers[1].params().distribution.as_deref(), Some("deterministic"));
        assert_eq!(e.solvers[2].params().alpha, Some(4));
        assert_eq!(e.solvers[2].params().distribution, None);
        // PB-ECBS's records say its root order and greed, the solver's defaults if unset
        assert_eq!(e.solvers[2].params().root_order.as_deref(), Some("shortest"));
        assert_eq!(pb_ecbs::DEFAULT_ROOT_ORDER, pb_ecbs::RootOrder::Shortest);
        assert_eq!(e.solvers[2].params().ll_greed, Some(pb_ecbs::DEFAULT_GREED));
        assert_eq!((p.root_order, p.ll_greed), (None, None));
    }

    #[test]
    fn selections_keep_ids_and_indices() {
        let e = small();
        let full = e.tasks();
        let sel = Selection { instances: Some(1), solvers: vec!["pb".into(), "ecbs".into()] };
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
        assert!(improve("-1.0").contains("improve_s"));
        assert!(improve("inf").contains("improve_s"));
        assert!(
            edit("name = \"ecbs\"\nalgo = \"ecbs\"", "name = \"ecbs\"\nalgo = \"ecbs\"\nthreads = 4")
                .contains("one thread")
        );
        assert!(edit("algo = \"ecbs\"", "algo = \"external\"").contains("command"));
        assert!(edit("algo = \"ecbs\"", "algo = \"external\"\ncommand = \"run {map}\"").contains("{output}"));
        assert!(edit("algo = \"ecbs\"", "algo = \"lacam\"").contains("bad.toml"));
        assert!(edit("source = \"corner\"", "source = \"corner\"\nmap = \"x.map\"").contains("generated"));
        assert!(edit("alpha = 4", "alpha = 4\nroot_order = \"random\"").contains("root_order"));
        assert!(
            edit("name = \"ecbs\"\nalgo = \"ecbs\"", "name = \"ecbs\"\nalgo = \"ecbs\"\nll_greed = 3")
                .contains("for pb-ecbs")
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
                "dense",
                "dense-quick",
                "dense-threads",
                "dp-targets",
                "improve",
                "large",
                "large-quick",
                "ll-cap",
                "pb-root-cap",
                "pb-shanghai-root"
            ]
        );
    }
}

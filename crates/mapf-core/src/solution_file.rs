//! Solution files in the text format of LaCAM and mapf-visualizer (docs/design.md section 1:
//! coordinates are `(x,y)` with x the column and y the row, one line per timestep with
//! finished agents padded on their last cell), written and read, plus a JSON form.
//!
//! ```text
//! agents=3
//! map_file=random-32-32-20.map
//! solver=ecbs
//! solved=1
//! soc=123
//! soc_lb=100
//! makespan=45
//! comp_time=12
//! starts=(x,y),(x,y),(x,y),
//! goals=(x,y),(x,y),(x,y),
//! solution=
//! 0:(x,y),(x,y),(x,y),
//! 1:(x,y),(x,y),(x,y),
//! ```
//!
//! The reader accepts the known keys in any order and keeps unknown ones (`seed=`,
//! `makespan_lb=`, `checkpoints=`, ...) in [`SolutionFile::extra`]. It tolerates CRLF line
//! endings, blank lines, spaces around values and a missing trailing comma, and rejects
//! everything else with the 1-based line and the reason.

use crate::grid::{Cell, Grid};
use crate::instance::Instance;
use crate::solution::Solution;
use crate::solver::{Stats, Status};
use serde::{Deserialize, Serialize};
use std::fmt;
use std::path::{Path, PathBuf};

/// The contents of a solution file. Only `agents` is required when reading; a missing
/// `map_file` or `solver` reads as empty, a missing `solved` as false, a missing number
/// as `None`, missing `starts`/`goals` as empty lists and a missing `solution=` block as
/// no steps.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SolutionFile {
    pub agents: usize,
    pub map_file: String,
    pub solver: String,
    pub solved: bool,
    pub soc: Option<u64>,
    pub soc_lb: Option<u64>,
    pub makespan: Option<u64>,
    /// `comp_time=`, in milliseconds. Written as an integer when it is one (as
    /// [`SolutionFile::from_solution`] makes it); LaCAM writes a C++ `double`, which reads
    /// back as is (`12.5`, `1.23457e+06`).
    pub comp_time_ms: Option<f64>,
    /// Empty, or one `(x, y)` per agent.
    pub starts: Vec<(u32, u32)>,
    /// Empty, or one `(x, y)` per agent.
    pub goals: Vec<(u32, u32)>,
    /// `steps[t][agent]`, every agent at every timestep `t = 0, 1, ...`.
    pub steps: Vec<Vec<(u32, u32)>>,
    /// Unknown `key=value` lines, in file order. Keys must not contain `=` or line
    /// breaks, values no line breaks.
    pub extra: Vec<(String, String)>,
    /// Where the timesteps were in the text this was parsed from, for error messages.
    #[serde(skip)]
    pub source: SourceLines,
}

/// The 1-based line of each timestep of a parsed file (empty for a file built in memory).
///
/// Provenance only: two `SourceLines` always compare equal, so a parsed file equals the
/// one it was written from.
#[derive(Clone, Debug, Default)]
pub struct SourceLines {
    steps: Vec<usize>,
    /// The line of each known header key.
    keys: Vec<(&'static str, usize)>,
}

impl SourceLines {
    /// The line of timestep `t`, when known.
    pub fn step(&self, t: usize) -> Option<usize> {
        self.steps.get(t).copied()
    }

    /// The line of the header key `key` (`soc_lb`, `agents`, ...), when the file had it.
    pub fn key(&self, key: &str) -> Option<usize> {
        self.keys.iter().find(|(k, _)| *k == key).map(|&(_, line)| line)
    }
}

impl PartialEq for SourceLines {
    fn eq(&self, _: &SourceLines) -> bool {
        true
    }
}

/// Why a solution file could not be read or converted: the file (once known), the
/// 1-based line (when the problem has one) and the reason.
///
/// Displayed as `{file}:{line}: {reason}`, leaving out the parts that are unknown.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub struct SolutionFileError {
    pub file: Option<PathBuf>,
    pub line: Option<usize>,
    pub reason: String,
}

impl SolutionFileError {
    fn at(line: usize, reason: impl Into<String>) -> SolutionFileError {
        SolutionFileError { file: None, line: Some(line), reason: reason.into() }
    }

    /// The same error, naming `file`.
    pub fn with_file(mut self, file: impl Into<PathBuf>) -> SolutionFileError {
        self.file = Some(file.into());
        self
    }
}

impl fmt::Display for SolutionFileError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match (&self.file, self.line) {
            (Some(file), Some(line)) => write!(f, "{}:{line}: ", file.display())?,
            (Some(file), None) => write!(f, "{}: ", file.display())?,
            (None, Some(line)) => write!(f, "line {line}: ")?,
            (None, None) => {}
        }
        f.write_str(&self.reason)
    }
}

/// A difference between a solution file and the instance it is checked against
/// (see [`SolutionFile::check_against`]).
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Mismatch {
    AgentCount {
        file: usize,
        instance: usize,
    },
    /// The map names differ (compared by basename).
    MapFile {
        file: String,
        instance: String,
    },
    Start {
        agent: usize,
        file: (u32, u32),
        instance: (u32, u32),
    },
    Goal {
        agent: usize,
        file: (u32, u32),
        instance: (u32, u32),
    },
}

impl fmt::Display for Mismatch {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Mismatch::AgentCount { file, instance } => {
                write!(f, "the file has {file} agents but the instance has {instance}")
            }
            Mismatch::MapFile { file, instance } => {
                write!(f, "the file is for map {file:?} but the instance is on {instance:?}")
            }
            Mismatch::Start { agent, file: (fx, fy), instance: (ix, iy) } => {
                write!(f, "agent {agent}: the file's start is ({fx},{fy}) but the instance's is ({ix},{iy})")
            }
            Mismatch::Goal { agent, file: (fx, fy), instance: (ix, iy) } => {
                write!(f, "agent {agent}: the file's goal is ({fx},{fy}) but the instance's is ({ix},{iy})")
            }
        }
    }
}

impl SolutionFile {
    /// The file for a solver's `solution` of `instance`. `soc`, `soc_lb`, `makespan` and
    /// `comp_time` come from `stats` (runtime rounded to whole milliseconds); a missing
    /// `soc` or `makespan` is computed from the solution, and `solved` follows
    /// `stats.status` (true when it is unset). The steps cover `t = 0..` the longest path,
    /// with finished agents padded on their last cell.
    ///
    /// Meant for solutions that pass the validator: an empty path is written as the agent
    /// waiting on its start.
    ///
    /// # Panics
    /// If a path holds a cell id that is not on the instance's grid.
    pub fn from_solution(instance: &Instance, solution: &Solution, solver: &str, stats: &Stats) -> SolutionFile {
        let grid = &instance.grid;
        let xy = |cells: &[Cell]| -> Vec<(u32, u32)> { cells.iter().map(|&c| grid.coords(c)).collect() };
        let horizon = solution.paths.iter().map(Vec::len).max().unwrap_or(0).max(1);
        let steps = (0..horizon)
            .map(|t| {
                (0..solution.paths.len())
                    .map(|a| {
                        let path = &solution.paths[a];
                        let cell = path.get(t).or(path.last()).copied().unwrap_or(instance.starts[a]);
                        grid.coords(cell)
                    })
                    .collect()
            })
            .collect();
        SolutionFile {
            agents: solution.paths.len(),
            map_file: instance.map_file.clone(),
            solver: solver.to_string(),
            solved: stats.status.is_none_or(|s| s == Status::Solved),
            soc: stats.soc.or_else(|| solution.soc(&instance.goals)),
            soc_lb: stats.lb,
            makespan: stats.makespan.or_else(|| solution.makespan(&instance.goals)),
            comp_time_ms: Some(stats.runtime_ms.max(0.0).round()),
            starts: xy(&instance.starts),
            goals: xy(&instance.goals),
            steps,
            extra: Vec::new(),
            source: SourceLines::default(),
        }
    }

    /// The paths of the file's steps as cells of `grid` (each path as long as the file has
    /// timesteps). A coordinate on a blocked or outside cell is an error naming the line
    /// (for a parsed file), the timestep, the agent and the coordinate, as is a file
    /// without steps or a step with the wrong number of agents.
    pub fn to_solution(&self, grid: &Grid) -> Result<Solution, SolutionFileError> {
        let error = |t: usize, reason: String| SolutionFileError { file: None, line: self.source.step(t), reason };
        if self.steps.is_empty() {
            return Err(SolutionFileError {
                file: None,
                line: None,
                reason: "the file holds no solution steps".into(),
            });
        }
        let mut paths = vec![Vec::with_capacity(self.steps.len()); self.agents];
        for (t, step) in self.steps.iter().enumerate() {
            if step.len() != self.agents {
                return Err(error(t, format!("timestep {t} lists {} agents, expected {}", step.len(), self.agents)));
            }
            for (agent, &(x, y)) in step.iter().enumerate() {
                let Some(cell) = grid.cell_at(x, y) else {
                    let why = if x >= grid.width() || y >= grid.height() {
                        format!("outside the {}x{} map", grid.width(), grid.height())
                    } else {
                        "a blocked cell".to_string()
                    };
                    return Err(error(t, format!("timestep {t}: agent {agent} is at ({x},{y}), {why}")));
                };
                paths[agent].push(cell);
            }
        }
        Ok(Solution::new(paths))
    }

    /// Every way the file's header disagrees with `instance`: the agent count, the map
    /// name (by basename, skipped if either is empty), and each agent's start and goal
    /// (skipped when the file lists none). An empty list means they agree. The steps are
    /// not looked at: run the validator on [`SolutionFile::to_solution`] for those.
    pub fn check_against(&self, instance: &Instance) -> Vec<Mismatch> {
        let mut out = Vec::new();
        if self.agents != instance.num_agents() {
            out.push(Mismatch::AgentCount { file: self.agents, instance: instance.num_agents() });
        }
        let base = |s: &str| Path::new(s).file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        let (fm, im) = (base(&self.map_file), base(&instance.map_file));
        if !fm.is_empty() && !im.is_empty() && fm != im {
            out.push(Mismatch::MapFile { file: self.map_file.clone(), instance: instance.map_file.clone() });
        }
        let grid = &instance.grid;
        for (agent, (&file, &cell)) in self.starts.iter().zip(&instance.starts).enumerate() {
            if file != grid.coords(cell) {
                out.push(Mismatch::Start { agent, file, instance: grid.coords(cell) });
            }
        }
        for (agent, (&file, &cell)) in self.goals.iter().zip(&instance.goals).enumerate() {
            if file != grid.coords(cell) {
                out.push(Mismatch::Goal { agent, file, instance: grid.coords(cell) });
            }
        }
        out
    }

    /// The JSON form (pretty-printed).
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).expect("a solution file always serializes")
    }

    pub fn from_json(text: &str) -> Result<SolutionFile, serde_json::Error> {
        serde_json::from_str(text)
    }
}

/// The file's text. `None` numbers and empty `starts`/`goals` are left out; unknown keys
/// go after `comp_time`, in order; `solution=` is always written.
pub fn write(file: &SolutionFile) -> String {
    use std::fmt::Write as _;
    let mut s = String::new();
    let tuples = |s: &mut String, list: &[(u32, u32)]| {
        for &(x, y) in list {
            let _ = write!(s, "({x},{y}),");
        }
        s.push('\n');
    };
    let _ = writeln!(s, "agents={}", file.agents);
    let _ = writeln!(s, "map_file={}", file.map_file);
    let _ = writeln!(s, "solver={}", file.solver);
    let _ = writeln!(s, "solved={}", u8::from(file.solved));
    for (key, value) in [("soc", file.soc), ("soc_lb", file.soc_lb), ("makespan", file.makespan)] {
        if let Some(v) = value {
            let _ = writeln!(s, "{key}={v}");
        }
    }
    if let Some(ms) = file.comp_time_ms {
        let _ = writeln!(s, "comp_time={ms}");
    }
    for (key, value) in &file.extra {
        let _ = writeln!(s, "{key}={value}");
    }
    for (key, list) in [("starts", &file.starts), ("goals", &file.goals)] {
        if !list.is_empty() {
            s.push_str(key);
            s.push('=');
            tuples(&mut s, list);
        }
    }
    s.push_str("solution=\n");
    for (t, step) in file.steps.iter().enumerate() {
        let _ = write!(s, "{t}:");
        tuples(&mut s, step);
    }
    s
}

/// Reads a solution file from text (see the module docs for what is accepted).
pub fn parse(text: &str) -> Result<SolutionFile, SolutionFileError> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let mut file = SolutionFile::default();
    let mut agents_seen = false;
    let mut seen: Vec<&str> = Vec::new();
    // Lines of starts= and goals=, for the count check once `agents` is known.
    let (mut starts_line, mut goals_line) = (None, None);
    let mut in_solution = false;
    let mut last_line = 1;

    for (i, raw) in text.lines().enumerate() {
        let line_no = i + 1;
        last_line = line_no;
        let line = raw.trim();
        if line.is_empty() {
            continue;
        }
        if in_solution {
            let (index, rest) =
                line.split_once(':').ok_or_else(|| SolutionFileError::at(line_no, "expected `t:(x,y),...`"))?;
            let t = file.steps.len();
            let index: usize = index.trim().parse().map_err(|_| {
                SolutionFileError::at(line_no, format!("timestep index {:?} is not a number", index.trim()))
            })?;
            if index != t {
                return Err(SolutionFileError::at(
                    line_no,
                    format!("timestep {index} where timestep {t} was expected"),
                ));
            }
            file.steps.push(parse_tuples(rest, line_no)?);
            file.source.steps.push(line_no);
            continue;
        }
        let (key, value) =
            line.split_once('=').ok_or_else(|| SolutionFileError::at(line_no, "expected `key=value`"))?;
        let (key, value) = (key.trim(), value.trim());
        if key.is_empty() {
            return Err(SolutionFileError::at(line_no, "empty key before `=`"));
        }
        const KNOWN: [&str; 11] = [
            "agents",
            "map_file",
            "solver",
            "solved",
            "soc",
            "soc_lb",
            "makespan",
            "comp_time",
            "starts",
            "goals",
            "solution",
        ];
        if let Some(&known) = KNOWN.iter().find(|&&k| k == key) {
            if seen.contains(&key) {
                return Err(SolutionFileError::at(line_no, format!("`{key}=` given twice")));
            }
            seen.push(key);
            file.source.keys.push((known, line_no));
        }
        match key {
            "agents" => {
                file.agents = parse_number(key, value, line_no)?;
                agents_seen = true;
            }
            "map_file" => file.map_file = value.to_string(),
            "solver" => file.solver = value.to_string(),
            "solved" => {
                file.solved = match value {
                    "1" | "true" => true,
                    "0" | "false" => false,
                    _ => return Err(SolutionFileError::at(line_no, format!("solved={value:?}: expected 1 or 0"))),
                }
            }
            "soc" => file.soc = Some(parse_number(key, value, line_no)?),
            "soc_lb" => file.soc_lb = Some(parse_number(key, value, line_no)?),
            "makespan" => file.makespan = Some(parse_number(key, value, line_no)?),
            "comp_time" => {
                let ms: f64 = value.parse().map_err(|_| not_a_number(key, value, line_no))?;
                if !ms.is_finite() || ms < 0.0 {
                    return Err(SolutionFileError::at(line_no, format!("comp_time={value}: not a time in ms")));
                }
                file.comp_time_ms = Some(ms);
            }
            "starts" => {
                file.starts = parse_tuples(value, line_no)?;
                starts_line = Some(line_no);
            }
            "goals" => {
                file.goals = parse_tuples(value, line_no)?;
                goals_line = Some(line_no);
            }
            "solution" => {
                if !value.is_empty() {
                    return Err(SolutionFileError::at(line_no, "expected nothing after `solution=`"));
                }
                in_solution = true;
            }
            _ => file.extra.push((key.to_string(), value.to_string())),
        }
    }

    if !agents_seen {
        return Err(SolutionFileError::at(last_line, "no `agents=` line in the file"));
    }
    let n = file.agents;
    for (what, list, line) in [("starts", &file.starts, starts_line), ("goals", &file.goals, goals_line)] {
        if let Some(line) = line
            && list.len() != n
        {
            return Err(SolutionFileError::at(line, format!("{what}= lists {} agents but agents={n}", list.len())));
        }
    }
    for (t, (step, &line)) in file.steps.iter().zip(&file.source.steps).enumerate() {
        if step.len() != n {
            return Err(SolutionFileError::at(
                line,
                format!("timestep {t} lists {} agents but agents={n}", step.len()),
            ));
        }
    }
    Ok(file)
}

/// Reads and parses the file at `path`; errors name the file.
pub fn read(path: impl AsRef<Path>) -> Result<SolutionFile, SolutionFileError> {
    let path = path.as_ref();
    let text = std::fs::read_to_string(path).map_err(|e| {
        SolutionFileError { file: None, line: None, reason: format!("cannot read: {e}") }.with_file(path)
    })?;
    parse(&text).map_err(|e| e.with_file(path))
}

fn not_a_number(key: &str, value: &str, line: usize) -> SolutionFileError {
    SolutionFileError::at(line, format!("{key}={value:?} is not a non-negative number"))
}

fn parse_number<T: std::str::FromStr>(key: &str, value: &str, line: usize) -> Result<T, SolutionFileError> {
    value.parse().map_err(|_| not_a_number(key, value, line))
}

/// `(x,y),(x,y),...` with optional spaces and an optional trailing comma.
fn parse_tuples(text: &str, line: usize) -> Result<Vec<(u32, u32)>, SolutionFileError> {
    let mut out = Vec::new();
    let mut rest = text.trim();
    while !rest.is_empty() {
        let bad = || SolutionFileError::at(line, format!("malformed coordinate near {:?}", clip(rest)));
        let body = rest.strip_prefix('(').ok_or_else(bad)?;
        let (inner, after) = body.split_once(')').ok_or_else(bad)?;
        let (x, y) = inner.split_once(',').ok_or_else(bad)?;
        let num = |s: &str| s.trim().parse::<u32>().map_err(|_| bad());
        out.push((num(x)?, num(y)?));
        let after = after.trim_start();
        rest = match after.strip_prefix(',') {
            Some(r) => r.trim_start(),
            None if after.is_empty() => after,
            None => return Err(bad()),
        };
    }
    Ok(out)
}

/// The start of `s`, short enough for an error message.
fn clip(s: &str) -> &str {
    match s.char_indices().nth(16) {
        Some((i, _)) => &s[..i],
        None => s,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Arc;

    const HAND_WRITTEN: &str = "\
agents=3
map_file=random-32-32-20.map
solver=ecbs
solved=1
soc=3
soc_lb=3
makespan=2
comp_time=12
starts=(0,0),(2,0),(0,1),
goals=(1,0),(2,1),(1,2),
solution=
0:(0,0),(2,0),(0,1),
1:(1,0),(2,1),(1,1),
2:(1,0),(2,1),(1,2),
";

    fn grid() -> Arc<Grid> {
        Arc::new(Grid::from_ascii("...\n..@\n..."))
    }

    /// Parses `text` and expects an error on `line` whose reason contains `reason`.
    fn check_error(text: &str, line: usize, reason: &str) {
        let err = parse(text).unwrap_err();
        assert_eq!(err.line, Some(line), "{err}");
        assert!(err.reason.contains(reason), "{err}");
    }

    #[test]
    fn hand_written_file_parses() {
        let f = parse(HAND_WRITTEN).unwrap();
        assert_eq!(f.agents, 3);
        assert_eq!(f.map_file, "random-32-32-20.map");
        assert_eq!(f.solver, "ecbs");
        assert!(f.solved);
        assert_eq!((f.soc, f.soc_lb, f.makespan, f.comp_time_ms), (Some(3), Some(3), Some(2), Some(12.0)));
        assert_eq!(f.starts, vec![(0, 0), (2, 0), (0, 1)]);
        assert_eq!(f.goals, vec![(1, 0), (2, 1), (1, 2)]);
        assert_eq!(f.steps.len(), 3);
        assert_eq!(f.steps[1], vec![(1, 0), (2, 1), (1, 1)]);
        assert_eq!(f.source.step(0), Some(12));
        assert!(f.extra.is_empty());
        // writing it again gives the same text
        assert_eq!(write(&f), HAND_WRITTEN);
    }

    #[test]
    fn round_trip() {
        let f = SolutionFile {
            agents: 2,
            map_file: "m.map".into(),
            solver: "pb-ecbs".into(),
            solved: true,
            soc: Some(7),
            soc_lb: None,
            makespan: Some(4),
            comp_time_ms: Some(12.25),
            starts: vec![(0, 0), (3, 1)],
            goals: vec![(2, 2), (0, 0)],
            steps: vec![vec![(0, 0), (3, 1)], vec![(1, 0), (3, 1)]],
            extra: vec![("seed".into(), "42".into()), ("note".into(), "a b, c".into())],
            source: SourceLines::default(),
        };
        assert_eq!(parse(&write(&f)).unwrap(), f);
        let empty = SolutionFile { agents: 1, ..SolutionFile::default() };
        assert_eq!(parse(&write(&empty)).unwrap(), empty);
        assert_eq!(SolutionFile::from_json(&f.to_json()).unwrap(), f);
    }

    #[test]
    fn tolerates_lacam_output() {
        let text = "agents=2\r\nmap_file=empty-8-8.map\r\nsolver=planner\r\nsolved=1\r\nsoc=2\r\nsoc_lb=2\r\n\
                    makespan=1\r\nmakespan_lb=1\r\nsum_of_loss=2\r\ncomp_time=0.532\r\nseed=0\r\n\
                    checkpoints=-1,\r\nstarts=(0,0),(1,1),\r\ngoals=(1,0),(1,2)\r\nsolution=\r\n\
                    0:(0,0),(1,1),\r\n1:( 1, 0 ), (1,2)\r\n\r\n\r\n";
        let f = parse(text).unwrap();
        assert_eq!(f.comp_time_ms, Some(0.532));
        assert_eq!(f.goals, vec![(1, 0), (1, 2)]);
        assert_eq!(f.steps, vec![vec![(0, 0), (1, 1)], vec![(1, 0), (1, 2)]]);
        let keys: Vec<_> = f.extra.iter().map(|(k, v)| format!("{k}={v}")).collect();
        assert_eq!(keys, ["makespan_lb=1", "sum_of_loss=2", "seed=0", "checkpoints=-1,"]);
        assert_eq!(parse("agents=1\ncomp_time=1.23457e+06\n").unwrap().comp_time_ms, Some(1234570.0));
        // an unsolved run: no steps at all
        let f = parse("agents=1\nsolved=0\nsoc=0\nsolution=\n").unwrap();
        assert!(!f.solved && f.steps.is_empty());
    }

    #[test]
    fn malformed_files_name_the_line() {
        check_error("agents=2\nstarts=(0,0),(1,1\n", 2, "malformed coordinate");
        check_error("agents=2\nstarts=(0,0),(1;1),\n", 2, "malformed coordinate");
        check_error("agents=1\nstarts=(0,0)(1,1)\n", 2, "malformed coordinate");
        check_error("agents=1\nstarts=(-1,0),\n", 2, "malformed coordinate");
        check_error("agents=two\n", 1, "not a non-negative number");
        check_error("agents=1\n\nsoc=12a\n", 3, "soc=\"12a\"");
        check_error("agents=1\ncomp_time=fast\n", 2, "comp_time");
        check_error("agents=1\nsolved=yes\n", 2, "expected 1 or 0");
        check_error("agents=1\nsoc=1\nsoc=2\n", 3, "given twice");
        check_error("agents=1\njust some words\n", 2, "key=value");
        check_error("agents=2\nsolution=\n0:(0,0),(1,1),\n1:(0,0),\n", 4, "timestep 1 lists 1 agents but agents=2");
        check_error("agents=1\nsolution=\n0:(0,0),\n2:(0,0),\n", 4, "timestep 2 where timestep 1 was expected");
        check_error("agents=1\nsolution=\n1:(0,0),\n", 3, "timestep 1 where timestep 0 was expected");
        check_error("agents=1\nsolution=\nx:(0,0),\n", 3, "not a number");
        check_error("agents=1\nsolution=\n(0,0),\n", 3, "expected `t:(x,y),...`");
        check_error("starts=(0,0),\ngoals=(1,1),(2,2),\nagents=1\n", 2, "goals= lists 2 agents but agents=1");
        check_error("map_file=m.map\nsolver=x\n", 2, "no `agents=`");
        let err = parse("agents=1\nsolution=\n0:(0,0),(1,1),\n").unwrap_err().with_file("out/run.txt");
        assert_eq!(err.to_string(), "out/run.txt:3: timestep 0 lists 2 agents but agents=1");
    }

    fn instance() -> Instance {
        Instance::from_coords("t", "maps/m.map", grid(), &[(0, 0), (2, 0)], &[(1, 0), (2, 2)]).unwrap()
    }

    #[test]
    fn from_solution_pads_finished_agents() {
        let inst = instance();
        let g = &inst.grid;
        let c = |x, y| g.cell_at(x, y).unwrap();
        // agent 0 is done at t=1, agent 1 needs four steps round the blocked cell
        let sol = Solution::new(vec![vec![c(0, 0), c(1, 0)], vec![c(2, 0), c(1, 0), c(1, 1), c(1, 2), c(2, 2)]]);
        let stats = Stats { lb: Some(5), runtime_ms: 3.6, ..Stats::default() };
        let f = SolutionFile::from_solution(&inst, &sol, "ecbs", &stats);
        assert_eq!(f.steps.len(), 5);
        assert!(f.steps.iter().skip(1).all(|s| s[0] == (1, 0)));
        assert_eq!(f.steps[4], vec![(1, 0), (2, 2)]);
        assert_eq!((f.soc, f.soc_lb, f.makespan, f.comp_time_ms), (Some(5), Some(5), Some(4), Some(4.0)));
        assert_eq!((f.map_file.as_str(), f.solved), ("maps/m.map", true));
        assert!(write(&f).contains("comp_time=4\n"));
        assert_eq!(f.check_against(&inst), vec![]);
        // and back: the padded paths mean the same plan
        let back = parse(&write(&f)).unwrap().to_solution(g).unwrap();
        assert_eq!(back.paths[0], vec![c(0, 0), c(1, 0), c(1, 0), c(1, 0), c(1, 0)]);
        assert_eq!(back.paths[1], sol.paths[1]);
        // stats win over the computed figures when they are given
        let stats = Stats { soc: Some(9), makespan: Some(8), status: Some(Status::Timeout), ..Stats::default() };
        let f = SolutionFile::from_solution(&inst, &sol, "ecbs", &stats);
        assert_eq!((f.soc, f.makespan, f.solved), (Some(9), Some(8), false));
    }

    #[test]
    fn to_solution_rejects_blocked_and_outside_coordinates() {
        let g = grid();
        let text = "agents=2\nsolution=\n0:(0,0),(2,0),\n1:(1,0),(2,1),\n";
        let err = parse(text).unwrap().to_solution(&g).unwrap_err();
        assert_eq!(err.line, Some(4));
        assert_eq!(err.to_string(), "line 4: timestep 1: agent 1 is at (2,1), a blocked cell");
        let err = parse("agents=1\nsolution=\n0:(7,0),\n").unwrap().to_solution(&g).unwrap_err();
        assert_eq!(err.to_string(), "line 3: timestep 0: agent 0 is at (7,0), outside the 3x3 map");
        let err = parse("agents=1\nsolution=\n").unwrap().to_solution(&g).unwrap_err();
        assert!(err.reason.contains("no solution steps"));
        // built in memory: no line to name, still no panic
        let f = SolutionFile { agents: 1, steps: vec![vec![(2, 1)]], ..SolutionFile::default() };
        assert_eq!(f.to_solution(&g).unwrap_err().to_string(), "timestep 0: agent 0 is at (2,1), a blocked cell");
        let f = SolutionFile { agents: 2, steps: vec![vec![(0, 0)]], ..SolutionFile::default() };
        assert!(f.to_solution(&g).unwrap_err().reason.contains("lists 1 agents, expected 2"));
    }

    #[test]
    fn check_against_lists_mismatches() {
        let inst = instance();
        let f = parse("agents=3\nmap_file=other.map\nstarts=(0,0),(2,1),(0,2),\ngoals=(1,0),(2,2),(1,1),\n").unwrap();
        let got: Vec<String> = f.check_against(&inst).iter().map(ToString::to_string).collect();
        assert_eq!(
            got,
            [
                "the file has 3 agents but the instance has 2",
                "the file is for map \"other.map\" but the instance is on \"maps/m.map\"",
                "agent 1: the file's start is (2,1) but the instance's is (2,0)",
            ]
        );
        // same basename, no starts or goals listed: nothing to report
        assert_eq!(parse("agents=2\nmap_file=m.map\n").unwrap().check_against(&inst), vec![]);
    }

    #[test]
    fn read_names_the_file() {
        let dir = std::env::temp_dir().join(format!("mapf-core-solution-file-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("bad.txt");
        std::fs::write(&path, "agents=1\nsoc=x\n").unwrap();
        let err = read(&path).unwrap_err();
        assert_eq!(err.to_string(), format!("{}:2: soc=\"x\" is not a non-negative number", path.display()));
        std::fs::write(&path, HAND_WRITTEN).unwrap();
        assert_eq!(read(&path).unwrap().agents, 3);
        std::fs::remove_dir_all(&dir).unwrap();
        let err = read(dir.join("missing.txt")).unwrap_err();
        assert!(err.line.is_none() && err.reason.starts_with("cannot read"), "{err}");
    }
}

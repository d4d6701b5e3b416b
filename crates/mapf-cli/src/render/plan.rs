//! The plan `mapf render` draws: the map, every agent's position at every timestep as
//! the solution file gives it (even off the map or on an obstacle), its start, goal and
//! arrival, and every violation the independent validator (`mapf_core::validate`, the
//! one `mapf validate` runs) finds, as marks: a timestep, the agents and the cells.

use crate::exit::{CliResult, Failure, WithCode};
use crate::load;
use crate::validate::ValidateArgs;
use mapf_core::solution_file::{self, Mismatch, SolutionFile};
use mapf_core::validate::{Violation, validate};
use mapf_core::{Cell, Grid, Instance, Solution, arrival_time, movingai};
use std::path::Path;
use std::sync::Arc;

/// A coordinate `(x, y)`, x the column and y the row from the top left.
pub type Xy = (u32, u32);

/// One violation, placed: what the page and the pictures mark.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Mark {
    pub t: usize,
    /// `vertex`, `edge`, `target`, `non_adjacent_move`, ... (the validator's kinds).
    pub kind: String,
    pub agents: Vec<usize>,
    /// Where it happens: one cell, or two for a swap, a jump, a wrong start or goal.
    pub cells: Vec<Xy>,
    /// The validator's message.
    pub text: String,
}

#[derive(Debug)]
pub struct Plan {
    /// The instance's name, for titles.
    pub name: String,
    pub grid: Arc<Grid>,
    /// `steps[t][agent]`, as in the solution file.
    pub steps: Vec<Vec<Xy>>,
    pub starts: Vec<Xy>,
    pub goals: Vec<Xy>,
    /// Each agent's final arrival on its goal (`None`: its path ends elsewhere).
    pub arrivals: Vec<Option<u64>>,
    pub marks: Vec<Mark>,
    /// How the file's header disagrees with the instance (not violations of the plan).
    pub notes: Vec<String>,
}

impl Plan {
    /// Reads the solution file and its instance: the scenario (on the map given, or on
    /// the one it names) when there is one, else the file's own starts and goals on the
    /// map, else the built-in default instance, as `mapf validate` does. With `-k K`,
    /// only the first K agents of the file.
    pub fn load(input: &ValidateArgs) -> CliResult<Plan> {
        let solution = &input.solution;
        let mut file = solution_file::read(solution).bad_input()?;
        let k = input.agents.unwrap_or(file.agents);
        if file.agents == 0 {
            return Err(Failure::input(format!("{}: agents=0: there is nothing to draw", solution.display())));
        }
        if k > file.agents {
            return Err(Failure::input(format!(
                "{}: agents={}, fewer than the {k} agents -k asks for",
                solution.display(),
                file.agents
            )));
        }
        if file.steps.is_empty() {
            return Err(Failure::input(format!(
                "{}: the file holds no solution steps (solved={}): there is nothing to draw",
                solution.display(),
                u8::from(file.solved)
            )));
        }
        for list in file.steps.iter_mut().chain([&mut file.starts, &mut file.goals]) {
            list.truncate(k);
        }
        file.agents = k;
        let instance = match (&input.map, &input.scen) {
            (Some(map), None) => instance_of_file(map, &file, solution)?,
            (map, scen) => load::load(map.as_deref(), scen.as_deref(), Some(k))?.instance,
        };
        Ok(Plan::new(&instance, file))
    }

    fn new(instance: &Instance, file: SolutionFile) -> Plan {
        let grid = Arc::clone(&instance.grid);
        let notes = file
            .check_against(instance)
            .into_iter()
            .filter(|m| !matches!(m, Mismatch::MapFile { .. }))
            .map(|m| m.to_string())
            .collect();
        // A cell id no grid has stands for a position off the map or on an obstacle:
        // the validator reports it as an invalid cell and leaves it out of every other
        // check.
        let off = Cell(u32::MAX);
        let mut paths = vec![Vec::with_capacity(file.steps.len()); file.agents];
        for step in &file.steps {
            for (path, &(x, y)) in paths.iter_mut().zip(step) {
                path.push(grid.cell_at(x, y).unwrap_or(off));
            }
        }
        let solution = Solution::new(paths);
        let marks = validate(instance, &solution).iter().map(|v| mark(&file.steps, v)).collect();
        let arrivals = solution.paths.iter().zip(&instance.goals).map(|(p, &g)| arrival_time(p, g)).collect();
        let xy = |cells: &[Cell]| cells.iter().map(|&c| grid.coords(c)).collect::<Vec<Xy>>();
        Plan {
            name: instance.name.clone(),
            starts: xy(&instance.starts),
            goals: xy(&instance.goals),
            grid: Arc::clone(&grid),
            steps: file.steps,
            arrivals,
            marks,
            notes,
        }
    }

    pub fn agents(&self) -> usize {
        self.starts.len()
    }

    /// The last timestep of the file.
    pub fn last_step(&self) -> usize {
        self.steps.len() - 1
    }

    /// Where `agent` is at `t` (on its last position after the file ends).
    pub fn at(&self, agent: usize, t: usize) -> Xy {
        self.steps[t.min(self.last_step())][agent]
    }

    /// The last timestep at which `agent` moves (0 if it never does): after it the
    /// agent stays where it is.
    pub fn last_move(&self, agent: usize) -> usize {
        (1..self.steps.len()).rev().find(|&t| self.steps[t][agent] != self.steps[t - 1][agent]).unwrap_or(0)
    }
}

/// The instance of a solution file on `map` alone: its `starts=` and `goals=` lines, or
/// failing those its first and last timesteps.
fn instance_of_file(map: &Path, file: &SolutionFile, solution: &Path) -> CliResult<Instance> {
    let grid = Arc::new(movingai::read_map(map).bad_input()?);
    let (first, last) = (&file.steps[0], &file.steps[file.steps.len() - 1]);
    let starts = if file.starts.is_empty() { first } else { &file.starts };
    let goals = if file.goals.is_empty() { last } else { &file.goals };
    let name = solution.file_stem().map_or_else(|| solution.display().to_string(), |s| s.to_string_lossy().into());
    let map_name = map.file_name().map_or_else(|| map.display().to_string(), |n| n.to_string_lossy().into());
    Instance::from_coords(name, map_name, grid, starts, goals).map_err(|e| {
        Failure::input(format!(
            "{}: its starts and goals are no instance on {}: {e}; give the scenario with --scen",
            solution.display(),
            map.display()
        ))
    })
}

/// The mark of one violation: its timestep, agents and the cells it names.
fn mark(steps: &[Vec<Xy>], v: &Violation) -> Mark {
    let place = |p: mapf_core::validate::Place| (p.x, p.y);
    let cells = match *v {
        Violation::WrongAgentCount { .. } | Violation::EmptyPath { .. } => Vec::new(),
        // The file's own coordinate: the id stands for no cell of the grid.
        Violation::InvalidCell { agent, t, .. } => vec![steps[t][agent]],
        Violation::WrongStart { expected, found, .. } | Violation::WrongGoal { expected, found, .. } => {
            vec![place(found), place(expected)]
        }
        Violation::NonAdjacentMove { from, to, .. } | Violation::Edge { from, to, .. } => {
            vec![place(from), place(to)]
        }
        Violation::Vertex { at, .. } | Violation::Target { at, .. } => vec![place(at)],
    };
    let kind = serde_json::to_value(v.kind()).ok().and_then(|k| k.as_str().map(str::to_string)).unwrap_or_default();
    Mark { t: v.time(), kind, agents: v.agents(), cells, text: v.to_string() }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 4x2 open map; agent 0 goes (0,0) -> (2,0), agent 1 (3,0) -> (1,0).
    fn plan(steps: &str) -> Plan {
        let grid = Arc::new(Grid::from_ascii("....\n....\n"));
        let instance =
            Instance::from_coords("t", "t.map", grid, &[(0, 0), (3, 0)], &[(2, 0), (1, 0)]).expect("an instance");
        let text = format!("agents=2\nsolved=1\nsolution=\n{steps}");
        Plan::new(&instance, solution_file::parse(&text).expect("a solution file"))
    }

    #[test]
    fn a_valid_plan_has_no_marks_and_knows_each_arrival() {
        let p = plan("0:(0,0),(3,0),\n1:(1,0),(3,1),\n2:(2,0),(2,1),\n3:(2,0),(1,1),\n4:(2,0),(1,0),\n");
        assert_eq!(p.marks, vec![]);
        assert_eq!(p.arrivals, vec![Some(2), Some(4)]);
        assert_eq!((p.last_move(0), p.last_move(1), p.at(1, 9)), (2, 4, (1, 0)));
    }

    #[test]
    fn every_violation_is_marked_with_its_time_agents_and_cells() {
        // t=1: agent 1 jumps (3,0) -> (1,0), its goal, and agent 0 steps onto it there;
        // t=2: agent 0 is off the map.
        let p = plan("0:(0,0),(3,0),\n1:(1,0),(1,0),\n2:(9,0),(1,0),\n3:(2,0),(1,0),\n");
        let got: Vec<(usize, &str, Vec<usize>, Vec<Xy>)> =
            p.marks.iter().map(|m| (m.t, m.kind.as_str(), m.agents.clone(), m.cells.clone())).collect();
        assert_eq!(
            got,
            vec![
                (1, "non_adjacent_move", vec![1], vec![(3, 0), (1, 0)]),
                (1, "target", vec![0, 1], vec![(1, 0)]),
                (2, "invalid_cell", vec![0], vec![(9, 0)]),
            ]
        );
        assert!(p.marks[1].text.contains("agent 0 is on (1,0), the goal where agent 1 rests"), "{:?}", p.marks[1]);
    }
}

//! Random tiny instances for property tests: grids of a few cells with a few agents,
//! printed as a picture when a case fails, and small generated instances the exact
//! reference solver takes.

use crate::reference::ExactSolver;
use mapf_core::generate::{random_agents, random_map};
use mapf_core::{Cell, Grid, Instance};
use proptest::prelude::*;
use std::fmt;
use std::ops::RangeInclusive;
use std::sync::Arc;

/// An agent's start and goal, `(x, y)` each.
pub type Endpoints = ((u32, u32), (u32, u32));

/// A random instance as a cell mask and the agents' endpoints; its `Debug` form is a
/// picture plus the agents, so a failure reads well.
#[derive(Clone)]
pub struct Case {
    pub width: u32,
    pub height: u32,
    /// Row-major, `true` for a free cell.
    pub free: Vec<bool>,
    pub starts: Vec<(u32, u32)>,
    pub goals: Vec<(u32, u32)>,
}

impl Case {
    /// A case from a picture (`.` free, `@` blocked) and the agents' endpoints.
    pub fn from_rows(rows: &[&str], agents: &[Endpoints]) -> Case {
        Case {
            width: rows[0].len() as u32,
            height: rows.len() as u32,
            free: rows.iter().flat_map(|r| r.chars().map(|c| c == '.')).collect(),
            starts: agents.iter().map(|a| a.0).collect(),
            goals: agents.iter().map(|a| a.1).collect(),
        }
    }

    pub fn instance(&self) -> Instance {
        let grid = Arc::new(Grid::from_mask(self.width, self.height, &self.free));
        Instance::from_coords("prop", "prop.map", grid, &self.starts, &self.goals).expect("strategy builds valid cases")
    }
}

impl fmt::Debug for Case {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(f, "Case {}x{} (x = column, y = row, (0,0) top-left)", self.width, self.height)?;
        for y in 0..self.height {
            let row: String =
                (0..self.width).map(|x| if self.free[(y * self.width + x) as usize] { '.' } else { '@' }).collect();
            writeln!(f, "  {row}")?;
        }
        for (a, (s, g)) in self.starts.iter().zip(&self.goals).enumerate() {
            writeln!(f, "  agent {a}: ({},{}) -> ({},{})", s.0, s.1, g.0, g.1)?;
        }
        Ok(())
    }
}

/// Grids of `sizes x sizes` cells, each free with probability `p_free`, and `agents`
/// agents with distinct starts and distinct goals, drawn from the largest connected
/// component when `one_component` (else from all free cells, so some cases are
/// infeasible).
pub fn cases(
    sizes: RangeInclusive<u32>,
    p_free: f64,
    agents: RangeInclusive<usize>,
    one_component: bool,
) -> impl Strategy<Value = Case> {
    (sizes.clone(), sizes)
        .prop_flat_map(move |(w, h)| {
            (Just(w), Just(h), proptest::collection::vec(proptest::bool::weighted(p_free), (w * h) as usize))
        })
        .prop_filter_map("too few free cells", move |(w, h, free)| {
            let grid = Grid::from_mask(w, h, &free);
            let cells: Vec<(u32, u32)> = if one_component {
                grid.largest_component().into_iter().map(|c| grid.coords(c)).collect()
            } else {
                (0..grid.num_cells() as u32).map(|c| grid.coords(Cell(c))).collect()
            };
            (cells.len() >= 2).then_some((w, h, free, cells))
        })
        .prop_flat_map(move |(w, h, free, cells)| {
            let k = *agents.start()..=(*agents.end()).min(cells.len());
            (Just((w, h, free)), k, Just(cells.clone()).prop_shuffle(), Just(cells).prop_shuffle())
        })
        .prop_map(|((width, height, free), k, s, g)| Case {
            width,
            height,
            free,
            starts: s[..k].to_vec(),
            goals: g[..k].to_vec(),
        })
}

/// A seeded `w x h` map with `obstacles` of its cells blocked and `agents` random
/// agents, or `None` when they do not fit.
pub fn generated(w: u32, h: u32, obstacles: f64, agents: usize, seed: u64) -> Option<Instance> {
    let grid = Arc::new(random_map(w, h, obstacles, seed).ok()?);
    let (s, g) = random_agents(&grid, agents, seed + 1).ok()?;
    Instance::new(format!("rand-{w}x{h}-{seed}"), "gen.map", grid, s, g).ok()
}

/// Generated instances of up to 3 agents on up to 5x5 cells, so the exact solver takes
/// them.
pub fn tiny_generated() -> impl Strategy<Value = Instance> {
    (2u32..=5, 2u32..=5, 0.0f64..0.35, 1usize..=3, any::<u64>()).prop_filter_map("no instance", |(w, h, o, k, seed)| {
        let inst = generated(w, h, o, k, seed)?;
        ExactSolver::accepts(&inst).then_some(inst)
    })
}

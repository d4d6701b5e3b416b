//! The distance tables of an instance (docs/design.md section 2): one
//! [`DistTable`] per goal, built in parallel with rayon.

pub use mapf_core::dist::{DistTable, UNREACHABLE, table_bytes};
use mapf_core::{Cell, Grid};
use rayon::prelude::*;

/// The most tables one rayon task builds in [`build_all`].
const DIST_TABLES_PER_TASK: usize = 8;

/// One table per goal, built in parallel with rayon.
pub fn build_all(grid: &Grid, goals: &[Cell]) -> Vec<DistTable> {
    // Short pieces: rayon's default split leaves a few long runs of goals that an idle
    // thread cannot take over (warehouse, 2000 goals, 2 threads: one thread built the
    // last ~100 ms of tables alone).
    goals.par_iter().with_max_len(DIST_TABLES_PER_TASK).map(|&g| DistTable::bfs(grid, g)).collect()
}

/// The agents' start-goal distances summed (`None` when a start cannot reach its goal):
/// no plan's SOC is lower, and any checker can compute it, so `SOC / sum` says how far
/// from optimal a plan is whatever lower bound a solver proves. One table at a time per
/// thread, so it needs no room for an instance's tables.
pub fn sum_of_distances(grid: &Grid, starts: &[Cell], goals: &[Cell]) -> Option<u64> {
    starts
        .par_iter()
        .zip(goals.par_iter())
        .with_max_len(DIST_TABLES_PER_TASK)
        .map(|(&s, &g)| match DistTable::bfs(grid, g).get(s) {
            UNREACHABLE => None,
            d => Some(d as u64),
        })
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sum_of_distances_adds_each_agents_distance() {
        // agent 0 goes round the wall (4 steps), agent 1 stays (0), agent 2 one step
        let g = Grid::from_ascii("....\n.@@.\n....");
        let c = |x, y| g.cell_at(x, y).unwrap();
        let (starts, goals) = ([c(1, 0), c(0, 0), c(3, 1)], [c(1, 2), c(0, 0), c(3, 2)]);
        assert_eq!(sum_of_distances(&g, &starts, &goals), Some(4 + 1));
        let walled = Grid::from_ascii(".@.");
        assert_eq!(sum_of_distances(&walled, &[Cell(0)], &[Cell(1)]), None, "no way through the wall");
    }

    #[test]
    fn parallel_build_matches_serial() {
        let g = Grid::from_ascii("....\n.@@.\n....");
        let goals: Vec<Cell> = (0..g.num_cells() as u32).map(Cell).collect();
        let all = build_all(&g, &goals);
        for (i, t) in all.iter().enumerate() {
            let s = DistTable::bfs(&g, Cell(i as u32));
            for c in 0..g.num_cells() as u32 {
                assert_eq!(t.get(Cell(c)), s.get(Cell(c)));
            }
        }
    }
}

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

#[cfg(test)]
mod tests {
    use super::*;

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

//! Perfect single-agent heuristic (docs/design.md section 2): BFS distances from one goal,
//! stored as `u16` when every distance fits (docs/design.md section 6). The tables of a
//! whole instance are built in parallel by `lowlevel::build_all`.

use crate::grid::{Cell, Grid};

/// Distance value of a cell that cannot reach the goal.
pub const UNREACHABLE: u32 = u32::MAX;

/// Shortest 4-connected distance from every cell to one goal.
#[derive(Clone, Debug)]
pub struct DistTable {
    data: Data,
}

#[derive(Clone, Debug)]
enum Data {
    /// Used when the grid has fewer than `u16::MAX` cells, so every distance fits.
    Small(Box<[u16]>),
    Large(Box<[u32]>),
}

impl DistTable {
    /// BFS from `goal` over `grid`.
    pub fn bfs(grid: &Grid, goal: Cell) -> DistTable {
        let n = grid.num_cells();
        let data = if n < u16::MAX as usize {
            Data::Small(bfs_into::<u16>(grid, goal, u16::MAX))
        } else {
            Data::Large(bfs_into::<u32>(grid, goal, UNREACHABLE))
        };
        DistTable { data }
    }

    /// Distance from `c` to the goal, or [`UNREACHABLE`].
    #[inline]
    pub fn get(&self, c: Cell) -> u32 {
        match &self.data {
            Data::Small(d) => {
                let v = d[c.idx()];
                if v == u16::MAX { UNREACHABLE } else { v as u32 }
            }
            Data::Large(d) => d[c.idx()],
        }
    }

    /// Bytes held by the table.
    pub fn bytes(&self) -> usize {
        match &self.data {
            Data::Small(d) => d.len() * 2,
            Data::Large(d) => d.len() * 4,
        }
    }
}

/// The bytes of one agent's table on a grid of `num_cells` free cells, before it is
/// built (the same as [`DistTable::bytes`] of the built table).
pub fn table_bytes(num_cells: usize) -> usize {
    if num_cells < u16::MAX as usize { num_cells * 2 } else { num_cells * 4 }
}

/// BFS with a flat queue, writing distances of type `D` directly (`none` = unreached).
/// Every distance is below the number of cells, so `D` only has to hold that.
fn bfs_into<D: Copy + PartialEq + TryFrom<usize>>(grid: &Grid, goal: Cell, none: D) -> Box<[D]> {
    let n = grid.num_cells();
    let mut dist = vec![none; n];
    let mut queue: Vec<Cell> = Vec::with_capacity(n);
    let as_d = |v: usize| D::try_from(v).ok().expect("distances are below the cell count");
    dist[goal.idx()] = as_d(0);
    queue.push(goal);
    let (mut head, mut level_end, mut level) = (0, 1, 0usize);
    while head < queue.len() {
        if head == level_end {
            level += 1;
            level_end = queue.len();
        }
        let c = queue[head];
        head += 1;
        for nb in grid.neighbors(c) {
            if dist[nb.idx()] == none {
                dist[nb.idx()] = as_d(level + 1);
                queue.push(nb);
            }
        }
    }
    dist.into_boxed_slice()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bfs_distances_around_a_wall() {
        let g = Grid::from_ascii("...\n@@.\n...");
        let goal = g.cell_at(0, 2).unwrap();
        let d = DistTable::bfs(&g, goal);
        assert_eq!(d.get(goal), 0);
        assert_eq!(d.get(g.cell_at(0, 0).unwrap()), 6);
        assert_eq!(d.get(g.cell_at(2, 1).unwrap()), 3);
        assert_eq!(d.bytes(), g.num_cells() * 2);
    }

    #[test]
    fn unreachable_cells_are_marked() {
        let g = Grid::from_ascii(".@.");
        let d = DistTable::bfs(&g, g.cell_at(0, 0).unwrap());
        assert_eq!(d.get(g.cell_at(2, 0).unwrap()), UNREACHABLE);
    }
}

//! The 4-connected grid graph (docs/design.md section 1): dense ids over free cells only.
//!
//! A [`Cell`] numbers the passable cells `0..num_cells()` in row-major order, so
//! per-cell tables (distances, occupancy) are sized by free cells, not by `W x H`.

use serde::{Deserialize, Serialize};

/// A passable cell of a [`Grid`], numbered densely in row-major order.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub struct Cell(pub u32);

impl Cell {
    /// The id as an index into per-cell tables.
    #[inline]
    pub fn idx(self) -> usize {
        self.0 as usize
    }
}

const NONE: u32 = u32::MAX;

/// A 4-connected grid. Column `x` grows to the right, row `y` grows downwards, `(0,0)` is
/// the top-left corner, as in MovingAI files.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Grid {
    width: u32,
    height: u32,
    /// `y * width + x` -> cell id, or `NONE` for a blocked position.
    index: Vec<u32>,
    /// cell id -> `(x, y)`.
    coords: Vec<(u32, u32)>,
    /// cell id -> up to four neighbours, padded with `NONE`, in the order up, left,
    /// right, down (fixed so that searches are deterministic).
    adj: Vec<[u32; 4]>,
}

impl Grid {
    /// Builds a grid from a row-major passability mask (`true` = free).
    ///
    /// # Panics
    /// If `free.len() != width * height`; parsers check sizes before they get here.
    pub fn from_mask(width: u32, height: u32, free: &[bool]) -> Grid {
        assert_eq!(free.len(), width as usize * height as usize, "mask size");
        let mut index = vec![NONE; free.len()];
        let mut coords = Vec::new();
        for (i, &f) in free.iter().enumerate() {
            if f {
                index[i] = coords.len() as u32;
                coords.push((i as u32 % width, i as u32 / width));
            }
        }
        let mut g = Grid { width, height, index, coords, adj: Vec::new() };
        g.adj = (0..g.coords.len())
            .map(|c| {
                let (x, y) = g.coords[c];
                let mut out = [NONE; 4];
                let mut k = 0;
                let cand = [
                    (x as i64, y as i64 - 1),
                    (x as i64 - 1, y as i64),
                    (x as i64 + 1, y as i64),
                    (x as i64, y as i64 + 1),
                ];
                for (nx, ny) in cand {
                    if let Some(n) = g.cell_at_signed(nx, ny) {
                        out[k] = n.0;
                        k += 1;
                    }
                }
                out
            })
            .collect();
        g
    }

    /// Parses a picture of `.` (free) and `@` (blocked) rows, for tests and fixtures.
    ///
    /// # Panics
    /// If the rows differ in length or hold other characters.
    pub fn from_ascii(rows: &str) -> Grid {
        let lines: Vec<&str> = rows.lines().map(str::trim).filter(|l| !l.is_empty()).collect();
        let h = lines.len() as u32;
        let w = lines.first().map_or(0, |l| l.len()) as u32;
        let mut mask = Vec::with_capacity((w * h) as usize);
        for l in &lines {
            assert_eq!(l.len() as u32, w, "ragged ascii grid");
            for ch in l.chars() {
                match ch {
                    '.' => mask.push(true),
                    '@' => mask.push(false),
                    _ => panic!("unknown character {ch:?} in ascii grid"),
                }
            }
        }
        Grid::from_mask(w, h, &mask)
    }

    pub fn width(&self) -> u32 {
        self.width
    }

    pub fn height(&self) -> u32 {
        self.height
    }

    /// Number of free cells.
    pub fn num_cells(&self) -> usize {
        self.coords.len()
    }

    /// The free cell at column `x`, row `y`, or `None` if blocked or outside.
    pub fn cell_at(&self, x: u32, y: u32) -> Option<Cell> {
        if x >= self.width || y >= self.height {
            return None;
        }
        let id = self.index[(y * self.width + x) as usize];
        (id != NONE).then_some(Cell(id))
    }

    fn cell_at_signed(&self, x: i64, y: i64) -> Option<Cell> {
        if x < 0 || y < 0 || x > u32::MAX as i64 || y > u32::MAX as i64 {
            return None;
        }
        self.cell_at(x as u32, y as u32)
    }

    /// `(x, y)` of a cell.
    #[inline]
    pub fn coords(&self, c: Cell) -> (u32, u32) {
        self.coords[c.idx()]
    }

    /// Whether `(x, y)` is inside the grid and free.
    pub fn is_free(&self, x: u32, y: u32) -> bool {
        self.cell_at(x, y).is_some()
    }

    /// The free 4-neighbours of `c`, in a fixed order.
    #[inline]
    pub fn neighbors(&self, c: Cell) -> impl Iterator<Item = Cell> + '_ {
        self.adj[c.idx()].iter().take_while(|&&n| n != NONE).map(|&n| Cell(n))
    }

    /// Whether `a` and `b` are 4-neighbours.
    pub fn adjacent(&self, a: Cell, b: Cell) -> bool {
        self.adj[a.idx()].contains(&b.0)
    }

    /// Connected-component label of every cell (labels `0..count`, largest not implied).
    pub fn components(&self) -> (Vec<u32>, u32) {
        let mut label = vec![NONE; self.num_cells()];
        let mut next = 0;
        let mut stack = Vec::new();
        for s in 0..self.num_cells() {
            if label[s] != NONE {
                continue;
            }
            label[s] = next;
            stack.push(Cell(s as u32));
            while let Some(c) = stack.pop() {
                for n in self.neighbors(c) {
                    if label[n.idx()] == NONE {
                        label[n.idx()] = next;
                        stack.push(n);
                    }
                }
            }
            next += 1;
        }
        (label, next)
    }

    /// The cells of the largest connected component, in id order (ties: lowest label).
    pub fn largest_component(&self) -> Vec<Cell> {
        let (label, count) = self.components();
        let mut size = vec![0usize; count as usize];
        for &l in &label {
            size[l as usize] += 1;
        }
        let Some(best) = (0..count as usize).max_by_key(|&l| (size[l], std::cmp::Reverse(l))) else {
            return Vec::new();
        };
        (0..self.num_cells() as u32).filter(|&c| label[c as usize] == best as u32).map(Cell).collect()
    }

    /// The grid as text, one row a line, `.` free and `@` blocked.
    pub fn to_ascii(&self) -> String {
        let mut s = String::with_capacity(((self.width + 1) * self.height) as usize);
        for y in 0..self.height {
            for x in 0..self.width {
                s.push(if self.is_free(x, y) { '.' } else { '@' });
            }
            s.push('\n');
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ids_are_dense_over_free_cells() {
        let g = Grid::from_ascii("..@\n@..");
        assert_eq!(g.num_cells(), 4);
        assert_eq!(g.cell_at(0, 0), Some(Cell(0)));
        assert_eq!(g.cell_at(2, 0), None);
        assert_eq!(g.cell_at(1, 1), Some(Cell(2)));
        assert_eq!(g.coords(Cell(3)), (2, 1));
        assert_eq!(g.cell_at(5, 0), None);
    }

    #[test]
    fn neighbours_are_four_connected_in_fixed_order() {
        let g = Grid::from_ascii("...\n...\n...");
        let centre = g.cell_at(1, 1).unwrap();
        let n: Vec<_> = g.neighbors(centre).map(|c| g.coords(c)).collect();
        assert_eq!(n, vec![(1, 0), (0, 1), (2, 1), (1, 2)]);
        let corner = g.cell_at(0, 0).unwrap();
        assert_eq!(g.neighbors(corner).count(), 2);
        assert!(!g.adjacent(centre, corner));
    }

    #[test]
    fn components_and_largest() {
        let g = Grid::from_ascii(".@..\n.@..\n@@@.");
        let (_, n) = g.components();
        assert_eq!(n, 2);
        let big = g.largest_component();
        assert_eq!(big.len(), 5);
        assert!(big.iter().all(|&c| g.coords(c).0 >= 2));
    }

    #[test]
    fn ascii_round_trip() {
        let pic = "..@\n@..\n";
        assert_eq!(Grid::from_ascii(pic).to_ascii(), pic);
    }
}

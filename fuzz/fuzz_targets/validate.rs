//! Fuzz target: the independent validator (docs/design.md section 1) on a tiny instance and
//! arbitrary paths built from the fuzz bytes.
//!
//! Input layout, each field one byte, missing bytes read as 0:
//! - width `1 + b % 5`, height `1 + b % 5`, then one byte per 8 cells of the
//!   free-cell mask (a set bit is an obstacle);
//! - the agent count `1 + b % min(4, free cells)`, then for each agent a start and a goal,
//!   each picked among the cells not taken yet (so they are distinct, as an instance
//!   requires);
//! - the path count, `agents - 1 + b % 3`, then for each path its length `b % 12` and one
//!   byte per step: the top 3 bits pick a wait or one of four moves from the previous
//!   cell (a move off the map or into an obstacle stays put), a raw cell id in
//!   `0..32` (often not a free cell: ids must be `< num_cells`), or a huge id.
//!
//! Checks: `validate` never panics, its report is sorted by time and names only real
//! agents, `is_valid` and `check` agree with it, and its yes/no verdict equals that of a
//! brute-force oracle written here from the rules alone.
#![no_main]

use libfuzzer_sys::fuzz_target;
use mapf_core::validate::{check, is_valid, validate};
use mapf_core::{Cell, Grid, Instance, Solution, position};
use std::sync::Arc;

struct Bytes<'a>(&'a [u8]);

impl Bytes<'_> {
    fn next(&mut self) -> u8 {
        match self.0.split_first() {
            Some((&b, rest)) => {
                self.0 = rest;
                b
            }
            None => 0,
        }
    }
}

/// The step byte `b` applied to `prev`.
fn step(grid: &Grid, prev: Cell, b: u8) -> Cell {
    let op = b >> 5;
    let low = u32::from(b & 0x1f);
    match op {
        0..=4 if prev.idx() < grid.num_cells() => {
            let (x, y) = grid.coords(prev);
            let (dx, dy) = [(0, 0), (0, -1), (-1, 0), (1, 0), (0, 1)][op as usize];
            let (nx, ny) = (x as i64 + dx, y as i64 + dy);
            if nx < 0 || ny < 0 {
                return prev;
            }
            grid.cell_at(nx as u32, ny as u32).unwrap_or(prev)
        }
        0..=4 => prev,
        5 | 6 => Cell(low),
        _ => Cell(u32::MAX - low),
    }
}

/// Whether the plan breaks no rule, checked pair by pair and step by step.
fn oracle(grid: &Grid, inst: &Instance, paths: &[Vec<Cell>]) -> bool {
    if paths.len() != inst.num_agents() {
        return false;
    }
    let free = |c: Cell| c.idx() < grid.num_cells();
    for (a, p) in paths.iter().enumerate() {
        if p.is_empty() || !p.iter().all(|&c| free(c)) || p[0] != inst.starts[a] || p[p.len() - 1] != inst.goals[a] {
            return false;
        }
        for w in p.windows(2) {
            let ((x0, y0), (x1, y1)) = (grid.coords(w[0]), grid.coords(w[1]));
            if x0.abs_diff(x1) + y0.abs_diff(y1) > 1 {
                return false;
            }
        }
    }
    let horizon = paths.iter().map(Vec::len).max().unwrap_or(0);
    for t in 0..horizon {
        for a in 0..paths.len() {
            for b in a + 1..paths.len() {
                let (pa, pb) = (position(&paths[a], t), position(&paths[b], t));
                if pa == pb {
                    return false;
                }
                if t > 0 && pa == position(&paths[b], t - 1) && pb == position(&paths[a], t - 1) {
                    return false;
                }
            }
        }
    }
    true
}

fuzz_target!(|data: &[u8]| {
    let mut b = Bytes(data);
    let (w, h) = (1 + u32::from(b.next() % 5), 1 + u32::from(b.next() % 5));
    let n = (w * h) as usize;
    let mut mask = vec![true; n];
    for chunk in mask.chunks_mut(8) {
        let bits = b.next();
        for (i, m) in chunk.iter_mut().enumerate() {
            *m = bits & (1 << i) == 0;
        }
    }
    let grid = Arc::new(Grid::from_mask(w, h, &mask));
    let cells = grid.num_cells();
    if cells == 0 {
        return;
    }
    let agents = 1 + usize::from(b.next()) % cells.min(4);
    let mut pick = |pool: &mut Vec<Cell>| pool.remove(usize::from(b.next()) % pool.len());
    let all: Vec<Cell> = (0..cells as u32).map(Cell).collect();
    let (mut free_starts, mut free_goals) = (all.clone(), all);
    let mut starts = Vec::new();
    let mut goals = Vec::new();
    for _ in 0..agents {
        starts.push(pick(&mut free_starts));
        goals.push(pick(&mut free_goals));
    }
    let inst = Instance::new("fuzz", "fuzz.map", grid.clone(), starts, goals).expect("distinct free endpoints");

    let count = agents - 1 + usize::from(b.next()) % 3;
    let mut paths = Vec::with_capacity(count);
    for a in 0..count {
        let len = usize::from(b.next()) % 12;
        let mut path: Vec<Cell> = Vec::with_capacity(len);
        for i in 0..len {
            let byte = b.next();
            let prev = match (i, path.last()) {
                (0, _) => inst.starts.get(a).copied().unwrap_or(Cell(0)),
                (_, Some(&c)) => c,
                (_, None) => unreachable!(),
            };
            path.push(step(&grid, prev, byte));
        }
        paths.push(path);
    }

    let solution = Solution::new(paths.clone());
    let violations = validate(&inst, &solution);
    assert!(violations.windows(2).all(|p| p[0].time() <= p[1].time()), "report not sorted: {violations:?}");
    assert!(violations.iter().all(|v| v.agents().iter().all(|&a| a < count.min(agents))), "{violations:?}");
    for v in &violations {
        let _ = v.to_string();
    }
    assert_eq!(is_valid(&inst, &solution), violations.is_empty());
    match check(&inst, &solution) {
        Ok(()) => assert!(violations.is_empty()),
        Err(e) => {
            assert_eq!(e.violations, violations);
            let _ = e.to_string();
        }
    }
    let valid = violations.is_empty();
    assert_eq!(valid, oracle(&grid, &inst, &paths), "validator and oracle disagree: {violations:?}");
    if valid {
        assert!(solution.soc(&inst.goals).is_some() && solution.makespan(&inst.goals).is_some());
    }
});

//! Seeded instance generators (docs/design.md section 1 and docs/sweeps.md): random maps, uniformly random
//! starts and goals on the largest connected component, the paper's 60x60 corner
//! rearrangement, and the built-in instance the CLI uses when it is given no map.
//!
//! All randomness comes from a `ChaCha8Rng` seeded with `seed_from_u64(seed)`, so a seed
//! names one result on every platform.

use crate::grid::{Cell, Grid};
use crate::instance::{Instance, InstanceError};
use crate::movingai::{MAX_CELLS, MAX_SIDE};
use rand_chacha::ChaCha8Rng;
use rand_core::{Rng, SeedableRng};
use std::sync::Arc;
use thiserror::Error;

/// Width and height of the corner-rearrangement map.
pub const CORNER_MAP_SIDE: u32 = 60;

/// Why a generator cannot produce what was asked for.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum GenError {
    #[error(
        "a {width}x{height} map is not allowed: each side must be 1 to {MAX_SIDE} and the \
         area at most {MAX_CELLS} cells"
    )]
    BadSize { width: u32, height: u32 },
    #[error("obstacle ratio {0} is not in [0, 1)")]
    BadRatio(f64),
    #[error("no agents requested (k = 0)")]
    NoAgents,
    #[error("{requested} agents requested but {region} has only {available} cells")]
    TooManyAgents { requested: usize, available: usize, region: &'static str },
    #[error(transparent)]
    Instance(#[from] InstanceError),
}

fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

/// A uniform integer in `0..n`, without modulo bias (also the improvement's picks in
/// `improve::replan`).
///
/// # Panics
/// If `n == 0`.
pub fn below<R: Rng + ?Sized>(rng: &mut R, n: usize) -> usize {
    assert!(n > 0, "below(0)");
    let n = n as u64;
    // 2^64 mod n: accepting only x >= this leaves a multiple of n values.
    let reject = n.wrapping_neg() % n;
    loop {
        let x = rng.next_u64();
        if x >= reject {
            return (x % n) as usize;
        }
    }
}

/// `k` distinct elements of `pool`, uniformly, in random order (partial Fisher-Yates).
fn sample<T: Copy, R: Rng + ?Sized>(rng: &mut R, pool: &[T], k: usize) -> Vec<T> {
    debug_assert!(k <= pool.len());
    let mut v = pool.to_vec();
    for i in 0..k {
        let j = i + below(rng, v.len() - i);
        v.swap(i, j);
    }
    v.truncate(k);
    v
}

/// A `width x height` map with exactly `round(obstacle_ratio * width * height)` blocked
/// cells, chosen uniformly among all cells. The map may be disconnected.
pub fn random_map(width: u32, height: u32, obstacle_ratio: f64, seed: u64) -> Result<Grid, GenError> {
    let (w, h) = (width as u64, height as u64);
    if w == 0 || h == 0 || w > MAX_SIDE || h > MAX_SIDE || w * h > MAX_CELLS {
        return Err(GenError::BadSize { width, height });
    }
    if !(0.0..1.0).contains(&obstacle_ratio) {
        return Err(GenError::BadRatio(obstacle_ratio));
    }
    let n = (w * h) as usize;
    let blocked = ((obstacle_ratio * n as f64).round() as usize).min(n);
    let all: Vec<u32> = (0..n as u32).collect();
    let mut mask = vec![true; n];
    for i in sample(&mut rng(seed), &all, blocked) {
        mask[i as usize] = false;
    }
    Ok(Grid::from_mask(width, height, &mask))
}

/// `k` distinct starts and `k` distinct goals, each set drawn uniformly from the largest
/// connected component (so every goal is reachable). A start may equal a goal.
pub fn random_agents(grid: &Grid, k: usize, seed: u64) -> Result<(Vec<Cell>, Vec<Cell>), GenError> {
    let pool = grid.largest_component();
    pick_endpoints(&pool, k, seed, "the largest connected component")
}

fn pick_endpoints(
    pool: &[Cell],
    k: usize,
    seed: u64,
    region: &'static str,
) -> Result<(Vec<Cell>, Vec<Cell>), GenError> {
    if k == 0 {
        return Err(GenError::NoAgents);
    }
    if k > pool.len() {
        return Err(GenError::TooManyAgents { requested: k, available: pool.len(), region });
    }
    let mut r = rng(seed);
    let starts = sample(&mut r, pool, k);
    let goals = sample(&mut r, pool, k);
    Ok((starts, goals))
}

/// An instance of `k` agents from [`random_agents`] on `grid`, named
/// `{map stem} random seed {seed} ({k} agents)`.
pub fn random_instance(grid: Arc<Grid>, map_file: &str, k: usize, seed: u64) -> Result<Instance, GenError> {
    let (starts, goals) = random_agents(&grid, k, seed)?;
    let stem = std::path::Path::new(map_file).file_stem().map_or(String::new(), |s| s.to_string_lossy().into_owned());
    let name = format!("{stem} random seed {seed} ({})", crate::agents(k));
    Ok(Instance::new(name, map_file, grid, starts, goals)?)
}

/// The side of the corner square for `k` agents: the smallest `s` with `s * s >= 2k`
/// (half the square is occupied), at most [`CORNER_MAP_SIDE`].
pub fn corner_side(k: usize) -> u32 {
    let need = 2 * k as u64;
    let mut s = (need as f64).sqrt() as u64;
    while s * s < need {
        s += 1;
    }
    while s > 0 && (s - 1) * (s - 1) >= need {
        s -= 1;
    }
    s.clamp(1, CORNER_MAP_SIDE as u64) as u32
}

/// The paper's dense rearrangement: an empty 60x60 map whose starts and goals all lie in
/// the lower-left `s x s` square, `x` in `0..s`, `y` in `60-s..60`, with
/// `s = corner_side(k)` (50% density until the square reaches the whole map at
/// `k > 1800`). Starts are `k` distinct cells of the square; goals are an independent
/// draw of `k` distinct cells of the square. `k` may be at most 3600.
pub fn corner_instance(k: usize, seed: u64) -> Result<Instance, GenError> {
    let side = CORNER_MAP_SIDE;
    let grid = Grid::from_mask(side, side, &vec![true; (side * side) as usize]);
    let s = corner_side(k);
    let square: Vec<Cell> =
        (side - s..side).flat_map(|y| (0..s).map(move |x| (x, y))).filter_map(|(x, y)| grid.cell_at(x, y)).collect();
    let (starts, goals) = pick_endpoints(&square, k, seed, "the 60x60 corner map")?;
    let name = format!("corner-60-60 seed {seed} ({} in the {s}x{s} corner)", crate::agents(k));
    Ok(Instance::new(name, "empty-60-60.map", Arc::new(grid), starts, goals)?)
}

/// The CLI's instance when no map is given: a 32x32 map with 20% obstacles (seed 0, so
/// 819 free cells like MovingAI's random-32-32-20) and 100 agents (seed 0).
pub fn default_instance() -> Instance {
    let grid = random_map(32, 32, 0.2, 0).expect("valid map parameters");
    let mut inst = random_instance(Arc::new(grid), "builtin-random-32-32-20.map", 100, 0)
        .expect("the largest component holds 100 agents");
    inst.name = "builtin random-32-32-20 seed 0 (100 agents)".to_string();
    inst
}

#[cfg(test)]
mod tests {
    use super::*;

    fn blocked(g: &Grid) -> usize {
        (g.width() * g.height()) as usize - g.num_cells()
    }

    fn distinct(cells: &[Cell]) -> bool {
        let mut v = cells.to_vec();
        v.sort();
        v.dedup();
        v.len() == cells.len()
    }

    #[test]
    fn below_is_in_range_and_roughly_uniform() {
        let mut r = rng(1);
        let mut count = [0usize; 3];
        for _ in 0..30_000 {
            count[below(&mut r, 3)] += 1;
        }
        assert!(count.iter().all(|&c| (9_000..11_000).contains(&c)), "{count:?}");
        assert_eq!(below(&mut r, 1), 0);
    }

    #[test]
    fn random_map_is_deterministic_with_exact_obstacle_count() {
        let a = random_map(32, 32, 0.2, 7).unwrap();
        assert_eq!(a, random_map(32, 32, 0.2, 7).unwrap());
        assert_ne!(a, random_map(32, 32, 0.2, 8).unwrap());
        assert_eq!(blocked(&a), 205);
        assert_eq!(blocked(&random_map(10, 7, 0.333, 1).unwrap()), 23);
        assert_eq!(blocked(&random_map(5, 5, 0.0, 1).unwrap()), 0);
        assert_eq!(blocked(&random_map(1, 1, 0.99, 1).unwrap()), 1);
    }

    #[test]
    fn random_map_rejects_bad_parameters() {
        for r in [-0.1, 1.0, 1.5, f64::NAN] {
            assert!(matches!(random_map(4, 4, r, 0), Err(GenError::BadRatio(_))), "{r}");
        }
        for (w, h) in [(0, 4), (4, 0), (70_000, 1), (60_000, 60_000)] {
            assert_eq!(random_map(w, h, 0.1, 0).unwrap_err(), GenError::BadSize { width: w, height: h });
        }
        assert!(GenError::BadRatio(1.0).to_string().contains("[0, 1)"));
    }

    #[test]
    fn agents_come_from_the_largest_component() {
        let g = Grid::from_ascii("..@....\n..@....\n@@@....");
        let big = g.largest_component();
        let (s, t) = random_agents(&g, 6, 3).unwrap();
        assert_eq!((s.len(), t.len()), (6, 6));
        assert!(distinct(&s) && distinct(&t));
        assert!(s.iter().chain(&t).all(|c| big.contains(c)));
        assert_eq!(random_agents(&g, 6, 3).unwrap(), (s.clone(), t.clone()));
        assert_ne!(random_agents(&g, 6, 4).unwrap(), (s, t));
        assert!(random_agents(&g, 12, 0).is_ok());
        let e = random_agents(&g, 13, 0).unwrap_err();
        assert!(matches!(e, GenError::TooManyAgents { requested: 13, available: 12, .. }), "{e}");
        assert_eq!(random_agents(&g, 0, 0).unwrap_err(), GenError::NoAgents);
    }

    #[test]
    fn random_instance_is_valid_and_reachable() {
        let g = Arc::new(random_map(20, 20, 0.3, 2).unwrap());
        let i = random_instance(g, "maps/r20.map", 50, 9).unwrap();
        assert_eq!(i.num_agents(), 50);
        assert_eq!(i.name, "r20 random seed 9 (50 agents)");
        assert_eq!(i.map_file, "maps/r20.map");
        assert!(i.unreachable_agents().is_empty());
    }

    #[test]
    fn corner_side_gives_half_density() {
        let cases = [(1, 2), (2, 2), (3, 3), (8, 4), (9, 5), (50, 10), (1800, 60), (1801, 60)];
        for (k, s) in cases {
            assert_eq!(corner_side(k), s, "k = {k}");
        }
    }

    #[test]
    fn corner_instance_stays_in_the_lower_left_square() {
        for k in [1, 7, 100, 450] {
            let i = corner_instance(k, 11).unwrap();
            let s = corner_side(k);
            assert_eq!((i.grid.width(), i.grid.height(), i.grid.num_cells()), (60, 60, 3600));
            assert_eq!(i.num_agents(), k);
            for &c in i.starts.iter().chain(&i.goals) {
                let (x, y) = i.grid.coords(c);
                assert!(x < s && y >= 60 - s, "({x},{y}) outside the {s}-square for k = {k}");
            }
        }
        let a = corner_instance(100, 1).unwrap();
        assert_eq!(a.starts, corner_instance(100, 1).unwrap().starts);
        assert_ne!(a.goals, corner_instance(100, 2).unwrap().goals);
        assert_eq!(corner_instance(3600, 0).unwrap().num_agents(), 3600);
        assert!(matches!(corner_instance(3601, 0), Err(GenError::TooManyAgents { available: 3600, .. })));
        assert_eq!(corner_instance(0, 0).unwrap_err(), GenError::NoAgents);
    }

    #[test]
    fn default_instance_is_fixed_and_solvable() {
        let i = default_instance();
        assert_eq!(i.num_agents(), 100);
        assert_eq!((i.grid.width(), i.grid.height(), i.grid.num_cells()), (32, 32, 819));
        assert_eq!(i.name, "builtin random-32-32-20 seed 0 (100 agents)");
        assert_eq!(i.map_file, "builtin-random-32-32-20.map");
        assert!(i.unreachable_agents().is_empty());
        let j = default_instance();
        assert_eq!((&i.starts, &i.goals, &i.grid), (&j.starts, &j.goals, &j.grid));
    }
}

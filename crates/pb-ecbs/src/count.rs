//! Parallel conflict counting over time windows (docs/design.md section 4; Guo and Yu,
//! Alg. 2, the recount after a bypass round): the time axis `0..horizon` is cut into `k`
//! contiguous windows, each window is swept by one rayon task with its own per-timestep
//! occupancy index (`ecbs_serial::conflict::conflicts_in_window`), and the per-window
//! results are merged so that each conflicting pair keeps exactly its earliest conflict.
//!
//! Borders: a window `s..e` reports the vertex and target conflicts at `s <= t < e` and
//! the swaps *arriving* at such a `t` (the sweep reads `t - 1` from the paths, not from
//! the window), so a swap that straddles a border belongs to exactly one window. A pair
//! whose collisions span several windows is reported by each of them; the merge keeps
//! its earliest. Hence the merged result equals one serial count, with no duplicate and
//! nothing missed, for any `k` (including more windows than timesteps: empty windows).
//!
//! Windows have equal *work* rather than equal length: the sweep at time `t` scans every
//! path and then does real work for the paths still moving, and far more paths move
//! early than late, so cuts are placed on the running sum of
//! `moving(t) + paths / SCAN_SHARE`.

use ecbs_serial::Conflict;
use ecbs_serial::conflict::{WindowScratch, conflict_horizon, conflicts_in_window, goal_owners, merge_windows};
use mapf_core::Cell;
use rayon::prelude::*;
use std::ops::Range;

/// The cost of scanning a path that is no longer moving, as a fraction of the cost of
/// a moving one (one length test against a few scattered loads).
const SCAN_SHARE: u64 = 8;

/// `k` contiguous windows covering `0..conflict_horizon(paths)` in order, of about
/// equal sweep work. Some are empty when `k` exceeds the number of timesteps.
pub fn window_ranges(paths: &[impl AsRef<[Cell]>], k: usize) -> Vec<Range<u32>> {
    let k = k.max(1);
    let h = conflict_horizon(paths) as usize;
    // ending[l]: paths of length l; a path of length l moves at t < l.
    let mut ending = vec![0u64; h + 1];
    for p in paths {
        ending[p.as_ref().len()] += 1;
    }
    let scan = (paths.len() as u64).div_ceil(SCAN_SHARE);
    let mut moving = paths.len() as u64;
    let mut prefix = Vec::with_capacity(h + 1);
    prefix.push(0u64);
    for &e in &ending[..h] {
        moving -= e;
        prefix.push(prefix.last().copied().unwrap_or(0) + moving + scan);
    }
    let total = prefix[h] as u128;
    let mut bounds = Vec::with_capacity(k + 1);
    bounds.push(0u32);
    let mut t = 0usize;
    for i in 1..k {
        let target = (total * i as u128 / k as u128) as u64;
        while t < h && prefix[t] < target {
            t += 1;
        }
        bounds.push(t as u32);
    }
    bounds.push(h as u32);
    bounds.windows(2).map(|b| b[0]..b[1]).collect()
}

/// Counts all conflicts of a set of paths in parallel over `k` windows, on the rayon
/// pool it is called in. Keeps one sweep scratch per window alive between calls.
#[derive(Debug)]
pub struct WindowCounter {
    goal_owner: Vec<u32>,
    scratch: Vec<WindowScratch>,
    windows: usize,
}

impl WindowCounter {
    /// A counter for agents with goals `goals` on a grid of `cells` cells, using
    /// `windows` windows (at least one).
    pub fn new(cells: usize, goals: &[Cell], windows: usize) -> WindowCounter {
        let windows = windows.max(1);
        WindowCounter {
            goal_owner: goal_owners(cells, goals),
            scratch: vec![WindowScratch::default(); windows],
            windows,
        }
    }

    pub fn windows(&self) -> usize {
        self.windows
    }

    /// Every conflict among `paths` (one per pair, its earliest, sorted), exactly as
    /// `ecbs_serial::conflict::all_conflicts` finds them.
    pub fn count<P: AsRef<[Cell]> + Sync>(&mut self, paths: &[P]) -> Vec<Conflict> {
        let ranges = window_ranges(paths, self.windows);
        let owner = &self.goal_owner;
        let parts: Vec<Vec<Conflict>> = self
            .scratch
            .par_iter_mut()
            .zip(ranges)
            .with_max_len(1)
            .map(
                |(scratch, range)| {
                    if range.is_empty() { Vec::new() } else { conflicts_in_window(paths, owner, range, scratch) }
                },
            )
            .collect();
        merge_windows(parts)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ecbs_serial::conflict::all_conflicts;

    fn p(v: &[u32]) -> Vec<Cell> {
        v.iter().map(|&c| Cell(c)).collect()
    }

    fn check_partition(ranges: &[Range<u32>], k: usize, h: u32) {
        assert_eq!(ranges.len(), k.max(1));
        assert_eq!(ranges.first().map(|r| r.start), Some(0));
        assert_eq!(ranges.last().map(|r| r.end), Some(h));
        for w in ranges.windows(2) {
            assert_eq!(w[0].end, w[1].start);
            assert!(w[0].start <= w[0].end);
        }
    }

    #[test]
    fn ranges_partition_the_horizon() {
        let paths = vec![p(&[0, 1, 2, 3, 4, 5, 6]), p(&[7]), p(&[8, 9])];
        for k in 0..20 {
            check_partition(&window_ranges(&paths, k), k, 7);
        }
        // equal work: the early, busy timesteps get shorter windows
        let r = window_ranges(&paths, 2);
        assert!(r[0].len() <= r[1].len(), "{r:?}");
    }

    #[test]
    fn no_paths_gives_empty_windows() {
        let paths: Vec<Vec<Cell>> = Vec::new();
        let r = window_ranges(&paths, 3);
        check_partition(&r, 3, 0);
        let mut counter = WindowCounter::new(4, &[], 3);
        assert!(counter.count(&paths).is_empty());
    }

    #[test]
    fn border_swap_is_counted_once() {
        // a swap arriving at t = 2 and a vertex conflict at t = 4, whatever the cut
        let paths = vec![p(&[0, 0, 1, 1, 5]), p(&[1, 1, 0, 6, 5, 6])];
        let goals = vec![Cell(5), Cell(6)];
        let reference = all_conflicts(&paths, &goals, 7);
        assert_eq!(reference.len(), 1);
        for k in 1..=10 {
            let mut counter = WindowCounter::new(7, &goals, k);
            assert_eq!(counter.count(&paths), reference, "{k} windows");
        }
    }
}

//! Parallel windowed conflict counting (docs/design.md section 4; Guo and Yu, Alg. 2) against
//! the serial sweep and the pairwise reference on random path sets: vertex, edge (also
//! straddling window borders) and target conflicts, one per pair, for window counts
//! from 1 to far more windows than timesteps, on pools of 1 to 3 threads.

use ecbs_serial::conflict::{all_conflicts, all_conflicts_pairwise, conflict_horizon};
use mapf_core::Cell;
use pb_ecbs::count::{WindowCounter, window_ranges};
use proptest::prelude::*;
use proptest::test_runner::{Config, TestRunner};

/// A random set of walks on a `width x height` grid without obstacles: each step waits
/// or moves to a 4-neighbour, so swaps (edge conflicts) happen often. Walks end on
/// distinct cells (their goals).
#[derive(Clone, Debug)]
struct Walks {
    cells: usize,
    paths: Vec<Vec<Cell>>,
}

fn walks() -> impl Strategy<Value = Walks> {
    (2u32..=5, 1u32..=5, 1usize..=9)
        .prop_flat_map(|(w, h, n)| {
            let agent = (0..w * h, proptest::collection::vec(0u8..5, 0..14));
            (Just((w, h)), proptest::collection::vec(agent, n))
        })
        .prop_filter_map("goals must be distinct", |((w, h), agents)| {
            let mut paths = Vec::new();
            for (start, steps) in agents {
                let (mut x, mut y) = (start % w, start / w);
                let mut p = vec![Cell(start)];
                for s in steps {
                    match s {
                        1 if x + 1 < w => x += 1,
                        2 if x > 0 => x -= 1,
                        3 if y + 1 < h => y += 1,
                        4 if y > 0 => y -= 1,
                        _ => {}
                    }
                    p.push(Cell(y * w + x));
                }
                paths.push(p);
            }
            let mut goals: Vec<Cell> = paths.iter().map(|p| *p.last().unwrap()).collect();
            goals.sort_unstable();
            goals.dedup();
            (goals.len() == paths.len()).then_some(Walks { cells: (w * h) as usize, paths })
        })
}

fn check(walks: &Walks, pools: &[rayon::ThreadPool]) -> Result<(), TestCaseError> {
    let paths = &walks.paths;
    let goals: Vec<Cell> = paths.iter().map(|p| *p.last().unwrap()).collect();
    let serial = all_conflicts(paths, &goals, walks.cells);
    prop_assert_eq!(&serial, &all_conflicts_pairwise(paths), "the serial sweep and the pairwise reference differ");
    let h = conflict_horizon(paths) as usize;
    let mut ks: Vec<usize> = (1..=12).collect();
    ks.extend([h, h + 1, 2 * h + 3, 64]);
    for (i, pool) in pools.iter().enumerate() {
        for &k in &ks {
            let ranges = window_ranges(paths, k);
            prop_assert_eq!(ranges.len(), k.max(1));
            prop_assert_eq!(ranges.first().map(|r| r.start), Some(0));
            prop_assert_eq!(ranges.last().map(|r| r.end), Some(h as u32));
            prop_assert!(ranges.windows(2).all(|r| r[0].end == r[1].start && r[0].start <= r[0].end));
            let mut counter = WindowCounter::new(walks.cells, &goals, k);
            let windowed = pool.install(|| counter.count(paths));
            prop_assert_eq!(&windowed, &serial, "{} windows on {} thread(s)", k, i + 1);
        }
    }
    Ok(())
}

#[test]
fn windowed_count_equals_the_serial_count() {
    let pools: Vec<rayon::ThreadPool> =
        (1..=3).map(|t| rayon::ThreadPoolBuilder::new().num_threads(t).build().expect("a pool")).collect();
    let mut runner = TestRunner::new(Config { cases: 1500, failure_persistence: None, ..Config::default() });
    let seen = std::cell::Cell::new((0usize, 0usize, 0usize));
    runner
        .run(&walks(), |w| {
            let goals: Vec<Cell> = w.paths.iter().map(|p| *p.last().unwrap()).collect();
            for c in all_conflicts(&w.paths, &goals, w.cells) {
                let (mut v, mut e, mut t) = seen.get();
                match c.kind {
                    ecbs_serial::ConflictKind::Vertex { .. } => v += 1,
                    ecbs_serial::ConflictKind::Edge { .. } => e += 1,
                    ecbs_serial::ConflictKind::Target { .. } => t += 1,
                }
                seen.set((v, e, t));
            }
            check(&w, &pools)
        })
        .unwrap();
    // The generator must exercise every kind of conflict.
    let (v, e, t) = seen.get();
    eprintln!("conflicts seen: {v} vertex, {e} edge, {t} target");
    assert!(v > 100 && e > 20 && t > 20, "vertex/edge/target conflicts seen: {v}/{e}/{t}");
}

#[test]
fn swaps_on_every_border() {
    // Two agents that swap at every step: each window border cuts an edge conflict, and
    // only the earliest (arriving at t = 1) may be reported.
    let a: Vec<Cell> = (0..10).map(|t| Cell(t % 2)).collect();
    let b: Vec<Cell> = (0..10).map(|t| Cell(1 - t % 2)).chain([Cell(2)]).collect();
    let paths = vec![a, b];
    let goals = vec![Cell(1), Cell(2)];
    let serial = all_conflicts(&paths, &goals, 3);
    assert_eq!(serial.len(), 1);
    assert_eq!(serial[0].t, 1);
    for k in 1..=15 {
        assert_eq!(WindowCounter::new(3, &goals, k).count(&paths), serial, "{k} windows");
    }
}

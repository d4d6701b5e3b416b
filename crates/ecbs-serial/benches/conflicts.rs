//! Micro-benchmarks of conflict detection (docs/design.md sections 2 and 4): the one-window
//! sweep, the same sweep split into 2 and 4 windows (called serially, to show the
//! splitting overhead PB-ECBS pays before any parallelism), the pairwise reference, and
//! the incremental count of one path against the rest through the CAT.
//!
//! Paths: 500 and 2000 agents' independent shortest paths (focal search, w = 1, no CAT)
//! on warehouse-20-40-10-2-2 when the benchmark data is present, else on a generated
//! 128x128 map with 20% obstacles, so the bench never needs the data.

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use ecbs_serial::conflict::{
    WindowScratch, all_conflicts, all_conflicts_pairwise, conflict_horizon, conflicts_in_window, conflicts_of,
    goal_owners, merge_windows,
};
use lowlevel::{Cat, ConstraintSet, FocalSearch, Query, build_all};
use mapf_core::generate::{random_agents, random_map};
use mapf_core::{Cell, Grid};
use std::hint::black_box;
use std::path::Path;
use std::time::Duration;

const SEED: u64 = 11;

/// The warehouse map from the benchmark folder, or a generated stand-in.
fn map() -> (String, Grid) {
    let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/benchmarks/maps/warehouse-20-40-10-2-2.map");
    if let Ok(grid) = mapf_core::movingai::read_map(&file) {
        return ("warehouse".into(), grid);
    }
    eprintln!("{} not found: using a generated 128x128 map", file.display());
    ("random128".into(), random_map(128, 128, 0.2, SEED).expect("valid map"))
}

/// Independent shortest paths of `k` random agents, and their goals.
fn paths(grid: &Grid, k: usize) -> (Vec<Vec<Cell>>, Vec<Cell>) {
    let (starts, goals) = random_agents(grid, k, SEED).expect("enough free cells");
    let dist = build_all(grid, &goals);
    let empty = Cat::new(grid.num_cells());
    let mut search = FocalSearch::new();
    let paths = (0..k)
        .map(|a| {
            let cons = ConstraintSet::new(goals[a], []);
            let q = Query {
                grid,
                dist: &dist[a],
                start: starts[a],
                goal: goals[a],
                constraints: &cons,
                cat: &empty,
                w: 1.0,
                budget: None,
                effort_cap: None,
                backstop: None,
                backstop_penalty: 0,
                greed: 0,
            };
            search.search(&q).expect("the largest component is connected").path
        })
        .collect();
    (paths, goals)
}

/// `conflicts_in_window` over `k` equal windows of `0..horizon`, one after another.
fn split_count(paths: &[Vec<Cell>], owner: &[u32], k: u32, scratch: &mut WindowScratch) -> usize {
    let h = conflict_horizon(paths);
    let parts: Vec<_> =
        (0..k).map(|i| conflicts_in_window(paths, owner, h * i / k..h * (i + 1) / k, scratch)).collect();
    merge_windows(parts).len()
}

fn conflict_detection(c: &mut Criterion) {
    let (map_name, grid) = map();
    let cells = grid.num_cells();
    let mut group = c.benchmark_group(format!("conflicts_{map_name}"));
    for k in [500, 2000] {
        let (paths, goals) = paths(&grid, k);
        let owner = goal_owners(cells, &goals);
        let h = conflict_horizon(&paths);
        let found = all_conflicts(&paths, &goals, cells);
        let path_cells: u64 = paths.iter().map(|p| p.len() as u64).sum();
        eprintln!("{map_name}, {k} agents: horizon {h}, {path_cells} path cells, {} conflicts", found.len());
        group.throughput(Throughput::Elements(path_cells));
        group.bench_function(BenchmarkId::new("all_conflicts", k), |b| {
            b.iter(|| black_box(all_conflicts(black_box(&paths), &goals, cells)))
        });
        let mut scratch = WindowScratch::default();
        for windows in [2, 4] {
            assert_eq!(split_count(&paths, &owner, windows, &mut scratch), found.len(), "windows disagree");
            group.bench_function(BenchmarkId::new(format!("windows_{windows}_serial"), k), |b| {
                b.iter(|| black_box(split_count(black_box(&paths), &owner, windows, &mut scratch)))
            });
        }
        // The O(n^2 T) reference is slow at 2000 agents: criterion's fewest samples.
        group.sample_size(10);
        group.bench_function(BenchmarkId::new("pairwise", k), |b| {
            b.iter(|| black_box(all_conflicts_pairwise(black_box(&paths))))
        });
        group.sample_size(20);

        // Incremental upkeep: one agent's path against the others, through a CAT that
        // holds them. `one_agent` is the pure query; `replace_and_count` also swaps the
        // agent's path out of and back into the CAT, as the expander does per child.
        let mut cat = Cat::new(cells);
        for p in &paths[1..] {
            cat.add_path(p);
        }
        group.throughput(Throughput::Elements(paths[0].len() as u64));
        group.bench_function(BenchmarkId::new("conflicts_of/one_agent", k), |b| {
            b.iter(|| black_box(conflicts_of(0, black_box(&paths[0]), &paths, &cat)))
        });
        cat.add_path(&paths[0]);
        let mut next = 0usize;
        group.throughput(Throughput::Elements(1));
        group.bench_function(BenchmarkId::new("conflicts_of/replace_and_count", k), |b| {
            b.iter(|| {
                let a = next % k;
                next += 1;
                cat.remove_path(&paths[a]);
                let n = conflicts_of(a as u32, &paths[a], &paths, &cat).len();
                cat.add_path(&paths[a]);
                black_box(n)
            })
        });
    }
    group.finish();
}

fn config() -> Criterion {
    Criterion::default().sample_size(20).measurement_time(Duration::from_secs(3)).warm_up_time(Duration::from_secs(1))
}

criterion_group! { name = benches; config = config(); targets = conflict_detection }
criterion_main!(benches);

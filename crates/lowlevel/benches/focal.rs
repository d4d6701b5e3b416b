//! Micro-benchmarks of the low level (docs/design.md section 6): one focal search on a
//! generated 64x64 map with 20% obstacles, alone and against a CAT of 200 other agents'
//! shortest paths (and those plus an agent standing on the goal, an unavoidable
//! conflict), at w = 1 and w = 2, with and without an effort cap; the CAT's
//! add/remove; and one BFS distance table. Throughput is reported per low-level
//! expansion (searches), per path cell (CAT) and per cell (BFS).

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use lowlevel::{Cat, ConstraintSet, DistTable, FocalSearch, Query, build_all};
use mapf_core::generate::{random_agents, random_map};
use mapf_core::{Cell, Grid};
use std::hint::black_box;
use std::time::Duration;

const SEED: u64 = 7;
const OTHERS: usize = 200;
/// The solver's default effort cap (`ecbs_serial::ecbs::DEFAULT_LL_EFFORT_CAP`; this
/// crate cannot depend on that one).
const EFFORT_CAP: u64 = 4096;

/// The map, one benched agent and the other agents' shortest paths. The benched agent is
/// the one whose own shortest path collides most with the others' (ties: the longer),
/// so that its search has conflicts to avoid.
struct Setup {
    grid: Grid,
    start: Cell,
    goal: Cell,
    dist: DistTable,
    others: Vec<Vec<Cell>>,
}

fn query<'a>(s: &'a Setup, cons: &'a ConstraintSet, cat: &'a Cat, w: f64, cap: Option<u64>) -> Query<'a> {
    Query {
        grid: &s.grid,
        dist: &s.dist,
        start: s.start,
        goal: s.goal,
        constraints: cons,
        cat,
        w,
        budget: None,
        effort_cap: cap,
        backstop: None,
        backstop_penalty: 0,
        greed: 0,
    }
}

/// Conflicts of `path` with the paths in `cat`, as the focal search counts them.
fn collisions(cat: &Cat, path: &[Cell]) -> u32 {
    let steps = path.iter().enumerate().map(|(t, &c)| {
        let edge = if t > 0 { cat.edge_count(path[t - 1], c, t as u32) } else { 0 };
        cat.vertex_count(c, t as u32) + edge
    });
    steps.sum()
}

fn setup() -> Setup {
    let grid = random_map(64, 64, 0.2, SEED).expect("valid map");
    let (starts, goals) = random_agents(&grid, OTHERS + 1, SEED).expect("enough free cells");
    let dist = build_all(&grid, &goals);
    let empty = Cat::new(grid.num_cells());
    let mut search = FocalSearch::new();
    let mut paths: Vec<Vec<Cell>> = (0..=OTHERS)
        .map(|a| {
            let cons = ConstraintSet::new(goals[a], []);
            let q = Query {
                grid: &grid,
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
    let mut all = Cat::new(grid.num_cells());
    paths.iter().for_each(|p| all.add_path(p));
    let score = |a: usize, all: &mut Cat| {
        all.remove_path(&paths[a]);
        let n = collisions(all, &paths[a]);
        all.add_path(&paths[a]);
        (n, paths[a].len(), std::cmp::Reverse(a))
    };
    let me = (0..=OTHERS).max_by_key(|&a| score(a, &mut all)).expect("agents");
    paths.remove(me);
    Setup { grid, start: starts[me], goal: goals[me], dist: dist[me].clone(), others: paths }
}

fn focal_search(c: &mut Criterion) {
    let s = setup();
    let cons = ConstraintSet::new(s.goal, []);
    let empty = Cat::new(s.grid.num_cells());
    let mut crowded = Cat::new(s.grid.num_cells());
    for p in &s.others {
        crowded.add_path(p);
    }
    let mut group = c.benchmark_group("focal_search");
    // One search object for every iteration: its arena, heaps and visited table stay
    // allocated, as in the solver.
    // The same plus one agent standing on the benched agent's goal: a conflict no path
    // can avoid, so without a cap the search exhausts every state within the bound.
    let mut blocked = crowded.clone();
    blocked.add_path(&[s.goal]);
    let mut search = FocalSearch::new();
    let shortest = search.search(&query(&s, &cons, &empty, 1.0, None)).expect("a path exists").path;
    for (cat_name, cat) in [("empty_cat", &empty), ("cat200", &crowded), ("cat200_goal_taken", &blocked)] {
        for w in [1.0, 2.0] {
            for (cap_name, cap) in [("nocap", None), ("cap4096", Some(EFFORT_CAP))] {
                let q = query(&s, &cons, cat, w, cap);
                let before = search.counters.expanded;
                let found = search.search(&q).expect("a path exists");
                let expanded = search.counters.expanded - before;
                eprintln!(
                    "focal_search/{cat_name}/w{w}/{cap_name}: {expanded} expansions, cost {}, lb {}, {} conflicts \
                     (shortest path: {} conflicts)",
                    found.cost,
                    found.lb,
                    found.conflicts,
                    collisions(cat, &shortest)
                );
                group.throughput(Throughput::Elements(expanded.max(1)));
                let id = BenchmarkId::new(format!("{cat_name}/w{w}"), cap_name);
                group.bench_function(id, |b| b.iter(|| black_box(search.search(black_box(&q)))));
            }
        }
    }
    group.finish();
}

fn cat_updates(c: &mut Criterion) {
    let s = setup();
    let cells: u64 = s.others.iter().map(|p| p.len() as u64).sum();
    let mut cat = Cat::new(s.grid.num_cells());
    let mut group = c.benchmark_group("cat");
    group.throughput(Throughput::Elements(cells));
    group.bench_function("add_remove_200_paths", |b| {
        b.iter(|| {
            for p in &s.others {
                cat.add_path(black_box(p));
            }
            for p in &s.others {
                cat.remove_path(black_box(p));
            }
        })
    });
    for p in &s.others {
        cat.add_path(p);
    }
    // One agent's path replaced, the expander's pattern (remove the old, add the new).
    let one = &s.others[0];
    group.throughput(Throughput::Elements(one.len() as u64));
    group.bench_function("replace_one_path_in_200", |b| {
        b.iter(|| {
            cat.remove_path(black_box(one));
            cat.add_path(black_box(one));
        })
    });
    group.finish();
}

fn bfs(c: &mut Criterion) {
    let s = setup();
    let mut group = c.benchmark_group("dist");
    group.throughput(Throughput::Elements(s.grid.num_cells() as u64));
    group.bench_function("bfs_64x64", |b| b.iter(|| black_box(DistTable::bfs(&s.grid, black_box(s.goal)))));
    group.finish();
}

fn config() -> Criterion {
    Criterion::default().sample_size(20).measurement_time(Duration::from_secs(3)).warm_up_time(Duration::from_secs(1))
}

criterion_group! { name = benches; config = config(); targets = focal_search, cat_updates, bfs }
criterion_main!(benches);

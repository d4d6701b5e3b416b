//! The MovingAI parsers on real benchmark files (docs/design.md section 1): the
//! files vendored in `data/benchmarks/` load with the counts of the benchmark's own
//! tables, and a missing one fails the test. The tests marked `#[ignore]` check the full
//! MovingAI set (game and city maps included, which the repository does not ship): run
//! them with `MAPF_BENCHMARKS=DIR cargo test -p mapf-core -- --ignored`.

use mapf_core::movingai::{
    LoadError, instance_from_scenario, load_instance, parse_map, read_map, read_scen, write_map,
};
use mapf_core::{Grid, InstanceError};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use test_support::{bench_path, benchmarks_dir, full_bench_path, full_benchmarks_dir};

#[test]
fn loads_random_32_32_20_scenario() {
    let map = bench_path("maps/random-32-32-20.map");
    let scen = bench_path("scens/random-32-32-20-random-1.scen");
    let i = load_instance(&map, &scen, 10).unwrap();
    assert_eq!(i.num_agents(), 10);
    assert_eq!(i.name, "random-32-32-20-random-1 (10 agents)");
    assert_eq!(i.map_file, "random-32-32-20.map");
    // first line: 7  random-32-32-20.map  32  32  5  16  31  24  31.31370850
    assert_eq!(i.grid.coords(i.starts[0]), (5, 16));
    assert_eq!(i.grid.coords(i.goals[0]), (31, 24));
    assert_eq!(read_scen(&scen).unwrap().entries[0].optlen, 31.3137085);
    assert!(load_instance(&map, &scen, 409).is_ok());
    let e = load_instance(&map, &scen, 410).unwrap_err();
    let too_many = InstanceError::TooManyAgents { requested: 410, available: 409 };
    assert!(matches!(&e, LoadError::Instance { error, .. } if *error == too_many), "{e}");
}

#[test]
fn loads_10000_agent_warehouse_scenario_with_absolute_map_path() {
    let map = bench_path("maps/warehouse-20-40-10-2-2.map");
    let scen = bench_path("scens/warehouse-20-40-10-2-2-10000agents-1.scen");
    let i = load_instance(&map, &scen, 5).unwrap();
    assert_eq!(i.num_agents(), 5);
    assert_eq!((i.grid.width(), i.grid.height()), (340, 164));
    assert_eq!(i.grid.coords(i.starts[0]), (176, 121));
    assert_eq!(i.grid.coords(i.goals[0]), (79, 54));
    let s = read_scen(&scen).unwrap();
    assert_eq!(s.len(), 10000);
    assert!(s.entries[0].map.starts_with('/'));
    assert_eq!((s.entries[1].bucket, s.entries[1].optlen), (1, 0.0));
}

#[test]
#[ignore = "needs the full MovingAI set: set MAPF_BENCHMARKS and pass --ignored"]
fn parses_shanghai_with_crlf() {
    let path = full_bench_path("maps/Shanghai_0_256.map");
    assert!(std::fs::read_to_string(&path).unwrap().contains("\r\n"), "expected CRLF");
    let g = read_map(&path).unwrap();
    assert_eq!((g.width(), g.height(), g.num_cells()), (256, 256, 48_708));
    assert_eq!(g.largest_component().len(), 48_697);
    assert_eq!(g.components().1, 7);
}

/// The files of `dir/sub` ending in `.ext`, sorted.
fn files(dir: &Path, sub: &str, ext: &str) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir.join(sub))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == ext))
        .collect();
    v.sort();
    v
}

/// Loads every scenario of `dir` in full, each on the map it names; returns how many.
fn every_scenario_loads_in_full(dir: &Path) -> usize {
    let scens = files(dir, "scens", "scen");
    let mut grids: std::collections::BTreeMap<String, Arc<Grid>> = Default::default();
    for path in &scens {
        let scen = read_scen(path).unwrap_or_else(|e| panic!("{e}"));
        let map = scen.entries[0].map_basename().to_string();
        let grid =
            grids.entry(map.clone()).or_insert_with(|| Arc::new(read_map(&dir.join("maps").join(&map)).unwrap()));
        let k = scen.len();
        let inst = instance_from_scenario(grid.clone(), &map, &scen, path, k).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(inst.num_agents(), k);
    }
    scens.len()
}

#[test]
fn every_vendored_scenario_loads_in_full() {
    let n = every_scenario_loads_in_full(&benchmarks_dir());
    assert!(n >= 7, "{n} vendored scenario files (data/benchmarks/README.md lists 7)");
}

#[test]
#[ignore = "needs the full MovingAI set: set MAPF_BENCHMARKS and pass --ignored"]
fn every_benchmark_scenario_loads_in_full() {
    let n = every_scenario_loads_in_full(&full_benchmarks_dir());
    assert!(n >= 1000, "{n} scenario files");
}

/// The free-cell counts of the benchmark README's table.
const FREE_CELLS: [(&str, u32, u32, usize); 35] = [
    ("orz201d", 47, 45, 745),
    ("random-32-32-20", 32, 32, 819),
    ("warehouse-20-40-10-2-2", 340, 164, 38_756),
    ("Shanghai_0_256", 256, 256, 48_708),
    ("empty-8-8", 8, 8, 64),
    ("empty-16-16", 16, 16, 256),
    ("empty-32-32", 32, 32, 1_024),
    ("empty-48-48", 48, 48, 2_304),
    ("random-32-32-10", 32, 32, 922),
    ("random-64-64-10", 64, 64, 3_687),
    ("random-64-64-20", 64, 64, 3_270),
    ("room-32-32-4", 32, 32, 682),
    ("room-64-64-8", 64, 64, 3_232),
    ("room-64-64-16", 64, 64, 3_646),
    ("maze-32-32-2", 32, 32, 666),
    ("maze-32-32-4", 32, 32, 790),
    ("den312d", 65, 81, 2_445),
    ("den520d", 256, 257, 28_178),
    ("lak303d", 194, 194, 14_784),
    ("ost003d", 194, 194, 13_214),
    ("brc202d", 530, 481, 43_151),
    ("warehouse-10-20-10-2-1", 161, 63, 5_699),
    ("warehouse-10-20-10-2-2", 170, 84, 9_776),
    ("warehouse-20-40-10-2-1", 321, 123, 22_599),
    ("Berlin_1_256", 256, 256, 47_540),
    ("Boston_0_256", 256, 256, 47_768),
    ("Paris_1_256", 256, 256, 47_240),
    ("maze-128-128-1", 128, 128, 8_191),
    ("maze-128-128-2", 128, 128, 10_858),
    ("maze-128-128-10", 128, 128, 14_818),
    ("ht_chantry", 162, 141, 7_461),
    ("ht_mansion_n", 133, 270, 8_959),
    ("lt_gallowstemplar_n", 251, 180, 10_021),
    ("w_woundedcoast", 642, 578, 34_020),
    ("orz900d", 1491, 656, 96_603),
];

/// Parses every map of `dir`, checks the sizes and free-cell counts of those in
/// [`FREE_CELLS`] and the write/parse round trip; returns the maps' names.
fn every_map_parses_with_the_readme_counts(dir: &Path) -> Vec<String> {
    let names = files(dir, "maps", "map");
    assert!(!names.is_empty());
    let mut stems = Vec::new();
    for path in &names {
        let g = read_map(path).unwrap_or_else(|e| panic!("{e}"));
        let stem = path.file_stem().unwrap().to_string_lossy().into_owned();
        if let Some(&(_, w, h, free)) = FREE_CELLS.iter().find(|r| r.0 == stem) {
            assert_eq!((g.width(), g.height(), g.num_cells()), (w, h, free), "{stem}");
        }
        assert_eq!(parse_map(&write_map(&g)).unwrap(), g, "{stem} round trip");
        stems.push(stem);
    }
    stems
}

#[test]
fn every_vendored_map_parses_with_the_readme_counts() {
    for stem in every_map_parses_with_the_readme_counts(&benchmarks_dir()) {
        assert!(FREE_CELLS.iter().any(|r| r.0 == stem), "{stem}: a vendored map without a row in FREE_CELLS");
    }
}

#[test]
#[ignore = "needs the full MovingAI set: set MAPF_BENCHMARKS and pass --ignored"]
fn every_benchmark_map_parses_with_the_readme_counts() {
    let dir = full_benchmarks_dir();
    every_map_parses_with_the_readme_counts(&dir);
    for (name, ..) in FREE_CELLS {
        assert!(dir.join(format!("maps/{name}.map")).is_file(), "{name}.map is missing");
    }
}

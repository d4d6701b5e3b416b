//! Serial ECBS on real MovingAI instances (docs/design.md section 2): each one solved
//! with w = 2 within an expansion cap, validated, and `SOC <= 2 * LB`. The files are the
//! ones vendored in `data/benchmarks/`; a missing file fails the test. The game map
//! (den312d) is not shipped: its test is `#[ignore]`d and reads the full MovingAI set
//! named by `MAPF_BENCHMARKS`.

use ecbs_serial::{Ecbs, EcbsConfig};
use mapf_core::movingai::load_instance;
use mapf_core::validate::validate;
use mapf_core::{Budget, Outcome, Solver};
use std::path::Path;
use test_support::{bench_path, full_bench_path};

/// High-level expansion cap of every run (the instances below need fewer than 20).
const CAP: u64 = 2_000;

/// Solves the first `k` agents of `scens/{scen}.scen` on `maps/{map}.map` with ECBS at
/// w = 2 and checks the result.
fn check(map: &str, scen: &str, k: usize) {
    let (map_path, scen_path) = (bench_path(&format!("maps/{map}.map")), bench_path(&format!("scens/{scen}.scen")));
    check_files(&map_path, &scen_path, k);
}

/// [`check`] on files given by path.
fn check_files(map_path: &Path, scen_path: &Path, k: usize) {
    let scen = scen_path.display();
    let inst = load_instance(map_path, scen_path, k).unwrap_or_else(|e| panic!("{scen}: {e}"));
    assert_eq!(inst.num_agents(), k);
    let config = EcbsConfig { w: 2.0, ..EcbsConfig::default() };
    let report = Ecbs::new(config).solve(&inst, &Budget::unlimited().with_expansions(CAP));
    let s = &report.stats;
    let Outcome::Solved(sol) = &report.outcome else {
        panic!("{}: not solved within {CAP} expansions: {:?} ({} expanded)", inst.name, report.outcome, s.hl_expanded);
    };
    let violations = validate(&inst, sol);
    assert!(violations.is_empty(), "{}: {} violations, first {}", inst.name, violations.len(), violations[0]);
    let (soc, lb) = (sol.soc(&inst.goals).unwrap(), s.lb.expect("a solved run has a lower bound"));
    assert_eq!(s.soc, Some(soc));
    assert!(lb <= soc && soc <= 2 * lb, "{}: SOC {soc}, LB {lb}", inst.name);
    let root_ms = s.phase_ms.root.expect("the root's time is reported");
    assert!((0.0..=s.runtime_ms).contains(&root_ms), "{}: root {root_ms} ms of {} ms", inst.name, s.runtime_ms);
    eprintln!("{}: SOC {soc}, LB {lb}, {} HL expansions, {} LL expansions", inst.name, s.hl_expanded, s.ll_expanded);
}

#[test]
fn random_32_32_20_with_100_agents() {
    check("random-32-32-20", "random-32-32-20-random-1", 100);
}

#[test]
fn empty_16_16_with_60_agents() {
    check("empty-16-16", "empty-16-16-even-1", 60);
}

#[test]
fn maze_32_32_4_with_30_agents() {
    check("maze-32-32-4", "maze-32-32-4-random-1", 30);
}

#[test]
fn room_32_32_4_with_50_agents() {
    check("room-32-32-4", "room-32-32-4-random-1", 50);
}

#[test]
#[ignore = "needs the full MovingAI set: set MAPF_BENCHMARKS and pass --ignored"]
fn den312d_with_100_agents() {
    check_files(&full_bench_path("maps/den312d.map"), &full_bench_path("scens/den312d-random-1.scen"), 100);
}

#[test]
fn warehouse_10_20_10_2_1_with_100_agents() {
    check("warehouse-10-20-10-2-1", "warehouse-10-20-10-2-1-random-1", 100);
}

#[test]
#[should_panic(expected = "is missing")]
fn missing_data_fails_rather_than_skips() {
    check("no-such-map", "no-such-scen", 1);
}

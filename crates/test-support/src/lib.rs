//! Helpers for the workspace's tests, in one dev-only crate: the paths of the vendored
//! benchmark files (`data/benchmarks/`), the exact reference solver used as an oracle
//! (`reference`, docs/design.md section 1), random tiny instances for property tests
//! (`tiny`), the check every solved report must pass (`check_solved`) and the check of
//! an outcome against the exact optimum (`optimum`, `check_against_optimum`).
//!
//! No crate depends on this one outside `[dev-dependencies]`.

pub mod reference;
pub mod tiny;

use mapf_core::validate::validate;
use mapf_core::{Instance, Outcome, SolveReport};
use std::path::{Path, PathBuf};

/// The environment variable that names a folder with the full MovingAI benchmark set
/// (`maps/` and `scens/`), read by the tests marked `#[ignore]` that need files the
/// repository does not ship.
pub const FULL_SET_VAR: &str = "MAPF_BENCHMARKS";

/// The repository's root (this crate lives in `crates/test-support`).
pub fn repo_root() -> PathBuf {
    let here = Path::new(env!("CARGO_MANIFEST_DIR"));
    here.parent().and_then(Path::parent).unwrap_or(here).to_path_buf()
}

/// `data/benchmarks/`, the MovingAI files vendored for the tests. Panics when its
/// `maps/` or `scens/` folder is missing: a test never passes by skipping.
pub fn benchmarks_dir() -> PathBuf {
    let dir = repo_root().join("data").join("benchmarks");
    for sub in ["maps", "scens"] {
        assert!(
            dir.join(sub).is_dir(),
            "the vendored benchmark folder {} is missing (see data/benchmarks/README.md)",
            dir.join(sub).display()
        );
    }
    dir
}

/// The path of a vendored benchmark file, `rel` relative to `data/benchmarks/` (for
/// instance `maps/random-32-32-20.map`). Panics, naming the file, when it is missing.
pub fn bench_path(rel: &str) -> PathBuf {
    let path = benchmarks_dir().join(rel);
    assert!(
        path.is_file(),
        "vendored benchmark file {} is missing: data/benchmarks/README.md lists the files the tests need",
        path.display()
    );
    path
}

/// The folder of the full MovingAI set named by `MAPF_BENCHMARKS`. Panics with the
/// reason when the variable is unset or the folder lacks `maps/` and `scens/`. Only the
/// `#[ignore]`d tests call it (`cargo test -- --ignored` with the variable set).
pub fn full_benchmarks_dir() -> PathBuf {
    let dir = std::env::var_os(FULL_SET_VAR).unwrap_or_else(|| {
        panic!("this test needs the full MovingAI benchmark set: set {FULL_SET_VAR} to a folder with maps/ and scens/")
    });
    let dir = PathBuf::from(dir);
    assert!(
        dir.join("maps").is_dir() && dir.join("scens").is_dir(),
        "{FULL_SET_VAR}={}: the folder should hold the MovingAI maps/ and scens/ folders",
        dir.display()
    );
    dir
}

/// A file of the full set, `rel` relative to [`full_benchmarks_dir`]; panics when it is
/// missing.
pub fn full_bench_path(rel: &str) -> PathBuf {
    let path = full_benchmarks_dir().join(rel);
    assert!(path.is_file(), "{} is missing from the {FULL_SET_VAR} folder", path.display());
    path
}

/// Checks a solved report: a valid plan, `stats.soc` equal to the plan's SOC, and
/// `LB <= SOC <= w * LB`. Returns `(soc, lb)`, or why the report fails.
pub fn check_solved(inst: &Instance, w: f64, r: &SolveReport) -> Result<(u64, u64), String> {
    let Outcome::Solved(sol) = &r.outcome else { return Err(format!("not solved: {:?}", r.outcome)) };
    let v = validate(inst, sol);
    if !v.is_empty() {
        return Err(format!("{} violations, first {}", v.len(), v[0]));
    }
    let soc = sol.soc(&inst.goals).ok_or("paths do not end on their goals")?;
    let lb = r.stats.lb.ok_or("no LB")?;
    if r.stats.soc != Some(soc) || lb > soc || soc as f64 > w * lb as f64 + 1e-9 {
        return Err(format!("SOC {soc} (stats {:?}), LB {lb}, w {w}", r.stats.soc));
    }
    Ok((soc, lb))
}

/// The optimal SOC of `inst` by the exact solver (`None`: it is infeasible), or why the
/// solver did not finish.
pub fn optimum(inst: &Instance) -> Result<Option<u64>, String> {
    let exact = mapf_core::Solver::solve(&mut reference::ExactSolver, inst, &mapf_core::Budget::unlimited());
    match &exact.outcome {
        Outcome::Solved(_) => Ok(exact.stats.soc),
        Outcome::Infeasible(_) => Ok(None),
        other => Err(format!("the exact solver did not finish: {other:?}")),
    }
}

/// Checks the outcome of a bounded-suboptimal run with bound `w` and lower bound `lb`
/// against the optimum `opt` ([`optimum`]): a plan must be valid with `LB <= OPT`,
/// `SOC <= w * LB` and `SOC <= w * OPT`; an infeasible instance must get no plan and a
/// solvable one no `Infeasible`. An expansion cap is not a failure.
pub fn check_against_optimum(
    inst: &Instance,
    w: f64,
    outcome: &Outcome,
    lb: Option<u64>,
    opt: Option<u64>,
) -> Result<(), String> {
    match (outcome, opt) {
        (Outcome::Solved(sol), Some(opt)) => {
            let violations = validate(inst, sol);
            if !violations.is_empty() {
                let shown: Vec<String> = violations.iter().map(ToString::to_string).collect();
                return Err(format!("invalid plan: {}; paths {:?}", shown.join("; "), sol.paths));
            }
            let soc = sol.soc(&inst.goals).ok_or("paths do not end on their goals")?;
            let lb = lb.ok_or("solved without a lower bound")?;
            let within = |x: u64| (soc as f64) <= w * x as f64 + 1e-9;
            if lb > opt || !within(lb) || !within(opt) {
                return Err(format!("SOC {soc}, LB {lb}, OPT {opt}: a bound is broken"));
            }
            Ok(())
        }
        (Outcome::Solved(sol), None) => Err(format!("a plan {:?} of an infeasible instance", sol.paths)),
        (Outcome::Infeasible(why), Some(opt)) => Err(format!("Infeasible ({why:?}) but OPT is {opt}")),
        (Outcome::Infeasible(_) | Outcome::ResourceLimit(mapf_core::Limit::Expansions), _) => Ok(()),
        (other, _) => Err(format!("unexpected outcome {other:?}")),
    }
}

/// A proptest runner of `cases` cases from a fresh random seed, that keeps no failure
/// file and shrinks a failure at most 100 times.
pub fn fresh_runner(cases: u32) -> proptest::test_runner::TestRunner {
    use proptest::test_runner::{Config, RngSeed, TestRunner};
    TestRunner::new(Config {
        cases,
        failure_persistence: None,
        max_shrink_iters: 100,
        rng_seed: RngSeed::Random,
        ..Config::default()
    })
}

/// A proptest runner of `cases` cases from the fixed seed `seed`: the same cases on every
/// run, for a property whose tally is checked against thresholds that a small fresh
/// sample would miss now and then. No failure file, at most 100 shrinks.
pub fn seeded_runner(cases: u32, seed: u64) -> proptest::test_runner::TestRunner {
    use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};
    let config = Config { cases, failure_persistence: None, max_shrink_iters: 100, ..Config::default() };
    let mut bytes = [0u8; 32];
    bytes[..8].copy_from_slice(&seed.to_le_bytes());
    TestRunner::new_with_rng(config, TestRng::from_seed(RngAlgorithm::ChaCha, &bytes))
}

/// The end of a property test that tallies what it saw: prints the tally under `what`,
/// then fails the test if the property failed.
pub fn settle<T: std::fmt::Debug, E: std::fmt::Display>(what: &str, tally: &T, result: Result<(), E>) {
    eprintln!("{what}: {tally:#?}");
    if let Err(e) = result {
        panic!("{e}");
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_vendored_files_the_tests_name_are_there() {
        for rel in ["maps/random-32-32-20.map", "scens/random-32-32-20-random-1.scen"] {
            assert!(bench_path(rel).is_file());
        }
    }

    #[test]
    #[should_panic(expected = "is missing")]
    fn a_missing_file_fails_the_test() {
        bench_path("maps/no-such-map.map");
    }
}

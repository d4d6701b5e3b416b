//! Helpers for the workspace's tests, in one dev-only crate: the paths of the vendored
//! benchmark files (`data/benchmarks/`), the exact reference solver used as an oracle
//! (`reference`, docs/design.md section 1), random tiny instances for property tests
//! (`tiny`) and the check every solved report must pass (`check_solved`).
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

//! The improvement after the search on PB-ECBS's plan for the first K agents of
//! warehouse-20-40-10-2-2-10000agents-1 (w = 2, 2 threads): the plan is found once (and
//! kept in `target/improvebench-K.json` for the next run), then improved for the given
//! time at each thread count, interleaved per repetition in the same process so that
//! background load hits all alike. Every improved plan is validated.
//!
//! ```text
//! cargo run --release -p pb-ecbs --example improvebench -- [--agents K] [--threads 1,2]
//!     [--seconds S] [--reps N] [--group G]
//! ```

#![allow(clippy::print_stdout)]

use lowlevel::improve::{Limits, Replanning, Setting, improve};
use mapf_core::movingai::load_instance;
use mapf_core::validate::validate;
use mapf_core::{Budget, Cell, Solution, Solver};
use pb_ecbs::{PbConfig, PbEcbs};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

fn main() {
    if let Err(e) = run() {
        eprintln!("improvebench: {e}");
        std::process::exit(2);
    }
}

fn run() -> Result<(), String> {
    let (mut agents, mut threads, mut seconds, mut reps, mut group) = (4000usize, vec![1usize, 2], 15.0f64, 1usize, 8);
    let mut it = std::env::args().skip(1);
    while let Some(flag) = it.next() {
        let value = it.next().ok_or(format!("{flag} needs a value"))?;
        let bad = |e: &dyn std::fmt::Display| format!("{flag} {value}: {e}");
        match flag.as_str() {
            "--agents" => agents = value.parse().map_err(|e| bad(&e))?,
            "--threads" => {
                threads = value.split(',').map(|t| t.parse::<usize>()).collect::<Result<_, _>>().map_err(|e| bad(&e))?
            }
            "--seconds" => seconds = value.parse().map_err(|e| bad(&e))?,
            "--reps" => reps = value.parse().map_err(|e| bad(&e))?,
            "--group" => group = value.parse().map_err(|e| bad(&e))?,
            _ => return Err(format!("unknown flag {flag}")),
        }
    }
    if threads.contains(&0) || group == 0 || !(seconds.is_finite() && seconds > 0.0) {
        return Err("--threads and --group must be at least 1, --seconds above 0".into());
    }
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let bench = root.join("../shared/benchmarks");
    let (map, scen) =
        (bench.join("maps/warehouse-20-40-10-2-2.map"), bench.join("scens/warehouse-20-40-10-2-2-10000agents-1.scen"));
    if !map.exists() || !scen.exists() {
        println!("skipped: {} or {} is missing", map.display(), scen.display());
        return Ok(());
    }
    let inst = load_instance(&map, &scen, agents).map_err(|e| e.to_string())?;
    let cache: PathBuf = root.join(format!("target/improvebench-{agents}.json"));
    let plan: Vec<Vec<Cell>> = match std::fs::read_to_string(&cache).ok().and_then(|s| serde_json::from_str(&s).ok()) {
        Some(p) => p,
        None => {
            let t = Instant::now();
            let report = PbEcbs::new(PbConfig { threads: 2, ..PbConfig::default() }).solve(&inst, &Budget::unlimited());
            let sol = report.outcome.solution().ok_or(format!("PB-ECBS ended {:?}", report.stats.status))?;
            println!("PB-ECBS (2 threads): {:.2} s", t.elapsed().as_secs_f64());
            let paths = sol.clone().trimmed(&inst.goals).paths;
            std::fs::write(&cache, serde_json::to_string(&paths).map_err(|e| e.to_string())?)
                .map_err(|e| format!("{}: {e}", cache.display()))?;
            paths
        }
    };
    if !validate(&inst, &Solution::new(plan.clone())).is_empty() {
        return Err(format!("{} holds no valid plan of {agents} agents: delete it", cache.display()));
    }
    let dist = lowlevel::build_all(&inst.grid, &inst.goals);
    let lb: u64 = (0..agents).map(|a| dist[a].get(inst.starts[a]) as u64).sum();
    let soc = |paths: &[Vec<Cell>]| paths.iter().map(|p| p.len() as u64 - 1).sum::<u64>();
    println!(
        "{agents} agents, LB {lb}, the search's SOC {} ({:.4}); {seconds} s, group {group}",
        soc(&plan),
        soc(&plan) as f64 / lb as f64
    );
    println!("rep threads      SOC  SOC/LB  tried   kept clashed  tried/s  exp/try");
    let setting = Setting { grid: &inst.grid, dist: &dist, starts: &inst.starts, goals: &inst.goals };
    for rep in 0..reps {
        for &n in &threads {
            let mut paths = plan.clone();
            let budget = Budget::unlimited().with_time_limit(Duration::from_secs_f64(seconds));
            let limits = Limits { budget, max_tries: None };
            let t = Instant::now();
            let f = improve(setting, &mut paths, Replanning { group, threads: n, seed: rep as u64 }, &limits);
            let secs = t.elapsed().as_secs_f64();
            let after = soc(&paths);
            let valid = validate(&inst, &Solution::new(paths)).is_empty();
            println!(
                "{rep:>3} {n:>7} {after:>8} {:>7.4} {:>6} {:>6} {:>7} {:>8.0} {:>8.0}{}",
                after as f64 / lb as f64,
                f.tried,
                f.kept,
                f.clashed,
                f.tried as f64 / secs,
                f.expanded as f64 / f.tried.max(1) as f64,
                if valid { "" } else { "  INVALID" }
            );
            if !valid {
                return Err("an improved plan failed validation".into());
            }
        }
    }
    Ok(())
}

//! PB-ECBS benchmark (design.md sections 4-6; Guo and Yu, Alg. 2, large instances):
//! serial ECBS with bypass against PB-ECBS at 1 and 2 threads on the same instances, in
//! the same process, interleaved per repetition so background load hits all alike.
//! Every solution is validated. Stands in for an xtask subcommand until xtask is free.
//!
//! ```text
//! cargo run --release -p pb-ecbs --example pbbench -- [--reps N] [--limit SECS]
//!     [--suite warehouse|shanghai|all] [--agents 1000,2000] [--solvers ecbs,pb1,pb2]
//!     [--alpha A] [--min-yield Y] [--windows K] [--batch B] [--root-cap C|none] [--root-batch R] [--ll-cap C|none] [--w W]
//!     [--greed K (PB-ECBS's low-level FOCAL order)] [--ecbs-greed K (serial ECBS's)] [--root-order index|shortest]
//!     [--scen N (warehouse scenario 10000agents-N, Shanghai seed N-1)]
//! ```

#![allow(clippy::print_stdout)]

use ecbs_serial::{Ecbs, EcbsConfig};
use mapf_core::generate::random_instance;
use mapf_core::movingai::{instance_from_scenario, read_map, read_scen};
use mapf_core::validate::validate;
use mapf_core::{Budget, Instance, Outcome, SolveReport, Solver, Stats};
use pb_ecbs::{
    DEFAULT_ALPHA, DEFAULT_BATCH, DEFAULT_GREED, DEFAULT_MIN_YIELD, DEFAULT_ROOT_BATCH, DEFAULT_ROOT_EFFORT_CAP,
    DEFAULT_ROOT_ORDER, PbConfig, PbEcbs, RootOrder,
};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Duration;

struct Args {
    reps: usize,
    limit: f64,
    suite: String,
    agents: Option<Vec<usize>>,
    solvers: Vec<String>,
    alpha: usize,
    min_yield: f64,
    windows: Option<usize>,
    batch: usize,
    root_cap: Option<u64>,
    root_batch: usize,
    ll_cap: Option<u64>,
    scen: u32,
    w: f64,
    greed: u32,
    ecbs_greed: u32,
    root_order: RootOrder,
}

fn parse_args() -> Result<Args, String> {
    let mut a = Args {
        reps: 2,
        limit: 60.0,
        suite: "all".into(),
        agents: None,
        solvers: vec!["ecbs".into(), "pb1".into(), "pb2".into()],
        alpha: DEFAULT_ALPHA,
        min_yield: DEFAULT_MIN_YIELD,
        windows: None,
        batch: DEFAULT_BATCH,
        root_cap: DEFAULT_ROOT_EFFORT_CAP,
        root_batch: DEFAULT_ROOT_BATCH,
        ll_cap: EcbsConfig::default().ll_effort_cap,
        scen: 1,
        w: 2.0,
        greed: DEFAULT_GREED,
        ecbs_greed: EcbsConfig::default().ll_greed,
        root_order: DEFAULT_ROOT_ORDER,
    };
    let mut it = std::env::args().skip(1);
    while let Some(flag) = it.next() {
        let mut value = || it.next().ok_or(format!("{flag} needs a value"));
        let bad = |e: String| format!("bad value for {flag}: {e}");
        match flag.as_str() {
            "--reps" => a.reps = value()?.parse().map_err(|e| bad(format!("{e}")))?,
            "--limit" => a.limit = value()?.parse().map_err(|e| bad(format!("{e}")))?,
            "--suite" => a.suite = value()?,
            "--agents" => {
                let v = value()?;
                let ks: Result<Vec<usize>, _> = v.split(',').map(str::parse).collect();
                a.agents = Some(ks.map_err(|e| bad(format!("{e}")))?);
            }
            "--solvers" => a.solvers = value()?.split(',').map(String::from).collect(),
            "--alpha" => a.alpha = value()?.parse().map_err(|e| bad(format!("{e}")))?,
            "--min-yield" => a.min_yield = value()?.parse().map_err(|e| bad(format!("{e}")))?,
            "--windows" => a.windows = Some(value()?.parse().map_err(|e| bad(format!("{e}")))?),
            "--batch" => a.batch = value()?.parse().map_err(|e| bad(format!("{e}")))?,
            "--root-cap" => {
                let v = value()?;
                a.root_cap = if v == "none" { None } else { Some(v.parse().map_err(|e| bad(format!("{e}")))?) };
            }
            "--ll-cap" => {
                let v = value()?;
                a.ll_cap = if v == "none" { None } else { Some(v.parse().map_err(|e| bad(format!("{e}")))?) };
            }
            "--root-batch" => a.root_batch = value()?.parse().map_err(|e| bad(format!("{e}")))?,
            "--scen" => a.scen = value()?.parse().map_err(|e| bad(format!("{e}")))?,
            "--w" => a.w = value()?.parse().map_err(|e| bad(format!("{e}")))?,
            "--greed" => a.greed = value()?.parse().map_err(|e| bad(format!("{e}")))?,
            "--ecbs-greed" => a.ecbs_greed = value()?.parse().map_err(|e| bad(format!("{e}")))?,
            "--root-order" => {
                let v = value()?;
                a.root_order = RootOrder::parse(&v).ok_or_else(|| bad(format!("{v} (index or shortest)")))?;
            }
            other => return Err(format!("unknown flag {other}")),
        }
    }
    Ok(a)
}

fn benchmarks() -> PathBuf {
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../../shared/benchmarks"))
}

/// The instances of the suite, built lazily one at a time (they are large).
fn instances(args: &Args) -> Result<Vec<Box<dyn Fn() -> Instance>>, String> {
    let dir = benchmarks();
    let mut out: Vec<Box<dyn Fn() -> Instance>> = Vec::new();
    if args.suite == "warehouse" || args.suite == "all" {
        let map = dir.join("maps/warehouse-20-40-10-2-2.map");
        let scen_path = dir.join(format!("scens/warehouse-20-40-10-2-2-10000agents-{}.scen", args.scen));
        let grid = Arc::new(read_map(&map).map_err(|e| e.to_string())?);
        let scen = Arc::new(read_scen(&scen_path).map_err(|e| e.to_string())?);
        for &k in args.agents.as_deref().unwrap_or(&[1000, 2000, 4000]) {
            let (grid, scen, scen_path) = (grid.clone(), scen.clone(), scen_path.clone());
            out.push(Box::new(move || {
                instance_from_scenario(grid.clone(), "warehouse-20-40-10-2-2.map", &scen, &scen_path, k)
                    .expect("the scenario holds 10000 agents")
            }));
        }
    }
    if args.suite == "shanghai" || args.suite == "all" {
        let map = dir.join("maps/Shanghai_0_256.map");
        let grid = Arc::new(read_map(&map).map_err(|e| e.to_string())?);
        for &k in args.agents.as_deref().unwrap_or(&[1000, 2000, 3000]) {
            let (grid, seed) = (grid.clone(), u64::from(args.scen) - 1);
            out.push(Box::new(move || {
                random_instance(grid.clone(), "Shanghai_0_256.map", k, seed).expect("the map has room for the agents")
            }));
        }
    }
    Ok(out)
}

/// Runs solver `name`; returns its report and, for PB-ECBS, its phase counters.
fn solve_with(name: &str, args: &Args, inst: &Instance, budget: &Budget) -> Result<(SolveReport, String), String> {
    let ecbs = EcbsConfig { w: args.w, ll_effort_cap: args.ll_cap, ..EcbsConfig::default() };
    if name == "ecbs" {
        let ecbs = EcbsConfig { ll_greed: args.ecbs_greed, ..ecbs };
        return Ok((Ecbs::new(ecbs).solve(inst, budget), String::new()));
    }
    let ecbs = EcbsConfig { ll_greed: args.greed, ..ecbs };
    let threads: usize = name
        .strip_prefix("pb")
        .and_then(|t| t.parse().ok())
        .ok_or(format!("unknown solver {name} (ecbs, pb1, pb2, ...)"))?;
    let config = PbConfig {
        ecbs,
        threads,
        alpha: args.alpha,
        min_yield: args.min_yield,
        windows: args.windows,
        batch: args.batch,
        root_effort_cap: args.root_cap,
        root_batch: args.root_batch,
        root_order: args.root_order,
    };
    let mut pb = PbEcbs::new(config);
    let report = pb.solve(inst, budget);
    let c = pb.last_counters().map_or(String::new(), |c| {
        format!(
            "accept-ms {:.0} first-phase {}/{} phases {} skipped {} rounds {} searches {} accepted {} over-bound {} not-better {} resolved {} root-LL {} bypass-LL {}",
            report.stats.phase_ms.get("bypass_accept").copied().unwrap_or(0.0),
            c.first_phase_accepted,
            c.first_phase_searches,
            c.phases,
            c.skipped,
            c.rounds,
            c.searches,
            c.accepted,
            c.over_bound,
            c.not_better,
            c.conflicts_resolved,
            c.root_ll_expanded,
            c.bypass_ll_expanded
        )
    });
    Ok((report, c))
}

struct Row {
    time_s: f64,
    solved: bool,
    ratio: Option<f64>,
    hl: u64,
}

fn phase(s: &Stats, key: &str) -> f64 {
    s.phase_ms.get(key).copied().unwrap_or(0.0)
}

/// CPU time of this process so far (user + system, from `/proc/self/stat`), in
/// seconds; `None` where that file does not exist. Comparing it with the wall time
/// shows how much parallelism a run really got on a shared machine.
fn cpu_seconds() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    // Fields after the command name (which is in parentheses and may hold spaces).
    let rest = stat.rsplit_once(')')?.1;
    let f: Vec<&str> = rest.split_whitespace().collect();
    let ticks: f64 = f.get(11)?.parse::<f64>().ok()? + f.get(12)?.parse::<f64>().ok()?;
    Some(ticks / 100.0)
}

fn run_one(inst: &Instance, name: &str, args: &Args) -> Result<Row, String> {
    let budget = Budget::unlimited().with_time_limit(Duration::from_secs_f64(args.limit));
    let cpu0 = cpu_seconds();
    let (report, counters) = solve_with(name, args, inst, &budget)?;
    let cpu = match (cpu0, cpu_seconds()) {
        (Some(a), Some(b)) => format!("{:.2}", b - a),
        _ => "-".into(),
    };
    let s = &report.stats;
    let (valid, ratio) = match &report.outcome {
        Outcome::Solved(sol) => {
            let violations = validate(inst, sol);
            let soc = sol.soc(&inst.goals).expect("a solution ends on the goals");
            let lb = s.lb.expect("a solved run reports LB");
            if !violations.is_empty() || soc > (args.w * lb as f64).floor() as u64 || s.soc != Some(soc) {
                return Err(format!(
                    "{name} on {}: INVALID ({} violations, SOC {soc}, LB {lb})",
                    inst.name,
                    violations.len()
                ));
            }
            ("valid", Some(soc as f64 / lb as f64))
        }
        _ => ("-", None),
    };
    println!(
        "{:<44} {:>5} {:<5} {:>2} {:<10} {:>8.2} {:>8} {:>7} {:>8} {:>9.0} {:>9.0} {:>8.0} {:>8.0} {:>11} {:>6} {:>7} {valid} {counters}",
        inst.name,
        inst.num_agents(),
        name,
        s.threads,
        s.status.map_or("-".into(), |x| x.to_string()),
        s.runtime_ms / 1e3,
        ratio.map_or("-".into(), |r| format!("{r:.4}")),
        s.hl_expanded,
        s.bypasses,
        phase(s, "bypass"),
        phase(s, "counting"),
        phase(s, "root"),
        phase(s, "distances"),
        s.ll_expanded,
        s.root_conflicts,
        cpu,
    );
    Ok(Row { time_s: s.runtime_ms / 1e3, solved: ratio.is_some(), ratio, hl: s.hl_expanded })
}

fn main() {
    let args = match parse_args() {
        Ok(a) => a,
        Err(e) => {
            eprintln!("pbbench: {e}");
            std::process::exit(2);
        }
    };
    if !benchmarks().join("maps").is_dir() {
        eprintln!("pbbench: skipped: {} is absent", benchmarks().display());
        return;
    }
    let list = match instances(&args) {
        Ok(l) => l,
        Err(e) => {
            eprintln!("pbbench: {e}");
            std::process::exit(2);
        }
    };
    println!(
        "w = {}, alpha = {}, windows = {:?}, limit {} s, {} repetitions; times in s, phases in ms",
        args.w, args.alpha, args.windows, args.limit, args.reps
    );
    println!(
        "{:<44} {:>5} {:<5} {:>2} {:<10} {:>8} {:>8} {:>7} {:>8} {:>9} {:>9} {:>8} {:>8} {:>11} {:>6} {:>7}",
        "instance",
        "k",
        "algo",
        "th",
        "status",
        "time",
        "SOC/LB",
        "HL exp",
        "bypass#",
        "bypass",
        "counting",
        "root",
        "dist",
        "LL exp",
        "root#",
        "cpu"
    );
    let mut failed = false;
    let mut summary: Vec<(String, BTreeMap<String, Vec<Row>>)> = Vec::new();
    for make in &list {
        let inst = make();
        let mut rows: BTreeMap<String, Vec<Row>> = BTreeMap::new();
        for _ in 0..args.reps {
            for name in &args.solvers {
                match run_one(&inst, name, &args) {
                    Ok(r) => rows.entry(name.clone()).or_default().push(r),
                    Err(e) => {
                        eprintln!("pbbench: {e}");
                        failed = true;
                    }
                }
            }
        }
        summary.push((format!("{} ({} agents)", map_of(&inst), inst.num_agents()), rows));
    }
    println!("\nsummary: median time in s (failures count at the limit), SOC/LB and HL expansions of the median run");
    for (name, rows) in &summary {
        let med: BTreeMap<&str, (f64, String, u64)> = rows
            .iter()
            .map(|(s, r)| {
                let mut v: Vec<&Row> = r.iter().collect();
                v.sort_by(|a, b| a.time_s.total_cmp(&b.time_s));
                let m = v[v.len() / 2];
                let t = if m.solved { m.time_s } else { args.limit };
                (s.as_str(), (t, m.ratio.map_or("-".into(), |x| format!("{x:.4}")), m.hl))
            })
            .collect();
        let mut line = format!("{name:<40}");
        for (s, (t, r, hl)) in &med {
            line += &format!("  {s}: {t:>7.2} s {r:>6} {hl:>6} HL");
        }
        let speed = |a: &str, b: &str| match (med.get(a), med.get(b)) {
            (Some(x), Some(y)) => format!("{:.2}x", x.0 / y.0),
            _ => "-".into(),
        };
        line += &format!("  | pb2 vs pb1 {}  pb2 vs ecbs {}", speed("pb1", "pb2"), speed("ecbs", "pb2"));
        println!("{line}");
    }
    if failed {
        std::process::exit(1);
    }
}

fn map_of(inst: &Instance) -> String {
    Path::new(&inst.map_file).file_stem().map_or(String::new(), |s| s.to_string_lossy().into_owned())
}

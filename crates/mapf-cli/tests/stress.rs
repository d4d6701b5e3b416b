//! Stress and budget tests (issue #5) of every solver the CLI can run: ECBS, DP-ECBS and
//! PB-ECBS.
//!
//! - `stress_quick` (always on) and `stress_heavy` (ignored; `cargo test --release -p
//!   mapf-cli --test stress -- --ignored --nocapture`): random instances from
//!   `mapf_core::generate` (maps 4x4 to 24x24 with up to 30% obstacles, 1 to 40 agents,
//!   one in ten made infeasible on purpose where the map has a second component), each
//!   solved by every solver with random parameters (w in [1, 3], bypass, low-level cap,
//!   1 to 8 threads, distribution, PB-ECBS's alpha, windows, batch and root cap) under an expansion cap of 1 to 500, so that nothing
//!   depends on the clock. Every solution is validated and checked against
//!   `SOC <= w * LB`, and on instances the exact solver takes (at most 3 agents and 25
//!   cells) against `LB <= OPT` and `SOC <= w * OPT`. A run may end `Solved`,
//!   `ResourceLimit(Expansions)` or `Infeasible` for an instance that is (the designed
//!   ones, caught by the precheck, one the precheck proves infeasible, or one the exact
//!   solver proves infeasible); anything
//!   else fails, and so does a run that outlives its 60 s safety deadline.
//! - `memory_budget_ends_the_search` (always on): a small memory budget on a dense
//!   instance ends every solver with `ResourceLimit(Memory)`, the nodes held at most one
//!   node's worth above the budget (DP-ECBS: two per thread, see the test).
//! - `peak_rss_stays_under_the_memory_limit_on_a_growing_tree` and
//!   `peak_rss_stays_under_the_cli_memory_limit_on_a_large_instance` (always on, Linux):
//!   the CLI's `--memory-limit-mb` holds the peak resident size under the limit, on a
//!   tree that grows to the limit and on an instance dominated by distance tables.
//! - `the_process_ends_by_its_time_limit_on_a_growing_tree` (always on): the CLI's whole
//!   process ends soon after `-t`, on a tree that grows all the while (a loose bound).
//! - `deadline_overshoot` (ignored): how late each solver returns after its deadline, at
//!   1 to 8 threads, on an instance too hard to finish, and how late the whole process
//!   ends on a growing tree, at limits of 1 to 30 s. A report, never a timed unit test.

use dp_ecbs::{Distribution, DpConfig, DpEcbs};
use ecbs_serial::ecbs::DEFAULT_LL_EFFORT_CAP;
use ecbs_serial::{Ecbs, EcbsConfig, Expander, HlHeuristic, Problem, Reasoning};
use mapf_core::generate::{random_instance, random_map};
use mapf_core::validate::validate;
use mapf_core::{Budget, Grid, Instance, Limit, Outcome, SolveReport, Solver};
use pb_ecbs::{PbConfig, PbEcbs, RootOrder};
use rand_chacha::ChaCha8Rng;
use rand_core::{Rng, SeedableRng};
use std::collections::BTreeMap;
use std::path::Path;
use std::sync::Arc;
use std::time::{Duration, Instant};
use test_support::bench_path;
use test_support::reference::ExactSolver;

/// A run still going after this long counts as a hang.
const SAFETY_DEADLINE: Duration = Duration::from_secs(60);

fn below(rng: &mut ChaCha8Rng, n: u64) -> u64 {
    rng.next_u64() % n
}

/// Uniform in [0, 1).
fn unit(rng: &mut ChaCha8Rng) -> f64 {
    (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64
}

/// A random instance and how it was made (for a failure message that reproduces it).
struct Case {
    instance: Instance,
    /// Agent 0's goal was moved outside its start's component: the precheck must say so.
    infeasible: bool,
    what: String,
}

fn random_case(rng: &mut ChaCha8Rng) -> Case {
    // One case in four is tiny enough for the exact solver.
    let tiny = below(rng, 4) == 0;
    let (w, h) = if tiny { (4 + below(rng, 2), 4 + below(rng, 2)) } else { (4 + below(rng, 21), 4 + below(rng, 21)) };
    let ratio = 0.3 * unit(rng);
    let (map_seed, agent_seed) = (rng.next_u64(), rng.next_u64());
    let grid = Arc::new(random_map(w as u32, h as u32, ratio, map_seed).expect("a valid map size"));
    let most = if tiny { 3 } else { 40 };
    let k = 1 + below(rng, most.min(grid.largest_component().len() as u64)) as usize;
    let mut instance = random_instance(grid.clone(), "stress.map", k, agent_seed).expect("k fits the component");
    let mut what = format!("random_map({w}, {h}, {ratio}, {map_seed}), random_instance(k = {k}, seed {agent_seed})");
    let mut infeasible = false;
    if below(rng, 10) == 0 {
        let (label, _) = grid.components();
        let home = label[instance.starts[0].idx()];
        let away = (0..grid.num_cells() as u32)
            .map(mapf_core::Cell)
            .find(|c| label[c.idx()] != home && !instance.goals.contains(c));
        if let Some(goal) = away {
            let mut goals = instance.goals.clone();
            goals[0] = goal;
            what.push_str(&format!(", agent 0's goal moved to {:?}", grid.coords(goal)));
            instance = Instance::new(&instance.name, "stress.map", grid, instance.starts.clone(), goals).unwrap();
            infeasible = true;
        }
    }
    Case { instance, infeasible, what }
}

fn random_ecbs_config(rng: &mut ChaCha8Rng) -> EcbsConfig {
    let w = if below(rng, 8) == 0 { 1.0 } else { 1.0 + 2.0 * unit(rng) };
    let ll_effort_cap = match below(rng, 4) {
        0 => None,
        1 => Some(DEFAULT_LL_EFFORT_CAP),
        _ => Some(1 + below(rng, 512)),
    };
    let ll_greed = [0, 1, 2, 33][below(rng, 4) as usize];
    let heuristic = HlHeuristic::ALL[below(rng, HlHeuristic::ALL.len() as u64) as usize];
    EcbsConfig { w, bypass: below(rng, 2) == 0, ll_effort_cap, ll_greed, heuristic, ..EcbsConfig::default() }
}

/// The solvers under test, each with random parameters: its name, w, threads and the
/// solver itself.
fn random_solvers(rng: &mut ChaCha8Rng) -> Vec<(&'static str, f64, usize, Box<dyn Solver>)> {
    let ecbs = random_ecbs_config(rng);
    let dp = DpConfig {
        ecbs: random_ecbs_config(rng),
        threads: 1 + below(rng, 8) as usize,
        distribution: Distribution::ALL[below(rng, Distribution::ALL.len() as u64) as usize],
        seed: rng.next_u64(),
        helper_reasoning: Reasoning {
            target: below(rng, 2) == 0,
            corridor: below(rng, 2) == 0,
            rectangle: below(rng, 2) == 0,
            target_guard: below(rng, 2) == 0,
        },
        helper_heuristic: HlHeuristic::ALL[below(rng, HlHeuristic::ALL.len() as u64) as usize],
    };
    let alphas = [1, 2, 4, 8, 16, usize::MAX];
    let pb = PbConfig {
        ecbs: random_ecbs_config(rng),
        threads: 1 + below(rng, 8) as usize,
        alpha: alphas[below(rng, alphas.len() as u64) as usize],
        windows: if below(rng, 2) == 0 { None } else { Some(1 + below(rng, 8) as usize) },
        batch: 1 + below(rng, 64) as usize,
        root_effort_cap: if below(rng, 2) == 0 { None } else { Some(1 + below(rng, 256)) },
        root_batch: 1 + below(rng, 64) as usize,
        min_yield: [0.0, 0.5, 1.0][below(rng, 3) as usize],
        root_order: if below(rng, 2) == 0 { RootOrder::Index } else { RootOrder::Shortest },
        root_penalty: [0, 1, 8, 64][below(rng, 4) as usize],
        root_safe: [0, 1, 64, 65_536][below(rng, 4) as usize],
        repair_group: [0, 1, 2, 8][below(rng, 4) as usize],
        repair_window: [1, 2, 8, 64][below(rng, 4) as usize],
        repair_penalty: [1, 8, 64][below(rng, 3) as usize],
    };
    vec![
        ("ecbs", ecbs.w, 1, Box::new(Ecbs::new(ecbs)) as Box<dyn Solver>),
        ("dp-ecbs", dp.ecbs.w, dp.threads, Box::new(DpEcbs::new(dp.clone()))),
        ("pb-ecbs", pb.ecbs.w, pb.threads, Box::new(PbEcbs::new(pb.clone()))),
    ]
}

#[derive(Debug, Default)]
struct Counts {
    runs: u64,
    solved: u64,
    capped: u64,
    /// Infeasible by the precheck (a goal outside its start's component, or a proof of
    /// `mapf_core::feasibility`).
    infeasible: u64,
    /// Infeasible because the search ran out of nodes (only accepted when the exact
    /// solver agrees).
    exhausted: u64,
}

#[derive(Debug, Default)]
struct Tally {
    instances: u64,
    runs: u64,
    per_solver: BTreeMap<&'static str, Counts>,
    /// Solved runs checked against the exact optimum.
    exact_checks: u64,
    violations: u64,
    failures: Vec<String>,
}

/// `OPT` (or `None` when infeasible) for instances the exact solver takes.
fn exact_opt(instance: &Instance) -> Option<Option<u64>> {
    if !ExactSolver::accepts(instance) {
        return None;
    }
    let report = ExactSolver.solve(instance, &Budget::unlimited());
    match report.outcome {
        Outcome::Solved(s) => {
            assert!(validate(instance, &s).is_empty(), "the exact solver's plan is invalid");
            Some(s.soc(&instance.goals))
        }
        Outcome::Infeasible(_) => Some(None),
        other => panic!("the exact solver ended {:?}", other.status()),
    }
}

/// Checks one run; returns why it is wrong, if it is.
fn judge(
    case: &Case,
    w: f64,
    opt: Option<Option<u64>>,
    report: &SolveReport,
    counts: &mut Counts,
    tally: &mut Tally,
) -> Option<String> {
    let inst = &case.instance;
    match &report.outcome {
        Outcome::Solved(sol) => {
            counts.solved += 1;
            let violations = validate(inst, sol);
            if !violations.is_empty() {
                tally.violations += violations.len() as u64;
                return Some(format!("invalid solution: {}", violations[0]));
            }
            if case.infeasible {
                return Some("solved an instance whose goal is unreachable".into());
            }
            let soc = sol.soc(&inst.goals).expect("a valid plan ends on the goals");
            let Some(lb) = report.stats.lb else { return Some("solved without a lower bound".into()) };
            if report.stats.soc != Some(soc) {
                return Some(format!("stats.soc {:?} but the plan costs {soc}", report.stats.soc));
            }
            if soc as f64 > w * lb as f64 + 1e-9 {
                return Some(format!("SOC {soc} > w * LB = {w} * {lb}"));
            }
            match opt {
                Some(Some(opt)) => {
                    tally.exact_checks += 1;
                    if lb > opt || soc as f64 > w * opt as f64 + 1e-9 {
                        return Some(format!("SOC {soc}, LB {lb}, but OPT = {opt} and w = {w}"));
                    }
                }
                Some(None) => return Some("solved an instance the exact solver proves infeasible".into()),
                None => {}
            }
        }
        Outcome::ResourceLimit(Limit::Expansions) => counts.capped += 1,
        Outcome::Infeasible(why) if case.infeasible && why.to_string().contains("not reachable") => {
            counts.infeasible += 1
        }
        // The precheck's proof (its classes are checked against exact answers in
        // crates/ecbs-serial/tests/feasibility.rs), also on instances too large for the
        // exact solver.
        Outcome::Infeasible(why) if mapf_core::feasibility::prove(inst).as_ref() == Some(why) => counts.infeasible += 1,
        Outcome::Infeasible(why) => {
            counts.exhausted += 1;
            if opt != Some(None) {
                return Some(format!("infeasible ({why}) but the instance is not known to be"));
            }
        }
        other => return Some(format!("ended {:?}", other.status())),
    }
    None
}

/// `instances` random cases from `seed`, each solved by every solver.
fn stress(instances: u64, seed: u64) -> Tally {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut tally = Tally::default();
    for i in 0..instances {
        let case = random_case(&mut rng);
        let opt = exact_opt(&case.instance);
        tally.instances += 1;
        for (name, w, threads, mut solver) in random_solvers(&mut rng) {
            let cap = 1 + below(&mut rng, 500);
            let budget = Budget::unlimited().with_expansions(cap).with_time_limit(SAFETY_DEADLINE);
            let report = solver.solve(&case.instance, &budget);
            tally.runs += 1;
            let mut counts = std::mem::take(tally.per_solver.entry(name).or_default());
            counts.runs += 1;
            if let Some(why) = judge(&case, w, opt, &report, &mut counts, &mut tally) {
                tally.failures.push(format!(
                    "seed {seed} instance {i} ({}): {name} w={w} threads={threads} cap={cap}: {why}",
                    case.what
                ));
            }
            tally.per_solver.insert(name, counts);
        }
    }
    tally
}

fn report(tally: &Tally) {
    eprintln!(
        "stress: {} runs on {} instances, {} exact checks, {} violations",
        tally.runs, tally.instances, tally.exact_checks, tally.violations
    );
    for (name, c) in &tally.per_solver {
        eprintln!(
            "  {name:8} {:6} runs: {:6} solved, {:6} capped, {:5} infeasible (precheck), {} exhausted",
            c.runs, c.solved, c.capped, c.infeasible, c.exhausted
        );
    }
    for f in tally.failures.iter().take(20) {
        eprintln!("FAILED: {f}");
    }
    assert!(tally.failures.is_empty(), "{} of {} runs failed (listed above)", tally.failures.len(), tally.runs);
    assert_eq!(tally.violations, 0);
}

#[test]
fn stress_quick() {
    let tally = stress(100, 1);
    report(&tally);
    assert!(tally.runs >= 300);
}

#[test]
#[ignore = "heavy: 30,000 runs; run with --release -- --ignored --nocapture"]
fn stress_heavy() {
    let tally = stress(10_000, 2);
    report(&tally);
    assert!(tally.runs >= 30_000);
}

// ---------------------------------------------------------------------------------------
// budgets

/// The solvers of the budget tests: ECBS, and DP-ECBS and PB-ECBS at 1, 2, 4 and 8
/// threads, all at w = 2 with their default parameters.
fn budget_solvers() -> Vec<(String, Box<dyn Solver>)> {
    let mut out: Vec<(String, Box<dyn Solver>)> = vec![("ecbs".into(), Box::new(Ecbs::default()))];
    for threads in [1, 2, 4, 8] {
        let dp = DpConfig { threads, ..DpConfig::default() };
        out.push((format!("dp-ecbs t{threads}"), Box::new(DpEcbs::new(dp))));
        let pb = PbConfig { threads, ..PbConfig::default() };
        out.push((format!("pb-ecbs t{threads}"), Box::new(PbEcbs::new(pb))));
    }
    out
}

/// A dense generated instance: a 32x32 map with 20% obstacles and `k` agents.
fn dense_instance(k: usize) -> Instance {
    let grid: Arc<Grid> = Arc::new(random_map(32, 32, 0.2, 7).unwrap());
    random_instance(grid, "dense-32-32-20.map", k, 7).unwrap()
}

#[test]
fn memory_budget_ends_the_search() {
    // 400 agents: dense enough that no solver finishes inside the budget (PB-ECBS's
    // parallel bypass solved the 250- and 300-agent instances inside theirs).
    let instance = dense_instance(400);
    let problem = Arc::new(Problem::new(instance.clone(), 2.0));
    let fixed = problem.fixed_bytes();
    let mut ex = Expander::new(problem, true, Some(DEFAULT_LL_EFFORT_CAP));
    let root = ex.root(&Budget::unlimited()).expect("a root");
    let node = root.bytes();
    // The budget counts the distance tables, each thread's scratch space (its CAT and
    // low-level search; PB-ECBS adds a frozen CAT and a search per thread) and the
    // nodes. Scratch space grows with the longest search so far: a thread's is about
    // what 400 expansions of serial ECBS leave, plus a quarter.
    let root_scratch = ex.scratch_bytes();
    let mut stats = mapf_core::Stats::default();
    ecbs_serial::ecbs::run(&mut ex, &Budget::unlimited().with_expansions(400), &mut stats);
    let scratch = ex.scratch_bytes() + ex.scratch_bytes() / 4;
    // Every node holds the same per-agent tables; the rest is its conflicts and the path
    // its split made. FOCAL expands nodes with about the root's conflicts or fewer, so
    // the root plus half of it bounds the nodes of the first few hundred expansions.
    let largest = node + node / 2;
    for (name, mut solver) in budget_solvers() {
        let threads: u64 = name.rsplit_once(" t").map_or(1, |(_, t)| t.parse().unwrap());
        // DP-ECBS: an expander per thread; PB-ECBS: one expander (with a second search
        // and CAT for the children on two or more threads), a frozen CAT of the same
        // size and a low-level search per thread
        let pb = (2 + threads + u64::from(threads > 1)) * scratch;
        let scratch_of_all = if name.starts_with("pb-ecbs") { pb } else { threads * scratch };
        let budget = fixed + scratch_of_all + 40 * node;
        let limits = Budget::unlimited().with_memory(budget).with_time_limit(SAFETY_DEADLINE);
        let report = solver.solve(&instance, &limits);
        let stats = &report.stats;
        eprintln!(
            "{name:12} {:?}: peak {} node bytes in {} nodes, budget {budget} = tables {fixed} + scratch \
             {scratch_of_all} + 40 root nodes of {node}, {} expansions",
            report.outcome.status(),
            stats.peak_node_bytes,
            stats.peak_nodes,
            stats.hl_expanded
        );
        let status = report.outcome.status();
        assert!(matches!(report.outcome, Outcome::ResourceLimit(Limit::Memory)), "{name}: {status:?}");
        assert!(stats.hl_expanded >= 10, "{name}: the budget was full before the search began");
        assert!(
            fixed + 2 * scratch_of_all + stats.peak_node_bytes >= budget,
            "{name}: stopped with the budget far from full"
        );
        // Serial loops check the budget, then expand one node into at most two children:
        // at most one node's worth above it. DP-ECBS's threads each pass the check and
        // then expand, so its overshoot grows with the thread count (about one node per
        // thread measured): bounded here by two children per thread.
        let allowed = if name.starts_with("dp-ecbs") { 2 * threads * largest } else { largest };
        assert!(
            fixed + root_scratch + stats.peak_node_bytes <= budget + allowed,
            "{name}: peak {} node bytes, more than {allowed} over the budget {budget} less the tables and the \
             root's scratch",
            stats.peak_node_bytes
        );
    }
}

#[test]
fn a_budget_the_distance_tables_would_fill_ends_before_they_are_built() {
    let instance = dense_instance(300);
    let fixed = Problem::estimated_fixed_bytes(&instance);
    assert_eq!(fixed, Problem::new(instance.clone(), 2.0).fixed_bytes(), "the estimate is exact");
    for (name, mut solver) in budget_solvers() {
        let limits = Budget::unlimited().with_memory(fixed - 1).with_time_limit(SAFETY_DEADLINE);
        let report = solver.solve(&instance, &limits);
        assert!(matches!(report.outcome, Outcome::ResourceLimit(Limit::Memory)), "{name}: {:?}", report.outcome);
        assert_eq!(report.stats.hl_expanded + report.stats.ll_expanded, 0, "{name}: searched");
        assert!(report.stats.phase_ms.distances.is_none(), "{name}: built the tables");
    }
}

/// The peak resident memory (VmHWM, kB) of a child, read from /proc while it runs.
fn run_and_watch_rss(mut cmd: std::process::Command) -> (std::process::ExitStatus, u64) {
    let mut child = cmd.stdout(std::process::Stdio::null()).stderr(std::process::Stdio::null()).spawn().unwrap();
    let status_file = format!("/proc/{}/status", child.id());
    let mut peak = 0;
    loop {
        if let Ok(text) = std::fs::read_to_string(&status_file)
            && let Some(kb) = text.lines().find_map(|l| l.strip_prefix("VmHWM:"))
        {
            let kb: u64 = kb.trim().trim_end_matches("kB").trim().parse().unwrap_or(0);
            peak = peak.max(kb);
        }
        if let Some(status) = child.try_wait().unwrap() {
            return (status, peak);
        }
        std::thread::sleep(Duration::from_millis(5));
    }
}

#[test]
fn peak_rss_stays_under_the_cli_memory_limit_on_a_large_instance() {
    let (map, scen) =
        (bench_path("maps/warehouse-20-40-10-2-2.map"), bench_path("scens/warehouse-20-40-10-2-2-10000agents-1.scen"));
    assert!(Path::new("/proc/self/status").exists(), "this test reads the peak RSS from /proc, which is missing");
    // 4000 agents: the distance tables alone are 296 MiB. Each limit stops the search
    // (exit 5) at a different stage: before the tables, in the root, in the search.
    // The time limit is far beyond the minute a quiet machine needs to reach them, so
    // a machine busy with other work reaches them too.
    for (algo, limit_mb) in [("ecbs", 250), ("ecbs", 450), ("dp-ecbs", 500), ("pb-ecbs", 500)] {
        let mut cmd = std::process::Command::new(env!("CARGO_BIN_EXE_mapf"));
        cmd.arg("solve").arg("-m").arg(&map).arg("-a").arg(&scen).args(["-k", "4000", "-t", "600", "--algo", algo]);
        if algo != "ecbs" {
            cmd.args(["--threads", "2"]);
        }
        cmd.args(["--memory-limit-mb", &limit_mb.to_string()]);
        let (status, peak_kb) = run_and_watch_rss(cmd);
        eprintln!("{algo} --memory-limit-mb {limit_mb}: {status}, peak RSS {} MiB", peak_kb / 1024);
        assert_eq!(status.code(), Some(5), "{algo} at {limit_mb} MiB: not stopped by the memory limit");
        assert!(peak_kb < limit_mb * 1024, "{algo}: peak RSS {peak_kb} kB over the {limit_mb} MiB limit");
    }
}

/// Writes a corridor of 16 cells with a one-cell pocket under its second cell, and two
/// agents that must pass each other through the pocket, into a fresh folder named after
/// `test`; returns the map and the scenario. The instance is solvable, but at w = 1 the
/// high-level tree of every solver here grows for as long as it is let, by about 20 MB
/// a second: the case for limits on a tree that grows, not on distance tables.
fn pocket_corridor(test: &str) -> (std::path::PathBuf, std::path::PathBuf) {
    let dir = std::env::temp_dir().join(format!("mapf-stress-{}-{test}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (map, scen) = (dir.join("pocket.map"), dir.join("pocket.scen"));
    let rows = format!("{}\n@.{}\n", ".".repeat(16), "@".repeat(14));
    std::fs::write(&map, format!("type octile\nheight 2\nwidth 16\nmap\n{rows}")).unwrap();
    let agents = "version 1\n0\tpocket.map\t16\t2\t15\t0\t2\t0\t13\n0\tpocket.map\t16\t2\t2\t0\t15\t0\t13\n";
    std::fs::write(&scen, agents).unwrap();
    (map, scen)
}

/// The CLI on the pocket corridor at w = 1 with `algo` and `extra` arguments.
fn pocket_command(map: &Path, scen: &Path, algo: &[&str], extra: &[&str]) -> std::process::Command {
    let mut cmd = std::process::Command::new(env!("CARGO_BIN_EXE_mapf"));
    cmd.arg("solve").arg("-m").arg(map).arg("-a").arg(scen).args(["-w", "1", "--algo"]).args(algo).args(extra);
    cmd
}

/// The solvers of the growing-tree tests, as CLI arguments.
const GROWING_TREE_SOLVERS: [&[&str]; 4] =
    [&["ecbs"], &["dp-ecbs", "--threads", "2"], &["pb-ecbs", "--threads", "2"], &["dp-ecbs", "--threads", "64"]];

#[test]
fn peak_rss_stays_under_the_memory_limit_on_a_growing_tree() {
    assert!(Path::new("/proc/self/status").exists(), "this test reads the peak RSS from /proc, which is missing");
    let (map, scen) = pocket_corridor("rss");
    let limit_mb = 64;
    for algo in GROWING_TREE_SOLVERS {
        let cmd = pocket_command(&map, &scen, algo, &["-t", "120", "--memory-limit-mb", &limit_mb.to_string()]);
        let (status, peak_kb) = run_and_watch_rss(cmd);
        eprintln!("{algo:?} --memory-limit-mb {limit_mb}: {status}, peak RSS {:.1} MiB", peak_kb as f64 / 1024.0);
        assert_eq!(status.code(), Some(5), "{algo:?}: not stopped by the memory limit");
        assert!(peak_kb < limit_mb * 1024, "{algo:?}: peak RSS {peak_kb} kB over the {limit_mb} MiB limit");
        // the tree, not the program, filled the limit
        assert!(peak_kb > limit_mb * 1024 / 2, "{algo:?}: stopped at {peak_kb} kB, far below the limit");
    }
}

/// The whole process's wall time, from its start to its exit, with `-t limit`.
fn process_wall(map: &Path, scen: &Path, algo: &[&str], limit: f64) -> (Option<i32>, Duration) {
    let cmd = pocket_command(map, scen, algo, &["-t", &limit.to_string()]);
    let started = Instant::now();
    let (status, _) = run_and_watch_rss(cmd);
    (status.code(), started.elapsed())
}

#[test]
fn the_process_ends_by_its_time_limit_on_a_growing_tree() {
    let (map, scen) = pocket_corridor("deadline");
    for algo in GROWING_TREE_SOLVERS {
        let (code, wall) = process_wall(&map, &scen, algo, 2.0);
        eprintln!("{algo:?} -t 2: exit {code:?} after {:.3} s", wall.as_secs_f64());
        assert_eq!(code, Some(3), "{algo:?}: not a timeout");
        // a bound loose enough for a loaded machine; `deadline_overshoot` reports the
        // real figures and holds them to 100 ms
        assert!(wall < Duration::from_secs_f64(2.5), "{algo:?}: the process ended {wall:?} after its start");
    }
}

/// `mapf args` with its address space capped at 400 MB (`ulimit -v`): room for the
/// program, not for 256 threads' stacks of 2 MiB each. Returns the exit code and stderr.
fn run_with_little_address_space(args: &[&str]) -> (Option<i32>, String) {
    let out = std::process::Command::new("sh")
        .arg("-c")
        .arg("ulimit -v 400000 && exec \"$0\" \"$@\"")
        .arg(env!("CARGO_BIN_EXE_mapf"))
        .args(args)
        .output()
        .expect("sh runs");
    (out.status.code(), String::from_utf8_lossy(&out.stderr).into_owned())
}

#[test]
fn threads_the_system_will_not_start_end_the_run_with_exit_5() {
    let (map, scen) = (bench_path("maps/random-32-32-20.map"), bench_path("scens/random-32-32-20-random-1.scen"));
    let (map, scen) = (map.to_str().unwrap(), scen.to_str().unwrap());
    let base = ["solve", "-m", map, "-a", scen, "-k", "50", "-t", "20", "--threads", "256", "--algo"];
    let refused = "resource limit: threads: the system would not start 256 threads; ask for fewer with --threads";
    for algo in [&["dp-ecbs"][..], &["dp-ecbs", "--distribution", "random"], &["pb-ecbs"], &["auto"]] {
        let args: Vec<&str> = base.iter().copied().chain(algo.iter().copied()).collect();
        let (code, stderr) = run_with_little_address_space(&args);
        assert_eq!(code, Some(5), "{algo:?}: {stderr}");
        assert!(stderr.lines().any(|l| l == refused), "{algo:?}: {stderr}");
    }
}

/// random-32-32-20 with 400 agents (the vendored scenario): too hard for any solver
/// here to finish in 0.5 s.
fn hard_instance() -> Instance {
    let (map, scen) = (bench_path("maps/random-32-32-20.map"), bench_path("scens/random-32-32-20-random-1.scen"));
    mapf_core::movingai::load_instance(&map, &scen, 400).expect("the benchmark instance loads")
}

/// The `p`-th percentile (nearest rank) of sorted `v`.
fn percentile(v: &[Duration], p: f64) -> Duration {
    let rank = ((p / 100.0) * v.len() as f64).ceil() as usize;
    v[rank.clamp(1, v.len()) - 1]
}

#[test]
#[ignore = "a report on the clock: run with --release -- --ignored --nocapture"]
fn deadline_overshoot() {
    let instance = hard_instance();
    let runs = 100;
    let mut worst = Duration::ZERO;
    eprintln!("deadline -> return latency on {}, {runs} runs per solver, limits 0.05 to 0.5 s", instance.name);
    eprintln!("{:12} {:>8} {:>10} {:>10} {:>10}", "solver", "timeouts", "median ms", "p99 ms", "max ms");
    for (name, mut solver) in budget_solvers() {
        let mut late = Vec::new();
        for i in 0..runs {
            let limit = Duration::from_secs_f64(0.05 + 0.45 * i as f64 / (runs - 1) as f64);
            let budget = Budget::unlimited().with_time_limit(limit);
            let deadline = budget.deadline.expect("a deadline");
            let report = solver.solve(&instance, &budget);
            let returned = Instant::now();
            if report.outcome.status() == mapf_core::Status::Timeout {
                late.push(returned.saturating_duration_since(deadline));
            }
        }
        late.sort();
        let ms = |d: Duration| d.as_secs_f64() * 1e3;
        let (median, p99, max) = (percentile(&late, 50.0), percentile(&late, 99.0), late[late.len() - 1]);
        eprintln!("{name:12} {:>8} {:>10.2} {:>10.2} {:>10.2}", late.len(), ms(median), ms(p99), ms(max));
        worst = worst.max(max);
    }
    // The whole process on a tree that grows for the whole limit (hundreds of MB at
    // 30 s): from its start to its exit, freeing and all.
    let (map, scen) = pocket_corridor("overshoot");
    eprintln!("whole process, pocket corridor at w = 1: wall time past the limit");
    eprintln!("{:24} {:>6} {:>8} {:>10}", "solver", "limit", "exit", "late ms");
    for algo in GROWING_TREE_SOLVERS {
        for limit in [1.0, 3.0, 10.0, 30.0] {
            let (code, wall) = process_wall(&map, &scen, algo, limit);
            let late = wall.saturating_sub(Duration::from_secs_f64(limit));
            eprintln!("{:24} {limit:>6} {:>8?} {:>10.1}", algo.join(" "), code, late.as_secs_f64() * 1e3);
            worst = worst.max(late);
        }
    }
    assert!(worst <= Duration::from_millis(100), "a solver returned {worst:?} after its deadline");
}

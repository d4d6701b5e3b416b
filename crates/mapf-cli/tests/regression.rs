//! The regression suite: small hand-made instances in `tests/fixtures`,
//! solved by every solver of [`solvers`], one insta snapshot per fixture and solver,
//! rendered as readable text: the outcome, SOC, LB, makespan, high-level expansions,
//! every path and the map drawn at every timestep. Timings are redacted. Every solution
//! is validated here, and ECBS is checked against the exact solver where it applies.
//!
//! # Fixture format
//!
//! ```text
//! # comment lines: what the fixture is about (copied into the snapshot)
//! map:
//! ..@..        rows of `.` (free) and `@` (blocked); short rows are padded with `@`
//! agents:
//! 0 0 -> 4 0   one agent a line: start x y -> goal x y (x column, y row, (0,0) top-left)
//! ```
//!
//! Update snapshots with `cargo insta test` (or `INSTA_UPDATE=always cargo test -p
//! mapf-cli --test regression`) and review them; CI runs with `CI=true`, which writes none.

use dp_ecbs::{Distribution, DpConfig, DpEcbs};
use ecbs_serial::{Ecbs, EcbsConfig, HighLevel, HlHeuristic};
use improve::{ImproveConfig, Improving};
use mapf_core::validate::validate;
use mapf_core::{Budget, Grid, Instance, Outcome, SolveReport, Solver, position};
use pb_ecbs::{PbConfig, PbEcbs};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Duration;
use test_support::reference::ExactSolver;

/// High-level expansion cap of every run: nothing depends on the clock.
const CAP: u64 = 1_000;

/// One solver under test: its snapshot name, its bound, how to build it and which
/// fixtures it takes.
struct Entry {
    name: &'static str,
    w: f64,
    make: fn() -> Box<dyn Solver>,
    takes: fn(&Instance) -> bool,
    /// Whether runs repeat exactly (the snapshot then holds paths and counts; a
    /// multi-threaded run's snapshot holds only its status).
    deterministic: bool,
}

impl Entry {
    /// A deterministic solver that takes every fixture.
    fn all(name: &'static str, w: f64, make: fn() -> Box<dyn Solver>) -> Entry {
        Entry { name, w, make, takes: |_| true, deterministic: true }
    }

    /// A multi-threaded solver that takes every fixture: its paths and counts vary from
    /// run to run, so only the status is snapshotted (validity and the bound are
    /// asserted as for every solver).
    fn parallel(name: &'static str, w: f64, make: fn() -> Box<dyn Solver>) -> Entry {
        Entry { deterministic: false, ..Entry::all(name, w, make) }
    }
}

fn pb(threads: usize) -> Box<dyn Solver> {
    Box::new(PbEcbs::new(PbConfig { threads, alpha: 1, ..PbConfig::default() }))
}

fn dp(threads: usize, distribution: Distribution) -> Box<dyn Solver> {
    Box::new(DpEcbs::new(DpConfig { threads, distribution, ..DpConfig::default() }))
}

fn ecbs(w: f64, bypass: bool) -> Box<dyn Solver> {
    Box::new(Ecbs::new(EcbsConfig { w, bypass, ..EcbsConfig::default() }))
}

/// Every solver the suite runs, one line each: `Entry::all` for a deterministic
/// configuration (full snapshot), `Entry::parallel` for a multi-threaded one.
fn solvers() -> Vec<Entry> {
    vec![
        Entry::all("ecbs", 2.0, || ecbs(2.0, true)),
        Entry::all("ecbs-nobypass", 2.0, || ecbs(2.0, false)),
        Entry::all("ecbs-w1", 1.0, || ecbs(1.0, true)),
        Entry {
            name: "exact",
            w: 1.0,
            make: || Box::new(ExactSolver),
            takes: ExactSolver::accepts,
            deterministic: true,
        },
        Entry::all("dp-ecbs-t1", 2.0, || dp(1, Distribution::Random)),
        Entry::parallel("dp-ecbs-t2", 2.0, || dp(2, Distribution::Random)),
        Entry::parallel("dp-ecbs-t8-det", 2.0, || dp(8, Distribution::Deterministic)),
        Entry::parallel("dp-ecbs-t2-leader", 2.0, || dp(2, Distribution::Leader)),
        Entry::parallel("dp-ecbs-t3-portfolio", 2.0, || dp(3, Distribution::Portfolio)),
        // PB-ECBS is deterministic at any thread count; alpha = 1 runs its phase here.
        Entry::all("pb-ecbs-t1", 2.0, || pb(1)),
        Entry::all("pb-ecbs-t2", 2.0, || pb(2)),
        // EECBS's high level in each form (docs/design.md 2.9).
        Entry::all("eecbs", 2.0, || {
            Box::new(Ecbs::new(EcbsConfig { high_level: HighLevel::Ees, ..EcbsConfig::default() }))
        }),
        Entry::parallel("dp-eecbs-t2", 2.0, || {
            let ecbs = EcbsConfig { high_level: HighLevel::Ees, ..EcbsConfig::default() };
            Box::new(DpEcbs::new(DpConfig {
                ecbs,
                threads: 2,
                distribution: Distribution::Portfolio,
                ..DpConfig::default()
            }))
        }),
        Entry::all("pb-eecbs-t2", 2.0, || {
            let mut config = PbConfig { threads: 2, alpha: 1, ..PbConfig::default() };
            config.ecbs.high_level = HighLevel::Ees;
            Box::new(PbEcbs::new(config))
        }),
        // The high-level heuristic (docs/design.md 2.10) at a tight bound, with EECBS's
        // high level, as the tight-bound sweeps run it.
        Entry::all("eecbs-wdg-w1.1", 1.1, || {
            Box::new(Ecbs::new(EcbsConfig {
                w: 1.1,
                high_level: HighLevel::Ees,
                heuristic: HlHeuristic::Wdg,
                ..EcbsConfig::default()
            }))
        }),
        // The improvement after the search, by attempts (no clock), on ECBS's plans.
        Entry::all("ecbs-improved", 2.0, || {
            let config = ImproveConfig { time: Duration::ZERO, max_tries: Some(500), ..ImproveConfig::default() };
            Box::new(Improving { inner: ecbs(2.0, true), config })
        }),
    ]
}

fn fixtures_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures")
}

/// A parsed fixture.
struct Fixture {
    about: Vec<String>,
    instance: Instance,
}

fn parse_fixture(name: &str, text: &str) -> Fixture {
    #[derive(PartialEq)]
    enum Section {
        Head,
        Map,
        Agents,
    }
    let mut section = Section::Head;
    let (mut about, mut rows, mut starts, mut goals) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for (i, raw) in text.lines().enumerate() {
        let line = raw.trim_end();
        let at = || format!("{name}.txt line {}", i + 1);
        if let Some(comment) = line.strip_prefix('#') {
            about.push(comment.trim().to_string());
        } else if line == "map:" {
            section = Section::Map;
        } else if line == "agents:" {
            section = Section::Agents;
        } else if line.trim().is_empty() {
            continue;
        } else if section == Section::Map {
            assert!(line.chars().all(|c| c == '.' || c == '@'), "{}: map rows hold only '.' and '@'", at());
            rows.push(line.to_string());
        } else if section == Section::Agents {
            let (s, g) = line.split_once("->").unwrap_or_else(|| panic!("{}: expected 'x y -> x y'", at()));
            let xy = |part: &str| -> (u32, u32) {
                let v: Vec<u32> = part.split_whitespace().map(|n| n.parse().expect("a coordinate")).collect();
                assert_eq!(v.len(), 2, "{}: a cell is 'x y'", at());
                (v[0], v[1])
            };
            starts.push(xy(s));
            goals.push(xy(g));
        } else {
            panic!("{}: text before 'map:'", at());
        }
    }
    let width = rows.iter().map(String::len).max().expect("a fixture has a map");
    let mask: Vec<bool> =
        rows.iter().flat_map(|r| (0..width).map(move |x| r.as_bytes().get(x) == Some(&b'.'))).collect();
    let grid = Arc::new(Grid::from_mask(width as u32, rows.len() as u32, &mask));
    let instance = Instance::from_coords(name, format!("{name}.txt"), grid, &starts, &goals)
        .unwrap_or_else(|e| panic!("{name}: {e}"));
    Fixture { about, instance }
}

/// `A`, `B`, ... for agents 0, 1, ...
fn letter(agent: usize) -> char {
    (b'A' + agent as u8) as char
}

/// The map at time `t` (`None`: the instance itself, agents on their starts): agents as
/// capital letters, goals nobody stands on as small letters, walls `@`, free cells `.`.
fn draw(inst: &Instance, paths: Option<&[Vec<mapf_core::Cell>]>, t: usize, out: &mut String) {
    let grid = &inst.grid;
    for y in 0..grid.height() {
        out.push_str("  ");
        for x in 0..grid.width() {
            let Some(cell) = grid.cell_at(x, y) else {
                out.push('@');
                continue;
            };
            let here = |a: usize| match paths {
                Some(p) => position(&p[a], t) == cell,
                None => inst.starts[a] == cell,
            };
            let ch = match (0..inst.num_agents()).find(|&a| here(a)) {
                Some(a) => letter(a),
                None => match inst.goals.iter().position(|&g| g == cell) {
                    Some(a) => letter(a).to_ascii_lowercase(),
                    None => '.',
                },
            };
            out.push(ch);
        }
        out.push('\n');
    }
}

fn opt_str(v: Option<u64>) -> String {
    v.map_or_else(|| "-".into(), |v| v.to_string())
}

/// The snapshot text of one run.
fn render(fixture: &str, fx: &Fixture, solver: &str, report: &SolveReport) -> String {
    let inst = &fx.instance;
    let s = &report.stats;
    let mut out = String::new();
    writeln!(out, "fixture: {fixture}").unwrap();
    for line in &fx.about {
        writeln!(out, "  {line}").unwrap();
    }
    writeln!(out, "solver: {solver}").unwrap();
    let detail = match &report.outcome {
        Outcome::Infeasible(why) => format!(" ({why})"),
        Outcome::ResourceLimit(limit) => format!(" ({limit:?}, cap {CAP})"),
        _ => String::new(),
    };
    writeln!(out, "status: {}{detail}", report.outcome.status()).unwrap();
    writeln!(out, "soc: {}  lb: {}  makespan: {}", opt_str(s.soc), opt_str(s.lb), opt_str(s.makespan)).unwrap();
    writeln!(out, "hl_expanded: {}  runtime_ms: {}", s.hl_expanded, s.runtime_ms).unwrap();
    writeln!(out, "agents:").unwrap();
    for a in 0..inst.num_agents() {
        let (s, g) = (inst.grid.coords(inst.starts[a]), inst.grid.coords(inst.goals[a]));
        writeln!(out, "  {}: ({},{}) -> ({},{})", letter(a), s.0, s.1, g.0, g.1).unwrap();
    }
    writeln!(out, "instance:").unwrap();
    draw(inst, None, 0, &mut out);
    if let Some(sol) = report.outcome.solution() {
        writeln!(out, "paths:").unwrap();
        for (a, p) in sol.paths.iter().enumerate() {
            let cells: Vec<String> = p.iter().map(|&c| format!("{:?}", inst.grid.coords(c)).replace(' ', "")).collect();
            let cost = mapf_core::arrival_time(p, inst.goals[a]).expect("validated");
            writeln!(out, "  {} (cost {cost}): {}", letter(a), cells.join(" ")).unwrap();
        }
        let horizon = sol.paths.iter().map(Vec::len).max().unwrap_or(1);
        for t in 0..horizon {
            writeln!(out, "t={t}").unwrap();
            draw(inst, Some(&sol.paths), t, &mut out);
        }
    }
    out
}

/// Runs every solver on one fixture, checks and snapshots each run, and compares ECBS
/// with the exact solver.
fn check_fixture(name: &str) {
    let path = fixtures_dir().join(format!("{name}.txt"));
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let fx = parse_fixture(name, &text);
    let inst = &fx.instance;
    let mut socs: Vec<(&str, f64, Outcome, Option<u64>)> = Vec::new();
    for entry in solvers() {
        if !(entry.takes)(inst) {
            continue;
        }
        let report = (entry.make)().solve(inst, &Budget::unlimited().with_expansions(CAP));
        if let Some(sol) = report.outcome.solution() {
            let v = validate(inst, sol);
            assert!(v.is_empty(), "{name} / {}: invalid solution: {v:?}", entry.name);
            let (soc, lb) = (sol.soc(&inst.goals).unwrap(), report.stats.lb.unwrap());
            assert_eq!(report.stats.soc, Some(soc), "{name} / {}", entry.name);
            assert!(
                lb <= soc && soc as f64 <= entry.w * lb as f64 + 1e-9,
                "{name} / {}: SOC {soc} LB {lb}",
                entry.name
            );
        }
        let text = if entry.deterministic {
            render(name, &fx, entry.name, &report)
        } else {
            format!("fixture: {name}\nsolver: {}\nstatus: {}\n", entry.name, report.outcome.status())
        };
        insta::with_settings!({ filters => vec![(r"runtime_ms: [0-9.e+-]+", "runtime_ms: [redacted]")] }, {
            insta::assert_snapshot!(format!("{name}__{}", entry.name), text);
        });
        socs.push((entry.name, entry.w, report.outcome, report.stats.soc));
    }
    let find = |n: &str| socs.iter().find(|r| r.0 == n);
    match find("exact").map(|r| &r.2) {
        Some(Outcome::Solved(_)) => {
            let opt = find("exact").and_then(|r| r.3).unwrap();
            assert_eq!(find("ecbs-w1").and_then(|r| r.3), Some(opt), "{name}: ecbs-w1 is not optimal");
            let ecbs = find("ecbs").and_then(|r| r.3).expect("ecbs solves what exact solves");
            assert!(ecbs <= 2 * opt, "{name}: ecbs SOC {ecbs} > 2 * OPT {opt}");
            for (solver, w, _, soc) in &socs {
                if let Some(soc) = soc {
                    assert!(*soc as f64 <= w * opt as f64 + 1e-9, "{name} / {solver}: SOC {soc} > {w} * OPT {opt}");
                }
            }
        }
        Some(Outcome::Infeasible(_)) => {
            for (solver, _, outcome, _) in &socs {
                assert!(outcome.solution().is_none(), "{name} / {solver}: solved an infeasible instance");
            }
        }
        Some(other) => panic!("{name}: the exact solver did not finish: {other:?}"),
        None => {}
    }
}

macro_rules! fixtures {
    ($($test:ident => $name:literal),* $(,)?) => {
        $(
            #[test]
            fn $test() {
                check_fixture($name);
            }
        )*
        /// Every fixture that has a test above.
        const FIXTURES: &[&str] = &[$($name),*];
    };
}

fixtures! {
    swap_2x1 => "swap-2x1",
    corridor_swap_with_pocket => "corridor-swap-with-pocket",
    goal_in_corridor => "goal-in-corridor",
    start_equals_goal => "start-equals-goal",
    infeasible_components => "infeasible-components",
    leave_goal_and_return => "leave-goal-and-return",
    four_way_crossing => "four-way-crossing",
    empty_5x5_3_agents => "empty-5x5-3-agents",
    bottleneck_door => "bottleneck-door",
}

#[test]
fn every_fixture_file_has_a_test() {
    let mut on_disk: Vec<String> = std::fs::read_dir(fixtures_dir())
        .expect("fixtures folder")
        .filter_map(|e| e.ok()?.file_name().to_str()?.strip_suffix(".txt").map(str::to_string))
        .collect();
    on_disk.sort();
    let mut listed: Vec<String> = FIXTURES.iter().map(|s| s.to_string()).collect();
    listed.sort();
    assert_eq!(on_disk, listed, "add a line to fixtures! for each fixture file");
}

#[test]
fn the_exact_solver_agrees_on_what_it_takes() {
    // The fixtures the exact solver takes: at most 3 agents on at most 25 free cells.
    let taken: Vec<&str> = FIXTURES
        .iter()
        .copied()
        .filter(|name| {
            let text = std::fs::read_to_string(fixtures_dir().join(format!("{name}.txt"))).unwrap();
            ExactSolver::accepts(&parse_fixture(name, &text).instance)
        })
        .collect();
    assert!(taken.len() >= 7, "{taken:?}");
}

/// The solvers of the ECBS family hand their distance tables to the step after them
/// (the improvement) when asked, once, and only then; the exact solver never does.
#[test]
fn the_ecbs_family_hands_its_tables_over_only_when_asked() {
    use lowlevel::DistTable;
    let name = "bottleneck-door";
    let text = std::fs::read_to_string(fixtures_dir().join(format!("{name}.txt"))).unwrap();
    let inst = parse_fixture(name, &text).instance;
    let budget = Budget::unlimited().with_expansions(CAP);
    for entry in solvers() {
        let mut solver = (entry.make)();
        if !(entry.takes)(&inst) {
            continue;
        }
        solver.solve(&inst, &budget);
        assert!(solver.take_handoff().is_none(), "{}: nothing asked for", entry.name);
        solver.keep_handoff(true);
        solver.solve(&inst, &budget);
        let handed = solver.take_handoff();
        assert!(solver.take_handoff().is_none(), "{}: taken once", entry.name);
        // the improvement asks for the tables only while it runs, and the exact solver
        // builds none
        if entry.name == "exact" || entry.name == "ecbs-improved" {
            assert!(handed.is_none(), "{}", entry.name);
            continue;
        }
        let tables = handed.expect(entry.name).tables;
        assert_eq!(tables.len(), inst.num_agents(), "{}", entry.name);
        for (a, t) in tables.iter().enumerate() {
            let own = DistTable::bfs(&inst.grid, inst.goals[a]);
            let cells = (0..inst.grid.num_cells() as u32).map(mapf_core::Cell);
            assert!(cells.clone().all(|c| t.get(c) == own.get(c)), "{}: agent {a}'s table", entry.name);
        }
        solver.keep_handoff(false);
        solver.solve(&inst, &budget);
        assert!(solver.take_handoff().is_none(), "{}: no longer kept", entry.name);
    }
}

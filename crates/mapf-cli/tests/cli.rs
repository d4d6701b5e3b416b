//! End-to-end tests of the `mapf` binary: exit codes, error messages that name the file
//! and line, the solve -> validate round trip, and gen -> solve.

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use test_support::bench_path;

/// What one run of the binary produced.
#[derive(Debug)]
struct Run {
    code: Option<i32>,
    stdout: String,
    stderr: String,
}

impl Run {
    /// Asserts the exit code and that stderr or stdout mentions each of `needles`.
    fn expect(&self, code: i32, needles: &[&str]) -> &Run {
        assert_eq!(self.code, Some(code), "{self:#?}");
        for n in needles {
            assert!(self.stdout.contains(n) || self.stderr.contains(n), "{n:?} not in the output of {self:#?}");
        }
        self
    }
}

fn mapf<S: AsRef<std::ffi::OsStr>>(args: &[S]) -> Run {
    let out = Command::new(env!("CARGO_BIN_EXE_mapf")).args(args).output().expect("the binary runs");
    Run {
        code: out.status.code(),
        stdout: String::from_utf8_lossy(&out.stdout).into_owned(),
        stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
    }
}

/// A fresh folder for one test.
fn temp(test: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("mapf-cli-{}-{test}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn write(dir: &Path, name: &str, text: &str) -> String {
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path.to_string_lossy().into_owned()
}

fn s(p: &Path) -> String {
    p.to_string_lossy().into_owned()
}

fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// A 3x3 open map where two agents swap the ends of the middle row.
fn swap_instance(dir: &Path) -> (String, String) {
    let map = write(dir, "swap.map", "type octile\nheight 3\nwidth 3\nmap\n...\n...\n...\n");
    let scen =
        write(dir, "swap.scen", "version 1\n0\tswap.map\t3\t3\t0\t1\t2\t1\t2\n0\tswap.map\t3\t3\t2\t1\t0\t1\t2\n");
    (map, scen)
}

/// A corridor with one side pocket where two agents swap ends: every path of the second
/// agent meets the first one's, so the root has a conflict and a solution needs a split.
fn corridor_instance(dir: &Path) -> (String, String) {
    let map = write(dir, "corridor.map", "type octile\nheight 2\nwidth 5\nmap\n@@.@@\n.....\n");
    let rows = ["0\tcorridor.map\t5\t2\t0\t1\t4\t1\t4", "0\tcorridor.map\t5\t2\t4\t1\t0\t1\t4"];
    let scen = write(dir, "corridor.scen", &format!("version 1\n{}\n{}\n", rows[0], rows[1]));
    (map, scen)
}

#[test]
fn default_run_uses_the_builtin_instance_and_round_trips_through_validate() {
    let dir = temp("default");
    let (out, stats) = (dir.join("result.txt"), dir.join("stats.json"));
    let run = mapf(&["solve", "-o", &s(&out), "--stats", &s(&stats)]);
    run.expect(0, &["built-in default instance", "auto picked ", "solved: 100 agents, SOC "]);
    let text = std::fs::read_to_string(&out).unwrap();
    // auto picks DP-ECBS on every core, serial ECBS on one
    let picked = if std::thread::available_parallelism().map_or(1, |n| n.get()) > 1 { "dp-ecbs" } else { "ecbs" };
    let head = format!("agents=100\nmap_file=builtin-random-32-32-20.map\nsolver={picked}\nsolved=1\n");
    assert!(text.starts_with(&head), "{text}");
    let json: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&stats).unwrap()).unwrap();
    assert_eq!(json["stats"]["auto"]["solver"], picked, "{json}");
    assert!(text.contains("\nseed=0\n") && text.contains("\nsolution=\n0:("), "{text}");

    mapf(&["validate", "--solution", &s(&out)]).expect(0, &["valid: 100 agents"]);
    // the data/ files hold the same instance; only the map's file name differs
    let data = repo_root().join("data");
    let (map, scen) = (s(&data.join("default.map")), s(&data.join("default.scen")));
    mapf(&["validate", "-m", &map, "-a", &scen, "--solution", &s(&out)])
        .expect(0, &["valid: 100 agents", "warning: the file is for map"]);

    let json: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&stats).unwrap()).unwrap();
    assert_eq!(json["stats"]["status"], "solved");
    assert_eq!(json["stats"]["agents"], 100);
    assert_eq!(json["seed"], 0);
    assert!(json["map"].is_null() && json["instance"].as_str().unwrap().contains("builtin"));
    if Path::new("/proc/self/status").exists() {
        assert!(json["peak_rss_kb"].as_u64().unwrap() > 0, "{json}");
    }
    // the same instance from the data files gives the same plan
    let from_files = dir.join("from-files.txt");
    mapf(&["solve", "-q", "-m", &map, "-a", &scen, "-o", &s(&from_files)]).expect(0, &[]);
    let again = std::fs::read_to_string(&from_files).unwrap();
    let strip = |t: &str| -> Vec<String> {
        t.lines().filter(|l| !l.starts_with("comp_time=") && !l.starts_with("map_file=")).map(String::from).collect()
    };
    assert_eq!(strip(&text), strip(&again));
}

#[test]
fn improve_lowers_the_default_runs_soc_and_the_plan_stays_valid() {
    let dir = temp("improve");
    let (plain, improved, stats) = (dir.join("plain.txt"), dir.join("improved.txt"), dir.join("stats.json"));
    mapf(&["solve", "-q", "-o", &s(&plain)]).expect(0, &[]);
    let run = mapf(&["solve", "--improve", "0.5", "-o", &s(&improved), "--stats", &s(&stats)]);
    run.expect(0, &["improved: SOC ", " x the sum of distances) in "]);
    mapf(&["validate", "--solution", &s(&improved)]).expect(0, &["valid: 100 agents"]);
    let soc = |p: &Path| -> u64 {
        let text = std::fs::read_to_string(p).unwrap();
        text.lines().find_map(|l| l.strip_prefix("soc=")).expect("a soc line").parse().unwrap()
    };
    let json: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&stats).unwrap()).unwrap();
    assert_eq!(json["stats"]["improve"]["soc_before"].as_u64(), Some(soc(&plain)), "{json}");
    assert_eq!(json["stats"]["soc"].as_u64(), Some(soc(&improved)), "{json}");
    let sum_dist = json["stats"]["improve"]["sum_dist"].as_u64().unwrap();
    assert!(sum_dist > 0 && sum_dist <= soc(&improved), "{json}");
    // the pass over the agents held at their goals, then the six generators
    let names: Vec<&str> = json["stats"]["improve"]["generators"]
        .as_array()
        .map(|g| g.iter().filter_map(|x| x["name"].as_str()).collect())
        .unwrap_or_default();
    assert_eq!(names, ["held-at-goal", "alone", "blockers", "walk", "passers", "crossing", "random"], "{json}");
    // ECBS leaves room on this instance (SOC/LB about 1.1): half a second finds some.
    assert!(soc(&improved) < soc(&plain), "{} -> {}", soc(&plain), soc(&improved));
    assert!(json["stats"]["phase_ms"]["improve"].as_f64().unwrap() <= 1000.0, "{json}");
    // Under a memory limit that holds the search but not the improvement's tables, the
    // search's plan comes back and the CLI says why it was not improved.
    let small = mapf(&["solve", "--improve", "0.5", "--memory-limit-mb", "20", "-o", &s(&improved)]);
    small.expect(0, &["note: --improve skipped: its tables would not fit the memory limit"]);
    assert_eq!(soc(&improved), soc(&plain));
    // A time too large for the clock is no limit of its own (no overflow).
    mapf(&["solve", "-q", "--improve", "1e19", "-t", "5"]).expect(0, &[]);
    // Serial ECBS with the improvement on two threads (parallel rounds of groups).
    let par =
        mapf(&["solve", "--improve", "0.5", "--improve-threads", "2", "-o", &s(&improved), "--stats", &s(&stats)]);
    par.expect(0, &["improved: SOC ", " on 2 threads ("]);
    mapf(&["validate", "--solution", &s(&improved)]).expect(0, &["valid: 100 agents"]);
    assert!(soc(&improved) < soc(&plain), "{} -> {} on two threads", soc(&plain), soc(&improved));
    let json: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&stats).unwrap()).unwrap();
    let figures = &json["stats"]["improve"];
    assert!(figures["tried"].as_u64() > Some(0) && figures["clashed"].as_u64() <= figures["tried"].as_u64(), "{json}");
    // Threads for an improvement that is not asked for, or none at all: bad input.
    mapf(&["solve", "--improve-threads", "2"]).expect(2, &["--improve-threads 2", "--improve SECONDS"]);
    mapf(&["solve", "--improve", "1", "--improve-threads", "0"]).expect(2, &["--improve-threads"]);
}

#[test]
fn data_files_are_what_gen_default_writes() {
    let dir = temp("gen-default");
    let run = mapf(&["gen", "default", "--out-dir", &s(&dir)]);
    run.expect(0, &["default.map", "default.scen"]);
    for name in ["default.map", "default.scen"] {
        let fresh = std::fs::read_to_string(dir.join(name)).unwrap();
        let kept = std::fs::read_to_string(repo_root().join("data").join(name)).unwrap();
        assert!(fresh == kept, "data/{name} is stale: rerun `mapf gen default --out-dir data`");
    }
}

#[test]
fn quiet_prints_nothing_and_flags_are_accepted() {
    let run = mapf(&["solve", "--quiet", "--no-bypass", "--ll-cap", "0", "--suboptimality", "1.5"]);
    run.expect(0, &[]);
    assert_eq!((run.stdout.as_str(), run.stderr.as_str()), ("", ""));
    mapf(&["solve", "-q", "-N", "10", "-t", "2.5", "--seed", "7", "--threads", "1", "--memory-limit-mb", "64"])
        .expect(0, &[]);
}

/// PB-ECBS's root and phase options: the serial root with the paper's phase rule solves
/// the default instance to a valid plan, and values out of range are bad input.
#[test]
fn pb_ecbs_root_and_phase_options() {
    let dir = temp("pb-options");
    let plan = dir.join("plan.txt");
    let args = [
        "--algo",
        "pb-ecbs",
        "--threads",
        "2",
        "--root-batch",
        "1",
        "--root-cap",
        "0",
        "--min-yield",
        "0",
        "--root-order",
        "index",
        "--ll-greed",
        "0",
        "--repair-group",
        "2",
        "--repair-window",
        "1",
    ];
    let mut solve = vec!["solve", "-q", "-o", plan.to_str().unwrap()];
    solve.extend(args);
    mapf(&solve).expect(0, &[]);
    mapf(&["validate", "--solution", &s(&plan)]).expect(0, &["valid: 100 agents"]);
    mapf(&["solve", "--algo", "pb-ecbs", "--min-yield", "1.5"]).expect(2, &["--min-yield", "from 0 to 1"]);
    mapf(&["solve", "--algo", "pb-ecbs", "--min-yield", "-0.1"]).expect(2, &["--min-yield", "from 0 to 1"]);
    mapf(&["solve", "--algo", "pb-ecbs", "--root-batch", "0"]).expect(2, &["--root-batch", "at least 1"]);
    mapf(&["solve", "--algo", "pb-ecbs", "--root-order", "random"]).expect(2, &["--root-order", "index, shortest"]);
    mapf(&["solve", "--root-order", "index"]).expect(2, &["--root-order index", "pb-ecbs or pb-eecbs only"]);
    mapf(&["solve", "--algo", "pb-ecbs", "--repair-window", "0"]).expect(2, &["--repair-window", "at least 1"]);
    mapf(&["solve", "--algo", "pb-ecbs", "--repair-group", "-1"]).expect(2, &["--repair-group", "whole number >= 0"]);
    mapf(&["solve", "--repair-group", "4"]).expect(2, &["--repair-group 4", "pb-ecbs or pb-eecbs only"]);
    mapf(&["solve", "--ll-greed", "-1"]).expect(2, &["--ll-greed", "whole number from 0"]);
    // --ll-greed applies to every solver
    mapf(&["solve", "-q", "--ll-greed", "33", "-o", plan.to_str().unwrap()]).expect(0, &[]);
    mapf(&["validate", "--solution", &s(&plan)]).expect(0, &["valid: 100 agents"]);
}

#[test]
fn missing_files_exit_2_naming_the_file() {
    let dir = temp("missing");
    let (map, scen) = swap_instance(&dir);
    let nope = s(&dir.join("nope.map"));
    mapf(&["solve", "-m", &nope, "-a", &scen]).expect(2, &["nope.map", "cannot read"]);
    let nope = s(&dir.join("nope.scen"));
    mapf(&["solve", "-m", &map, "-a", &nope]).expect(2, &["nope.scen", "cannot read"]);
    mapf(&["validate", "--solution", &s(&dir.join("nope.txt"))]).expect(2, &["nope.txt"]);
}

#[test]
fn malformed_map_exits_2_with_file_and_line() {
    let dir = temp("malformed");
    let (_, scen) = swap_instance(&dir);
    let map = write(&dir, "swap.map", "type octile\nheight 3\nwidth 3\nmap\n...\n.x.\n...\n");
    mapf(&["solve", "-m", &map, "-a", &scen]).expect(2, &["swap.map:6:", "unexpected character 'x'"]);
    let scen = write(&dir, "short.scen", "version 1\n0\tswap.map\t3\t3\t0\t1\n");
    let map = write(&dir, "swap.map", "type octile\nheight 3\nwidth 3\nmap\n...\n...\n...\n");
    mapf(&["solve", "-m", &map, "-a", &scen]).expect(2, &["short.scen:2:", "expected 9 fields"]);
}

#[test]
fn bad_parameters_exit_2_naming_the_problem() {
    let cases: &[(&[&str], &str)] = &[
        (&["-w", "0.5"], "w must be a finite number >= 1"),
        (&["-w", "NaN"], "w must be a finite number >= 1"),
        (&["--w", "inf"], "w must be a finite number >= 1"),
        (&["-t", "0"], "time limit"),
        (&["--time-limit", "-2"], "time limit"),
        (&["-k", "0"], "--agents"),
        (&["--threads", "0"], "--threads"),
        (&["--algo", "ecbs", "--threads", "2"], "--threads 2: this option is for --algo auto or dp-ecbs or pb-ecbs"),
        (&["--algo", "ecbs", "--distribution", "random"], "--distribution random: this option is for --algo dp-ecbs"),
        (&["--alpha", "4"], "--alpha 4: this option is for --algo pb-ecbs or pb-eecbs only (not auto)"),
        (&["--seed", "-1"], "must be a whole number >= 0"),
        (&["--algo", "dp-ecbs", "--threads", "100000"], "--threads 100000: at most 256 threads"),
        (&["--algo", "pb-ecbs", "--threads", "4000"], "--threads 4000: at most 256 threads"),
        (&["--ll-cap", "-1"], "must be a whole number >= 0"),
        (&["--max-expansions", "0"], "--max-expansions"),
        (&["--algo", "cbs"], "--algo"),
    ];
    for (args, needle) in cases {
        let mut all = vec!["solve"];
        all.extend_from_slice(args);
        mapf(&all).expect(2, &[needle]);
    }
}

#[test]
fn more_agents_than_the_scenario_exits_2() {
    let dir = temp("too-many");
    let (map, scen) = swap_instance(&dir);
    mapf(&["solve", "-m", &map, "-a", &scen, "-k", "3"])
        .expect(2, &["swap.scen", "3 agents requested but the scenario has only 2"]);
    mapf(&["solve", "-k", "101"]).expect(2, &["built-in default instance has only 100 agents"]);
}

#[test]
fn a_scenario_alone_finds_its_map_in_the_movingai_layout() {
    let dir = temp("layout");
    std::fs::create_dir_all(dir.join("maps")).unwrap();
    std::fs::create_dir_all(dir.join("scens")).unwrap();
    let (map, scen) = swap_instance(&dir);
    std::fs::rename(&map, dir.join("maps/swap.map")).unwrap();
    std::fs::rename(&scen, dir.join("scens/swap.scen")).unwrap();
    mapf(&["solve", "-a", &s(&dir.join("scens/swap.scen"))]).expect(0, &["solved: 2 agents"]);
    std::fs::remove_file(dir.join("maps/swap.map")).unwrap();
    mapf(&["solve", "-a", &s(&dir.join("scens/swap.scen"))])
        .expect(2, &["swap.scen:2:", "map 'swap.map' was not found", "--map"]);
    mapf(&["solve", "-m", &s(&dir.join("x.map"))]).expect(2, &["needs a scenario"]);
}

#[test]
fn infeasible_instance_exits_4_and_writes_an_unsolved_file() {
    let dir = temp("infeasible");
    let map = write(&dir, "split.map", "type octile\nheight 2\nwidth 3\nmap\n.@.\n.@.\n");
    let scen = write(&dir, "split.scen", "version 1\n0\tsplit.map\t3\t2\t0\t0\t2\t1\t3\n");
    let out = dir.join("out.txt");
    mapf(&["solve", "-m", &map, "-a", &scen, "-o", &s(&out)]).expect(4, &["infeasible", "agent(s) 0"]);
    let text = std::fs::read_to_string(&out).unwrap();
    assert!(text.contains("solved=0\n") && text.ends_with("solution=\n"), "{text}");
    mapf(&["validate", "-m", &map, "-a", &scen, "--solution", &s(&out)]).expect(1, &["solved=0"]);
}

/// Writes `NAME.map` from `rows` and `NAME.scen` with one agent a line, `[start x, start
/// y, goal x, goal y]`, into `dir`; returns their paths.
fn write_instance(dir: &Path, name: &str, rows: &[&str], agents: &[[u32; 4]]) -> (String, String) {
    let (w, h) = (rows[0].len(), rows.len());
    let map_text = format!("type octile\nheight {h}\nwidth {w}\nmap\n{}\n", rows.join("\n"));
    let lines: String =
        agents.iter().map(|[sx, sy, gx, gy]| format!("0\t{name}.map\t{w}\t{h}\t{sx}\t{sy}\t{gx}\t{gy}\t1\n")).collect();
    let map = write(dir, &format!("{name}.map"), &map_text);
    (map, write(dir, &format!("{name}.scen"), &format!("version 1\n{lines}")))
}

/// Two agents that must swap in a dead-end corridor: proved infeasible before the
/// search (docs/design.md section 1.4), so every solver exits 4 at once with the reason
/// on stderr instead of searching until the time limit (exit 3).
#[test]
fn a_corridor_swap_exits_4_with_the_reason() {
    let dir = temp("corridor-swap");
    let (map, scen) = write_instance(&dir, "line", &["........"], &[[0, 0, 7, 0], [7, 0, 0, 0]]);
    let reason = "infeasible: agents 0 and 1 must pass each other in the corridor from (0,0) to (7,0)";
    for algo in ["auto", "ecbs", "dp-ecbs", "pb-ecbs"] {
        let run = mapf(&["solve", "-m", &map, "-a", &scen, "--algo", algo, "-t", "30"]);
        run.expect(4, &[]);
        assert!(run.stderr.contains(reason), "{algo}: {run:#?}");
    }
    // A dead-end corridor off a junction with two more cells: with four agents the
    // deepest one can never leave, so the two behind the opening cannot swap.
    let agents = [[0, 0, 1, 0], [1, 0, 0, 0], [5, 0, 5, 0], [4, 1, 4, 1]];
    let (map, scen) = write_instance(&dir, "dead-end", &["......", "@@@@.@"], &agents);
    mapf(&["solve", "-m", &map, "-a", &scen, "-t", "30"])
        .expect(4, &["infeasible: agent 0 can never leave the dead-end corridor from (0,0) to its opening (3,0)"]);
}

/// The other proofs before the search (docs/design.md section 1.4): a ring whose order
/// the goals change, a tree with one free cell, and a complete search of a small part
/// (a pocket too small for three agents to pass in); each exits 4 naming the agents.
#[test]
fn proofs_before_the_search_exit_4_naming_the_agents() {
    let dir = temp("proofs");
    let solve = |name: &str, rows: &[&str], agents: &[[u32; 4]], reason: &str| {
        let (map, scen) = write_instance(&dir, name, rows, agents);
        mapf(&["solve", "-m", &map, "-a", &scen, "-t", "30"]).expect(4, &[reason]);
    };
    let ring = "infeasible: agents 0, 1 and 2 must change their order around the ring of 8 cells through (0,0)";
    solve("ring", &["...", ".@.", "..."], &[[0, 0, 2, 0], [2, 0, 0, 0], [2, 2, 2, 2]], ring);
    let tree = "infeasible: agent 0 cannot end on its goal: its part of the map (5 cells through (0,0)) is a tree \
                with 1 free cell";
    solve("tree", &["...", "@.@", "@.@"], &[[0, 0, 2, 0], [2, 0, 0, 0], [1, 0, 1, 0], [1, 1, 1, 1]], tree);
    let pocket = "infeasible: no joint configuration reachable from the starts has every agent on its goal \
                  (complete search over 20 states of agent(s) 0, 1, 2)";
    solve("pocket", &["@....", ".@.@@"], &[[2, 1, 3, 0], [3, 0, 2, 1], [1, 0, 2, 0]], pocket);
}

#[test]
fn expansion_cap_exits_5() {
    let dir = temp("cap");
    let (map, scen) = corridor_instance(&dir);
    let (out, stats) = (dir.join("out.txt"), dir.join("stats.json"));
    // serial ECBS stops at exactly the cap (a parallel solver's threads may each start one)
    let args = ["solve", "-m", &map, "-a", &scen, "--algo", "ecbs", "--max-expansions", "1"];
    mapf(&[&args[..], &["-o", &s(&out), "--stats", &s(&stats)]].concat())
        .expect(5, &["resource_limit: 2 agents", "resource limit: expansions: --max-expansions 1 high-level"]);
    assert!(std::fs::read_to_string(&out).unwrap().contains("solved=0\n"));
    let json: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&stats).unwrap()).unwrap();
    assert_eq!(json["stats"]["status"], "resource_limit");
    assert_eq!(json["stats"]["hl_expanded"], 1);
    assert_eq!(json["reason"], "expansions: --max-expansions 1 high-level expansions reached", "{json}");
    // without the cap the same instance solves
    mapf(&["solve", "-m", &map, "-a", &scen]).expect(0, &["solved: 2 agents"]);
}

/// An output that cannot be created fails with 2 before the search, not after it.
#[cfg(target_os = "linux")]
#[test]
fn unwritable_outputs_exit_2_before_the_search() {
    for flag in ["-o", "--stats"] {
        let run = mapf(&["solve", flag, "/proc/version"]);
        run.expect(2, &["error: /proc/version: cannot create a file in the folder /proc: "]);
        assert!(!run.stderr.contains("solving ") && !run.stderr.contains("solved:"), "{run:#?}");
    }
}

/// An existing output file is replaced whole by the new run's, and no temporary file
/// stays beside it.
#[test]
fn an_existing_output_is_replaced_whole() {
    let dir = temp("replace");
    let (map, scen) = swap_instance(&dir);
    let (out, stats) = (dir.join("out.txt"), dir.join("stats.json"));
    let old = "an older, longer file that the new run must not leave any of\n".repeat(200);
    for path in [&out, &stats] {
        std::fs::write(path, &old).unwrap();
    }
    mapf(&["solve", "-q", "-m", &map, "-a", &scen, "-o", &s(&out), "--stats", &s(&stats)]).expect(0, &[]);
    let text = std::fs::read_to_string(&out).unwrap();
    assert!(text.starts_with("agents=2\n") && text.contains("solved=1\n") && !text.contains("older"), "{text}");
    let json: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&stats).unwrap()).unwrap();
    assert_eq!(json["stats"]["status"], "solved");
    let mut names: Vec<String> =
        std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    names.sort();
    assert_eq!(names, ["out.txt", "stats.json", "swap.map", "swap.scen"]);
}

/// A memory limit the search cannot keep exits 5, and the summary and the stats file
/// say it was the memory.
#[test]
fn memory_limit_exits_5_naming_the_memory() {
    let dir = temp("memory");
    mapf(&["gen", "random-map", "--width", "32", "--height", "32", "-k", "600", "--out-dir", &s(&dir), "--name", "d"])
        .expect(0, &[]);
    let stats = dir.join("stats.json");
    // 17 MiB leave the search 768 KiB: less than 600 agents' distance tables
    mapf(&["solve", "-a", &s(&dir.join("d.scen")), "--memory-limit-mb", "17", "--stats", &s(&stats)]).expect(
        5,
        &[
            "resource_limit: 600 agents",
            "resource limit: memory: the search would pass its share of --memory-limit-mb 17 MiB",
        ],
    );
    let json: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&stats).unwrap()).unwrap();
    assert_eq!(json["stats"]["status"], "resource_limit");
    assert!(json["reason"].as_str().unwrap().starts_with("memory: "), "{json}");
}

#[test]
fn timeout_exits_3() {
    let dir = temp("timeout");
    mapf(&["gen", "random-map", "--width", "32", "--height", "32", "-k", "600", "--out-dir", &s(&dir), "--name", "d"])
        .expect(0, &[]);
    mapf(&["solve", "-a", &s(&dir.join("d.scen")), "-t", "0.001"]).expect(3, &["timeout: 600 agents"]);
}

/// A solution file for the swap instance with the given steps.
fn swap_solution(dir: &Path, header: &str, steps: &[&str]) -> String {
    let mut text = format!("agents=2\nmap_file=swap.map\nsolver=hand\nsolved=1\n{header}");
    text.push_str("starts=(0,1),(2,1),\ngoals=(2,1),(0,1),\nsolution=\n");
    for (t, step) in steps.iter().enumerate() {
        text.push_str(&format!("{t}:{step}\n"));
    }
    write(dir, "hand.txt", &text)
}

#[test]
fn validate_names_the_conflicts_of_a_colliding_solution() {
    let dir = temp("collide");
    let (map, scen) = swap_instance(&dir);
    // both agents walk the middle row: they meet at (1,1) at t=1 and swap at t=2
    let sol = swap_solution(&dir, "", &["(0,1),(2,1),", "(1,1),(1,1),", "(2,1),(0,1),"]);
    mapf(&["validate", "-m", &map, "-a", &scen, "--solution", &sol])
        .expect(1, &["vertex conflict between agents 0 and 1 at (1,1)", "invalid:"]);
    // a detour through the top row is fine
    let sol = swap_solution(
        &dir,
        "soc=6\n",
        &["(0,1),(2,1),", "(0,0),(1,1),", "(1,0),(0,1),", "(2,0),(0,1),", "(2,1),(0,1),"],
    );
    mapf(&["validate", "-m", &map, "-a", &scen, "--solution", &sol]).expect(0, &["valid: 2 agents", "SOC 6"]);
}

#[test]
fn validate_checks_claimed_costs_and_endpoints() {
    let dir = temp("claims");
    let (map, scen) = swap_instance(&dir);
    let detour = ["(0,1),(2,1),", "(0,0),(1,1),", "(1,0),(0,1),", "(2,0),(0,1),", "(2,1),(0,1),"];
    let sol = swap_solution(&dir, "soc=5\nmakespan=4\n", &detour);
    mapf(&["validate", "-m", &map, "-a", &scen, "--solution", &sol])
        .expect(1, &["the file says soc=5 but the paths give 6"]);
    let text = std::fs::read_to_string(&sol).unwrap().replace("starts=(0,1)", "starts=(0,0)");
    let sol = write(&dir, "hand.txt", &text);
    mapf(&["validate", "-m", &map, "-a", &scen, "--solution", &sol])
        .expect(1, &["agent 0: the file's start is (0,0) but the instance's is (0,1)"]);
    // a step onto a blocked cell names its line
    let map = write(&dir, "swap.map", "type octile\nheight 3\nwidth 3\nmap\n...\n...\n..@\n");
    let sol = swap_solution(&dir, "", &["(0,1),(2,1),", "(0,0),(2,2),"]);
    mapf(&["validate", "-m", &map, "-a", &scen, "--solution", &sol]).expect(1, &["hand.txt:9:", "blocked cell"]);
}

/// A lower bound above the plan's own SOC is a claim no plan can back: invalid, naming
/// the line. One below the sum of the shortest distances is only weak: a warning.
#[test]
fn validate_refuses_a_lower_bound_the_plan_cannot_have() {
    let dir = temp("lower-bound");
    let (map, scen) = swap_instance(&dir);
    let detour = ["(0,1),(2,1),", "(0,0),(1,1),", "(1,0),(0,1),", "(2,0),(0,1),", "(2,1),(0,1),"];
    let sol = swap_solution(&dir, "soc_lb=7\n", &detour);
    mapf(&["validate", "-m", &map, "-a", &scen, "--solution", &sol])
        .expect(1, &["mismatch: ", "hand.txt:5: soc_lb=7 but the plan's SOC is 6", "invalid: 1 problem"]);
    let sol = swap_solution(&dir, "soc_lb=3\n", &detour);
    mapf(&["validate", "-m", &map, "-a", &scen, "--solution", &sol]).expect(
        0,
        &["warning: ", "hand.txt:5: soc_lb=3 is below the sum of the agents' shortest distances, 4", "valid: 2 agents"],
    );
    for fine in ["soc_lb=4\n", "soc_lb=6\n", ""] {
        let sol = swap_solution(&dir, fine, &detour);
        let run = mapf(&["validate", "-m", &map, "-a", &scen, "--solution", &sol]);
        run.expect(0, &["valid: 2 agents"]);
        assert!(!run.stdout.contains("soc_lb=") || run.stdout.contains("in the file"), "{fine}: {}", run.stdout);
        assert!(!run.stdout.contains("warning"), "{fine}: {}", run.stdout);
    }
}

#[test]
fn malformed_solution_exits_2_with_file_and_line() {
    let dir = temp("bad-solution");
    let (map, scen) = swap_instance(&dir);
    let sol = swap_solution(&dir, "", &["(0,1),(2,1),", "(0,0),(1,1"]);
    mapf(&["validate", "-m", &map, "-a", &scen, "--solution", &sol]).expect(2, &["hand.txt:9:", "malformed"]);
}

#[test]
fn benchmark_instance_solves_and_validates() {
    let dir = temp("bench");
    let map = s(&bench_path("maps/random-32-32-20.map"));
    let scen = s(&bench_path("scens/random-32-32-20-random-1.scen"));
    let out = s(&dir.join("out.txt"));
    mapf(&["solve", "-m", &map, "-a", &scen, "-k", "50", "-o", &out]).expect(0, &["solved: 50 agents"]);
    mapf(&["validate", "-m", &map, "-a", &scen, "--solution", &out]).expect(0, &["valid: 50 agents"]);
    // the scenario alone finds ../maps/random-32-32-20.map
    mapf(&["validate", "-i", &scen, "--solution", &out]).expect(0, &["valid: 50 agents"]);
}

/// The EECBS forms solve a vendored benchmark, the plan validates, and the result file
/// and the stats name the solver that ran.
#[test]
fn the_eecbs_forms_solve_a_benchmark_and_say_so() {
    let dir = temp("eecbs");
    let map = s(&bench_path("maps/random-32-32-20.map"));
    let scen = s(&bench_path("scens/random-32-32-20-random-1.scen"));
    for (algo, threads) in [("eecbs", "1"), ("dp-eecbs", "2"), ("pb-eecbs", "2")] {
        let (out, stats) = (s(&dir.join(format!("{algo}.txt"))), s(&dir.join(format!("{algo}.json"))));
        let mut args = vec!["solve", "-m", &map, "-a", &scen, "-k", "50", "--algo", algo, "-w", "1.2"];
        if threads != "1" {
            args.extend(["--threads", threads]);
        }
        args.extend(["-o", &out, "--stats", &stats]);
        mapf(&args).expect(0, &["solved: 50 agents"]);
        mapf(&["validate", "-m", &map, "-a", &scen, "--solution", &out]).expect(0, &["valid: 50 agents"]);
        let text = std::fs::read_to_string(&out).unwrap();
        assert!(text.contains(&format!("\nsolver={algo}\n")), "{text}");
        let json: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&stats).unwrap()).unwrap();
        assert_eq!(json["stats"]["solver"], algo, "{json}");
        let (soc, lb) = (json["stats"]["soc"].as_u64().unwrap(), json["stats"]["lb"].as_u64().unwrap());
        assert!(soc as f64 <= 1.2 * lb as f64, "{algo}: SOC {soc} over 1.2 * LB {lb}");
    }
    mapf(&["solve", "--algo", "dp-eecbs", "--distribution", "random"])
        .expect(2, &["--distribution random: this option is for --algo dp-ecbs only (not dp-eecbs)"]);
}

#[test]
fn generated_instances_solve() {
    let dir = temp("gen");
    let d = s(&dir);
    let run = mapf(&[
        "gen",
        "random-map",
        "--width",
        "20",
        "--height",
        "12",
        "--obstacles",
        "0.1",
        "-k",
        "15",
        "-s",
        "3",
        "--out-dir",
        &d,
    ]);
    run.expect(0, &["random-20-12-10-seed3-15.map", "random-20-12-10-seed3-15.scen"]);
    let scen = s(&dir.join("random-20-12-10-seed3-15.scen"));
    mapf(&["solve", "-a", &scen]).expect(0, &["solved: 15 agents"]);

    mapf(&["gen", "corner", "-k", "20", "--out-dir", &d, "--name", "c"]).expect(0, &["c.map", "c.scen"]);
    mapf(&["solve", "-a", &s(&dir.join("c.scen"))]).expect(0, &["solved: 20 agents"]);

    let map = s(&dir.join("c.map"));
    mapf(&["gen", "on-map", "-m", &map, "-k", "30", "-s", "1", "--out-dir", &d]).expect(0, &["c-seed1-30.scen"]);
    let out = s(&dir.join("on-map.txt"));
    mapf(&["solve", "-m", &map, "-a", &s(&dir.join("c-seed1-30.scen")), "-o", &out]).expect(0, &["solved: 30 agents"]);
    mapf(&["validate", "-a", &s(&dir.join("c-seed1-30.scen")), "--solution", &out]).expect(0, &["valid: 30 agents"]);

    mapf(&["gen", "random-map", "--width", "4", "--height", "4", "--obstacles", "1.5", "-k", "2"])
        .expect(2, &["[0, 1)"]);
    mapf(&["gen", "corner", "-k", "3601", "--out-dir", &d]).expect(2, &["3601 agents requested"]);
    mapf(&["gen", "default", "--out-dir", &d, "--name", "a/b"]).expect(2, &["--name"]);
}

#[cfg(unix)]
#[test]
fn ctrl_c_interrupts_with_130_and_writes_stats() {
    let dir = temp("ctrl-c");
    let (mut child, rest) = spawn_solving(&long_run(&dir));
    send(&child, "-INT");
    let status = wait_at_most(&mut child, 60);
    let rest = rest.join().unwrap();
    assert_eq!(status.code(), Some(130), "{rest:?}");
    assert!(rest.iter().any(|l| l.starts_with("interrupted: 600 agents")), "{rest:?}");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("stats.json")).unwrap()).unwrap();
    assert_eq!(json["stats"]["status"], "interrupted");
}

/// `mapf args`, once it printed `solving ...` (its signal handler is installed by then),
/// with a thread collecting the rest of its stderr.
#[cfg(unix)]
fn spawn_solving(args: &[String]) -> (std::process::Child, std::thread::JoinHandle<Vec<String>>) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_mapf")).args(args).stderr(Stdio::piped()).spawn().unwrap();
    let mut lines = BufReader::new(child.stderr.take().unwrap()).lines();
    let started = lines.by_ref().map_while(Result::ok).any(|l| l.starts_with("solving "));
    assert!(started, "mapf {args:?} ended before its search");
    (child, std::thread::spawn(move || lines.map_while(Result::ok).collect()))
}

#[cfg(unix)]
fn send(child: &std::process::Child, signal: &str) {
    let kill = Command::new("kill").args([signal, &child.id().to_string()]).status().unwrap();
    assert!(kill.success());
}

/// Waits at most `secs` for `child` to end (killing it and failing after that).
#[cfg(unix)]
fn wait_at_most(child: &mut std::process::Child, secs: u64) -> std::process::ExitStatus {
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(secs);
    loop {
        if let Some(status) = child.try_wait().unwrap() {
            return status;
        }
        if std::time::Instant::now() > deadline {
            let _ = child.kill();
            let _ = child.wait();
            panic!("mapf did not end within {secs} s of the signal");
        }
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
}

/// A 600-agent instance that no solver finishes in a few seconds, and the `solve`
/// arguments that write both outputs into `dir`.
#[cfg(unix)]
fn long_run(dir: &Path) -> Vec<String> {
    mapf(&["gen", "random-map", "--width", "32", "--height", "32", "-k", "600", "--out-dir", &s(dir), "--name", "d"])
        .expect(0, &[]);
    let (out, stats) = (s(&dir.join("out.txt")), s(&dir.join("stats.json")));
    ["solve", "-a", &s(&dir.join("d.scen")), "-t", "60", "-o", &out, "--stats", &stats].map(String::from).to_vec()
}

/// SIGTERM (Slurm, Kubernetes) stops the search as Ctrl-C does, but exits 143.
#[cfg(unix)]
#[test]
fn sigterm_stops_cleanly_with_143_and_writes_the_outputs() {
    let dir = temp("sigterm");
    let (mut child, rest) = spawn_solving(&long_run(&dir));
    let sent = std::time::Instant::now();
    send(&child, "-TERM");
    let status = wait_at_most(&mut child, 10);
    eprintln!("mapf ended {:.3} s after SIGTERM", sent.elapsed().as_secs_f64());
    let rest = rest.join().unwrap();
    assert_eq!(status.code(), Some(143), "{rest:?}");
    assert!(rest.iter().any(|l| l.starts_with("interrupted: 600 agents")), "{rest:?}");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("stats.json")).unwrap()).unwrap();
    assert_eq!(json["stats"]["status"], "interrupted");
    assert_eq!((&json["interrupted"], &json["signal"]), (&true.into(), &"SIGTERM".into()), "{json}");
    let text = std::fs::read_to_string(dir.join("out.txt")).unwrap();
    assert!(text.starts_with("agents=600\n") && text.contains("\nsolved=0\n"), "{text}");
}

/// Two SIGINTs 1 ms apart (GNU `timeout -s INT` signals the process and its group) are
/// one Ctrl-C: the run still writes its summary and outputs and exits 130.
#[cfg(unix)]
#[test]
fn two_sigints_in_a_row_count_as_one() {
    let dir = temp("two-sigints");
    let (mut child, rest) = spawn_solving(&long_run(&dir));
    send(&child, "-INT");
    std::thread::sleep(std::time::Duration::from_millis(1));
    send(&child, "-INT");
    let status = wait_at_most(&mut child, 10);
    let rest = rest.join().unwrap();
    assert_eq!(status.code(), Some(130), "{rest:?}");
    assert!(rest.iter().any(|l| l.starts_with("interrupted: 600 agents")), "{rest:?}");
    assert!(!rest.iter().any(|l| l.contains("stopped at once")), "{rest:?}");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("stats.json")).unwrap()).unwrap();
    assert_eq!((&json["stats"]["status"], &json["signal"]), (&"interrupted".into(), &"SIGINT".into()), "{json}");
    assert!(std::fs::read_to_string(dir.join("out.txt")).unwrap().contains("\nsolved=0\n"));
}

/// Ctrl-C while `--improve` works on a found plan: the plan so far is written (exit 0),
/// and the summary and the stats file say the improvement was cut short.
#[cfg(unix)]
#[test]
fn ctrl_c_during_improve_says_the_improvement_was_interrupted() {
    let dir = temp("improve-ctrl-c");
    // 300 agents on 64x64: the search takes under a second, the improvement on one
    // thread some 10 s before it finds nothing more (debug build)
    mapf(&["gen", "random-map", "--width", "64", "--height", "64", "-k", "300", "--out-dir", &s(&dir), "--name", "d"])
        .expect(0, &[]);
    let (scen, out, stats) = (s(&dir.join("d.scen")), dir.join("out.txt"), dir.join("stats.json"));
    let args =
        ["solve", "-a", &scen, "--improve", "30", "--improve-threads", "1", "-o", &s(&out), "--stats", &s(&stats)]
            .map(String::from);
    let (mut child, rest) = spawn_solving(&args);
    std::thread::sleep(std::time::Duration::from_millis(1500));
    send(&child, "-INT");
    let status = wait_at_most(&mut child, 10);
    let rest = rest.join().unwrap();
    assert_eq!(status.code(), Some(0), "{rest:?}");
    assert!(rest.iter().any(|l| l.starts_with("improved: SOC ") && l.ends_with(" (interrupted)")), "{rest:?}");
    let json: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&stats).unwrap()).unwrap();
    assert_eq!((&json["stats"]["status"], &json["interrupted"]), (&"solved".into(), &true.into()), "{json}");
    assert!(json["stats"]["phase_ms"]["improve"].as_f64().unwrap() < 20_000.0, "{json}");
    mapf(&["validate", "-a", &scen, "--solution", &s(&out)]).expect(0, &["valid: 300 agents"]);
    // a run that is not signalled says nothing of the kind
    mapf(&["solve", "--improve", "0.2", "--stats", &s(&stats)]).expect(0, &["improved: SOC "]);
    let json: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&stats).unwrap()).unwrap();
    assert!(json["interrupted"] == false && json["signal"].is_null(), "{json}");
}

#[test]
fn help_documents_the_exit_codes() {
    for cmd in [&["--help"][..], &["solve", "--help"], &["validate", "--help"]] {
        let run = mapf(cmd);
        run.expect(0, &["Exit codes:", "130  interrupted", "143  terminated (SIGTERM)", "4    infeasible"]);
    }
    mapf(&["solve", "--help"]).expect(0, &["-N", "-i", "--suboptimality", "--algo", "ecbs"]);
    mapf::<&str>(&[]).expect(2, &["Usage"]);
}

/// `--progress` writes what the solver has got to while it runs, a line a second when
/// standard error is not a terminal: here the high-level search of a tree that grows
/// until the time limit (two agents pass each other through a one-cell pocket at w = 1).
#[test]
fn progress_lines_show_the_search_while_it_runs() {
    let dir = temp("progress");
    let rows = format!("{}\n@.{}\n", ".".repeat(16), "@".repeat(14));
    let map = write(&dir, "pocket.map", &format!("type octile\nheight 2\nwidth 16\nmap\n{rows}"));
    let scen = write(
        &dir,
        "pocket.scen",
        "version 1\n0\tpocket.map\t16\t2\t15\t0\t2\t0\t13\n0\tpocket.map\t16\t2\t2\t0\t15\t0\t13\n",
    );
    let run = mapf(&["solve", "-m", &map, "-a", &scen, "--algo", "ecbs", "-w", "1", "-t", "2.5", "--progress"]);
    let lines: Vec<&str> = run.stderr.lines().filter(|l| l.contains(" s] ")).collect();
    assert!(!lines.is_empty(), "no progress line: {run:#?}");
    assert!(lines.iter().any(|l| l.contains("] search: ") && l.contains("high-level expansions")), "{lines:?}");
    // --quiet shows none, and the two do not go together
    let quiet = mapf(&["solve", "-m", &map, "-a", &scen, "--algo", "ecbs", "-w", "1", "-t", "1.5", "-q"]);
    assert!(!quiet.stderr.contains(" s] "), "{quiet:#?}");
    mapf(&["solve", "-m", &map, "-a", &scen, "-q", "--progress"]).expect(2, &["--progress", "--quiet"]);
}

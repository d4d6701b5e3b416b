//! The catalogue of bad inputs (`docs/bad-inputs.md`), run through the `mapf` binary:
//! one test per input, each asserting the exit code and the exact line the user sees,
//! which names the file, the line (where the problem has one) and the reason.
//!
//! Every test writes its files into a fresh folder and runs the binary there with
//! relative file names, so the messages asserted here are the ones the catalogue quotes.
//! Inputs that `tests/cli.rs` or a library unit test already covers are listed in the
//! catalogue with that test and are not repeated here; the `bad_input_*` tests pin the
//! fixes this catalogue led to.

use std::path::PathBuf;
use std::process::Command;

/// A 3x3 open map and a scenario where two agents swap the ends of the middle row.
const OK_MAP: &str = "type octile\nheight 3\nwidth 3\nmap\n...\n...\n...\n";
const OK_SCEN: &str = "version 1\n0\tok.map\t3\t3\t0\t1\t2\t1\t2\n0\tok.map\t3\t3\t2\t1\t0\t1\t2\n";
/// The same map with an obstacle in the middle.
const OBS_MAP: &str = "type octile\nheight 3\nwidth 3\nmap\n...\n.@.\n...\n";

/// Runs `mapf args` in a fresh folder holding `ok.map`, `ok.scen`, `obs.map` and
/// `files`, and asserts the exit code and that `line` is one whole line of its stderr
/// (errors) or stdout (`validate`'s report). No run may panic.
fn check(test: &str, files: &[(&str, &str)], args: &[&str], code: i32, line: &str) {
    let dir = std::env::temp_dir().join(format!("mapf-bad-inputs-{}-{test}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    for (name, text) in [("ok.map", OK_MAP), ("ok.scen", OK_SCEN), ("obs.map", OBS_MAP)].iter().chain(files) {
        std::fs::write(dir.join(name), text).unwrap();
    }
    let out = Command::new(env!("CARGO_BIN_EXE_mapf")).args(args).current_dir(&dir).output().expect("mapf runs");
    let (stdout, stderr) = (String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    let shown = format!("mapf {}\nstdout:\n{stdout}\nstderr:\n{stderr}", args.join(" "));
    assert_eq!(out.status.code(), Some(code), "{shown}");
    assert!(!stderr.contains("panicked"), "{shown}");
    assert!(stderr.lines().chain(stdout.lines()).any(|l| l == line), "expected the line\n{line}\nin {shown}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// One test: `name: [files] [args] => exit code, "the line"`.
macro_rules! bad_input {
    ($name:ident: [$($file:expr => $text:expr),* $(,)?] [$($arg:expr),* $(,)?] => $code:expr, $line:expr) => {
        #[test]
        fn $name() {
            check(stringify!($name), &[$(($file, $text)),*], &[$($arg),*], $code, $line);
        }
    };
}

/// `solve` on `ok.scen` with the map `bad.map`.
macro_rules! bad_map {
    ($name:ident: $text:expr => $line:expr) => {
        bad_input!($name: ["bad.map" => $text] ["solve", "-m", "bad.map", "-a", "ok.scen"] => 2, $line);
    };
}

/// `solve` on `ok.map` with the scenario `bad.scen`.
macro_rules! bad_scen {
    ($name:ident: $text:expr => $line:expr) => {
        bad_input!($name: ["bad.scen" => $text] ["solve", "-m", "ok.map", "-a", "bad.scen"] => 2, $line);
    };
}

/// `solve` with bad parameters (rejected before the instance is loaded).
macro_rules! bad_param {
    ($name:ident: [$($arg:expr),*] => $line:expr) => {
        bad_input!($name: [] ["solve", "-m", "ok.map", "-a", "ok.scen", $($arg),*] => 2, $line);
    };
}

/// `validate` of the solution file `sol.txt` against `ok.map` / `ok.scen`.
macro_rules! bad_solution {
    ($name:ident: $text:expr => $code:expr, $line:expr) => {
        bad_input!($name: ["sol.txt" => $text] ["validate", "-m", "ok.map", "-a", "ok.scen", "--solution", "sol.txt"]
            => $code, $line);
    };
}

// ---------------------------------------------------------------------------------------
// maps

bad_map!(map_empty_file: "" =>
    "error: bad.map: the file is empty (expected 'type octile', 'height H', 'width W', 'map', then H rows)");
bad_map!(map_wrong_type: "type hex\nheight 3\nwidth 3\nmap\n...\n...\n...\n" =>
    "error: bad.map:1: unsupported map type 'hex' (expected 'type octile')");
bad_map!(map_unknown_header_line: "octile\nheight 3\nwidth 3\nmap\n...\n...\n...\n" =>
    "error: bad.map:1: unexpected header line 'octile' (expected 'type', 'height', 'width' or 'map')");
bad_map!(map_missing_height: "type octile\nwidth 3\nmap\n...\n...\n...\n" =>
    "error: bad.map:3: missing 'height' line before 'map'");
bad_map!(map_missing_map_line: "type octile\nheight 3\nwidth 3\n...\n...\n...\n" =>
    "error: bad.map:4: unexpected header line '...' (expected 'type', 'height', 'width' or 'map')");
bad_map!(map_duplicate_header: "type octile\nheight 3\nwidth 3\nheight 3\nmap\n...\n...\n...\n" =>
    "error: bad.map:4: duplicate 'height' line (first on line 2)");
bad_map!(map_row_too_short: "type octile\nheight 3\nwidth 3\nmap\n...\n..\n...\n" =>
    "error: bad.map:6: row y=1 (from 0) is too short: 2 characters but the header says width 3");
bad_map!(map_row_too_long: "type octile\nheight 3\nwidth 3\nmap\n...\n....\n...\n" =>
    "error: bad.map:6: row y=1 (from 0) is too long: 4 characters but the header says width 3");
bad_map!(map_too_few_rows: "type octile\nheight 4\nwidth 3\nmap\n...\n...\n...\n" =>
    "error: bad.map:8: too few rows: the map ends after 3 rows but the header says height 4");
bad_map!(map_too_many_rows: "type octile\nheight 2\nwidth 3\nmap\n...\n...\n...\n" =>
    "error: bad.map:7: too many rows: text after the 2 rows the header announces (height 2)");
bad_map!(map_negative_height: "type octile\nheight -3\nwidth 3\nmap\n...\n...\n...\n" =>
    "error: bad.map:2: height '-3' is not a whole number");
bad_map!(map_zero_width: "type octile\nheight 3\nwidth 0\nmap\n" =>
    "error: bad.map:3: width is 0; a map needs at least one row and one column");
bad_map!(map_huge_height: "type octile\nheight 99999999999\nwidth 3\nmap\n...\n" =>
    "error: bad.map:2: height 99999999999 is larger than the limit of 65536");
bad_map!(map_huge_area: "type octile\nheight 60000\nwidth 60000\nmap\n...\n" =>
    "error: bad.map:3: a 60000x60000 map has 3600000000 cells, more than the limit of 268435456");
bad_map!(map_non_numeric_width: "type octile\nheight 3\nwidth three\nmap\n...\n...\n...\n" =>
    "error: bad.map:3: width 'three' is not a whole number");

// ---------------------------------------------------------------------------------------
// scenarios

bad_scen!(scen_empty_file: "" => "error: bad.scen: the file is empty (expected a 'version 1' header)");
bad_scen!(scen_missing_version: "0 ok.map 3 3 0 1 2 1 2\n" =>
    "error: bad.scen:1: missing 'version 1' header, found '0 ok.map 3 3 0 1 2 1 2'");
bad_scen!(scen_wrong_version: "version 2\n0\tok.map\t3\t3\t0\t1\t2\t1\t2\n" =>
    "error: bad.scen:1: unsupported scenario version '2' (expected 'version 1')");
bad_scen!(scen_row_too_long: "version 1\n0\tok.map\t3\t3\t0\t1\t2\t1\t2\t5\n" =>
    "error: bad.scen:2: expected 9 fields (bucket map map_width map_height start_x start_y goal_x goal_y \
     optimal_length), found 10");
bad_scen!(scen_non_numeric_coordinate: "version 1\n0\tok.map\t3\t3\tx\t1\t2\t1\t2\n" =>
    "error: bad.scen:2: field 5 (start_x) 'x' is not a whole number");
bad_scen!(scen_negative_coordinate: "version 1\n0\tok.map\t3\t3\t0\t-1\t2\t1\t2\n" =>
    "error: bad.scen:2: field 6 (start_y) '-1' is negative");
bad_scen!(scen_huge_coordinate: "version 1\n0\tok.map\t3\t3\t0\t1\t99999999999\t1\t2\n" =>
    "error: bad.scen:2: field 7 (goal_x) '99999999999' is too large");
bad_scen!(scen_negative_size: "version 1\n0\tok.map\t-3\t3\t0\t1\t2\t1\t2\n" =>
    "error: bad.scen:2: field 3 (map_width) '-3' is negative");
bad_scen!(scen_non_numeric_optimal_length: "version 1\n0\tok.map\t3\t3\t0\t1\t2\t1\tfar\n" =>
    "error: bad.scen:2: field 9 (optimal_length) 'far' is not a number");
bad_scen!(scen_no_agents: "version 1\n" => "error: bad.scen: the instance has no agents");
bad_input!(scen_no_agents_names_no_map: ["bad.scen" => "version 1\n"] ["solve", "-a", "bad.scen"] =>
    2, "error: bad.scen: the scenario has no agents, so it names no map; give the map with --map");
bad_scen!(scen_start_outside_map: "version 1\n0\tok.map\t3\t3\t0\t1\t2\t1\t2\n0\tok.map\t3\t3\t5\t1\t0\t1\t2\n" =>
    "error: bad.scen:3: agent 1: start (5,1) is outside the 3x3 map");
bad_scen!(scen_goal_outside_map: "version 1\n0\tok.map\t3\t3\t0\t1\t2\t3\t2\n" =>
    "error: bad.scen:2: agent 0: goal (2,3) is outside the 3x3 map");
bad_scen!(scen_duplicate_start: "version 1\n0\tok.map\t3\t3\t0\t1\t2\t1\t2\n0\tok.map\t3\t3\t0\t1\t0\t0\t2\n" =>
    "error: bad.scen:3: agents 0 and 1 share the start (0,1)");
bad_scen!(scen_duplicate_goal: "version 1\n0\tok.map\t3\t3\t0\t1\t2\t1\t2\n0\tok.map\t3\t3\t0\t0\t2\t1\t2\n" =>
    "error: bad.scen:3: agents 0 and 1 share the goal (2,1)");
bad_scen!(scen_names_another_map: "version 1\n0\tok.map\t3\t3\t0\t1\t2\t1\t2\n0\tother.map\t3\t3\t2\t1\t0\t1\t2\n" =>
    "error: bad.scen:3: the scenario is for map 'other.map' but the map file is 'ok.map'");
bad_scen!(scen_size_mismatches_map: "version 1\n0\tok.map\t3\t4\t0\t1\t2\t1\t2\n" =>
    "error: bad.scen:2: the scenario says the map is 3x4 but 'ok.map' is 3x3");

bad_input!(scen_start_on_obstacle: ["obs.scen" => "version 1\n0\tobs.map\t3\t3\t1\t1\t2\t1\t2\n"]
    ["solve", "-m", "obs.map", "-a", "obs.scen"] => 2, "error: obs.scen:2: agent 0: start (1,1) is on a blocked cell");
bad_input!(scen_goal_on_obstacle: ["obs.scen" => "version 1\n0\tobs.map\t3\t3\t0\t0\t1\t1\t2\n"]
    ["solve", "-m", "obs.map", "-a", "obs.scen"] => 2, "error: obs.scen:2: agent 0: goal (1,1) is on a blocked cell");

// ---------------------------------------------------------------------------------------
// parameters

bad_param!(w_not_a_number: ["-w", "two"] =>
    "error: invalid value 'two' for '--w <W>': w must be a number >= 1, not 'two'");
bad_param!(bad_input_negative_infinite_w: ["-w", "-inf"] =>
    "error: invalid value '-inf' for '--w <W>': w must be a finite number >= 1, not -inf");
bad_param!(time_limit_infinite: ["-t", "inf"] =>
    "error: invalid value 'inf' for '--time-limit <SECONDS>': the time limit must be a finite number of seconds > 0, \
     not inf");
bad_param!(bad_input_negative_infinite_time_limit: ["-t", "-inf"] =>
    "error: invalid value '-inf' for '--time-limit <SECONDS>': the time limit must be a finite number of seconds > 0, \
     not -inf");
bad_param!(bad_input_negative_improve: ["--improve", "-1"] =>
    "error: invalid value '-1' for '--improve <SECONDS>': must be a finite number of seconds >= 0, not -1");
bad_param!(improve_not_a_number: ["--improve", "some"] =>
    "error: invalid value 'some' for '--improve <SECONDS>': must be a number of seconds, not 'some'");
bad_param!(bad_input_negative_k: ["-k", "-1"] =>
    "error: invalid value '-1' for '--agents <K>': must be a whole number >= 1, not '-1'");
bad_param!(bad_input_huge_k: ["-k", "99999999999999999999"] =>
    "error: invalid value '99999999999999999999' for '--agents <K>': 99999999999999999999 is too large (at most \
     18446744073709551615)");
bad_param!(dp_ecbs_zero_threads: ["--algo", "dp-ecbs", "--threads", "0"] =>
    "error: invalid value '0' for '--threads <N>': must be at least 1, not 0");
bad_param!(bad_input_negative_threads: ["--algo", "dp-ecbs", "--threads", "-2"] =>
    "error: invalid value '-2' for '--threads <N>': must be a whole number >= 1, not '-2'");
bad_param!(memory_limit_zero: ["--memory-limit-mb", "0"] =>
    "error: invalid value '0' for '--memory-limit-mb <N>': must be at least 1, not 0");
bad_param!(output_is_a_directory: ["-o", "."] => "error: .: is a directory, not a file");
bad_param!(output_folder_missing: ["-o", "nowhere/out.txt"] =>
    "error: nowhere/out.txt: the folder nowhere does not exist");

// ---------------------------------------------------------------------------------------
// solution files (`mapf validate`)

/// The header of a hand-written solution for `ok.scen`; timestep t is on line 6 + t.
macro_rules! sol {
    ($($step:expr),* $(,)?) => {
        concat!("agents=2\nmap_file=ok.map\nsolver=hand\nsolved=1\nsolution=\n", $($step, "\n"),*)
    };
}

bad_solution!(solution_empty_file: "" => 2, "error: sol.txt:1: no `agents=` line in the file");
bad_solution!(solution_zero_agents: "agents=0\nsolution=\n" =>
    2, "error: sol.txt: agents=0: there is nothing to check");
bad_solution!(solution_non_numeric_agents: "agents=two\n" =>
    2, "error: sol.txt:1: agents=\"two\" is not a non-negative number");
bad_solution!(solution_step_misses_an_agent: sol!("0:(0,1),(2,1),", "1:(0,0),") =>
    2, "error: sol.txt:7: timestep 1 lists 1 agents but agents=2");
bad_solution!(solution_timestep_out_of_order: sol!("0:(0,1),(2,1),", "2:(0,0),(2,0),") =>
    2, "error: sol.txt:7: timestep 2 where timestep 1 was expected");
bad_solution!(solution_key_given_twice: "agents=2\nsoc=4\nsoc=5\n" => 2, "error: sol.txt:3: `soc=` given twice");
bad_solution!(solution_step_off_the_map: sol!("0:(0,1),(2,1),", "1:(0,0),(3,1),") =>
    1, "sol.txt:7: timestep 1: agent 1 is at (3,1), outside the 3x3 map");
bad_solution!(solution_without_steps: sol!() => 1, "sol.txt: the file holds no solution steps");
bad_solution!(solution_wrong_start: sol!("0:(0,0),(2,1),", "1:(0,1),(2,0),", "2:(1,1),(1,0),", "3:(2,1),(0,0),",
    "4:(2,1),(0,1),") =>
    1, "violation: sol.txt:6: t=0: agent 0 starts at (0,0) instead of its start (0,1)");
bad_solution!(solution_wrong_goal: sol!("0:(0,1),(2,1),", "1:(0,0),(1,1),", "2:(1,0),(0,1),", "3:(2,0),(0,1),") =>
    1, "violation: sol.txt:9: t=3: agent 0 ends at (2,0) instead of its goal (2,1)");
bad_solution!(solution_teleport: sol!("0:(0,1),(2,1),", "1:(0,0),(2,2),", "2:(2,0),(1,2),", "3:(2,1),(0,2),",
    "4:(2,1),(0,1),") =>
    1, "violation: sol.txt:8: t=2: agent 0 jumps from (0,0) to (2,0), which are not neighbours");
bad_solution!(bad_input_collision_names_its_line: sol!("0:(0,1),(2,1),", "1:(1,1),(1,1),", "2:(2,1),(0,1),") =>
    1, "violation: sol.txt:7: t=1: vertex conflict between agents 0 and 1 at (1,1)");
bad_solution!(solution_swap: sol!("0:(0,1),(2,1),", "1:(1,1),(2,1),", "2:(2,1),(1,1),", "3:(2,1),(0,1),") =>
    1, "violation: sol.txt:8: t=2: edge conflict: agents 0 and 1 swap between (1,1) and (2,1)");
bad_input!(solution_target_conflict: [
        "t.scen" => "version 1\n0\tok.map\t3\t3\t0\t0\t1\t0\t1\n0\tok.map\t3\t3\t2\t0\t0\t0\t2\n",
        "sol.txt" => sol!("0:(0,0),(2,0),", "1:(1,0),(2,0),", "2:(1,0),(1,0),", "3:(1,0),(0,0),"),
    ] ["validate", "-m", "ok.map", "-a", "t.scen", "--solution", "sol.txt"] =>
    1, "violation: sol.txt:8: t=2: target conflict: agent 1 is on (1,0), the goal where agent 0 rests since t=1");
bad_input!(solution_missing_agent: ["sol.txt" => "agents=1\nsolution=\n0:(0,1),\n1:(1,1),\n2:(2,1),\n"]
    ["validate", "-m", "ok.map", "-a", "ok.scen", "-k", "2", "--solution", "sol.txt"] =>
    1, "mismatch: the file has 1 agents but the instance has 2");
bad_input!(bad_input_solution_agents_exceed_scenario: ["sol.txt" => "agents=3\nsolution=\n0:(0,1),(2,1),(1,1),\n"]
    ["validate", "-m", "ok.map", "-a", "ok.scen", "--solution", "sol.txt"] =>
    2, "error: sol.txt: agents=3 (-k checks the first K agents): ok.scen: 3 agents requested but the scenario has \
        only 2");
bad_input!(bad_input_solution_agents_exceed_builtin: ["sol.txt" => "agents=101\nsolution=\n"]
    ["validate", "--solution", "sol.txt"] =>
    2, "error: sol.txt: agents=101 (-k checks the first K agents): 101 agents requested but the built-in default \
        instance has only 100 agents");

/// The catalogue names a test for every row; this keeps it from naming one that is gone.
#[test]
fn the_catalogue_names_only_existing_tests() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    let doc = std::fs::read_to_string(root.join("docs/bad-inputs.md")).expect("docs/bad-inputs.md");
    let mut named = 0;
    // Every `path/file.rs::test_name` in the text.
    for (at, _) in doc.match_indices(".rs::") {
        let start = doc[..at].rfind([' ', '`', '|', '(', ',']).map_or(0, |i| i + 1);
        let file = &doc[start..at + 3];
        let rest = &doc[at + 5..];
        let test = &rest[..rest.find(|c: char| !c.is_alphanumeric() && c != '_').unwrap_or(rest.len())];
        let text = std::fs::read_to_string(root.join(file)).unwrap_or_else(|e| panic!("{file}: {e}"));
        // A plain `fn name(` or a row of this file's macros, `name:`.
        let defined = text.contains(&format!("fn {test}(")) || text.contains(&format!("!({test}:"));
        assert!(defined, "docs/bad-inputs.md names {file}::{test}, which does not exist");
        named += 1;
    }
    assert!(named >= 60, "only {named} tests named in the catalogue");
}

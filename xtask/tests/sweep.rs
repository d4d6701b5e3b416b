//! `cargo xtask sweep` end to end on a sweep of a few seconds: run, resume, shards,
//! merge and report, with our own CLI (`mapf`) as an external solver.

use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use test_support::{bench_path, benchmarks_dir};

fn xtask() -> Command {
    Command::new(env!("CARGO_BIN_EXE_xtask"))
}

/// The `mapf` binary of this build, built with the workspace's tests (`cargo test
/// --workspace` builds every member's binaries before any test runs). Panics when it is
/// missing: the external-solver part of the sweep is never skipped.
fn mapf_binary() -> PathBuf {
    let dir = Path::new(env!("CARGO_BIN_EXE_xtask")).parent().expect("the xtask binary has a folder");
    let exe = dir.join(format!("mapf{}", std::env::consts::EXE_SUFFIX));
    assert!(
        exe.is_file(),
        "no mapf binary beside xtask at {}: run cargo test --workspace (or cargo build -p mapf-cli first)",
        exe.display()
    );
    exe
}

/// The vendored benchmark folder, which holds the two random-32-32-20 scenarios the
/// sweep reads.
fn bench_dir() -> PathBuf {
    for i in 1..=2 {
        bench_path(&format!("scens/random-32-32-20-random-{i}.scen"));
    }
    bench_path("maps/random-32-32-20.map");
    benchmarks_dir()
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("xtask-sweep-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn experiment(dir: &Path, mapf: Option<&Path>, with_bench: bool) -> PathBuf {
    let mut text = String::from(
        "name = \"e2e\"\ntime_limit_s = 5\ninstances_per_point = 2\nkill_grace_s = 20\n\n\
         [[families]]\nsource = \"corner\"\nagents = [12, 24]\n\n",
    );
    if with_bench {
        text.push_str(
            "[[families]]\nmap = \"random-32-32-20.map\"\nsource = \"scen\"\n\
             scen = \"random-32-32-20-random-{i}.scen\"\nagents = [20]\n\n",
        );
    }
    text.push_str("[[solvers]]\nname = \"ecbs\"\nalgo = \"ecbs\"\n\n");
    text.push_str("[[solvers]]\nname = \"dp-t2\"\nalgo = \"dp-ecbs\"\nthreads = 2\n\n");
    text.push_str("[[solvers]]\nname = \"pb-t2\"\nalgo = \"pb-ecbs\"\nthreads = 2\n\n");
    if let Some(mapf) = mapf {
        let cmd = format!(
            "{} solve --map {{map}} --scen {{scen}} --agents {{agents}} -t {{time_limit}} --w {{w}} -o {{output}}",
            mapf.display()
        );
        text.push_str(&format!("[[solvers]]\nname = \"mapf-cli\"\nalgo = \"external\"\ncommand = \"{cmd}\"\n\n"));
    }
    text.push_str("[[solvers]]\nname = \"broken\"\nalgo = \"external\"\ncommand = \"/bin/false {output}\"\n");
    let path = dir.join("e2e.toml");
    std::fs::write(&path, text).unwrap();
    path
}

fn run(args: &[&str], envs: &[(&str, &str)]) -> Output {
    let mut c = xtask();
    c.arg("sweep").args(args);
    for (k, v) in envs {
        c.env(k, v);
    }
    for var in ["SLURM_ARRAY_TASK_ID", "SLURM_ARRAY_TASK_COUNT", "SLURM_ARRAY_TASK_MIN", "JOB_COMPLETION_INDEX"] {
        if !envs.iter().any(|(k, _)| *k == var) {
            c.env_remove(var);
        }
    }
    let out = c.output().unwrap();
    assert!(
        out.status.success(),
        "xtask sweep {args:?} failed:\n{}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

fn records(file: &Path) -> Vec<Value> {
    let text = std::fs::read_to_string(file).unwrap();
    text.lines().map(|l| serde_json::from_str(l).unwrap()).collect()
}

fn tasks(records: &[Value]) -> Vec<String> {
    let mut v: Vec<String> = records.iter().map(|r| r["task"].as_str().unwrap().to_string()).collect();
    v.sort();
    v
}

#[test]
fn a_quick_sweep_runs_resumes_shards_and_reports() {
    let mapf = mapf_binary();
    let bench = bench_dir();
    let dir = scratch("e2e");
    let exp = experiment(&dir, Some(&mapf), true);
    let exp_s = exp.to_str().unwrap();
    let out = dir.join("out");
    let out_s = out.to_str().unwrap();
    let mut base: Vec<&str> = vec!["run", exp_s, "--out", out_s];
    let bench_s = bench.to_str().unwrap().to_string();
    base.extend(["--bench-dir", &bench_s]);
    // four solvers and the external mapf, on 2 x 2 corner instances and 2 scenarios
    let (solvers, instances) = (5, 4 + 2);
    let total = solvers * instances;

    // the whole sweep
    run(&base, &[]);
    let all = records(&out.join("runs.jsonl"));
    assert_eq!(all.len(), total);
    for r in &all {
        let solver = r["solver"].as_str().unwrap();
        let status = r["status"].as_str().unwrap();
        if solver == "broken" {
            assert_eq!(status, "failed", "{r}");
            assert!(r["problem"].as_str().unwrap().contains("exit code 1"), "{r}");
        } else {
            assert_eq!(status, "solved", "{r}");
            let (soc, lb) = (r["soc"].as_u64().unwrap(), r["lb"].as_u64().unwrap());
            assert!(soc as f64 <= 2.0 * lb as f64 && lb > 0, "{r}");
        }
        assert_eq!(r["experiment"], "e2e");
        assert!(r["cores"].as_u64().unwrap() >= 1);
        assert!(r["time_limit_s"].as_f64() == Some(5.0));
    }
    let threads: Vec<u64> =
        all.iter().filter(|r| r["solver"] == "pb-t2").map(|r| r["params"]["threads"].as_u64().unwrap()).collect();
    assert!(threads.iter().all(|&t| t == 2) && !threads.is_empty());
    let report = out.join("report");
    let summary = std::fs::read_to_string(report.join("summary.md")).unwrap();
    for name in ["ecbs", "dp-t2", "pb-t2", "broken"] {
        assert!(summary.contains(name), "summary.md lacks {name}");
    }
    for plot in ["corner-60-60-runtime", "corner-60-60-success"] {
        for ext in ["svg", "png"] {
            let f = report.join(format!("{plot}.{ext}"));
            assert!(std::fs::metadata(&f).is_ok_and(|m| m.len() > 100), "{}", f.display());
        }
    }

    // a rerun resumes: nothing left to do, nothing appended
    let again = run(&base, &[]);
    let err = String::from_utf8_lossy(&again.stderr);
    assert!(err.contains(&format!("0 runs done, {total} skipped")), "{err}");
    assert_eq!(records(&out.join("runs.jsonl")).len(), total);

    // --again runs the selected tasks once more; the report counts the latest of each
    let again = run(&[base.as_slice(), &["--again", "--solver", "ecbs"]].concat(), &[]);
    let err = String::from_utf8_lossy(&again.stderr);
    assert!(err.contains(&format!("{instances} runs done, 0 skipped")), "{err}");
    assert!(err.contains(&format!("report of {instances} of {instances} runs")), "{err}");
    let with_again = records(&out.join("runs.jsonl"));
    assert_eq!(with_again.len(), total + instances);
    assert!(with_again[total..].iter().all(|r| r["solver"] == "ecbs"));

    // two shards, one from --shard and one from a Slurm array's environment, merged,
    // give the same runs as the whole sweep
    let sharded = dir.join("sharded");
    let sharded_s = sharded.to_str().unwrap();
    let mut sbase = base.clone();
    sbase[3] = sharded_s;
    run(&[sbase.as_slice(), &["--shard", "0/2"]].concat(), &[]);
    run(&sbase, &[("SLURM_ARRAY_TASK_ID", "1"), ("SLURM_ARRAY_TASK_COUNT", "2")]);
    let s0 = records(&sharded.join("runs.shard-0-of-2.jsonl"));
    let s1 = records(&sharded.join("runs.shard-1-of-2.jsonl"));
    assert_eq!(s0.len() + s1.len(), total);
    assert!(s0.iter().all(|r| r["index"].as_u64().unwrap() % 2 == 0));
    assert!(s1.iter().all(|r| r["index"].as_u64().unwrap() % 2 == 1));
    assert!(!sharded.join("runs.jsonl").exists(), "a shard does not write the merged file");
    run(&["merge", exp_s, "--out", sharded_s], &[]);
    let merged = records(&sharded.join("runs.jsonl"));
    assert_eq!(tasks(&merged), tasks(&all));
    let indices: Vec<u64> = merged.iter().map(|r| r["index"].as_u64().unwrap()).collect();
    assert!(indices.windows(2).all(|w| w[0] < w[1]), "merged in task order");
    run(&["report", exp_s, "--out", sharded_s], &[]);
    assert!(sharded.join("report/summary.md").is_file());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn bad_experiments_and_shards_fail_with_a_reason() {
    let dir = scratch("bad");
    let bad = dir.join("bad.toml");
    std::fs::write(&bad, "name = \"bad\"\ntime_limit_s = -1\ninstances_per_point = 1\n").unwrap();
    let out = xtask().args(["sweep", "run", bad.to_str().unwrap()]).output().unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("bad.toml"), "{err}");
    let out = xtask().args(["sweep", "run", "no-such-experiment"]).output().unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("dense-quick"), "lists the shipped experiments");
    let out = xtask().args(["sweep", "run", "dense-quick", "--shard", "3/3", "--dry-run"]).output().unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("shard"));
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A `bench-one --watch-parent` run ends at once when the sweep that started it is gone
/// (its standard input closes), not at its own time limit: a sweep killed alone leaves
/// no solver behind.
#[test]
fn a_watched_run_ends_with_its_parent() {
    let (map, scen) = (bench_path("maps/random-32-32-20.map"), bench_path("scens/random-32-32-20-random-1.scen"));
    let mut child = xtask()
        .arg("bench-one")
        .arg("--map")
        .arg(&map)
        .arg("--scen")
        .arg(&scen)
        .args(["--agents", "400", "--time-limit", "120", "--watch-parent", "--spec", r#"{"algo":"ecbs"}"#])
        .stdin(std::process::Stdio::piped())
        .stdout(std::process::Stdio::null())
        .spawn()
        .expect("xtask bench-one starts");
    std::thread::sleep(std::time::Duration::from_millis(500));
    assert!(child.try_wait().unwrap().is_none(), "the run ended before its parent did");
    drop(child.stdin.take());
    let t = std::time::Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        assert!(t.elapsed() < std::time::Duration::from_secs(30), "the run outlived its parent");
        std::thread::sleep(std::time::Duration::from_millis(20));
    };
    assert_eq!(status.code(), Some(70), "{status}");
}

/// `sweep list` into a reader that has gone (`cargo xtask sweep list | head`) ends
/// quietly with status 0 instead of an error about the pipe.
#[test]
fn a_listing_into_a_closed_pipe_ends_quietly() {
    for args in [&["sweep", "list"][..], &["sweep", "list", "city"][..]] {
        let mut child = xtask()
            .args(args)
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        // the read end closes before the listing's first line is written
        drop(child.stdout.take());
        let out = child.wait_with_output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(out.status.success(), "{args:?}: {:?} {err}", out.status);
        assert!(err.is_empty(), "{args:?}: {err}");
    }
}

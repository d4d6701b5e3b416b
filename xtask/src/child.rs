//! Runs one instance in a child process (`xtask bench-one`, or an external solver) under
//! a hard kill limit and a memory limit, and turns whatever happened, a report, a crash,
//! a kill or an out-of-memory death, into a [`ChildOutcome`]; nothing here ever aborts a
//! whole sweep. A child stopped by a signal from outside (a scheduler's SIGTERM, Ctrl-C)
//! is [`ChildOutcome::Interrupted`]: no result, to run again. [`Environment`] is what
//! every record says about the machine and the tree.

use crate::bench_one::{ChildReport, parse_report, read_peak_rss_kb};
use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// How often the parent looks at the child.
const POLL: Duration = Duration::from_millis(50);

/// What one child run produced.
#[derive(Debug, Clone, PartialEq)]
pub enum ChildOutcome {
    /// The child printed its report (its validation verdict may still be a failure).
    Report(Box<ChildReport>),
    /// The child ran past the hard limit and was killed.
    Killed { after_s: f64, peak_rss_kb: Option<u64> },
    /// The child died without a report: a panic, an error, a signal.
    Died { how: String, message: String, peak_rss_kb: Option<u64> },
    /// The child's resident memory passed the limit and it was killed.
    OutOfMemory { after_s: f64, peak_rss_kb: u64 },
    /// A signal from outside the sweep stopped the child ([`interrupted`]).
    Interrupted { how: String },
}

/// What a child that printed no report left behind, for callers that read its output
/// themselves (external solvers).
#[derive(Debug, Clone, PartialEq)]
pub struct Finished {
    /// `None` when waiting for it failed.
    pub status: Option<ExitStatus>,
    pub stdout: String,
    pub stderr: String,
    pub wall_s: f64,
    pub peak_rss_kb: Option<u64>,
}

/// How one supervised child ended.
#[derive(Debug, Clone, PartialEq)]
pub enum Supervised {
    Exited(Finished),
    Killed {
        after_s: f64,
        peak_rss_kb: Option<u64>,
    },
    OutOfMemory {
        after_s: f64,
        peak_rss_kb: u64,
    },
    /// A signal from outside the sweep stopped the child ([`interrupted`]).
    Interrupted {
        how: String,
    },
    NotStarted(String),
}

/// Runs `exe args`, killing it after `kill_after`, or as soon as its peak resident
/// memory passes `memory_limit_kb`. With `hold_stdin` the child's standard input is a
/// pipe this process holds open until the child has ended, so that a child that waits
/// for its end (`bench-one --watch-parent`) ends when this process does, however it
/// ends; otherwise the child's standard input is empty.
pub fn supervise(
    exe: &Path,
    args: &[String],
    kill_after: Duration,
    memory_limit_kb: Option<u64>,
    hold_stdin: bool,
) -> Supervised {
    let started = Instant::now();
    let stdin = if hold_stdin { Stdio::piped() } else { Stdio::null() };
    let mut child: Child =
        match Command::new(exe).args(args).stdin(stdin).stdout(Stdio::piped()).stderr(Stdio::piped()).spawn() {
            Ok(c) => c,
            Err(e) => return Supervised::NotStarted(format!("cannot start {}: {e}", exe.display())),
        };
    // dropped when this function returns, after the child has ended
    let _held = child.stdin.take();
    let out = drain(child.stdout.take().expect("stdout is piped"));
    let err = drain(child.stderr.take().expect("stderr is piped"));
    let proc_status = PathBuf::from(format!("/proc/{}/status", child.id()));
    let mut last_rss = None;
    let status = loop {
        match child.try_wait() {
            Ok(Some(s)) => break Some(s),
            Ok(None) => {}
            Err(_) => break None,
        }
        last_rss = read_peak_rss_kb(&proc_status).or(last_rss);
        let over = match (last_rss, memory_limit_kb) {
            (Some(rss), Some(limit)) if rss > limit => Some(rss),
            _ => None,
        };
        if over.is_some() || started.elapsed() >= kill_after {
            let _ = child.kill();
            let _ = child.wait();
            let _ = (out.join(), err.join());
            let after_s = started.elapsed().as_secs_f64();
            return match over {
                Some(peak_rss_kb) => Supervised::OutOfMemory { after_s, peak_rss_kb },
                None => Supervised::Killed { after_s, peak_rss_kb: last_rss },
            };
        }
        std::thread::sleep(POLL);
    };
    let wall_s = started.elapsed().as_secs_f64();
    let stdout = out.join().unwrap_or_default();
    let stderr = err.join().unwrap_or_default();
    if status.is_some_and(interrupted) {
        return Supervised::Interrupted { how: describe_exit(status) };
    }
    Supervised::Exited(Finished { status, stdout, stderr, wall_s, peak_rss_kb: last_rss })
}

fn drain(mut r: impl Read + Send + 'static) -> JoinHandle<String> {
    std::thread::spawn(move || {
        let mut buf = Vec::new();
        let _ = r.read_to_end(&mut buf);
        String::from_utf8_lossy(&buf).into_owned()
    })
}

/// Runs `exe args` (an `xtask bench-one` child, which ends with this process), killing
/// it after `kill_after` or past `memory_limit_kb`, and reads its report.
pub fn run_child(exe: &Path, args: &[String], kill_after: Duration, memory_limit_kb: Option<u64>) -> ChildOutcome {
    let mut args = args.to_vec();
    args.push("--watch-parent".into());
    match supervise(exe, &args, kill_after, memory_limit_kb, true) {
        Supervised::NotStarted(message) => ChildOutcome::Died { how: "not started".into(), message, peak_rss_kb: None },
        Supervised::Killed { after_s, peak_rss_kb } => ChildOutcome::Killed { after_s, peak_rss_kb },
        Supervised::OutOfMemory { after_s, peak_rss_kb } => ChildOutcome::OutOfMemory { after_s, peak_rss_kb },
        Supervised::Interrupted { how } => ChildOutcome::Interrupted { how },
        Supervised::Exited(f) => match parse_report(&f.stdout) {
            Ok(report) => ChildOutcome::Report(Box::new(report)),
            Err(_) => ChildOutcome::Died {
                how: describe_exit(f.status),
                message: tail(&f.stderr, 5),
                peak_rss_kb: f.peak_rss_kb,
            },
        },
    }
}

/// Whether a child ended because of a SIGHUP, SIGINT or SIGTERM, which the sweep never
/// sends (it kills with SIGKILL): a scheduler stopping the job (Slurm at the time limit
/// or on `scancel`, Kubernetes evicting a pod) or Ctrl-C. Dying of the signal and the
/// shells' and `mapf solve`'s exit status 128 + the signal both count. Such a run ended
/// for a reason that is no property of the solver, so it gets no record and runs again
/// on resume. A SIGKILL is not among them: the kernel's out-of-memory killer sends it.
pub fn interrupted(status: ExitStatus) -> bool {
    const STOP: [i32; 3] = [1, 2, 15];
    #[cfg(unix)]
    {
        use std::os::unix::process::ExitStatusExt;
        if status.signal().is_some_and(|s| STOP.contains(&s)) {
            return true;
        }
    }
    status.code().is_some_and(|c| STOP.iter().any(|s| c == 128 + s))
}

/// `exit code 101` or `signal 9 (SIGKILL: out of memory?)`.
pub fn describe_exit(status: Option<ExitStatus>) -> String {
    let Some(status) = status else { return "lost (wait failed)".into() };
    if let Some(code) = status.code() {
        return format!("exit code {code}");
    }
    #[cfg(unix)]
    {
        use std::os::unix::process::ExitStatusExt;
        if let Some(sig) = status.signal() {
            let name = match sig {
                9 => " (SIGKILL: out of memory?)",
                6 => " (SIGABRT)",
                15 => " (SIGTERM)",
                2 => " (SIGINT)",
                1 => " (SIGHUP)",
                11 => " (SIGSEGV)",
                _ => "",
            };
            return format!("signal {sig}{name}");
        }
    }
    status.to_string()
}

/// The last `n` non-empty lines of `text`, joined with ` | `.
pub fn tail(text: &str, n: usize) -> String {
    let lines: Vec<&str> = text.lines().map(str::trim_end).filter(|l| !l.is_empty()).collect();
    lines[lines.len().saturating_sub(n)..].join(" | ")
}

/// Facts about the machine and the tree, recorded with every run.
#[derive(Clone, Debug, Default)]
pub struct Environment {
    pub git_rev: Option<String>,
    pub git_dirty: Option<bool>,
    pub nproc: usize,
    pub host: Option<String>,
}

impl Environment {
    pub fn probe(root: &Path) -> Environment {
        let git = |args: &[&str]| -> Option<String> {
            let out = Command::new("git").arg("-C").arg(root).args(args).output().ok()?;
            out.status.success().then(|| String::from_utf8_lossy(&out.stdout).trim().to_string())
        };
        let host = std::env::var("HOSTNAME")
            .ok()
            .or_else(|| std::fs::read_to_string("/etc/hostname").ok())
            .map(|h| h.trim().to_string())
            .filter(|h| !h.is_empty());
        Environment {
            git_rev: git(&["rev-parse", "--short", "HEAD"]).filter(|s| !s.is_empty()),
            git_dirty: git(&["status", "--porcelain", "--untracked-files=no"]).map(|s| !s.is_empty()),
            nproc: std::thread::available_parallelism().map_or(1, |n| n.get()),
            host,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn which_python() -> bool {
        Command::new("python3").arg("-c").arg("pass").status().is_ok_and(|s| s.success())
    }

    #[test]
    fn tail_keeps_the_last_lines() {
        assert_eq!(tail("a\n\nb\nc\n", 2), "b | c");
        assert_eq!(tail("", 3), "");
    }

    #[cfg(unix)]
    #[test]
    fn crashes_and_kills_become_outcomes() {
        let sh = Path::new("/bin/sh");
        if !sh.exists() {
            return;
        }
        let args = |s: &str| vec!["-c".to_string(), s.to_string()];
        match run_child(sh, &args("echo boom >&2; exit 3"), Duration::from_secs(10), None) {
            ChildOutcome::Died { how, message, .. } => {
                assert_eq!(how, "exit code 3");
                assert_eq!(message, "boom");
            }
            other => panic!("{other:?}"),
        }
        match run_child(sh, &args("kill -9 $$"), Duration::from_secs(10), None) {
            ChildOutcome::Died { how, .. } => assert!(how.starts_with("signal 9"), "{how}"),
            other => panic!("{other:?}"),
        }
        // a signal from outside is an interruption, whether the child dies of it or exits
        // 128 + its number as `mapf solve` does (SIGINT and SIGHUP are sent below as wait
        // statuses: a child inherits them ignored from a sweep started with `&` or nohup)
        for script in ["kill -TERM $$", "exit 143", "exit 130", "exit 129"] {
            match run_child(sh, &args(script), Duration::from_secs(10), None) {
                ChildOutcome::Interrupted { .. } => {}
                other => panic!("{script}: {other:?}"),
            }
        }
        #[cfg(unix)]
        {
            use std::os::unix::process::ExitStatusExt;
            for (signal, stop) in [(1, true), (2, true), (15, true), (9, false), (11, false), (6, false)] {
                assert_eq!(interrupted(ExitStatus::from_raw(signal)), stop, "signal {signal}");
            }
            assert!(!interrupted(ExitStatus::from_raw(142 << 8)));
        }
        match run_child(sh, &args("exit 142"), Duration::from_secs(10), None) {
            ChildOutcome::Died { how, .. } => assert_eq!(how, "exit code 142"),
            other => panic!("{other:?}"),
        }
        match run_child(sh, &args("exec sleep 5"), Duration::from_millis(200), None) {
            ChildOutcome::Killed { after_s, .. } => assert!(after_s < 4.0),
            other => panic!("{other:?}"),
        }
        // a child that grows past a 50 MB limit is killed for it
        let hog = "exec python3 -c 'import time; b = bytearray(200 * 1024 * 1024); time.sleep(10)'";
        if Path::new("/proc/self/status").exists() && which_python() {
            match run_child(sh, &args(hog), Duration::from_secs(8), Some(50 * 1024)) {
                ChildOutcome::OutOfMemory { after_s, peak_rss_kb } => {
                    assert!(after_s < 8.0);
                    assert!(peak_rss_kb > 50 * 1024);
                }
                other => panic!("{other:?}"),
            }
        }
    }
}

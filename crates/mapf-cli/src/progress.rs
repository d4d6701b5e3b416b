//! `mapf solve`'s progress line: what the solver has got to, read from its
//! [`mapf_core::Progress`] by a thread of its own while the solve runs (the solvers never
//! print). On a terminal one line, rewritten four times a second and cleared at the
//! end; elsewhere (`--progress` into a log) a line a second when it has changed.

use mapf_core::progress::{Phase, Progress, Snapshot};
use std::io::Write;
use std::sync::Arc;
use std::sync::mpsc::{self, RecvTimeoutError};
use std::time::{Duration, Instant};

/// How often the line is rewritten on a terminal, and written to a log.
const TERMINAL_EVERY: Duration = Duration::from_millis(250);
const LOG_EVERY: Duration = Duration::from_secs(1);

/// The progress line of `s`, `elapsed` into the solve, for `agents` agents.
pub fn line(s: &Snapshot, elapsed: Duration, agents: usize) -> String {
    let what = match s.phase {
        Phase::Starting => "starting".to_string(),
        Phase::Distances => format!("distance tables of {}", mapf_core::agents(agents)),
        Phase::Root => format!("root: {} of {} agents planned", s.root_done, s.root_total),
        Phase::Search => format!(
            "search: {} high-level expansions, {} conflicts in the last node taken, LB {}",
            s.expanded, s.conflicts, s.lb
        ),
        Phase::Improve => format!("improving the plan: SOC {}", s.soc),
    };
    format!("[{:6.1} s] {what}", elapsed.as_secs_f64())
}

/// Runs `solve` with a [`Progress`] it gives to the solver's budget, showing the line
/// on standard error meanwhile; `terminal` chooses the rewritten line over a log's lines.
pub fn showing<T>(agents: usize, terminal: bool, solve: impl FnOnce(Arc<Progress>) -> T) -> T {
    let progress = Arc::new(Progress::new());
    let started = Instant::now();
    let (stop, stopped) = mpsc::channel::<()>();
    std::thread::scope(|scope| {
        let shown = progress.clone();
        let shower = scope.spawn(move || {
            let every = if terminal { TERMINAL_EVERY } else { LOG_EVERY };
            let mut last = String::new();
            let mut err = std::io::stderr();
            // wakes at each tick, or at once when the solve ends (the sender drops)
            while let Err(RecvTimeoutError::Timeout) = stopped.recv_timeout(every) {
                let text = line(&shown.snapshot(), started.elapsed(), agents);
                if terminal {
                    let _ = write!(err, "\r\x1b[2K{text}");
                    let _ = err.flush();
                } else if text.split_once("] ").map(|p| p.1) != last.split_once("] ").map(|p| p.1) {
                    let _ = writeln!(err, "{text}");
                }
                last = text;
            }
            if terminal && !last.is_empty() {
                let _ = write!(err, "\r\x1b[2K");
                let _ = err.flush();
            }
        });
        let out = solve(progress);
        drop(stop);
        let _ = shower.join();
        out
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_line_says_what_the_phase_has_done() {
        let p = Progress::new();
        let at = Duration::from_millis(12_345);
        assert_eq!(line(&p.snapshot(), at, 3), "[  12.3 s] starting");
        p.phase(Phase::Distances);
        assert_eq!(line(&p.snapshot(), at, 1), "[  12.3 s] distance tables of 1 agent");
        p.root(640, 10_000);
        assert_eq!(line(&p.snapshot(), at, 10_000), "[  12.3 s] root: 640 of 10000 agents planned");
        p.search(17, 230, 401_234);
        assert!(
            line(&p.snapshot(), at, 10_000)
                .ends_with("search: 17 high-level expansions, 230 conflicts in the last node taken, LB 401234")
        );
        p.improve(405_000);
        assert!(line(&p.snapshot(), at, 10_000).ends_with("improving the plan: SOC 405000"));
    }

    #[test]
    fn the_solve_runs_with_the_progress_it_is_given_and_returns_its_value() {
        let got = showing(5, false, |p| {
            p.root(5, 5);
            p.snapshot().root_done
        });
        assert_eq!(got, 5);
    }
}

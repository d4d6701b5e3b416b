//! SIGINT (Ctrl-C) and SIGTERM (what Slurm and Kubernetes send) for `mapf solve`.
//!
//! The first signal raises the budget's cancel flag: the search stops cleanly and the
//! run writes its summary, stats and solution file, exiting 130 (SIGINT) or 143
//! (SIGTERM). A second signal within [`GRACE`] of the first is the same one sent twice
//! (GNU `timeout -s INT` signals the process and then its group) and is ignored. One
//! after that ends the process at once, with 128 + its number, after removing those of
//! this run's output files that it had not written yet: a file of that name left there
//! is an earlier run's, and must not pass for this one's.

use crate::exit::CliResult;
use crate::solve::{temp_beside, write_file};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicI32, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant};

/// How long after the first signal a second one counts as the same.
pub const GRACE: Duration = Duration::from_millis(500);

#[cfg(unix)]
pub use signal_hook::consts::{SIGINT, SIGTERM};
#[cfg(not(unix))]
pub const SIGINT: i32 = 2;
#[cfg(not(unix))]
pub const SIGTERM: i32 = 15;

/// What a signal does, given when the first one came.
#[derive(Debug, PartialEq, Eq)]
pub enum Action {
    /// The first signal: stop the search cleanly.
    Cancel,
    /// The same signal again, within [`GRACE`].
    Ignore,
    /// A second signal: end the process now.
    EndNow,
}

/// The action for a signal at `now` when the first came at `first`.
pub fn decide(first: Option<Instant>, now: Instant) -> Action {
    match first {
        None => Action::Cancel,
        Some(t) if now.saturating_duration_since(t) < GRACE => Action::Ignore,
        Some(_) => Action::EndNow,
    }
}

/// The run's signal state, shared with the handler's thread.
#[derive(Clone)]
pub struct Signals {
    cancel: Arc<AtomicBool>,
    /// The first signal's number, 0 before one came.
    first: Arc<AtomicI32>,
    /// This run's output files not written yet.
    pending: Arc<Mutex<Vec<PathBuf>>>,
}

impl Signals {
    /// No signal yet; `outputs` are the run's `-o` and `--stats` files.
    pub fn new(outputs: Vec<PathBuf>) -> Signals {
        Signals { cancel: Arc::default(), first: Arc::default(), pending: Arc::new(Mutex::new(outputs)) }
    }

    /// The flag the first signal raises (the budget's cancel flag).
    pub fn cancel_flag(&self) -> Arc<AtomicBool> {
        self.cancel.clone()
    }

    /// The first signal's number, if one came.
    pub fn received(&self) -> Option<i32> {
        Some(self.first.load(Ordering::SeqCst)).filter(|&s| s != 0)
    }

    /// The first signal's name.
    pub fn received_name(&self) -> Option<&'static str> {
        self.received().map(|s| if s == SIGTERM { "SIGTERM" } else { "SIGINT" })
    }

    fn pending(&self) -> MutexGuard<'_, Vec<PathBuf>> {
        self.pending.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Writes one of the run's outputs ([`write_file`]); an immediate exit waits for it
    /// to end and then leaves it in place.
    pub fn write(&self, path: &Path, text: &str) -> CliResult<()> {
        let mut pending = self.pending();
        write_file(path, text)?;
        pending.retain(|p| p != path);
        Ok(())
    }

    /// Removes the outputs not written yet, and their temporary files; returns those
    /// that were there.
    pub fn remove_unwritten(&self) -> Vec<PathBuf> {
        let pending = self.pending();
        for p in pending.iter() {
            let _ = std::fs::remove_file(temp_beside(p));
        }
        pending.iter().filter(|p| std::fs::remove_file(p).is_ok()).cloned().collect()
    }

    /// Handles signal `sig` at `now`, the first one having come at `*first`.
    fn on_signal(&self, sig: i32, first: &mut Option<Instant>, now: Instant) {
        match decide(*first, now) {
            Action::Cancel => {
                *first = Some(now);
                self.first.store(sig, Ordering::SeqCst);
                self.cancel.store(true, Ordering::SeqCst);
            }
            Action::Ignore => {}
            Action::EndNow => {
                for p in self.remove_unwritten() {
                    eprintln!("removed {}: an earlier run's file, not this one's", p.display());
                }
                eprintln!("second signal: stopped at once");
                std::process::exit(128 + sig);
            }
        }
    }

    /// Installs the handler (a thread that waits for SIGINT and SIGTERM).
    #[cfg(unix)]
    pub fn install(&self) -> std::io::Result<()> {
        let mut signals = signal_hook::iterator::Signals::new([SIGINT, SIGTERM])?;
        let me = self.clone();
        std::thread::Builder::new().name("signals".into()).spawn(move || {
            let mut first = None;
            for sig in signals.forever() {
                me.on_signal(sig, &mut first, Instant::now());
            }
        })?;
        Ok(())
    }

    /// Installs the handler (Ctrl-C only).
    #[cfg(not(unix))]
    pub fn install(&self) -> std::io::Result<()> {
        let me = self.clone();
        let first = Mutex::new(None);
        ctrlc::set_handler(move || {
            let mut first = first.lock().unwrap_or_else(|e| e.into_inner());
            me.on_signal(SIGINT, &mut first, Instant::now());
        })
        .map_err(std::io::Error::other)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_second_signal_within_the_grace_is_the_same_one() {
        let t = Instant::now();
        assert_eq!(decide(None, t), Action::Cancel);
        assert_eq!(decide(Some(t), t + Duration::from_millis(1)), Action::Ignore);
        assert_eq!(decide(Some(t), t + GRACE - Duration::from_millis(1)), Action::Ignore);
        assert_eq!(decide(Some(t), t + GRACE), Action::EndNow);
        assert_eq!(decide(Some(t), t + Duration::from_secs(5)), Action::EndNow);
    }

    #[test]
    fn the_first_signal_raises_the_flag_and_is_remembered() {
        let signals = Signals::new(Vec::new());
        assert_eq!((signals.received(), signals.received_name()), (None, None));
        let (mut first, t) = (None, Instant::now());
        signals.on_signal(SIGTERM, &mut first, t);
        signals.on_signal(SIGINT, &mut first, t + Duration::from_millis(1));
        assert!(signals.cancel_flag().load(Ordering::SeqCst));
        assert_eq!((signals.received(), signals.received_name()), (Some(SIGTERM), Some("SIGTERM")));
        assert_eq!(first, Some(t));
    }

    /// An immediate exit removes the earlier run's files of the outputs not written yet,
    /// and keeps those this run wrote.
    #[test]
    fn only_unwritten_outputs_are_removed() {
        let dir = std::env::temp_dir().join(format!("mapf-signals-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let (written, old, never) = (dir.join("stats.json"), dir.join("out.txt"), dir.join("none.txt"));
        std::fs::write(&old, "an earlier run's plan").unwrap();
        let signals = Signals::new(vec![written.clone(), old.clone(), never.clone()]);
        signals.write(&written, "this run's stats").unwrap();
        assert_eq!(signals.remove_unwritten(), std::slice::from_ref(&old));
        assert!(!old.exists() && !never.exists());
        assert_eq!(std::fs::read_to_string(&written).unwrap(), "this run's stats");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}

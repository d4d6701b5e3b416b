//! What a running solve has done so far, for a front end that shows it while it runs
//! (solvers never print): the phase, the root's agents, the high-level search's
//! expansions, conflicts and lower bound, the improvement's SOC. A solver writes it
//! through [`crate::Budget::progress`] at the points where it checks its budget anyway;
//! each write is a few relaxed atomic stores, and a solver whose budget carries no
//! `Progress` writes nothing.

use std::sync::atomic::{AtomicU8, AtomicU64, Ordering::Relaxed};

/// The phase a solve is in.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum Phase {
    /// Before any of the others.
    Starting,
    /// The agents' distance tables.
    Distances,
    /// The root of the high-level tree: a path for every agent.
    Root,
    /// The high-level search.
    Search,
    /// The improvement of a plan after the search.
    Improve,
}

impl Phase {
    const ALL: [Phase; 5] = [Phase::Starting, Phase::Distances, Phase::Root, Phase::Search, Phase::Improve];
}

/// The figures of a running solve, written by its threads and read by any other.
#[derive(Debug, Default)]
pub struct Progress {
    phase: AtomicU8,
    root_done: AtomicU64,
    root_total: AtomicU64,
    expanded: AtomicU64,
    conflicts: AtomicU64,
    lb: AtomicU64,
    soc: AtomicU64,
}

/// One reading of a [`Progress`].
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub struct Snapshot {
    pub phase: Phase,
    /// Agents of the root planned so far, of all.
    pub root_done: u64,
    pub root_total: u64,
    /// High-level expansions (of the thread that wrote last), the conflicts of the node
    /// it expanded, and the lower bound then.
    pub expanded: u64,
    pub conflicts: u64,
    pub lb: u64,
    /// The SOC of the plan being improved.
    pub soc: u64,
}

impl Progress {
    pub fn new() -> Progress {
        Progress::default()
    }

    pub fn phase(&self, phase: Phase) {
        self.phase.store(phase as u8, Relaxed);
    }

    /// `done` of `total` agents of the root are planned.
    pub fn root(&self, done: usize, total: usize) {
        self.phase(Phase::Root);
        self.root_done.store(done as u64, Relaxed);
        self.root_total.store(total as u64, Relaxed);
    }

    /// The high-level search has made `expanded` expansions; the node it took has
    /// `conflicts` conflicts, and the lower bound is `lb`.
    pub fn search(&self, expanded: u64, conflicts: usize, lb: u64) {
        self.phase(Phase::Search);
        self.expanded.store(expanded, Relaxed);
        self.conflicts.store(conflicts as u64, Relaxed);
        self.lb.store(lb, Relaxed);
    }

    /// The plan being improved costs `soc`.
    pub fn improve(&self, soc: u64) {
        self.phase(Phase::Improve);
        self.soc.store(soc, Relaxed);
    }

    pub fn snapshot(&self) -> Snapshot {
        Snapshot {
            phase: Phase::ALL.get(self.phase.load(Relaxed) as usize).copied().unwrap_or(Phase::Starting),
            root_done: self.root_done.load(Relaxed),
            root_total: self.root_total.load(Relaxed),
            expanded: self.expanded.load(Relaxed),
            conflicts: self.conflicts.load(Relaxed),
            lb: self.lb.load(Relaxed),
            soc: self.soc.load(Relaxed),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_snapshot_reads_what_was_written_last() {
        let p = Progress::new();
        assert_eq!(p.snapshot().phase, Phase::Starting);
        p.phase(Phase::Distances);
        assert_eq!(p.snapshot().phase, Phase::Distances);
        p.root(64, 1000);
        let s = p.snapshot();
        assert_eq!((s.phase, s.root_done, s.root_total), (Phase::Root, 64, 1000));
        p.search(12, 340, 9876);
        let s = p.snapshot();
        assert_eq!((s.phase, s.expanded, s.conflicts, s.lb), (Phase::Search, 12, 340, 9876));
        p.improve(10200);
        assert_eq!((p.snapshot().phase, p.snapshot().soc), (Phase::Improve, 10200));
        // the root's figures stay as they were
        assert_eq!(p.snapshot().root_done, 64);
    }
}

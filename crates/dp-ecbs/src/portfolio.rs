//! The portfolio rule of DP-ECBS ([`Distribution::Portfolio`](crate::Distribution)) as a
//! solver of its own over the serial search: every thread runs serial ECBS's loop
//! (`ecbs_serial::ecbs::run_with`, with the configuration's high level: DP-EECBS is
//! this with `HighLevel::Ees`) on a tree of its own, grown from a copy of thread 0's
//! root. Thread 0 splits in the configured conflict order (serial ECBS's: the
//! earliest), thread `i > 0` in an order seeded with `i`. Under the mixed rule
//! ([`Distribution::Mixed`](crate::Distribution)) the odd threads run the other high
//! level and thread 1 splits in thread 0's order. Each tree's own lower bound
//! certifies its solutions, since its frontier covers every solution, so the first
//! thread to end its loop (a solution within its bound, its tree exhausted, or a limit)
//! decides the run, and the others give up at their next budget check. The expansion
//! cap and the memory limit are shared: every loop checks the budget against all
//! threads' expansions and nodes ([`Entrant`]'s `BeforeExpand::check`).
//!
//! On one thread this is serial ECBS exactly.

use crate::{Distribution, DpConfig, RootFigures, on_threads, record_threads};
use ecbs_serial::ecbs::run_with;
use ecbs_serial::shell;
use ecbs_serial::{BeforeExpand, Expander, HlNode, Problem};
use lowlevel::Failure;
use mapf_core::{Budget, Limit, Outcome, Stats, Stop, ThreadStats};
use parking_lot::{Condvar, Mutex};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering::Relaxed, Ordering::SeqCst};
use std::time::{Duration, Instant};

/// How long a helper waits for the root before it looks at the run again.
const ROOT_WAIT: Duration = Duration::from_millis(10);

/// What the threads share.
#[derive(Debug, Default)]
struct Race {
    threads: usize,
    /// Thread 0's root once built (`Some(None)`: it could not be built).
    root: Mutex<Option<Option<HlNode>>>,
    root_ready: Condvar,
    /// The first thread to end its loop: its outcome and figures.
    result: Mutex<Option<(Outcome, Stats)>>,
    /// Set once `result` is.
    done: AtomicBool,
    /// All loops' expansions, nodes and node bytes at their last budget check.
    expansions: AtomicU64,
    nodes: AtomicU64,
    bytes: AtomicU64,
    peak_nodes: AtomicU64,
    peak_bytes: AtomicU64,
}

impl Race {
    /// Records a thread's end unless another thread's came first.
    fn finish(&self, outcome: Outcome, stats: Stats) {
        let mut slot = self.result.lock();
        if slot.is_none() {
            *slot = Some((outcome, stats));
        }
        self.done.store(true, SeqCst);
    }
}

/// One thread's loop in the race: its [`BeforeExpand`] step shares the root, counts the
/// loop's work into the race and gives up once another thread has decided the run.
#[derive(Debug)]
struct Entrant<'a> {
    me: usize,
    race: &'a Race,
    /// What this loop had published at its last check.
    expanded: u64,
    nodes: u64,
    bytes: u64,
    /// Whether the loop ended because another thread decided the run (its outcome then
    /// says nothing).
    gave_up: bool,
    figures: ThreadStats,
}

impl Entrant<'_> {
    /// Adds `now - *seen` to `total` (which may fall) and returns the new total.
    fn publish(total: &AtomicU64, seen: &mut u64, now: u64) -> u64 {
        let after = if now >= *seen {
            total.fetch_add(now - *seen, SeqCst) + (now - *seen)
        } else {
            total.fetch_sub(*seen - now, SeqCst) - (*seen - now)
        };
        *seen = now;
        after
    }

    /// Thread 0 builds the root and hands copies to the helpers.
    fn build_root(&mut self, ex: &mut Expander, budget: &Budget) -> Result<HlNode, Failure> {
        let root = ex.root(budget);
        let copy = match &root {
            Ok(r) if self.race.threads > 1 => Some(r.clone()),
            _ => None,
        };
        self.figures.sent = if copy.is_some() { self.race.threads as u64 - 1 } else { 0 };
        *self.race.root.lock() = Some(copy);
        self.race.root_ready.notify_all();
        root
    }

    /// A helper waits for thread 0's root and takes a copy.
    fn copy_root(&mut self) -> Result<HlNode, Failure> {
        let t = Instant::now();
        let mut slot = self.race.root.lock();
        while slot.is_none() && !self.race.done.load(SeqCst) {
            self.race.root_ready.wait_for(&mut slot, ROOT_WAIT);
        }
        self.figures.idle_ms += t.elapsed().as_secs_f64() * 1e3;
        match slot.as_ref() {
            Some(Some(root)) => {
                self.figures.received = 1;
                Ok(root.clone())
            }
            // Thread 0 ends the run (it could not build the root, or stopped).
            _ => {
                self.gave_up = true;
                Err(Failure::Stopped(Stop::Cancelled))
            }
        }
    }
}

impl BeforeExpand for Entrant<'_> {
    fn before_expand(&mut self, _: &mut HlNode, _: u64, _: &mut Expander, _: &Budget) -> Result<(), Stop> {
        Ok(())
    }

    fn root(&mut self, ex: &mut Expander, budget: &Budget) -> Option<Result<HlNode, Failure>> {
        Some(if self.me == 0 { self.build_root(ex, budget) } else { self.copy_root() })
    }

    fn check(&mut self, budget: &Budget, ex: &Expander, nodes: usize, node_bytes: u64) -> Result<(), Stop> {
        if self.race.done.load(SeqCst) {
            self.gave_up = true;
            return Err(Stop::Cancelled);
        }
        let race = self.race;
        let expansions = Entrant::publish(&race.expansions, &mut self.expanded, ex.counters.expanded);
        race.peak_nodes.fetch_max(Entrant::publish(&race.nodes, &mut self.nodes, nodes as u64), Relaxed);
        let bytes = Entrant::publish(&race.bytes, &mut self.bytes, node_bytes);
        race.peak_bytes.fetch_max(bytes, Relaxed);
        // every thread has scratch space like this one's
        let held = || ex.problem.fixed_bytes() + ex.scratch_bytes() * race.threads as u64 + race.bytes.load(Relaxed);
        budget.check_held(expansions, held)
    }
}

/// The portfolio on `problem` with `threads` threads (at least 1); fills in `stats` and
/// returns the outcome of the first thread to end.
pub fn search(
    problem: &Arc<Problem>,
    dp: &DpConfig,
    rule: Distribution,
    threads: usize,
    budget: &Budget,
    stats: &mut Stats,
) -> Outcome {
    let config = &dp.ecbs;
    let race = Race { threads, ..Race::default() };
    let mut expanders: Vec<Expander> = (0..threads)
        .map(|i| {
            let mut ex = shell::expander(problem.clone(), config);
            ex.reasoning = rule.reasoning(i, config.reasoning, dp.helper_reasoning);
            ex.heuristic = rule.heuristic(i, config.heuristic, dp.helper_heuristic);
            // thread 1 with a heuristic thread 0 lacks splits in thread 0's order (its
            // cardinal conflicts first): the heuristic alone makes its tree another one
            ex.choice =
                if i == 1 && ex.heuristic != config.heuristic { config.choice } else { rule.choice(i, config.choice) };
            ex
        })
        .collect();
    let figures = on_threads(&mut expanders, |me, ex| {
        let mut entrant = Entrant {
            me,
            race: &race,
            expanded: 0,
            nodes: 0,
            bytes: 0,
            gave_up: false,
            figures: ThreadStats::default(),
        };
        let mut own = Stats::default();
        let outcome = run_with(ex, rule.high_level(me, config.high_level), budget, &mut own, &mut entrant);
        let root = own.phase_ms.root.filter(|_| me == 0).map(|ms| RootFigures { ms, conflicts: own.root_conflicts });
        if !entrant.gave_up {
            race.finish(outcome, own);
        }
        (ThreadStats { expanded: ex.counters.expanded, ..entrant.figures }, root)
    });
    let Ok(figures) = figures else {
        return Outcome::ResourceLimit(Limit::Threads { asked: threads });
    };
    record_threads(stats, &expanders, figures);
    stats.peak_nodes = race.peak_nodes.load(Relaxed);
    stats.peak_node_bytes = race.peak_bytes.load(Relaxed);
    let (outcome, winner) = race.result.into_inner().expect("a thread that does not give up records its end");
    (stats.soc, stats.makespan, stats.lb) = (winner.soc, winner.makespan, winner.lb);
    outcome
}

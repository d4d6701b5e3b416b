//! The solver vocabulary shared by every crate: the [`Solver`] trait and the
//! [`Handoff`] a run may pass to the step after it, one [`Budget`] that bounds a run,
//! and the [`Outcome`] that says what happened, with the serializable [`Stats`]
//! ([`crate::stats`]) beside it. A result says what happened; every limit is one value.

use crate::dist::DistTable;
use crate::instance::Instance;
use crate::progress::Progress;
use crate::resident::ResidentWatch;
use crate::solution::Solution;
pub use crate::stats::{AutoChoice, GeneratorFigures, ImproveFigures, PbFigures, PhaseTimes, Stats, ThreadStats};
use serde::{Deserialize, Serialize};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// A MAPF solver. Solvers never print; everything they have to say is in the report.
pub trait Solver {
    /// A short name for files and tables, e.g. `ecbs` or `pb-ecbs`.
    fn name(&self) -> String;
    /// Solves `instance` within `budget`.
    fn solve(&mut self, instance: &Instance, budget: &Budget) -> SolveReport;

    /// Where the solver keeps what a run hands to the step after it ([`Handoff`]), if it
    /// ever hands anything over (by default it does not). A solver that does returns its
    /// slot here and fills it with [`HandoffSlot::offer`]; `keep_handoff` and
    /// `take_handoff` then work through it.
    fn handoff_slot(&mut self) -> Option<&mut HandoffSlot> {
        None
    }

    /// Asks the solver to keep, after each run from now on, what a step after it on the
    /// same instance may reuse ([`Handoff`]); `false` stops that and drops what is kept.
    fn keep_handoff(&mut self, keep: bool) {
        if let Some(slot) = self.handoff_slot() {
            slot.keep(keep);
        }
    }

    /// What the last run kept for the next step, taken (`None`: nothing kept).
    fn take_handoff(&mut self) -> Option<Handoff> {
        self.handoff_slot()?.take()
    }
}

/// What a finished run hands to a step after it on the same instance: the ECBS family
/// hand over their per-goal distance tables, which the improvement after the search would
/// otherwise build again. The step checks that they fit before it uses them.
#[derive(Clone, Debug)]
pub struct Handoff {
    /// One table per agent, in agent (goal) order.
    pub tables: Arc<Vec<DistTable>>,
}

/// A solver's [`Handoff`] between a run and the step after it: filled only while the
/// step asks for it ([`Solver::keep_handoff`]), and taken once.
#[derive(Clone, Debug, Default)]
pub struct HandoffSlot {
    keep: bool,
    kept: Option<Handoff>,
}

impl HandoffSlot {
    /// Keep what runs hand over from now on (`false`: stop, and drop what is kept).
    pub fn keep(&mut self, keep: bool) {
        self.keep = keep;
        if !keep {
            self.kept = None;
        }
    }

    /// Drops what an earlier run kept: called as a run starts, so that a run that hands
    /// nothing over leaves nothing stale.
    pub fn clear(&mut self) {
        self.kept = None;
    }

    /// Keeps what `handoff` makes, if asked to (it is not called otherwise).
    pub fn offer(&mut self, handoff: impl FnOnce() -> Handoff) {
        if self.keep {
            self.kept = Some(handoff());
        }
    }

    /// What was kept, taken.
    pub fn take(&mut self) -> Option<Handoff> {
        self.kept.take()
    }
}

impl<S: Solver + ?Sized> Solver for Box<S> {
    fn name(&self) -> String {
        (**self).name()
    }

    fn solve(&mut self, instance: &Instance, budget: &Budget) -> SolveReport {
        (**self).solve(instance, budget)
    }

    fn handoff_slot(&mut self) -> Option<&mut HandoffSlot> {
        (**self).handoff_slot()
    }

    fn keep_handoff(&mut self, keep: bool) {
        (**self).keep_handoff(keep)
    }

    fn take_handoff(&mut self) -> Option<Handoff> {
        (**self).take_handoff()
    }
}

/// What one run produced.
#[derive(Clone, Debug)]
pub struct SolveReport {
    pub outcome: Outcome,
    pub stats: Stats,
}

/// How a run ended. A failure never comes with an empty solution.
#[derive(Clone, Debug)]
pub enum Outcome {
    /// A conflict-free plan; `stats.lb` certifies `soc <= w * lb`.
    Solved(Solution),
    /// The deadline passed first.
    Timeout,
    /// The instance has no solution (the reason names the agents or the proof).
    Infeasible(Infeasibility),
    /// An expansion cap or the memory budget was reached.
    ResourceLimit(Limit),
    /// The cancel flag was raised (Ctrl-C in the CLI).
    Interrupted,
}

/// Why an instance has no solution. `Display` gives the text the CLI prints.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Infeasibility {
    /// These agents' goals lie in another connected component than their starts
    /// (agent indices, ascending; at least one).
    Unreachable { agents: Vec<usize> },
    /// The root could not be built: an agent has no path even without constraints.
    NoRootPath,
    /// Every high-level node was expanded without a solution.
    Exhausted,
    /// An exhaustive search of joint states found no plan, after expanding `explored`.
    NoJointPlan { explored: u64 },
    /// Agents `agents.0 < agents.1` must pass each other on a part of the map with no
    /// branch and no cycle, whose end cells are `ends` (`(x, y)`): there the agents'
    /// order never changes ([`crate::feasibility`], class A).
    Corridor { agents: (usize, usize), ends: ((u32, u32), (u32, u32)) },
    /// A part of the map that is one cycle of `cells` cells through `at` (`(x, y)`):
    /// with a free cell, the named three agents must change their order around it;
    /// when `full`, the two named agents must turn by different amounts
    /// ([`crate::feasibility`], class B).
    Ring { agents: Vec<usize>, cells: usize, at: (u32, u32), full: bool },
    /// A part of the map that is a tree of `cells` cells through `at` with `free` free
    /// cells (0 or 1), where `agent` cannot end on its goal ([`crate::feasibility`],
    /// class C).
    Tree { agent: usize, free: usize, cells: usize, at: (u32, u32) },
    /// `stuck` can never leave the dead-end corridor from its closed end `ends.0` to its
    /// open end `ends.1` (`cells` long, `deeper` agents behind `stuck`, `free` free cells
    /// in its part of the map); its goal lies outside (`other` is `None`), or `other`
    /// would have to get past it ([`crate::feasibility`], class D).
    DeadEnd {
        stuck: usize,
        other: Option<usize>,
        ends: ((u32, u32), (u32, u32)),
        cells: usize,
        deeper: usize,
        free: usize,
    },
    /// A complete search over the joint configurations of `agents` (one part of the
    /// map) reached `states` configurations, none with every agent on its goal
    /// ([`crate::feasibility`], class E).
    NoJointConfiguration { agents: Vec<usize>, states: u64 },
}

/// How many agents a message names before it says how many more.
const NAMED_AGENTS: usize = 10;

impl std::fmt::Display for Infeasibility {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Infeasibility::Unreachable { agents } => {
                f.write_str("goal not reachable from start for agent(s) ")?;
                write_agents(f, agents)
            }
            Infeasibility::NoRootPath => f.write_str("an agent has no path at the root"),
            Infeasibility::Exhausted => f.write_str("the search space is exhausted"),
            Infeasibility::NoJointPlan { explored } => {
                write!(f, "no collision-free joint plan reaches the goals ({explored} joint states explored)")
            }
            Infeasibility::Corridor { agents: (a, b), ends: (p, q) } => write!(
                f,
                "agents {a} and {b} must pass each other in the corridor from {} to {}, which has no branch \
                 and no cycle, so no agent can pass another there",
                xy(*p),
                xy(*q)
            ),
            Infeasibility::Ring { agents, cells, at, full: true } => write!(
                f,
                "agents {} and {} would have to turn by different amounts around the full ring of {cells} \
                 cells through {}, whose agents can only turn all together",
                agents[0],
                agents[1],
                xy(*at)
            ),
            Infeasibility::Ring { agents, cells, at, full: false } => write!(
                f,
                "agents {}, {} and {} must change their order around the ring of {cells} cells through {}, \
                 where no agent can pass another",
                agents[0],
                agents[1],
                agents[2],
                xy(*at)
            ),
            Infeasibility::Tree { agent, free: 0, cells, at } => write!(
                f,
                "agent {agent} cannot move: its part of the map ({cells} cells through {}) is a tree with \
                 no free cell",
                xy(*at)
            ),
            Infeasibility::Tree { agent, free, cells, at } => write!(
                f,
                "agent {agent} cannot end on its goal: its part of the map ({cells} cells through {}) is a \
                 tree with {free} free cell, whose place decides where every agent stands",
                xy(*at)
            ),
            Infeasibility::DeadEnd { stuck, other, ends: (p, q), cells, deeper, free } => {
                write!(
                    f,
                    "agent {stuck} can never leave the dead-end corridor from {} to its opening {} ({}, {} \
                     behind it, {} in its part of the map), ",
                    xy(*p),
                    xy(*q),
                    many(*cells, "cell"),
                    crate::agents(*deeper),
                    many(*free, "free cell"),
                )?;
                match other {
                    None => f.write_str("but its goal lies outside it"),
                    Some(o) => write!(f, "so agent {o} cannot get past it as their goals require"),
                }
            }
            Infeasibility::NoJointConfiguration { agents, states } => {
                write!(
                    f,
                    "no joint configuration reachable from the starts has every agent on its goal (complete \
                     search over {} of agent(s) ",
                    many(*states as usize, "state")
                )?;
                write_agents(f, agents)?;
                f.write_str(")")
            }
        }
    }
}

/// `1 cell`, `2 cells`.
fn many(n: usize, word: &str) -> String {
    if n == 1 { format!("1 {word}") } else { format!("{n} {word}s") }
}

/// `(x,y)`, as the other messages name cells.
fn xy((x, y): (u32, u32)) -> String {
    format!("({x},{y})")
}

/// `agents` separated by commas, at most [`NAMED_AGENTS`] of them and then how many more.
fn write_agents(f: &mut std::fmt::Formatter<'_>, agents: &[usize]) -> std::fmt::Result {
    for (i, a) in agents.iter().take(NAMED_AGENTS).enumerate() {
        write!(f, "{}{a}", if i > 0 { ", " } else { "" })?;
    }
    if agents.len() > NAMED_AGENTS {
        write!(f, " and {} more", agents.len() - NAMED_AGENTS)?;
    }
    Ok(())
}

impl Infeasibility {
    /// [`Infeasibility::Unreachable`] for `instance`'s agents whose goals their starts
    /// cannot reach, if there are any.
    pub fn unreachable(instance: &Instance) -> Option<Infeasibility> {
        let agents = instance.unreachable_agents();
        (!agents.is_empty()).then_some(Infeasibility::Unreachable { agents })
    }
}

/// Which resource ran out.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Limit {
    Expansions,
    Memory,
    /// The system would not start the run's `asked` threads.
    Threads {
        asked: usize,
    },
}

/// The outcome's kind without its payload, for stats files and tables.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Status {
    Solved,
    Timeout,
    Infeasible,
    ResourceLimit,
    Interrupted,
}

impl Outcome {
    pub fn status(&self) -> Status {
        match self {
            Outcome::Solved(_) => Status::Solved,
            Outcome::Timeout => Status::Timeout,
            Outcome::Infeasible(_) => Status::Infeasible,
            Outcome::ResourceLimit(_) => Status::ResourceLimit,
            Outcome::Interrupted => Status::Interrupted,
        }
    }

    pub fn solution(&self) -> Option<&Solution> {
        match self {
            Outcome::Solved(s) => Some(s),
            _ => None,
        }
    }
}

impl From<Stop> for Outcome {
    fn from(s: Stop) -> Outcome {
        match s {
            Stop::Timeout => Outcome::Timeout,
            Stop::Expansions => Outcome::ResourceLimit(Limit::Expansions),
            Stop::Memory => Outcome::ResourceLimit(Limit::Memory),
            Stop::Cancelled => Outcome::Interrupted,
        }
    }
}

impl std::fmt::Display for Status {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Status::Solved => "solved",
            Status::Timeout => "timeout",
            Status::Infeasible => "infeasible",
            Status::ResourceLimit => "resource_limit",
            Status::Interrupted => "interrupted",
        })
    }
}

/// Why a budget check said stop.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum Stop {
    Timeout,
    Expansions,
    Memory,
    Cancelled,
}

/// Every limit of a run in one value, checked in one place ([`Budget::check`]).
/// Tests use expansion caps so that they never depend on the clock.
#[derive(Clone, Debug, Default)]
pub struct Budget {
    pub deadline: Option<Instant>,
    /// Cap on high-level expansions (all threads together).
    pub max_expansions: Option<u64>,
    /// Cap on the estimated bytes a search keeps: its distance tables (one per agent),
    /// each thread's scratch space (conflict-avoidance table, low-level search) and its
    /// high-level nodes.
    pub max_memory_bytes: Option<u64>,
    /// The process's resident memory, read from the system every few milliseconds by
    /// the cheap check ([`Budget::check_time`]): a cap on it, which catches what the
    /// estimate above misses, and the time the process needs to exit with it, by which
    /// the deadline is brought forward. A program that ends when its search does (the
    /// CLI) sets it; a memory limit given on the command line sets both limits.
    pub resident: Option<Arc<ResidentWatch>>,
    pub cancel: Option<Arc<AtomicBool>>,
    /// Where the solver writes how far it has got, for a front end to show; not a limit.
    pub progress: Option<Arc<Progress>>,
}

impl Budget {
    /// No limit at all.
    pub fn unlimited() -> Budget {
        Budget::default()
    }

    /// A deadline `limit` from now.
    pub fn with_time_limit(mut self, limit: Duration) -> Budget {
        self.deadline = Instant::now().checked_add(limit);
        self
    }

    pub fn with_expansions(mut self, cap: u64) -> Budget {
        self.max_expansions = Some(cap);
        self
    }

    pub fn with_memory(mut self, bytes: u64) -> Budget {
        self.max_memory_bytes = Some(bytes);
        self
    }

    /// Watches the process's resident memory ([`ResidentWatch`]), with a cap of `cap`
    /// bytes if given.
    pub fn with_resident_watch(mut self, cap: Option<u64>) -> Budget {
        self.resident = Some(Arc::new(ResidentWatch::new(cap)));
        self
    }

    pub fn with_cancel(mut self, flag: Arc<AtomicBool>) -> Budget {
        self.cancel = Some(flag);
        self
    }

    pub fn with_progress(mut self, progress: Arc<Progress>) -> Budget {
        self.progress = Some(progress);
        self
    }

    /// Writes to the run's [`Progress`], when it has one.
    #[inline]
    pub fn progress(&self, write: impl FnOnce(&Progress)) {
        if let Some(p) = &self.progress {
            write(p);
        }
    }

    /// The cheap part of the check (cancel flag, deadline, resident cap), for inner loops.
    #[inline]
    pub fn check_time(&self) -> Result<(), Stop> {
        if let Some(flag) = &self.cancel
            && flag.load(Ordering::Relaxed)
        {
            return Err(Stop::Cancelled);
        }
        if self.deadline.is_none() && self.resident.is_none() {
            return Ok(());
        }
        let now = Instant::now();
        let reserve = self.resident.as_ref().map_or(Duration::ZERO, |r| r.exit_reserve());
        if self.deadline.is_some_and(|d| now + reserve >= d) {
            return Err(Stop::Timeout);
        }
        if self.resident.as_ref().is_some_and(|r| r.over(now)) {
            return Err(Stop::Memory);
        }
        Ok(())
    }

    /// The full check, given the work done so far.
    pub fn check(&self, expansions: u64, memory_bytes: u64) -> Result<(), Stop> {
        self.check_held(expansions, || memory_bytes)
    }

    /// [`Budget::check`] with the bytes held worked out only when there is a memory cap
    /// to compare them with.
    pub fn check_held(&self, expansions: u64, memory_bytes: impl FnOnce() -> u64) -> Result<(), Stop> {
        self.check_time()?;
        if self.max_expansions.is_some_and(|cap| expansions >= cap) {
            return Err(Stop::Expansions);
        }
        if self.max_memory_bytes.is_some_and(|cap| memory_bytes() >= cap) {
            return Err(Stop::Memory);
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn budget_checks_each_limit() {
        assert_eq!(Budget::unlimited().check(u64::MAX - 1, u64::MAX - 1), Ok(()));
        assert_eq!(Budget::unlimited().with_expansions(5).check(5, 0), Err(Stop::Expansions));
        assert_eq!(Budget::unlimited().with_expansions(5).check(4, 0), Ok(()));
        assert_eq!(Budget::unlimited().with_memory(10).check(0, 10), Err(Stop::Memory));
        // the bytes are worked out only under a memory cap
        assert_eq!(Budget::unlimited().check_held(0, || unreachable!("no memory cap")), Ok(()));
        assert_eq!(Budget::unlimited().with_memory(10).check_held(0, || 9), Ok(()));
        assert_eq!(Budget::unlimited().with_memory(10).check_held(0, || 10), Err(Stop::Memory));
        let past = Budget { deadline: Some(Instant::now()), ..Budget::default() };
        assert_eq!(past.check(0, 0), Err(Stop::Timeout));
        let flag = Arc::new(AtomicBool::new(false));
        let b = Budget::unlimited().with_cancel(flag.clone());
        assert_eq!(b.check_time(), Ok(()));
        flag.store(true, Ordering::Relaxed);
        assert_eq!(b.check_time(), Err(Stop::Cancelled));
    }

    #[test]
    fn infeasibility_reads_as_before() {
        let few = Infeasibility::Unreachable { agents: vec![0, 3] };
        assert_eq!(few.to_string(), "goal not reachable from start for agent(s) 0, 3");
        let many = Infeasibility::Unreachable { agents: (0..12).collect() };
        assert_eq!(
            many.to_string(),
            "goal not reachable from start for agent(s) 0, 1, 2, 3, 4, 5, 6, 7, 8, 9 and 2 more"
        );
        assert_eq!(Infeasibility::NoRootPath.to_string(), "an agent has no path at the root");
        assert_eq!(Infeasibility::Exhausted.to_string(), "the search space is exhausted");
        assert_eq!(
            Infeasibility::NoJointPlan { explored: 7 }.to_string(),
            "no collision-free joint plan reaches the goals (7 joint states explored)"
        );
    }

    #[test]
    fn stop_maps_to_outcome() {
        assert_eq!(Outcome::from(Stop::Memory).status(), Status::ResourceLimit);
        assert_eq!(Outcome::from(Stop::Cancelled).status(), Status::Interrupted);
        assert_eq!(Outcome::from(Stop::Timeout).status(), Status::Timeout);
        assert_eq!(serde_json::to_string(&Status::ResourceLimit).unwrap(), "\"resource_limit\"");
    }
}

//! DP-ECBS (Guo and Yu, "Targeted Parallelization of Conflict-Based Search for
//! Multi-Robot Path Planning", Alg. 1; docs/design.md section 3): decentralized threads, each
//! with its own OPEN, FOCAL, inbox, CAT and low-level scratch, exploring different
//! branches of the ECBS tree at once, with a global lower bound that keeps the `w`
//! guarantee (the protocol: `docs/dp-ecbs-lower-bound.md`).
//!
//! The nodes, expansion, conflicts, bypass and focal queues are `ecbs-serial`'s; this
//! crate holds only the coordination.

mod bound;
mod portfolio;
mod worker;

use ecbs_serial::shell::{self, Shell};
use ecbs_serial::{ConflictChoice, EcbsConfig, Expander, HighLevel, HlHeuristic, Reasoning};
use mapf_core::{Budget, HandoffSlot, Instance, SolveReport, Solver, Stats, ThreadStats};
use serde::{Deserialize, Serialize};

/// Where a thread sends the children of a node it expands.
#[derive(Copy, Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Distribution {
    /// Each child to a uniformly random thread (itself included), seeded per thread from
    /// [`DpConfig::seed`].
    Random,
    /// One child stays, the one FOCAL prefers (fewer conflicts, then lower cost, then
    /// the first); the other goes to thread `(i + 1) mod N`.
    Deterministic,
    /// Thread 0 keeps every child, so it follows serial ECBS's own search exactly, and
    /// sends a copy of the child it would not dive into to the helpers in turn; a
    /// helper keeps all its children. The helpers explore the branches serial ECBS
    /// leaves for later, and whichever thread first pops a conflict-free node within
    /// the bound ends the run. (Not one of the paper's rules.)
    Leader,
    /// Every thread searches a tree of its own from a copy of thread 0's root and keeps
    /// all its children: thread 0 splits as the configuration says (serial ECBS: the
    /// earliest conflict), thread `i > 0` on any of the node's conflicts, picked by a
    /// hash seeded with `i` ([`PORTFOLIO_FIRST`]), so the trees usually part early. Each
    /// tree's own lower bound certifies its solutions (its frontier covers every
    /// solution), and whichever thread first pops a conflict-free node within its bound
    /// ends the run. Thread 0's search is serial ECBS's; its pace is not when the threads
    /// outnumber the cores, and an expansion cap or memory limit is shared by all trees.
    /// The odd threads add [`DpConfig::helper_reasoning`] to the configuration's
    /// reasoning, so on maps where the symmetry reasonings pay (corridors) one tree has
    /// them and on maps where they cost (rooms) another does not. With
    /// [`DpConfig::helper_heuristic`] the odd threads add a high-level heuristic too, and
    /// thread 1 then splits in thread 0's order (the heuristic's cardinal conflicts
    /// first) instead of a seeded one.
    /// (Not one of the paper's rules; it runs as a solver of its own, `portfolio`.)
    #[default]
    Portfolio,
    /// The portfolio with both high levels: the odd threads run the other one (ECBS's
    /// FOCAL where the configuration says EECBS's, and the reverse). Thread 1 splits as
    /// thread 0 does, so on two threads this races serial ECBS against serial EECBS on
    /// the same root; threads from 2 on split in seeded orders, as the portfolio's
    /// helpers do. Each thread's tree certifies its own solutions, as in the portfolio.
    Mixed,
}

impl Distribution {
    pub const ALL: [Distribution; 5] = [
        Distribution::Random,
        Distribution::Deterministic,
        Distribution::Leader,
        Distribution::Portfolio,
        Distribution::Mixed,
    ];

    /// The name in experiment files, records and on command lines (as serde writes it).
    pub fn name(self) -> &'static str {
        match self {
            Distribution::Random => "random",
            Distribution::Deterministic => "deterministic",
            Distribution::Leader => "leader",
            Distribution::Portfolio => "portfolio",
            Distribution::Mixed => "mixed",
        }
    }

    /// Whether the rule runs as the portfolio solver (a tree per thread), not on the
    /// shared workers' queues.
    pub fn is_portfolio(self) -> bool {
        matches!(self, Distribution::Portfolio | Distribution::Mixed)
    }

    /// The high level thread `me` runs under this rule, given the configuration's.
    pub fn high_level(self, me: usize, configured: HighLevel) -> HighLevel {
        match (self, configured) {
            (Distribution::Mixed, HighLevel::Focal) if me % 2 == 1 => HighLevel::Ees,
            (Distribution::Mixed, HighLevel::Ees) if me % 2 == 1 => HighLevel::Focal,
            _ => configured,
        }
    }

    /// The reasoning thread `me` splits with under this rule, given the configuration's
    /// and [`DpConfig::helper_reasoning`]: the portfolio's odd threads add the helper's.
    pub fn reasoning(self, me: usize, configured: Reasoning, helper: Reasoning) -> Reasoning {
        match self {
            Distribution::Portfolio if me % 2 == 1 => configured.or(helper),
            _ => configured,
        }
    }

    /// The high-level heuristic thread `me` uses under this rule, given the
    /// configuration's and [`DpConfig::helper_heuristic`]: the portfolio's odd threads
    /// take the helper's unless it is [`HlHeuristic::Zero`], every other thread the
    /// configuration's.
    pub fn heuristic(self, me: usize, configured: HlHeuristic, helper: HlHeuristic) -> HlHeuristic {
        match self {
            Distribution::Portfolio if me % 2 == 1 && helper != HlHeuristic::Zero => helper,
            _ => configured,
        }
    }

    pub fn parse(s: &str) -> Option<Distribution> {
        Distribution::ALL.into_iter().find(|d| d.name() == s)
    }
}

/// A portfolio helper splits on one of the node's this many earliest conflicts (0: any
/// of them).
// On random-32-32-20 with 400 agents (random-1 to -10, 30 s, 2 threads) the portfolio
// solved 7 of 10 with 0 and 6 with 4; serial ECBS solves 3 in 60 s.
pub const PORTFOLIO_FIRST: usize = 0;

impl Distribution {
    /// How thread `me` chooses the conflict it splits on under this rule, given the
    /// configuration's own choice (thread 0's, and every thread's under the other rules).
    /// A portfolio helper's seed is `me`, mixed with the configured seed if thread 0 is
    /// seeded too, so no two threads build the same tree.
    pub fn choice(self, me: usize, configured: ConflictChoice) -> ConflictChoice {
        match (self, configured) {
            (Distribution::Portfolio, ConflictChoice::Seeded { seed, first }) if me > 0 => {
                ConflictChoice::Seeded { seed: thread_seed(seed, me), first }
            }
            (Distribution::Portfolio, _) if me > 0 => {
                ConflictChoice::Seeded { seed: me as u64, first: PORTFOLIO_FIRST }
            }
            // thread 1 is the other high level on thread 0's order
            (Distribution::Mixed, _) if me > 1 => Distribution::Portfolio.choice(me, configured),
            (Distribution::Mixed, _) => configured,
            _ => configured,
        }
    }
}

/// How thread 0 built the root: its time and conflicts.
#[derive(Copy, Clone, Debug, Default, PartialEq)]
struct RootFigures {
    ms: f64,
    conflicts: u64,
}

/// Runs `work(i, expander i)` on a scoped thread per expander (so none outlives the
/// call) and returns what each returned, in thread order; or, if the process has not
/// the address space for them all ([`mapf_core::resident::room_for_threads`]) or the
/// system will not start them all, the error, with no thread having begun its work
/// (they wait at a gate until every one is started).
fn on_threads<T: Send>(
    expanders: &mut [Expander],
    work: impl Fn(usize, &mut Expander) -> T + Sync,
) -> std::io::Result<Vec<T>> {
    if expanders.len() > 1 && !mapf_core::resident::room_for_threads(expanders.len()) {
        return Err(std::io::Error::from(std::io::ErrorKind::OutOfMemory));
    }
    let work = &work;
    let gate = Gate::default();
    let gate = &gate;
    std::thread::scope(|s| {
        let mut handles = Vec::with_capacity(expanders.len());
        let mut refused = None;
        for (i, ex) in expanders.iter_mut().enumerate() {
            let started = std::thread::Builder::new()
                .name(format!("dp-ecbs-{i}"))
                .spawn_scoped(s, move || gate.wait().then(|| work(i, ex)));
            match started {
                Ok(h) => handles.push(h),
                Err(e) => {
                    refused = Some(e);
                    break;
                }
            }
        }
        gate.open(refused.is_none());
        let done: Vec<Option<T>> = handles.into_iter().map(|h| h.join().expect("a DP-ECBS thread panicked")).collect();
        match refused {
            Some(e) => Err(e),
            None => Ok(done.into_iter().map(|d| d.expect("every thread ran")).collect()),
        }
    })
}

/// Where started threads wait until every thread of the run is started: `open(true)`
/// lets them work, `open(false)` sends them home. (std's lock, not parking_lot's: a
/// thread sent home must not need memory, and parking_lot's first wait on a thread
/// allocates that thread's record.)
#[derive(Default)]
struct Gate {
    state: std::sync::Mutex<Option<bool>>,
    opened: std::sync::Condvar,
}

impl Gate {
    fn open(&self, go: bool) {
        *self.state.lock().unwrap_or_else(|e| e.into_inner()) = Some(go);
        self.opened.notify_all();
    }

    /// Blocks until the gate opens; whether to work.
    fn wait(&self) -> bool {
        let state = self.state.lock().unwrap_or_else(|e| e.into_inner());
        let state = self.opened.wait_while(state, |s| s.is_none()).unwrap_or_else(|e| e.into_inner());
        state.unwrap_or(false)
    }
}

/// Fills in `stats` from the threads' figures (thread 0's root among them, if it built
/// one) and every expander's work.
fn record_threads(stats: &mut Stats, expanders: &[Expander], figures: Vec<(ThreadStats, Option<RootFigures>)>) {
    let (per_thread, roots): (Vec<_>, Vec<_>) = figures.into_iter().unzip();
    if let Some(root) = roots.into_iter().flatten().next() {
        stats.root_conflicts = root.conflicts;
        stats.phase_ms.root = Some(root.ms);
    }
    for ex in expanders {
        shell::add_counters(stats, ex);
    }
    stats.per_thread = per_thread;
}

/// Thread `me`'s own seed from a run's `seed` (distinct for distinct threads).
fn thread_seed(seed: u64, me: usize) -> u64 {
    seed ^ (me as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
}

/// Parameters of DP-ECBS.
#[derive(Clone, Debug, PartialEq)]
pub struct DpConfig {
    /// The serial parameters (w, bypass, low-level effort cap), used by every thread.
    /// Its `high_level` is the portfolio's (every thread runs the serial loop with it);
    /// the other rules keep ECBS's OPEN and FOCAL, with the global lower bound.
    pub ecbs: EcbsConfig,
    /// Worker threads, `>= 1` (more than the cores is fine: idle threads block, and under
    /// the portfolio rule the trees share the cores).
    pub threads: usize,
    pub distribution: Distribution,
    /// The seed of [`Distribution::Random`] (each thread draws from its own generator,
    /// seeded from this and its index); the other rules do not use it.
    pub seed: u64,
    /// The symmetry reasonings the portfolio's odd threads split with besides
    /// `ecbs.reasoning` ([`Distribution::reasoning`]; the other rules do not use it).
    /// Default: all three ([`DEFAULT_HELPER_REASONING`]).
    pub helper_reasoning: Reasoning,
    /// The high-level heuristic of the portfolio's odd threads, in place of
    /// `ecbs.heuristic`, unless it is [`HlHeuristic::Zero`] ([`Distribution::heuristic`];
    /// the other rules do not use it). Default: none; `mapf-solvers` gives DP-EECBS's
    /// helpers WDG over every pair ([`default_helper_heuristic`]) unless told otherwise
    /// (`--helper-heuristic`, or `--hl-heuristic` for every thread).
    pub helper_heuristic: HlHeuristic,
}

/// The high-level heuristic of the portfolio's odd threads when none is configured:
/// WDG over every pair in conflict with EECBS's high level, the tight-bound solver,
/// where it pays on the maps with corridors and rooms (docs/experiment-results.md,
/// "tight-maps", sections 26 and 32); none with ECBS's, which `auto` picks for small
/// instances at any bound.
pub fn default_helper_heuristic(high_level: HighLevel) -> HlHeuristic {
    match high_level {
        HighLevel::Ees => HlHeuristic::WdgAll,
        HighLevel::Focal => HlHeuristic::Zero,
    }
}

/// The portfolio's odd threads split with every symmetry reasoning. On maze-32-32-4 they
/// pay, and elsewhere they can cost (docs/experiment-results.md, "portfolio-reasoning"
/// and "maze-reasoning"). With a tree of each kind the portfolio gets the faster of
/// the two.
pub const DEFAULT_HELPER_REASONING: Reasoning = Reasoning::ALL;

impl Default for DpConfig {
    fn default() -> Self {
        DpConfig {
            ecbs: EcbsConfig::default(),
            threads: 2,
            distribution: Distribution::default(),
            seed: 0,
            helper_reasoning: DEFAULT_HELPER_REASONING,
            helper_heuristic: HlHeuristic::Zero,
        }
    }
}

/// Decentralized parallel ECBS.
#[derive(Clone, Debug, Default)]
pub struct DpEcbs {
    pub config: DpConfig,
    handoff: HandoffSlot,
}

impl DpEcbs {
    pub fn new(config: DpConfig) -> DpEcbs {
        DpEcbs { config, handoff: HandoffSlot::default() }
    }
}

impl Solver for DpEcbs {
    /// `dp-ecbs`, or `dp-eecbs` when the portfolio runs EECBS's high level.
    fn name(&self) -> String {
        match self.config.distribution {
            Distribution::Portfolio | Distribution::Mixed => self.config.ecbs.high_level.solver_name("dp-ecbs"),
            _ => "dp-ecbs".into(),
        }
    }

    fn handoff_slot(&mut self) -> Option<&mut HandoffSlot> {
        Some(&mut self.handoff)
    }

    fn solve(&mut self, instance: &Instance, budget: &Budget) -> SolveReport {
        let cfg = &self.config;
        let threads = cfg.threads.max(1);
        let shell = Shell { name: self.name(), config: &cfg.ecbs, threads, handoff: &mut self.handoff };
        shell.solve(instance, budget, |tables, stats| {
            let problem = tables.build(stats);
            match cfg.distribution {
                rule if rule.is_portfolio() => portfolio::search(&problem, cfg, rule, threads, budget, stats),
                rule => worker::search(&problem, cfg, rule, budget, stats),
            }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_parse_back_and_match_serde() {
        for d in Distribution::ALL {
            assert_eq!(Distribution::parse(d.name()), Some(d));
            assert_eq!(serde_json::to_string(&d).unwrap(), format!("\"{}\"", d.name()));
        }
        assert_eq!(Distribution::parse("Portfolio"), None);
        assert_eq!(Distribution::default(), Distribution::Portfolio);
    }

    #[test]
    fn portfolio_threads_split_in_orders_of_their_own() {
        let rules = [Distribution::Random, Distribution::Deterministic, Distribution::Leader];
        for configured in [ConflictChoice::Earliest, ConflictChoice::Busiest] {
            for rule in rules {
                assert!((0..4).all(|me| rule.choice(me, configured) == configured), "{rule:?}");
            }
            let p = Distribution::Portfolio;
            assert_eq!(p.choice(0, configured), configured);
            let helpers: Vec<_> = (1..8).map(|me| p.choice(me, configured)).collect();
            for (i, c) in helpers.iter().enumerate() {
                assert_eq!(*c, ConflictChoice::Seeded { seed: i as u64 + 1, first: PORTFOLIO_FIRST });
            }
        }
        // a seeded thread 0: every helper's seed differs from it and from each other's
        let zero = ConflictChoice::Seeded { seed: 1, first: 3 };
        let mut seeds = vec![1];
        for me in 1..8 {
            let ConflictChoice::Seeded { seed, first } = Distribution::Portfolio.choice(me, zero) else {
                panic!("helper {me} is not seeded")
            };
            assert_eq!(first, 3);
            assert!(!seeds.contains(&seed), "helper {me} repeats seed {seed}");
            seeds.push(seed);
        }
    }

    #[test]
    fn the_portfolios_odd_threads_take_the_helpers_heuristic() {
        let (p, wdg, zero) = (Distribution::Portfolio, HlHeuristic::Wdg, HlHeuristic::Zero);
        let threads: Vec<_> = (0..4).map(|me| p.heuristic(me, zero, wdg)).collect();
        assert_eq!(threads, [zero, wdg, zero, wdg]);
        let (cg, all) = (HlHeuristic::Cg, HlHeuristic::WdgAll);
        let threads: Vec<_> = (0..4).map(|me| p.heuristic(me, cg, all)).collect();
        assert_eq!(threads, [cg, all, cg, all], "the helper's on the odd threads, the configured elsewhere");
        assert!((0..4).all(|me| p.heuristic(me, cg, zero) == cg), "no helper's: the configured on every thread");
        assert!((0..4).all(|me| Distribution::Mixed.heuristic(me, zero, wdg) == zero));
        assert_eq!(default_helper_heuristic(HighLevel::Ees), HlHeuristic::WdgAll);
        assert_eq!(default_helper_heuristic(HighLevel::Focal), zero);
        assert_eq!(DpConfig::default().helper_heuristic, zero);
    }

    #[test]
    fn the_portfolios_odd_threads_add_the_helpers_reasoning() {
        let none = Reasoning::default();
        let target = Reasoning { target: true, ..none };
        let corridor = Reasoning { corridor: true, ..none };
        let p = Distribution::Portfolio;
        let threads: Vec<_> = (0..5).map(|me| p.reasoning(me, target, corridor)).collect();
        let both = Reasoning { target: true, corridor: true, ..none };
        assert_eq!(threads, [target, both, target, both, target]);
        assert_eq!(p.reasoning(1, none, none), none, "no helper reasoning: the plain portfolio");
        assert_eq!(p.reasoning(3, none, Reasoning::ALL), Reasoning::ALL);
        let rules = [Distribution::Random, Distribution::Deterministic, Distribution::Leader, Distribution::Mixed];
        for rule in rules {
            assert!((0..5).all(|me| rule.reasoning(me, target, Reasoning::ALL) == target), "{rule:?}");
        }
        assert_eq!(DpConfig::default().helper_reasoning, DEFAULT_HELPER_REASONING);
    }

    #[test]
    fn the_mixed_portfolio_alternates_the_high_levels_and_pairs_the_first_two_threads() {
        let m = Distribution::Mixed;
        for (configured, other) in [(HighLevel::Focal, HighLevel::Ees), (HighLevel::Ees, HighLevel::Focal)] {
            let levels: Vec<_> = (0..5).map(|me| m.high_level(me, configured)).collect();
            assert_eq!(levels, [configured, other, configured, other, configured]);
            for rule in [Distribution::Portfolio, Distribution::Random, Distribution::Leader] {
                assert!((0..5).all(|me| rule.high_level(me, configured) == configured), "{rule:?}");
            }
        }
        let configured = ConflictChoice::Earliest;
        assert_eq!(m.choice(0, configured), configured);
        assert_eq!(m.choice(1, configured), configured, "thread 1 is thread 0's search with the other high level");
        for me in 2..6 {
            assert_eq!(m.choice(me, configured), Distribution::Portfolio.choice(me, configured));
        }
        assert!(m.is_portfolio() && Distribution::Portfolio.is_portfolio());
        assert!(!Distribution::Leader.is_portfolio());
    }
}

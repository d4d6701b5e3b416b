//! The PB-ECBS solver (docs/design.md section 4; Guo and Yu, Alg. 2): serial ECBS from
//! `ecbs-serial` (`run_with`, the one copy of the loop) with the parallel bypass phase
//! as its `BeforeExpand` step, all inside a rayon pool of `threads` threads that the run
//! owns.

use crate::bypass::{ParallelBypass, PhaseParams, RepairParams};
use ecbs_serial::EcbsConfig;
use ecbs_serial::ecbs::run_with;
use ecbs_serial::shell::{self, Shell, Tables};
use mapf_core::{Budget, HandoffSlot, Instance, Limit, Outcome, SolveReport, Solver, Stats};
use serde::{Deserialize, Serialize};

/// Counting windows per thread when [`PbConfig::windows`] is `None`: a few per thread
/// let rayon even out windows of unequal work.
pub const WINDOWS_PER_THREAD: usize = 4;

/// The default [`PbConfig::alpha`]. See `docs/pb-ecbs.md` for the measurements.
pub const DEFAULT_ALPHA: usize = 8;

/// The default [`PbConfig::batch`]. See `docs/pb-ecbs.md` for the measurements.
pub const DEFAULT_BATCH: usize = 16;

/// The default [`PbConfig::root_batch`]. See `docs/pb-ecbs.md`.
pub const DEFAULT_ROOT_BATCH: usize = 32;

/// The default [`PbConfig::min_yield`]. See `docs/pb-ecbs.md`.
pub const DEFAULT_MIN_YIELD: f64 = 0.5;

/// The default [`PbConfig::root_effort_cap`]: the low-level cap, as serial ECBS's root.
/// With greed 33 and the shortest-first root a full cap pays; see `docs/pb-ecbs.md`.
pub const DEFAULT_ROOT_EFFORT_CAP: Option<u64> = None;

/// The default [`PbConfig::root_order`]. See `docs/pb-ecbs.md`.
pub const DEFAULT_ROOT_ORDER: RootOrder = RootOrder::Shortest;

/// The default `ecbs.ll_greed` of [`PbConfig`] ([`lowlevel::Query::greed`]: FOCAL nodes of
/// equal conflicts by `g + 1.03 h`). See `docs/pb-ecbs.md`, "Greed".
pub const DEFAULT_GREED: u32 = 33;

/// The default [`PbConfig::root_penalty`]. See `docs/pb-ecbs.md`, "Dense roots".
pub const DEFAULT_ROOT_PENALTY: u32 = 8;

/// The default [`PbConfig::root_safe`]. See `docs/pb-ecbs.md`, "The safe-first root".
pub const DEFAULT_ROOT_SAFE: u64 = 65_536;

/// The default [`PbConfig::repair_group`]. See `docs/pb-ecbs.md`, "Group repair".
pub const DEFAULT_REPAIR_GROUP: usize = 8;

/// The default [`PbConfig::repair_window`]. See `docs/pb-ecbs.md`, "Group repair".
pub const DEFAULT_REPAIR_WINDOW: u64 = 64;

/// The default [`PbConfig::repair_penalty`]. See `docs/pb-ecbs.md`, "Group repair".
pub const DEFAULT_REPAIR_PENALTY: u32 = 64;

/// The order in which the root plans the agents, each against those before it (within
/// [`PbConfig::root_batch`]'s batches).
#[derive(Copy, Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RootOrder {
    /// By index, as serial ECBS plans its root.
    Index,
    /// Shortest start-goal distance first (ties by index). An agent that arrives early
    /// rests on its goal for the rest of the plan; planned first, it is seen by all the
    /// agents that pass later, which go round it, instead of having to wait for all of
    /// them to pass before it may arrive: far fewer conflicts at the root of a large
    /// instance (docs/pb-ecbs.md, "Root order").
    Shortest,
}

impl RootOrder {
    pub const ALL: [RootOrder; 2] = [RootOrder::Index, RootOrder::Shortest];

    /// The name in experiment files, records and on command lines (as serde writes it).
    pub fn name(self) -> &'static str {
        match self {
            RootOrder::Index => "index",
            RootOrder::Shortest => "shortest",
        }
    }

    pub fn parse(s: &str) -> Option<RootOrder> {
        RootOrder::ALL.into_iter().find(|r| r.name() == s)
    }
}

/// Parameters of PB-ECBS.
#[derive(Clone, Debug, PartialEq)]
pub struct PbConfig {
    /// The ECBS underneath: `w`, its own (serial, one child at a time) bypass, and the
    /// low-level effort cap, which the parallel bypass searches use too.
    pub ecbs: EcbsConfig,
    /// Worker threads of the run's pool (`0`: one per available core). `1` runs the
    /// same logic on one thread.
    pub threads: usize,
    /// The parallel bypass phase runs on a popped node with at least this many
    /// conflicts (then goes on while they fall). `usize::MAX` turns it off.
    pub alpha: usize,
    /// Time windows of the parallel conflict count (`k`); `None`:
    /// [`WINDOWS_PER_THREAD`] per thread.
    pub windows: Option<usize>,
    /// The most agents replanned in one round (at least 1). Independent of `threads`,
    /// so that every thread count gives the same result.
    pub batch: usize,
    /// Low-level effort cap of the root's searches; `None`: `ecbs.ll_effort_cap`, as in
    /// serial ECBS. A smaller cap makes the root cheaper and leaves more conflicts to
    /// the parallel rounds.
    pub root_effort_cap: Option<u64>,
    /// Agents planned in parallel at once when the root is built (at least 1), each
    /// against the agents of the batches before it. Independent of `threads`, so that
    /// every thread count gives the same result; `1` with [`RootOrder::Index`] (and
    /// serial ECBS's `ll_greed`, 0) plans the root as serial ECBS does.
    pub root_batch: usize,
    /// Once a phase adopts fewer than this share of its candidates, later nodes skip the
    /// phase (0: every node with `>= alpha` conflicts runs it, as in the paper). On the
    /// warehouse the first phase adopts 85% and later ones almost never search; on
    /// Shanghai_0_256 the later ones adopt about one candidate in ten and double the
    /// low-level work of the tail. Taken within `[0, 1]` (NaN: 0). Every phase ends with
    /// a round that adopted nothing, whose searches count too.
    pub min_yield: f64,
    /// The order in which the root plans the agents.
    pub root_order: RootOrder,
    /// Once many of the root's searches reach the A* backstop without a goal (the table
    /// is dense: see `docs/pb-ecbs.md`, "Dense roots"), the later ones go to a
    /// backstop that weighs each conflict as this many steps
    /// (`lowlevel::Query::backstop_penalty`) after a few thousand expansions without a
    /// goal. `0`: never (every root search as serial ECBS's).
    pub root_penalty: u32,
    /// The safe-first root: each root search first tries the safe-interval search
    /// (`improve::Sipp`) for a path that collides with none of the batches before its
    /// own, within the agent's bound, expanding at most this many intervals; failing
    /// that, the focal search plans it as before. `0`: the focal search only. See
    /// `docs/pb-ecbs.md`, "The safe-first root".
    pub root_safe: u64,
    /// The most agents the group repair replans together (`0`: never repair). The
    /// repair runs on the popped node when the search has stalled: see
    /// `docs/pb-ecbs.md`, "Group repair".
    pub repair_group: usize,
    /// Pops between two looks at whether the search has stalled (at least 1): it has
    /// when the fewest conflicts of any popped node fell by less than a quarter of
    /// this many (or of the conflicts, when they are fewer) since the last look.
    pub repair_window: u64,
    /// What a conflict weighs, in steps, in the repair searches' order (at least 1).
    pub repair_penalty: u32,
}

impl Default for PbConfig {
    fn default() -> Self {
        PbConfig {
            ecbs: EcbsConfig { ll_greed: DEFAULT_GREED, ..EcbsConfig::default() },
            threads: 0,
            alpha: DEFAULT_ALPHA,
            windows: None,
            batch: DEFAULT_BATCH,
            root_effort_cap: DEFAULT_ROOT_EFFORT_CAP,
            root_batch: DEFAULT_ROOT_BATCH,
            min_yield: DEFAULT_MIN_YIELD,
            root_order: DEFAULT_ROOT_ORDER,
            root_penalty: DEFAULT_ROOT_PENALTY,
            root_safe: DEFAULT_ROOT_SAFE,
            repair_group: DEFAULT_REPAIR_GROUP,
            repair_window: DEFAULT_REPAIR_WINDOW,
            repair_penalty: DEFAULT_REPAIR_PENALTY,
        }
    }
}

impl PbConfig {
    /// The thread count a run uses.
    pub fn resolved_threads(&self) -> usize {
        if self.threads > 0 { self.threads } else { std::thread::available_parallelism().map_or(1, |n| n.get()) }
    }

    /// The window count a run uses.
    pub fn resolved_windows(&self) -> usize {
        self.windows.unwrap_or(WINDOWS_PER_THREAD * self.resolved_threads()).max(1)
    }
}

/// PB-ECBS (PB-EECBS with `ecbs.high_level` [`ecbs_serial::HighLevel::Ees`]). A run's
/// `stats.pb` tells what the parallel phase did.
#[derive(Clone, Debug, Default)]
pub struct PbEcbs {
    pub config: PbConfig,
    handoff: HandoffSlot,
}

impl PbEcbs {
    pub fn new(config: PbConfig) -> PbEcbs {
        PbEcbs { config, handoff: HandoffSlot::default() }
    }
}

impl Solver for PbEcbs {
    fn name(&self) -> String {
        self.config.ecbs.high_level.solver_name("pb-ecbs")
    }

    fn handoff_slot(&mut self) -> Option<&mut HandoffSlot> {
        Some(&mut self.handoff)
    }

    fn solve(&mut self, instance: &Instance, budget: &Budget) -> SolveReport {
        let (c, threads) = (&self.config, self.config.resolved_threads());
        let shell = Shell { name: self.name(), config: &c.ecbs, threads, handoff: &mut self.handoff };
        shell.solve(instance, budget, |tables, stats| {
            let pool = mapf_core::resident::room_for_threads(threads).then(|| {
                rayon::ThreadPoolBuilder::new().num_threads(threads).thread_name(|i| format!("pb-ecbs-{i}")).build()
            });
            match pool {
                Some(Ok(pool)) => pool.install(|| run(c, tables, budget, stats, threads)),
                _ => Outcome::ResourceLimit(Limit::Threads { asked: threads }),
            }
        })
    }
}

/// The run proper, on a thread of the run's pool.
fn run(c: &PbConfig, tables: Tables<'_>, budget: &Budget, stats: &mut Stats, threads: usize) -> Outcome {
    // The distance tables are built with rayon, so on this pool's threads.
    let problem = tables.build(stats);
    let mut ex = shell::expander(problem.clone(), &c.ecbs);
    if threads > 1 {
        // Between phases the pool would sit idle while one expansion plans its two
        // children one after the other.
        ex.plan_children_with(|a, b| {
            rayon::join(a, b);
        });
    }
    let params = PhaseParams {
        threads,
        alpha: c.alpha,
        windows: c.resolved_windows(),
        batch: c.batch,
        root_batch: c.root_batch,
        root_cap: c.root_effort_cap,
        min_yield: c.min_yield,
        root_order: c.root_order,
        root_penalty: c.root_penalty,
        root_safe: c.root_safe,
        repair: RepairParams { group: c.repair_group, window: c.repair_window, penalty: c.repair_penalty },
    };
    let mut hook = ParallelBypass::new(problem, params);
    let outcome = run_with(&mut ex, c.ecbs.high_level, budget, stats, &mut hook);
    shell::add_counters(stats, &ex);
    let pll = hook.ll_counters();
    stats.ll_expanded += pll.expanded;
    stats.ll_generated += pll.generated;
    stats.ll_searches += hook.counters.searches + hook.counters.root_searches;
    stats.phase_ms.bypass = Some(ms(hook.bypass_time));
    stats.phase_ms.bypass_accept = Some(ms(hook.accept_time));
    stats.phase_ms.counting = Some(ms(hook.counting_time));
    stats.phase_ms.repair = (hook.counters.repairs > 0).then(|| ms(hook.repair_time));
    stats.pb = Some(hook.counters);
    outcome
}

fn ms(d: std::time::Duration) -> f64 {
    d.as_secs_f64() * 1e3
}

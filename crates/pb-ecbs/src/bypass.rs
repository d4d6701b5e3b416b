//! The parallel bypass phase of PB-ECBS (docs/design.md section 4; Guo and Yu, Alg. 2), run
//! on every popped node through ECBS's [`BeforeExpand`] hook.
//!
//! One round: choose agents ([`crate::select`]), freeze one CAT holding every path of
//! the node except the chosen agents', replan each chosen agent in parallel against it
//! under the node's own constraints, accept candidates in agent order when they keep
//! the node within the bound and lower that agent's conflicts against the *current*
//! paths, then recount all conflicts in parallel over time windows ([`crate::count`]).
//! Rounds repeat while the node's conflicts keep falling; see [`ParallelBypass`].

use crate::count::WindowCounter;
use crate::repair::Repair;
use crate::select::Selector;
use crate::solver::RootOrder;
use ecbs_serial::bypass::{self, Admission};
use ecbs_serial::conflict::{conflicts_of, first_conflict, keep_earliest};
use ecbs_serial::{BeforeExpand, Expander, HlNode, Problem, SharedPath};
use improve::{Reservations, Safe, Sipp};
use lowlevel::{
    Cat, Constraint, ConstraintSet, Failure, FocalSearch, Found, PerThread, Query, SyncedCat, plan_in_batches_settled,
    threshold_of,
};
use mapf_core::{Budget, Cell, PbFigures, Stop};
use parking_lot::RwLock;
use rayon::prelude::*;
use std::collections::VecDeque;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// Root batches over which backstops are counted (see `build_root`).
pub const DENSE_WINDOW: usize = 8;

/// Searches of the last [`DENSE_WINDOW`] root batches that reached the A* backstop
/// without a goal from which the root takes the penalized backstop.
pub const DENSE_BACKSTOPS: u64 = 16;

/// Expansions without a goal after which a root search takes the penalized backstop once
/// the root is dense (or `8 * cap` if that is fewer).
pub const DENSE_BACKSTOP_AFTER: u64 = 2048;

/// A candidate path and its conflicts with the agents not picked in its round.
#[derive(Debug)]
struct Candidate {
    found: Found,
    outside: usize,
}

/// One worker thread's low-level scratch, kept alive for the whole run.
#[derive(Debug, Default)]
pub(crate) struct Worker {
    pub(crate) search: FocalSearch,
    pub(crate) cons: ConstraintSet,
}

/// How hard one search tries (see [`Query`]): the effort cap and the A* backstop.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct Effort {
    pub(crate) cap: Option<u64>,
    pub(crate) backstop: Option<u64>,
    pub(crate) penalty: u32,
}

/// The query for `agent` of `p` under `cons` against `cat`.
pub(crate) fn query<'a>(
    p: &'a Problem,
    agent: usize,
    cons: &'a ConstraintSet,
    cat: &'a Cat,
    effort: Effort,
    budget: &'a Budget,
) -> Query<'a> {
    Query {
        grid: &p.instance.grid,
        dist: &p.dist[agent],
        start: p.instance.starts[agent],
        goal: p.instance.goals[agent],
        constraints: cons,
        cat,
        w: p.w,
        budget: Some(budget),
        effort_cap: effort.cap,
        backstop: effort.backstop,
        backstop_penalty: effort.penalty,
        greed: p.greed,
    }
}

/// Plans `agent` under `constraints` against `cat` on the calling thread's scratch.
fn plan_on_worker(
    workers: &PerThread<Worker>,
    p: &Problem,
    agent: usize,
    constraints: &[Constraint],
    cat: &Cat,
    effort: Effort,
    budget: &Budget,
) -> Result<Found, Failure> {
    let mut w = workers.mine();
    let Worker { search, cons } = &mut *w;
    cons.reset(p.instance.goals[agent], constraints.iter().copied());
    search.search(&query(p, agent, cons, cat, effort, budget))
}

/// The root's reservation table keeps this many timesteps in its dense part (at most
/// `improve::reserve::DENSE_STATES` states); later states go to its hashed part.
const ROOT_TABLE_WINDOW: usize = 256;

/// Agent `a`'s shortest path at the root that collides with nobody in `table` (the
/// batches planned before its own), within its bound `w * dist`, if the safe-interval
/// search finds it within `cap` intervals. With no constraints at the root, the agent's
/// lower bound is its distance, as the focal search's would be.
fn root_safe_path(p: &Problem, a: usize, table: &Reservations, sipp: &mut Sipp, cap: u64) -> Option<Found> {
    let (start, goal) = (p.instance.starts[a], p.instance.goals[a]);
    let lb = p.dist[a].get(start);
    let limit = u32::try_from(threshold_of(p.w, u64::from(lb))).unwrap_or(u32::MAX);
    match sipp.search(&p.instance.grid, &p.dist[a], (start, goal), table, limit, cap) {
        Safe::Path(path) => {
            let cost = (path.len() - 1) as u32;
            Some(Found { path, cost, lb, conflicts: 0 })
        }
        Safe::GaveUp | Safe::NoPath => None,
    }
}

/// Low-level expansions of the workers' searches so far.
fn workers_expanded(workers: &PerThread<Worker>) -> u64 {
    workers.each().map(|w| w.search.counters.expanded).sum()
}

/// Bytes held by the workers' low-level scratch.
fn workers_bytes(workers: &PerThread<Worker>) -> u64 {
    workers.each().map(|w| w.search.bytes() as u64).sum()
}

fn same(a: &SharedPath, b: &SharedPath) -> bool {
    Arc::ptr_eq(a, b)
}

/// Parameters of the phase (see [`crate::PbConfig`]).
#[derive(Clone, Copy, Debug)]
pub struct PhaseParams {
    pub threads: usize,
    pub alpha: usize,
    pub windows: usize,
    pub batch: usize,
    /// Agents planned at once when the root is built (at least 1).
    pub root_batch: usize,
    /// Low-level effort cap of the root's searches (`None`: the expander's).
    pub root_cap: Option<u64>,
    /// Later nodes skip the phase once a phase adopts fewer than this share of its
    /// candidates (0: never).
    pub min_yield: f64,
    /// The order in which the root plans the agents.
    pub root_order: RootOrder,
    /// Penalty per conflict of the root's backstop once the root is dense (0: never
    /// switch; see `build_root`).
    pub root_penalty: u32,
    /// Intervals a root search's safe-interval search may expand before the agent goes
    /// to the focal search (0: no safe-interval search; see `build_root`).
    pub root_safe: u64,
    pub repair: RepairParams,
}

/// When and how the group repair ([`crate::repair`]) runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RepairParams {
    /// The most agents replanned together (0: never repair).
    pub group: usize,
    /// Pops between two looks at whether the search has stalled (at least 1).
    pub window: u64,
    /// The repair searches' penalty per conflict (at least 1).
    pub penalty: u32,
}

/// The stall watch: the fewest conflicts of any popped node, overall and when the
/// current window began, the pop it began at, and its length (the parameter's, doubled
/// after each repair that removed less than a quarter of its node's conflicts).
#[derive(Clone, Copy, Debug)]
struct Stall {
    best: usize,
    window_best: usize,
    from: u64,
    window: u64,
}

/// The [`BeforeExpand`] step of PB-ECBS.
///
/// The phase runs on a node whose conflict count is at least `alpha`, and goes on round
/// after round while the count falls: it stops after a round that adopted nothing (the
/// count did not fall), when no conflict has an agent worth trying, or when the
/// budget's deadline or cancel flag says stop. Each adopted path strictly lowers the
/// node's conflict count, so a phase has at most as many rounds as the node had
/// conflicts. The node keeps its invariants: bypass paths are planned under the node's
/// own constraints, so its per-agent lower bounds (`lbs`, `lb`) stay valid and are left
/// as they are; a path is adopted only if `cost <= floor(w * LB_min)` afterwards and
/// its own cost is `<= floor(w * lbs[a])`; and after a round the conflicts are
/// recounted from the paths.
#[derive(Debug)]
pub struct ParallelBypass {
    problem: Arc<Problem>,
    alpha: usize,
    workers: PerThread<Worker>,
    /// The frozen CAT of a round: the node's paths except the picked agents'.
    cat: SyncedCat<SharedPath>,
    /// Stands for a masked agent in the frozen CAT (an empty path adds nothing).
    empty: SharedPath,
    view: Vec<SharedPath>,
    /// `slot[a]`: index of agent `a` among the round's picks, or `u32::MAX`.
    slot: Vec<u32>,
    selector: Selector,
    counter: WindowCounter,
    root_batch: usize,
    root_cap: Option<u64>,
    root_order: RootOrder,
    root_penalty: u32,
    root_safe: u64,
    min_yield: f64,
    /// Whether every phase so far adopted at least `min_yield` of its candidates.
    paying: bool,
    /// Conflicts the adoptions of the current round removed (checked against the
    /// recount in debug builds).
    resolved_in_round: usize,
    repair_params: RepairParams,
    /// Created at the first repair.
    repairer: Option<Repair>,
    /// Nodes popped so far (every `before_expand` call).
    pops: u64,
    stall: Stall,
    pub counters: PbFigures,
    pub bypass_time: Duration,
    pub counting_time: Duration,
    pub repair_time: Duration,
    /// The serial part of `bypass_time`: the acceptance checks.
    pub accept_time: Duration,
}

impl ParallelBypass {
    /// The phase for `problem`.
    pub fn new(problem: Arc<Problem>, params: PhaseParams) -> Self {
        let n = problem.agents();
        let cells = problem.instance.grid.num_cells();
        ParallelBypass {
            alpha: params.alpha.max(1),
            workers: PerThread::new(params.threads, Worker::default),
            cat: SyncedCat::new(cells),
            empty: Arc::from(Vec::<Cell>::new()),
            view: Vec::with_capacity(n),
            slot: vec![u32::MAX; n],
            selector: Selector::new(n, params.batch),
            counter: WindowCounter::new(cells, &problem.instance.goals, params.windows),
            root_batch: params.root_batch.max(1),
            root_cap: params.root_cap,
            root_order: params.root_order,
            root_penalty: params.root_penalty,
            root_safe: params.root_safe,
            // NaN counts as 0 (never skip).
            min_yield: if params.min_yield.is_nan() { 0.0 } else { params.min_yield.clamp(0.0, 1.0) },
            paying: true,
            resolved_in_round: 0,
            repair_params: params.repair,
            repairer: None,
            pops: 0,
            stall: Stall { best: usize::MAX, window_best: usize::MAX, from: 0, window: params.repair.window.max(1) },
            counters: PbFigures::default(),
            bypass_time: Duration::ZERO,
            counting_time: Duration::ZERO,
            repair_time: Duration::ZERO,
            accept_time: Duration::ZERO,
            problem,
        }
    }

    /// The root, built in parallel: the agents in `root_order`, in consecutive batches of `root_batch`,
    /// each planned against the paths of every batch before its own (one CAT, frozen
    /// while a batch's searches run on the pool). Agents of one batch do not see each
    /// other; the bypass rounds resolve what that leaves. The batches do not depend on
    /// the thread count, so neither does the root. The root's effort cap changes only
    /// which valid path a search returns, never a bound.
    ///
    /// Once [`DENSE_BACKSTOPS`] of the searches of the last [`DENSE_WINDOW`] batches have
    /// reached the A* backstop without a goal, the table is dense (no conflict-free way
    /// exists for many agents, and a search finds that out only by expanding every
    /// conflict-free state within the bound): with a `root_penalty`, every later search
    /// takes the penalized backstop ([`lowlevel::Query::backstop_penalty`]) after
    /// [`DENSE_BACKSTOP_AFTER`] expansions without a goal (`8 * cap` if fewer). Both orders keep the bound
    /// and the exact `lb`; the switch depends on the batches' results only.
    fn build_root(&mut self, ex: &mut Expander, budget: &Budget) -> Result<HlNode, Failure> {
        let p = self.problem.clone();
        let n = p.agents();
        let cap = self.root_cap.or(ex.effort_cap);
        let sparse = Effort { cap, ..Effort::default() };
        // never later than the plain backstop (`8 * cap`)
        let after = DENSE_BACKSTOP_AFTER.min(cap.map_or(u64::MAX, |c| c.saturating_mul(8)));
        let dense_effort = Effort { cap, backstop: Some(after), penalty: self.root_penalty };
        let dense = AtomicBool::new(false);
        let workers = &self.workers;
        let backstops = || workers.each().map(|w| w.search.counters.backstops).sum::<u64>();
        let backstops_before = backstops();
        // backstops so far after each of the last `DENSE_WINDOW` batches, and before them
        let mut recent: VecDeque<u64> = VecDeque::from([0]);
        let mut dense_from = None;
        // every start reaches its goal (`precheck`)
        let to_go: Vec<u32> = (0..n).map(|a| p.dist[a].get(p.instance.starts[a])).collect();
        let mut order: Vec<usize> = (0..n).collect();
        if self.root_order == RootOrder::Shortest {
            // stable: ties keep index order
            order.sort_by_key(|&a| to_go[a]);
        }
        // The safe-first root: a reservation table of the paths kept so far, which the
        // batches' safe-interval searches read and `settle` adds each kept path to.
        let safe_cap = self.root_safe;
        let cells = p.instance.grid.num_cells();
        let reserved = RwLock::new(Reservations::new(if safe_cap > 0 { cells } else { 1 }, ROOT_TABLE_WINDOW));
        let sipps = PerThread::new(if safe_cap > 0 { workers.len() } else { 1 }, Sipp::new);
        // whether agent `a`'s current root path came from the safe-interval search
        let from_safe: Vec<AtomicBool> =
            (0..if safe_cap > 0 { n } else { 0 }).map(|_| AtomicBool::new(false)).collect();
        let plan = |a: usize, cat: &Cat| {
            if safe_cap > 0
                && let Some(found) = root_safe_path(&p, a, &reserved.read(), &mut sipps.mine(), safe_cap)
            {
                from_safe[a].store(true, Ordering::Relaxed);
                return Ok(found);
            }
            let effort = if dense.load(Ordering::Relaxed) { dense_effort } else { sparse };
            plan_on_worker(workers, &p, a, &[], cat, effort, budget)
        };
        // the memory budget also holds while the root is built (its table grows)
        let check = |cat: &Cat, done: &[Found]| {
            budget.progress(|q| q.root(done.len(), n));
            recent.push_back(backstops() - backstops_before);
            if recent.len() > DENSE_WINDOW + 1 {
                recent.pop_front();
            }
            let in_window = recent.back().copied().unwrap_or(0) - recent.front().copied().unwrap_or(0);
            if self.root_penalty > 0 && dense_from.is_none() && in_window >= DENSE_BACKSTOPS {
                dense.store(true, Ordering::Relaxed);
                dense_from = Some(done.len());
            }
            let held = || {
                let paths: usize = done.iter().map(|f| f.path.len() * std::mem::size_of::<Cell>()).sum();
                let safe = if safe_cap > 0 { reserved.read().bytes() } else { 0 };
                p.fixed_bytes() + (paths + cat.bytes() + safe) as u64 + workers_bytes(workers)
            };
            budget.check_held(0, held).map_err(Failure::Stopped)
        };
        let mut table = Cat::new(p.instance.grid.num_cells());
        // Every path moves at least its distance, and most paths are about that long:
        // sized once, the table does not grow and rehash between batches (the serial part).
        let reachable = to_go.iter().filter(|&&d| d != lowlevel::UNREACHABLE).map(|&d| d as usize);
        let (longest, moves) = reachable.fold((0, 0), |(l, m), d| (l.max(d + 1), m + d));
        table.reserve(longest, moves);
        // A safe path that avoided the batches before its own but not an agent before it
        // in its batch is planned again, serially, against all of them. (A focal path is
        // an agent's whose safe-interval search already failed against the batches
        // before: it is not tried again.)
        let settle = |a: usize, found: Found, _: &Cat| {
            if safe_cap == 0 {
                return found;
            }
            let mut table = reserved.write();
            let mut found = found;
            if from_safe[a].load(Ordering::Relaxed)
                && !table.admits(&found.path)
                && let Some(again) = root_safe_path(&p, a, &table, &mut sipps.mine(), safe_cap)
            {
                found = again;
            }
            table.insert_crossing(a as u32, &found.path);
            found
        };
        let found = plan_in_batches_settled(&order, &mut table, self.root_batch, plan, settle, check)?;
        self.counters.root_safe = from_safe.iter().filter(|f| f.load(Ordering::Relaxed)).count() as u64;
        self.counters.root_penalized = dense_from.map_or(0, |d| (n - d) as u64);
        let lbs: Vec<u32> = found.iter().map(|f| f.lb).collect();
        let paths: Vec<SharedPath> = found.into_iter().map(|f| f.path.into()).collect();
        // The root's table becomes the rounds' frozen CAT: their first sync then costs
        // only the picked agents, not a whole table built again on one thread.
        self.cat = SyncedCat::holding(table, &paths);
        self.counters.root_searches = n as u64;
        self.counters.root_ll_expanded = self.ll_counters().expanded;
        let conflicts = self.counter.count(&paths);
        ex.counters.generated += 1;
        Ok(HlNode::root(paths, lbs, conflicts))
    }

    /// Low-level expansions and generations of the phase's searches.
    pub fn ll_counters(&self) -> lowlevel::Counters {
        let mut total = lowlevel::Counters::default();
        for w in self.workers.each() {
            let c = w.search.counters;
            total.expanded += c.expanded;
            total.generated += c.generated;
        }
        total
    }

    /// The constraints of each picked agent, in one walk along the node's chain
    /// (`slot` must map the picks to their indices).
    fn constraints_of(&self, node: &HlNode, picks: &[u32]) -> Vec<Vec<Constraint>> {
        let mut lists = vec![Vec::new(); picks.len()];
        let mut link = node.constraints.as_deref();
        while let Some(l) = link {
            if l.others {
                for (list, &x) in lists.iter_mut().zip(picks) {
                    if l.applies_to(x) {
                        list.extend(l.added());
                    }
                }
            } else {
                let s = self.slot[l.agent as usize];
                if s != u32::MAX {
                    lists[s as usize].extend(l.added());
                }
            }
            link = l.parent.as_deref();
        }
        lists
    }

    /// Replans every picked agent in parallel against one frozen CAT, and counts each
    /// candidate's conflicts with the agents that are not picked (`slot` must map the
    /// picks to their indices).
    fn search_all(
        &mut self,
        node: &HlNode,
        picks: &[u32],
        effort_cap: Option<u64>,
        budget: &Budget,
    ) -> Vec<Result<Candidate, Failure>> {
        let lists = self.constraints_of(node, picks);
        self.view.clear();
        self.view.extend(node.paths.iter().cloned());
        for &a in picks {
            self.view[a as usize] = self.empty.clone();
        }
        let cat = self.cat.sync(&self.view, None, same);
        let effort = Effort { cap: effort_cap, ..Effort::default() };
        let (p, workers, slot) = (&*self.problem, &self.workers, &self.slot);
        picks
            .par_iter()
            .zip(lists)
            .with_max_len(1)
            .map(|(&agent, list)| {
                let found = plan_on_worker(workers, p, agent as usize, &list, cat, effort, budget)?;
                // The CAT holds exactly the unpicked agents, so this finds every conflict
                // with them (and perhaps some with picked agents' old paths: dropped).
                let outside = conflicts_of(agent, &found.path, &node.paths, cat)
                    .iter()
                    .filter(|c| slot[if c.a == agent { c.b } else { c.a } as usize] == u32::MAX)
                    .count();
                Ok(Candidate { found, outside })
            })
            .collect()
    }

    /// Adopts the candidates that keep `node` within `threshold` and lower their agent's
    /// conflicts, in agent order; returns how many were adopted.
    ///
    /// A candidate's conflicts with the unpicked agents were counted in parallel, and
    /// the old path's come from the node's (exact) conflicts: neither changes during the
    /// round. Conflicts with the other picked agents are counted here, pairwise against
    /// their current paths (new if adopted earlier in the round), so both counts are
    /// exact.
    fn accept(
        &mut self,
        node: &mut HlNode,
        picks: &[u32],
        results: Vec<Result<Candidate, Failure>>,
        threshold: u64,
    ) -> usize {
        let mut old_outside = vec![0usize; picks.len()];
        for c in &node.conflicts {
            let (sa, sb) = (self.slot[c.a as usize], self.slot[c.b as usize]);
            if sa != u32::MAX && sb == u32::MAX {
                old_outside[sa as usize] += 1;
            } else if sb != u32::MAX && sa == u32::MAX {
                old_outside[sb as usize] += 1;
            }
        }
        let mut accepted = 0;
        self.resolved_in_round = 0;
        for (i, (&agent, result)) in picks.iter().zip(results).enumerate() {
            let a = agent as usize;
            let Ok(Candidate { found, outside }) = result else {
                self.counters.not_better += 1;
                self.selector.reject(agent, &node.paths[a]);
                continue;
            };
            // ECBS's bypass rule: both bounds, then fewer conflicts for the agent.
            let inside = |path: &[Cell]| {
                picks
                    .iter()
                    .filter(|&&b| b != agent && first_conflict(agent, path, b, &node.paths[b as usize]).is_some())
                    .count()
            };
            let conflicts = || (old_outside[i] + inside(&node.paths[a]), outside + inside(&found.path));
            match bypass::admit(node, a, found.cost as u64, self.problem.w, threshold, conflicts) {
                Admission::Adopt { cost, fewer_by } => {
                    self.resolved_in_round += fewer_by;
                    node.paths[a] = found.path.into();
                    node.cost = cost;
                    self.selector.accept(agent);
                    accepted += 1;
                }
                Admission::OverBound => {
                    self.counters.over_bound += 1;
                    self.selector.reject(agent, &node.paths[a]);
                }
                Admission::NotFewer => {
                    self.counters.not_better += 1;
                    self.selector.reject(agent, &node.paths[a]);
                }
            }
        }
        self.counters.accepted += accepted as u64;
        accepted
    }

    /// One round on `node`; returns the number of paths adopted.
    fn round(&mut self, node: &mut HlNode, threshold: u64, ex: &Expander, budget: &Budget) -> Result<usize, Stop> {
        let picks = self.selector.choose(node);
        if picks.is_empty() {
            return Ok(0);
        }
        let t0 = Instant::now();
        self.counters.rounds += 1;
        self.counters.searches += picks.len() as u64;
        for (i, &a) in picks.iter().enumerate() {
            self.slot[a as usize] = i as u32;
        }
        let results = self.search_all(node, &picks, ex.effort_cap, budget);
        // A stop leaves the node untouched (nothing adopted, conflicts still exact).
        let stop = results.iter().find_map(|r| match r {
            Err(Failure::Stopped(s)) => Some(*s),
            _ => None,
        });
        let t_accept = Instant::now();
        let accepted = if stop.is_none() { self.accept(node, &picks, results, threshold) } else { 0 };
        self.accept_time += t_accept.elapsed();
        for &a in &picks {
            self.slot[a as usize] = u32::MAX;
        }
        if let Some(s) = stop {
            self.bypass_time += t0.elapsed();
            return Err(s);
        }
        self.bypass_time += t0.elapsed();
        if accepted > 0 {
            let t1 = Instant::now();
            let expected = node.conflicts.len() - self.resolved_in_round;
            node.conflicts = self.counter.count(&node.paths);
            self.counting_time += t1.elapsed();
            debug_assert_eq!(node.conflicts.len(), expected, "the acceptance counts are not exact");
            debug_assert_eq!(
                node.conflicts,
                ecbs_serial::conflict::all_conflicts(
                    &node.paths,
                    &self.problem.instance.goals,
                    self.problem.instance.grid.num_cells()
                ),
                "the windowed recount differs from the serial count"
            );
        }
        Ok(accepted)
    }
}

impl ParallelBypass {
    /// Whether the search has stalled, seen from the pops (so on every thread count
    /// alike): checked at the end of every window of pops ([`RepairParams::window`]), it
    /// has when the fewest conflicts of any popped node fell over the window by less than
    /// a quarter of the window's length (or of the conflicts, when they are fewer).
    fn repair_due(&mut self, conflicts: usize) -> bool {
        self.stall.best = self.stall.best.min(conflicts);
        let window = self.stall.window.max(1);
        if self.repair_params.group == 0 || self.pops < self.stall.from + window {
            return false;
        }
        let need = (window as usize / 4).min(self.stall.window_best / 4).max(1);
        let stalled = self.stall.window_best.saturating_sub(self.stall.best) < need;
        self.stall.from = self.pops;
        self.stall.window_best = self.stall.best;
        stalled
    }

    /// Group repair ([`crate::repair`]) of a node the search stalled on; the node's
    /// conflicts are recounted after it, and the stall watch starts again from them.
    /// `penalized`: also the repair's second stage, the penalized searches for what safe
    /// paths leave (`Repair::run`).
    fn repair(
        &mut self,
        node: &mut HlNode,
        lb_min: u64,
        ex: &Expander,
        budget: &Budget,
        penalized: bool,
    ) -> Result<(), Stop> {
        let t0 = Instant::now();
        // the repair's own tables, copies of the node's paths, count before they are filled
        let copies = 1 + self.workers.len() as u64;
        let table = if self.repairer.is_none() { copies * self.cat.cat().bytes() as u64 } else { 0 };
        budget.check_held(0, || ex.held_bytes() + self.bytes() + node.bytes() + table)?;
        let (problem, group, threads) = (&self.problem, self.repair_params.group, self.workers.len());
        let repairer = self.repairer.get_or_insert_with(|| Repair::new(problem.clone(), group, threads, 0));
        let expanded_before = workers_expanded(&self.workers);
        let before = node.conflicts.len();
        // the penalized order from the first expansion
        let effort = Effort { cap: ex.effort_cap, backstop: Some(0), penalty: self.repair_params.penalty.max(1) };
        let effort = penalized.then_some(effort);
        let out = repairer.run(node, lb_min, &self.workers, effort, ex.counters.expanded, budget);
        self.counters.repairs += 1;
        // the repair's searches run on the phase's scratch
        self.counters.repair_ll_expanded += workers_expanded(&self.workers) - expanded_before;
        self.counters.repair_groups = repairer.figures.tried;
        self.counters.repair_adopted = repairer.figures.adopted;
        self.counters.repair_safe = repairer.figures.safe;
        self.counters.repair_safe_expanded = repairer.figures.safe_expanded;
        // The repair keeps the node's list exact (one earliest conflict per pair); it is
        // put in the order a count gives, on which the seeded split choices depend.
        let t1 = Instant::now();
        node.conflicts = keep_earliest(std::mem::take(&mut node.conflicts));
        debug_assert_eq!(
            node.conflicts,
            self.counter.count(&node.paths),
            "the repair's conflict list is not the node's"
        );
        self.counting_time += t1.elapsed();
        let resolved = before.saturating_sub(node.conflicts.len());
        self.counters.repair_resolved += resolved as u64;
        // a repair that did not pay waits twice as long for the next
        let base = self.repair_params.window.max(1);
        self.stall.window = if resolved >= (before / 4).max(1) { base } else { self.stall.window.saturating_mul(2) };
        self.stall.best = node.conflicts.len();
        self.stall.window_best = self.stall.best;
        self.stall.from = self.pops;
        self.repair_time += t0.elapsed();
        out
    }
}

impl BeforeExpand for ParallelBypass {
    fn root(&mut self, ex: &mut Expander, budget: &Budget) -> Option<Result<HlNode, Failure>> {
        Some(self.build_root(ex, budget))
    }

    fn bytes(&self) -> u64 {
        self.repairer.as_ref().map_or(0, Repair::bytes)
            + workers_bytes(&self.workers)
            + (self.cat.cat().bytes() + self.view.capacity() * std::mem::size_of::<SharedPath>()) as u64
    }

    fn before_expand(
        &mut self,
        node: &mut HlNode,
        lb_min: u64,
        ex: &mut Expander,
        budget: &Budget,
    ) -> Result<(), Stop> {
        self.pops += 1;
        if node.conflicts.len() < self.alpha {
            return Ok(());
        }
        let due = self.repair_due(node.conflicts.len());
        if !self.paying && !due {
            self.counters.skipped += 1;
            return Ok(());
        }
        self.counters.phases += 1;
        let (searches, accepted) = (self.counters.searches, self.counters.accepted);
        let threshold = threshold_of(self.problem.w, lb_min);
        // A root that turned dense (an open map's crowd, docs/pb-ecbs.md "Group repair")
        // is repaired by safe paths before its phase: there they remove conflicts faster
        // than the phase's searches, which take what they leave.
        if self.pops == 1 && self.counters.root_penalized > 0 && self.repair_params.group > 0 {
            self.repair(node, lb_min, ex, budget, false)?;
        }
        let (before, cost_before) = (node.conflicts.len(), node.cost);
        let result = if !self.paying {
            Ok(())
        } else {
            loop {
                // the node being worked on is the only one this phase adds to: the rest of
                // the queue is counted by the loop's own check before the phase
                if let Err(s) = budget.check_held(0, || ex.held_bytes() + self.bytes() + node.bytes()) {
                    break Err(s);
                }
                match self.round(node, threshold, ex, budget) {
                    Ok(0) => break Ok(()),
                    Ok(_) if node.conflicts.is_empty() => break Ok(()),
                    Ok(_) => {}
                    Err(s) => break Err(s),
                }
            }
        };
        if self.pops == 1 {
            // the watch starts from what the root's phase left
            self.stall.best = node.conflicts.len();
            self.stall.window_best = self.stall.best;
        }
        // the phase's own (the repair counts its own, `repair_resolved`)
        self.counters.conflicts_resolved += (before - node.conflicts.len()) as u64;
        let result = result.and_then(|()| {
            if due && node.conflicts.len() >= self.alpha { self.repair(node, lb_min, ex, budget, true) } else { Ok(()) }
        });
        // The expansion that follows syncs its CATs to this node: copies of this one
        // differ from it in the last round's picks only. The copies count before they
        // are made (at 4000 warehouse agents two of them are about 80 MB, which the
        // loop's next check would see only after the expansion).
        let copies = (ex.cats_to_seed() * self.cat.cat().bytes()) as u64;
        let result =
            result.and_then(|()| budget.check_held(0, || ex.held_bytes() + self.bytes() + node.bytes() + copies));
        if result.is_ok() {
            ex.seed_cats(&self.cat);
        }
        // A phase whose candidates mostly fail repeats searches the ECBS step would make
        // anyway (an agent's path changes mostly when a split replans it): stop paying.
        let (tried, adopted) = (self.counters.searches - searches, self.counters.accepted - accepted);
        if (adopted as f64) < self.min_yield * tried as f64 {
            self.paying = false;
        }
        self.counters.bypass_ll_expanded = self.ll_counters().expanded - self.counters.repair_ll_expanded;
        if self.counters.phases == 1 {
            self.counters.first_phase_searches = self.counters.searches;
            self.counters.first_phase_accepted = self.counters.accepted;
        }
        debug_assert_eq!(node.cost, node.paths.iter().map(|p| p.len() as u64 - 1).sum::<u64>());
        debug_assert!(node.cost <= threshold || node.cost == cost_before);
        debug_assert!(node.cost <= threshold_of(self.problem.w, node.lb) || node.cost == cost_before);
        result
    }
}

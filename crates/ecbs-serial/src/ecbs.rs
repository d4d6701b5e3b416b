//! Serial ECBS (Barer et al. 2014; docs/design.md section 2): best-first over the
//! high-level tree with FOCAL = open nodes with `cost <= w * LB_min`, ordered by
//! conflicts. Returns the first conflict-free node popped within `floor(w * LB_min)`;
//! `LB_min` at that moment certifies `SOC <= w * LB`. With [`HighLevel::Ees`] the same
//! loop pops by EECBS's explicit estimation instead ([`crate::ees`], docs/design.md
//! section 2.9): serial EECBS.

use crate::ees::EesQueue;
use crate::expand::{Expander, Expansion};
use crate::heuristic::HlHeuristic;
use crate::node::{ConflictChoice, HlNode};
use crate::queue::FocalQueue;
use crate::reasoning::Reasoning;
use crate::shell::{self, Shell};
use lowlevel::{Failure, threshold_of};
use mapf_core::{Budget, HandoffSlot, Infeasibility, Instance, Outcome, SolveReport, Solver, Stats, Stop};

/// Parameters of ECBS.
#[derive(Clone, Debug, PartialEq)]
pub struct EcbsConfig {
    /// Suboptimality bound, `>= 1` (used at both levels).
    pub w: f64,
    /// Adopt a child's path into its parent when it has fewer conflicts and stays
    /// within the bound, instead of splitting.
    pub bypass: bool,
    /// Low-level conflict-avoidance effort cap in expansions per search (`None`: search
    /// until the fewest-conflict path within the bound is proven). See
    /// [`lowlevel::Query::effort_cap`]; the bound and the lower bound stay exact.
    pub ll_effort_cap: Option<u64>,
    /// Which conflict a split takes (default: the earliest).
    pub choice: ConflictChoice,
    /// The low level's FOCAL order among nodes of equal conflicts
    /// ([`lowlevel::Query::greed`]; default 0: by `f`, as ECBS has it).
    pub ll_greed: u32,
    /// Symmetry reasoning in the splits (default: none; docs/design.md section 2.6).
    pub reasoning: Reasoning,
    /// How the high level picks the next node (default: ECBS's OPEN and FOCAL).
    pub high_level: HighLevel,
    /// The admissible heuristic added to each node's lower bound (default: none;
    /// docs/design.md section 2.10).
    pub heuristic: HlHeuristic,
}

/// The high level's queue of open nodes: which node the loop ([`run_with`]) expands
/// next. Either way a node is returned only when it is conflict-free with
/// `cost <= floor(w * LB_min)`, and `LB_min` is the smallest `lb` of an open node.
#[derive(Copy, Clone, Debug, Default, PartialEq, Eq)]
pub enum HighLevel {
    /// ECBS: FOCAL = the open nodes with `cost <= floor(w * LB_min)`, by conflicts
    /// ([`FocalQueue`]).
    #[default]
    Focal,
    /// EECBS: explicit estimation search over CLEANUP (by `lb`), OPEN (by a learned
    /// estimate of the solution's cost) and FOCAL (by conflicts) ([`EesQueue`]).
    Ees,
}

impl HighLevel {
    /// `name` for [`HighLevel::Focal`], `name` with an `e` in front of `ecbs` for
    /// [`HighLevel::Ees`]: the solvers' names (`ecbs`, `eecbs`; `dp-eecbs`, `pb-eecbs`).
    pub fn solver_name(self, name: &str) -> String {
        match self {
            HighLevel::Focal => name.to_string(),
            HighLevel::Ees => name.replacen("ecbs", "eecbs", 1),
        }
    }
}

/// The default [`EcbsConfig::ll_effort_cap`]: the value that solved the most runs of the
/// `ll-cap` sweep (`data/experiments/ll-cap.toml`, dense and warehouse instances; its
/// figures are in docs/experiment-results.md).
pub const DEFAULT_LL_EFFORT_CAP: u64 = 16384;

impl Default for EcbsConfig {
    fn default() -> Self {
        EcbsConfig {
            w: 2.0,
            bypass: true,
            ll_effort_cap: Some(DEFAULT_LL_EFFORT_CAP),
            choice: ConflictChoice::Earliest,
            ll_greed: 0,
            reasoning: Reasoning::default(),
            high_level: HighLevel::Focal,
            heuristic: HlHeuristic::Zero,
        }
    }
}

/// Serial ECBS (serial EECBS with [`HighLevel::Ees`]).
#[derive(Clone, Debug, Default)]
pub struct Ecbs {
    pub config: EcbsConfig,
    handoff: HandoffSlot,
}

impl Ecbs {
    pub fn new(config: EcbsConfig) -> Ecbs {
        Ecbs { config, handoff: HandoffSlot::default() }
    }
}

impl Solver for Ecbs {
    fn name(&self) -> String {
        self.config.high_level.solver_name("ecbs")
    }

    fn handoff_slot(&mut self) -> Option<&mut HandoffSlot> {
        Some(&mut self.handoff)
    }

    fn solve(&mut self, instance: &Instance, budget: &Budget) -> SolveReport {
        let shell = Shell { name: self.name(), config: &self.config, threads: 1, handoff: &mut self.handoff };
        shell.solve(instance, budget, |tables, stats| {
            let mut ex = shell::expander(tables.build(stats), &self.config);
            let outcome = run_with(&mut ex, self.config.high_level, budget, stats, &mut NoHook);
            shell::add_counters(stats, &ex);
            outcome
        })
    }
}

/// A step run on every popped node before it is tested and expanded: PB-ECBS uses it to
/// resolve conflicts by parallel bypass in place. It must keep the node valid: paths
/// that satisfy the node's constraints, `cost <= floor(w * lb_min)` if it changes paths,
/// every changed path within `floor(w * lbs[a])` of its own agent (the invariant
/// `cost_i <= w * lbs_i` that keeps the lowest-lb node in FOCAL), `lbs`/`lb` untouched,
/// and `conflicts` exactly the conflicts of its paths.
pub trait BeforeExpand {
    fn before_expand(&mut self, node: &mut HlNode, lb_min: u64, ex: &mut Expander, budget: &Budget)
    -> Result<(), Stop>;

    /// Approximate bytes of the step's own scratch space, which the memory budget counts.
    fn bytes(&self) -> u64 {
        0
    }

    /// The loop's budget check, once per iteration before a node is popped: `ex` has
    /// made `ex.counters.expanded` expansions and the queue holds `_nodes` nodes of
    /// `node_bytes` estimated bytes. By default the budget's own check of this loop's
    /// expansions and bytes (the expander's, the step's and the nodes'); a search of
    /// several loops that share one budget counts them all here.
    fn check(&mut self, budget: &Budget, ex: &Expander, _nodes: usize, node_bytes: u64) -> Result<(), Stop> {
        budget.check_held(ex.counters.expanded, || ex.held_bytes() + self.bytes() + node_bytes)
    }

    /// Builds the root in place of [`Expander::root`] (`None`: the expander's). It must
    /// satisfy the same contract: every agent's path with its search's lower bound in
    /// `lbs`, and `conflicts` exactly the conflicts of the paths.
    fn root(&mut self, _ex: &mut Expander, _budget: &Budget) -> Option<Result<HlNode, Failure>> {
        None
    }
}

/// The plain ECBS step: nothing.
#[derive(Debug, Default)]
pub struct NoHook;

impl BeforeExpand for NoHook {
    fn before_expand(&mut self, _: &mut HlNode, _: u64, _: &mut Expander, _: &Budget) -> Result<(), Stop> {
        Ok(())
    }
}

/// The ECBS loop over one expander, with ECBS's high level. Public so that tests and
/// the parallel solvers' one-thread paths can run exactly this.
pub fn run(ex: &mut Expander, budget: &Budget, stats: &mut Stats) -> Outcome {
    run_with(ex, HighLevel::Focal, budget, stats, &mut NoHook)
}

/// The loop with the high level `high` and a [`BeforeExpand`] step: the one copy of the
/// search every solver of the family runs (serial, PB-ECBS, DP-ECBS's portfolio).
pub fn run_with(
    ex: &mut Expander,
    high: HighLevel,
    budget: &Budget,
    stats: &mut Stats,
    hook: &mut impl BeforeExpand,
) -> Outcome {
    match high {
        HighLevel::Focal => search(ex, FocalQueue::new(), budget, stats, hook),
        HighLevel::Ees => search(ex, EesQueue::new(ex.problem.w), budget, stats, hook),
    }
}

/// What the loop needs of the high level's queue.
trait Frontier: PushNode {
    fn lb_min(&mut self) -> Option<u64>;
    /// The next node to expand or return; `threshold` is `floor(w * LB_min)`. Only
    /// called when the queue is not empty.
    fn pop_next(&mut self, threshold: u64) -> HlNode;
    /// After a split of a node of `(cost, conflicts)` into `children`.
    fn learn(&mut self, parent: (u64, u64), children: &[HlNode]);
    fn len(&self) -> usize;
    fn overhead_bytes(&self) -> u64;
    fn free(self);
}

/// The [`Frontier`] methods both queues have under the same names.
macro_rules! same_named {
    () => {
        fn lb_min(&mut self) -> Option<u64> {
            Self::lb_min(self)
        }

        fn len(&self) -> usize {
            Self::len(self)
        }

        fn overhead_bytes(&self) -> u64 {
            Self::overhead_bytes(self)
        }

        fn free(self) {
            Self::free(self)
        }
    };
}

impl Frontier for FocalQueue<HlNode> {
    same_named!();

    fn pop_next(&mut self, threshold: u64) -> HlNode {
        self.set_threshold(threshold);
        // Every node keeps `cost <= w * lb` (see `Expander::expand`), so the node with
        // `lb == LB_min` is always in FOCAL; OPEN is only a guard.
        self.pop_focal().or_else(|| self.pop_open()).expect("queue is not empty")
    }

    fn learn(&mut self, _: (u64, u64), _: &[HlNode]) {}
}

impl Frontier for EesQueue<HlNode> {
    same_named!();

    fn pop_next(&mut self, threshold: u64) -> HlNode {
        self.pop(threshold).expect("queue is not empty").0
    }

    /// The step to the best child: fewest conflicts, then lowest cost, then the first.
    fn learn(&mut self, parent: (u64, u64), children: &[HlNode]) {
        if let Some(best) = children.iter().min_by_key(|c| (c.conflicts.len(), c.cost)) {
            EesQueue::learn(self, parent, (best.cost, best.conflicts.len() as u64));
        }
    }
}

fn search(
    ex: &mut Expander,
    mut queue: impl Frontier,
    budget: &Budget,
    stats: &mut Stats,
    hook: &mut impl BeforeExpand,
) -> Outcome {
    let instance = ex.problem.instance.clone();
    let w = ex.problem.w;
    let t = std::time::Instant::now();
    let mut root = match hook.root(ex, budget).unwrap_or_else(|| ex.root(budget)) {
        Ok(r) => r,
        Err(Failure::Stopped(s)) => return s.into(),
        Err(Failure::NoPath) => return Outcome::Infeasible(Infeasibility::NoRootPath),
    };
    ex.evaluate_root(&mut root, budget);
    stats.phase_ms.root = Some(t.elapsed().as_secs_f64() * 1e3);
    stats.root_conflicts = root.conflicts.len() as u64;
    let mut bytes = root.bytes();
    let (mut peak_nodes, mut peak_bytes) = (1u64, bytes);
    queue.push_node(root);
    let stop = loop {
        let Some(lb_min) = queue.lb_min() else {
            break Outcome::Infeasible(Infeasibility::Exhausted);
        };
        if let Err(s) = hook.check(budget, ex, queue.len(), bytes + queue.overhead_bytes()) {
            break s.into();
        }
        let threshold = threshold_of(w, lb_min);
        let mut node = queue.pop_next(threshold);
        debug_assert!(node.cost <= threshold_of(w, node.lb), "node cost {} over w * lb {}", node.cost, node.lb);
        if ex.evaluate(&mut node, budget) {
            // its own heuristic raised its lower bound: back into the queue, in order
            queue.push_node(node);
            continue;
        }
        bytes -= node.freed_bytes();
        budget.progress(|p| p.search(ex.counters.expanded, node.conflicts.len(), lb_min));
        if !node.conflicts.is_empty()
            && let Err(s) = hook.before_expand(&mut node, lb_min, ex, budget)
        {
            break s.into();
        }
        if node.conflicts.is_empty() {
            if node.cost <= threshold {
                break shell::solved(stats, &instance, &node, lb_min);
            }
            // Unreachable while the invariant holds; never return a node that the bound
            // does not certify.
            continue;
        }
        let parent = (node.cost, node.conflicts.len() as u64);
        match ex.expand(node, lb_min, budget) {
            Err(s) => break Stop::into(s),
            Ok(Expansion::Bypassed(n)) => {
                bytes += n.bytes();
                queue.push_node(n);
            }
            Ok(Expansion::Children(children)) => {
                queue.learn(parent, &children);
                for c in children {
                    bytes += c.bytes();
                    queue.push_node(c);
                }
            }
        }
        peak_nodes = peak_nodes.max(queue.len() as u64);
        peak_bytes = peak_bytes.max(bytes + queue.overhead_bytes());
    };
    stats.peak_nodes = peak_nodes;
    stats.peak_node_bytes = peak_bytes;
    queue.free();
    stop
}

/// Pushing a node with its own keys.
pub trait PushNode {
    fn push_node(&mut self, node: HlNode) -> u64;
}

impl PushNode for FocalQueue<HlNode> {
    fn push_node(&mut self, node: HlNode) -> u64 {
        let (lb, cost, conflicts) = (node.lb, node.cost, node.conflicts.len() as u64);
        self.push(node, lb, cost, conflicts)
    }
}

impl PushNode for EesQueue<HlNode> {
    fn push_node(&mut self, node: HlNode) -> u64 {
        let (lb, cost, conflicts) = (node.lb, node.cost, node.conflicts.len() as u64);
        self.push(node, lb, cost, conflicts)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::expand::Problem;
    use mapf_core::{Grid, Limit};
    use std::sync::Arc;

    /// A search that stops on a large tree leaves the freeing of its nodes to the
    /// background thread ([`crate::reap`]), so that it returns at once.
    #[test]
    fn a_stopped_search_frees_its_large_tree_in_the_background() {
        // two agents that must swap ends of a three-cell corridor: no solution, and a
        // tree that grows by a node or two per expansion
        let grid = Arc::new(Grid::from_ascii("..."));
        let instance = Instance::from_coords("swap", "corridor", grid, &[(0, 0), (2, 0)], &[(2, 0), (0, 0)]).unwrap();
        let mut ex = Expander::new(Arc::new(Problem::new(instance, 2.0)), true, Some(DEFAULT_LL_EFFORT_CAP));
        let before = crate::reap::handed_over();
        let mut stats = Stats::default();
        let outcome = run(&mut ex, &Budget::unlimited().with_expansions(20_000), &mut stats);
        assert!(matches!(outcome, Outcome::ResourceLimit(Limit::Expansions)), "{outcome:?}");
        assert!(stats.peak_nodes >= 4096, "a tree of {} nodes is too small for the test", stats.peak_nodes);
        assert!(crate::reap::handed_over() > before, "the tree was freed on the search's thread");
    }
}

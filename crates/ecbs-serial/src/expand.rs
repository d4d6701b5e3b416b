//! Node construction and expansion (design.md section 2): the root with every agent
//! planned against the agents planned before it, the split on a conflict into two
//! children with one new constraint each, incremental conflict upkeep, and bypass
//! (Boyarski et al. 2015 in the bounded form of EECBS).
//!
//! An [`Expander`] owns one thread's scratch space (focal search, constraint set, CAT),
//! so the parallel solvers run one per thread over shared [`Problem`] data.

use crate::conflict::{Conflict, all_conflicts, conflicts_of};
use crate::node::{ConflictChoice, ConstraintLink, HlNode, SharedPath};
use lowlevel::{Cat, ConstraintSet, DistTable, Failure, FocalSearch, Query, SyncedCat, build_all, threshold_of};
use mapf_core::{Budget, Cell, Instance, Stop};
use std::sync::Arc;

/// Read-only data every thread shares: the instance and the distance tables.
#[derive(Debug)]
pub struct Problem {
    pub instance: Instance,
    pub dist: Vec<DistTable>,
    pub w: f64,
    /// The bytes of `dist`.
    fixed_bytes: u64,
}

impl Problem {
    /// Builds the distance tables (in parallel) for `instance`.
    pub fn new(instance: Instance, w: f64) -> Problem {
        let dist = build_all(&instance.grid, &instance.goals);
        let fixed_bytes = dist.iter().map(|d| d.bytes() as u64).sum();
        Problem { instance, dist, w, fixed_bytes }
    }

    pub fn agents(&self) -> usize {
        self.instance.num_agents()
    }

    /// The bytes of the distance tables: what a run holds whatever its nodes, and what
    /// the memory budget counts besides them.
    pub fn fixed_bytes(&self) -> u64 {
        self.fixed_bytes
    }

    /// [`Problem::fixed_bytes`] of `instance`, known before the tables are built.
    pub fn estimated_fixed_bytes(instance: &Instance) -> u64 {
        lowlevel::table_bytes(instance.grid.num_cells()) as u64 * instance.num_agents() as u64
    }
}

/// What expanding a node produced.
#[derive(Debug)]
pub enum Expansion {
    /// Up to two children (a child whose agent has no path is dropped).
    Children(Vec<HlNode>),
    /// A child's path was adopted into the node instead of splitting; push it back.
    Bypassed(HlNode),
}

/// Work counters of one expander.
#[derive(Copy, Clone, Debug, Default)]
pub struct ExpandCounters {
    pub expanded: u64,
    pub generated: u64,
    pub ll_searches: u64,
    pub bypasses: u64,
}

/// One thread's expansion machinery.
#[derive(Debug)]
pub struct Expander {
    pub problem: Arc<Problem>,
    pub bypass: bool,
    /// Low-level conflict-avoidance effort cap (see [`lowlevel::Query::effort_cap`]).
    pub effort_cap: Option<u64>,
    search: FocalSearch,
    cons: ConstraintSet,
    cat: SyncedCat<SharedPath>,
    pub counters: ExpandCounters,
    /// Which conflict a split takes (serial ECBS: the earliest).
    pub choice: ConflictChoice,
}

impl Expander {
    /// Approximate bytes of this expander's own scratch space: its conflict-avoidance
    /// table and its low-level search. The memory budget counts them with the distance
    /// tables and the nodes.
    pub fn scratch_bytes(&self) -> u64 {
        (self.cat.cat().bytes() + self.search.bytes()) as u64
    }

    /// What this expander holds for the memory budget besides nodes: the shared distance
    /// tables and its own scratch space.
    pub fn held_bytes(&self) -> u64 {
        self.problem.fixed_bytes() + self.scratch_bytes()
    }
}

fn same_path(a: &SharedPath, b: &SharedPath) -> bool {
    Arc::ptr_eq(a, b)
}

impl Expander {
    pub fn new(problem: Arc<Problem>, bypass: bool, effort_cap: Option<u64>) -> Expander {
        let cells = problem.instance.grid.num_cells();
        Expander {
            problem,
            bypass,
            effort_cap,
            search: FocalSearch::new(),
            cons: ConstraintSet::default(),
            cat: SyncedCat::new(cells),
            counters: ExpandCounters::default(),
            choice: ConflictChoice::Earliest,
        }
    }

    /// Low-level expansions and generations so far.
    pub fn ll_counters(&self) -> lowlevel::Counters {
        self.search.counters
    }

    fn plan(&mut self, agent: usize, cat: Option<&Cat>, budget: &Budget) -> Result<lowlevel::Found, Failure> {
        let p = &*self.problem;
        let q = Query {
            grid: &p.instance.grid,
            dist: &p.dist[agent],
            start: p.instance.starts[agent],
            goal: p.instance.goals[agent],
            constraints: &self.cons,
            cat: cat.unwrap_or_else(|| self.cat.cat()),
            w: p.w,
            budget: Some(budget),
            effort_cap: self.effort_cap,
        };
        self.counters.ll_searches += 1;
        self.search.search(&q)
    }

    /// The root: each agent planned in turn, avoiding the agents planned before it.
    pub fn root(&mut self, budget: &Budget) -> Result<HlNode, Failure> {
        let p = self.problem.clone();
        let n = p.agents();
        let mut cat = Cat::new(p.instance.grid.num_cells());
        let mut paths: Vec<SharedPath> = Vec::with_capacity(n);
        let mut lbs = Vec::with_capacity(n);
        let (fixed, mut path_bytes) = (p.fixed_bytes(), 0u64);
        for a in 0..n {
            self.cons.reset(p.instance.goals[a], []);
            let found = self.plan(a, Some(&cat), budget)?;
            path_bytes += (found.path.len() * std::mem::size_of::<Cell>()) as u64;
            if a % 64 == 63 {
                // the memory budget also holds while the root is built (its table grows)
                let held = || fixed + path_bytes + (cat.bytes() + self.search.bytes()) as u64;
                budget.check_held(0, held).map_err(Failure::Stopped)?;
            }
            cat.add_path(&found.path);
            lbs.push(found.lb);
            paths.push(found.path.into());
        }
        let conflicts = all_conflicts(&paths, &p.instance.goals, p.instance.grid.num_cells());
        self.counters.generated += 1;
        Ok(HlNode::root(paths, lbs, conflicts))
    }

    /// Splits `node` on its chosen conflict, or bypasses. `lb_min` is the current global
    /// lower bound (bypass keeps `cost <= w * lb_min`).
    ///
    /// # Panics
    /// If `node` has no conflict.
    pub fn expand(&mut self, mut node: HlNode, lb_min: u64, budget: &Budget) -> Result<Expansion, Stop> {
        self.counters.expanded += 1;
        let conflict: Conflict = node.choose_conflict(self.choice).expect("expand needs a conflict");
        let threshold = threshold_of(self.problem.w, lb_min);
        let mut children = Vec::with_capacity(2);
        for (agent, constraint) in conflict.branches() {
            let link = Arc::new(ConstraintLink { agent, constraint, parent: node.constraints.clone() });
            let a = agent as usize;
            let goal = self.problem.instance.goals[a];
            self.cons.reset(goal, std::iter::once(constraint).chain(node.constraints_of(agent)));
            self.cat.sync(&node.paths, Some(a), same_path);
            let found = match self.plan(a, None, budget) {
                Ok(f) => f,
                Err(Failure::NoPath) => continue,
                Err(Failure::Stopped(s)) => return Err(s),
            };
            let new_path: SharedPath = found.path.into();
            let mut conflicts: Vec<Conflict> = node.conflicts.iter().filter(|c| !c.involves(agent)).copied().collect();
            conflicts.extend(conflicts_of(agent, &new_path, &node.paths, self.cat.cat()));
            conflicts.sort_unstable();
            let lb_a = found.lb.max(node.lbs[a]);
            let cost = node.cost - (node.paths[a].len() as u64 - 1) + found.cost as u64;
            self.counters.generated += 1;
            // Bypass keeps two bounds: the node stays in FOCAL (`cost <= w * LB_min`), and
            // the path stays within w of the node's own bound for `a`, so that every node
            // keeps `cost_i <= w * lbs_i` for each agent and hence `cost <= w * lb`. Without
            // the second, children inherit a path over its agent's bound and can end with
            // `cost > w * lb` (found by the property tests; see
            // `bypass_keeps_soc_within_w_times_lb`).
            if self.bypass
                && cost <= threshold
                && found.cost as u64 <= threshold_of(self.problem.w, node.lbs[a] as u64)
                && conflicts.len() < node.conflicts.len()
            {
                // Adopt the path: it satisfies the node's own constraints too (they are a
                // subset of the child's). The node's lower bound for `a` stays.
                node.paths[a] = new_path;
                node.cost = cost;
                node.conflicts = conflicts;
                self.counters.bypasses += 1;
                return Ok(Expansion::Bypassed(node));
            }
            let mut paths = node.paths.clone();
            paths[a] = new_path;
            let mut lbs = node.lbs.clone();
            lbs[a] = lb_a;
            children.push(HlNode {
                lb: node.lb - node.lbs[a] as u64 + lb_a as u64,
                cost,
                paths,
                lbs,
                conflicts,
                constraints: Some(link),
                depth: node.depth + 1,
            });
        }
        Ok(Expansion::Children(children))
    }
}

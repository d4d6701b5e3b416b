//! Node construction and expansion (docs/design.md section 2): the root with every agent
//! planned against the agents planned before it, the split on a conflict into two
//! children with one new constraint each (or, with [`Reasoning`], the target split of
//! `crate::reasoning`, the corridor split of `crate::corridor` or the rectangle split of
//! `crate::rectangle`, whose children add a barrier of vertex constraints each),
//! incremental conflict upkeep, and bypass (Boyarski et al. 2015 in the bounded form of
//! EECBS).
//!
//! An [`Expander`] owns one thread's scratch space (focal search, constraint set, CAT),
//! so the parallel solvers run one per thread over shared [`Problem`] data.

use crate::bypass::{self, Admission};
use crate::conflict::{Conflict, all_conflicts, conflicts_of};
use crate::corridor;
use crate::heuristic::{Heuristic, HlHeuristic};
use crate::node::{ConflictChoice, ConstraintLink, HlNode, SharedPath, chain_of};
use crate::reasoning::{self, Reasoning};
use crate::rectangle;
use lowlevel::{
    Arrival, ArrivalQuery, Cat, Constraint, ConstraintSet, DistTable, Failure, FocalSearch, Query, SyncedCat,
    build_all, threshold_of,
};
use mapf_core::{Budget, Cell, Handoff, Instance, Stop};
use std::sync::Arc;

/// Read-only data every thread shares: the instance and the distance tables.
#[derive(Debug)]
pub struct Problem {
    pub instance: Instance,
    /// One table per agent's goal, shared (a solver may hand them on: [`Problem::handoff`]).
    pub dist: Arc<Vec<DistTable>>,
    pub w: f64,
    /// [`lowlevel::Query::greed`] of every low-level search (0 unless
    /// [`Problem::with_greed`] says otherwise).
    pub greed: u32,
    /// The bytes of `dist`.
    fixed_bytes: u64,
}

impl Problem {
    /// Builds the distance tables (in parallel) for `instance`.
    pub fn new(instance: Instance, w: f64) -> Problem {
        let dist = build_all(&instance.grid, &instance.goals);
        let fixed_bytes = dist.iter().map(|d| d.bytes() as u64).sum();
        Problem { instance, dist: Arc::new(dist), w, greed: 0, fixed_bytes }
    }

    /// A problem over `instance` with its distance tables given (one per agent).
    pub fn with_tables(instance: Instance, dist: Arc<Vec<DistTable>>, w: f64) -> Problem {
        assert_eq!(dist.len(), instance.num_agents(), "one table per agent");
        let fixed_bytes = dist.iter().map(|d| d.bytes() as u64).sum();
        Problem { instance, dist, w, greed: 0, fixed_bytes }
    }

    /// The same problem with the low level's FOCAL order set to `greed`.
    pub fn with_greed(mut self, greed: u32) -> Problem {
        self.greed = greed;
        self
    }

    pub fn agents(&self) -> usize {
        self.instance.num_agents()
    }

    /// The bytes of the distance tables: what a run holds whatever its nodes, and what
    /// the memory budget counts besides them.
    pub fn fixed_bytes(&self) -> u64 {
        self.fixed_bytes
    }

    /// The distance tables, for the step after the search ([`mapf_core::Solver::take_handoff`]).
    pub fn handoff(&self) -> Handoff {
        Handoff { tables: self.dist.clone() }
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
    /// Splits made by target reasoning ([`Reasoning::target`]).
    pub target_splits: u64,
    /// Splits made by corridor reasoning ([`Reasoning::corridor`]).
    pub corridor_splits: u64,
    /// Splits made by rectangle reasoning ([`Reasoning::rectangle`]).
    pub rectangle_splits: u64,
}

/// One child of a split: its agent, the constraint it adds, and the others it adds with
/// it (a barrier's other cells; empty for every other split).
#[derive(Clone, Debug)]
struct Branch {
    /// The agent the branch replans (first, with a guard).
    agent: u32,
    constraint: Constraint,
    more: Box<[Constraint]>,
    /// A target split's guard of agent `b`'s goal: the constraints are on every agent
    /// but `b` (`Some(b)`), and the child replans each one whose path breaks them.
    guard: Option<u32>,
}

impl From<(u32, Constraint)> for Branch {
    fn from((agent, constraint): (u32, Constraint)) -> Branch {
        Branch { agent, constraint, more: Box::default(), guard: None }
    }
}

impl Branch {
    /// A barrier's branch (never empty: the agent's current path stands on one of its
    /// cells).
    fn barrier((agent, cons): (u32, Vec<Constraint>)) -> Branch {
        let (&constraint, more) = cons.split_first().expect("a barrier has a cell");
        Branch { agent, constraint, more: more.into(), guard: None }
    }

    /// The agents besides `self.agent` whose paths in `node` break a guard: on its cell
    /// at its time or later (none without a guard).
    fn guarded(&self, node: &HlNode) -> Vec<u32> {
        let (Some(b), Constraint::AvoidFrom { cell, t }) = (self.guard, self.constraint) else {
            return Vec::new();
        };
        let crosses = |p: &SharedPath| p.iter().skip(t as usize).any(|&c| c == cell);
        (0..node.paths.len() as u32)
            .filter(|&x| x != b && x != self.agent && crosses(&node.paths[x as usize]))
            .collect()
    }

    fn all(&self) -> impl Iterator<Item = Constraint> + '_ {
        std::iter::once(self.constraint).chain(self.more.iter().copied())
    }
}

/// The scratch space of one low-level search: the search, its constraints and the CAT
/// of the node's other agents.
#[derive(Debug)]
struct Scratch {
    search: FocalSearch,
    cons: ConstraintSet,
    cat: SyncedCat<SharedPath>,
}

impl Scratch {
    fn new(cells: usize) -> Scratch {
        Scratch { search: FocalSearch::new(), cons: ConstraintSet::default(), cat: SyncedCat::new(cells) }
    }

    fn bytes(&self) -> usize {
        self.cat.cat().bytes() + self.search.bytes()
    }

    /// Sets the constraints of the agent of `branch` in `node`'s child with the branch's
    /// added, and the CAT to the node's other agents.
    fn prepare(&mut self, p: &Problem, node: &HlNode, branch: &Branch) {
        let agent = branch.agent;
        let goal = p.instance.goals[agent as usize];
        self.cons.reset(goal, branch.all().chain(node.constraints_of(agent)));
        self.cat.sync(&node.paths, Some(agent as usize), same_path);
    }

    /// Plans `agent` under the prepared constraints, avoiding `cat` (by default the
    /// prepared CAT).
    fn plan(
        &mut self,
        p: &Problem,
        agent: usize,
        cat: Option<&Cat>,
        effort_cap: Option<u64>,
        budget: &Budget,
    ) -> Result<lowlevel::Found, Failure> {
        let q = Query {
            grid: &p.instance.grid,
            dist: &p.dist[agent],
            start: p.instance.starts[agent],
            goal: p.instance.goals[agent],
            constraints: &self.cons,
            cat: cat.unwrap_or_else(|| self.cat.cat()),
            w: p.w,
            budget: Some(budget),
            effort_cap,
            backstop: None,
            backstop_penalty: 0,
            greed: p.greed,
        };
        self.search.search(&q)
    }
}

/// Runs both tasks, at once if it can ([`Expander::plan_children_with`]).
pub type Join = fn(&mut (dyn FnMut() + Send), &mut (dyn FnMut() + Send));

/// One thread's expansion machinery.
#[derive(Debug)]
pub struct Expander {
    pub problem: Arc<Problem>,
    pub bypass: bool,
    /// Low-level conflict-avoidance effort cap (see [`lowlevel::Query::effort_cap`]).
    pub effort_cap: Option<u64>,
    main: Scratch,
    /// With [`Expander::plan_children_with`]: how to run two searches at once, and the
    /// second child's scratch space.
    second: Option<(Join, Box<Scratch>)>,
    pub counters: ExpandCounters,
    /// Which conflict a split takes (serial ECBS: the earliest).
    pub choice: ConflictChoice,
    /// How a split is made (default: none of the reasoning, plain ECBS's split).
    pub reasoning: Reasoning,
    /// The earliest-arrival search of corridor reasoning.
    arrival: Arrival,
    /// The admissible heuristic added to every node's lower bound (default: none).
    pub heuristic: HlHeuristic,
    /// Its scratch space and counters.
    pub hl: Heuristic,
}

impl Expander {
    /// Approximate bytes of this expander's own scratch space: its conflict-avoidance
    /// table and its low-level search. The memory budget counts them with the distance
    /// tables and the nodes.
    pub fn scratch_bytes(&self) -> u64 {
        (self.main.bytes()
            + self.second.as_ref().map_or(0, |(_, s)| s.bytes())
            + self.arrival.bytes()
            + self.hl.bytes()) as u64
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
            main: Scratch::new(cells),
            second: None,
            counters: ExpandCounters::default(),
            choice: ConflictChoice::Earliest,
            reasoning: Reasoning::default(),
            arrival: Arrival::new(),
            heuristic: HlHeuristic::Zero,
            hl: Heuristic::default(),
        }
    }

    /// Plans the two children of each split at once, by `join`, with a second search,
    /// constraint set and CAT. The expansions are the same as one after the other; only
    /// the second child's search also runs when the first child is adopted by bypass
    /// (its result is then dropped). For a caller with idle threads during an expansion
    /// (PB-ECBS passes `rayon::join`; this crate starts no threads of its own).
    pub fn plan_children_with(&mut self, join: Join) {
        let cells = self.problem.instance.grid.num_cells();
        let scratch = self.second.take().map_or_else(|| Box::new(Scratch::new(cells)), |(_, s)| s);
        self.second = Some((join, scratch));
    }

    /// How many scratch CATs [`Expander::seed_cats`] would fill (those that hold nothing
    /// yet): what a caller's memory check counts before the copies are made.
    pub fn cats_to_seed(&self) -> usize {
        usize::from(self.main.cat.is_empty()) + self.second.as_ref().map_or(0, |(_, s)| usize::from(s.cat.is_empty()))
    }

    /// Gives every scratch CAT that holds nothing yet (before the first expansion) a copy
    /// of `from`, so that its first sync adds and removes only what differs instead of
    /// building a whole table (PB-ECBS passes its phase's table).
    /// With a second scratch both copies are made at once, by its `join`: a copy is
    /// mostly page faults on fresh memory, which do not queue behind each other.
    pub fn seed_cats(&mut self, from: &SyncedCat<SharedPath>) {
        if from.is_empty() {
            return;
        }
        assert_eq!(from.cat().cells(), self.problem.instance.grid.num_cells(), "a table of another grid");
        let seed = |s: &mut Scratch| {
            if s.cat.is_empty() {
                s.cat = from.clone();
            }
        };
        match self.second.as_mut() {
            Some((join, second)) => {
                let main = &mut self.main;
                join(&mut || seed(main), &mut || seed(second));
            }
            None => seed(&mut self.main),
        }
    }

    /// Low-level expansions and generations so far.
    pub fn ll_counters(&self) -> lowlevel::Counters {
        let mut c = self.main.search.counters;
        if let Some((_, s)) = &self.second {
            c.expanded += s.search.counters.expanded;
            c.generated += s.search.counters.generated;
        }
        if let Some(sub) = self.hl.pair_expander() {
            let s = sub.ll_counters();
            c.expanded += s.expanded;
            c.generated += s.generated;
        }
        c
    }

    fn goals(&self) -> &[Cell] {
        &self.problem.instance.goals
    }

    fn plan(&mut self, agent: usize, cat: Option<&Cat>, budget: &Budget) -> Result<lowlevel::Found, Failure> {
        self.counters.ll_searches += 1;
        self.main.plan(&self.problem, agent, cat, self.effort_cap, budget)
    }

    /// The root: each agent planned in turn, avoiding the agents planned before it.
    pub fn root(&mut self, budget: &Budget) -> Result<HlNode, Failure> {
        self.root_under(None, budget)
    }

    /// [`Expander::root`] with each agent planned under the constraints `chain` puts on
    /// it, which the root keeps (the WDG heuristic's two-agent searches start so).
    pub fn root_under(&mut self, chain: Option<Arc<ConstraintLink>>, budget: &Budget) -> Result<HlNode, Failure> {
        let p = self.problem.clone();
        let n = p.agents();
        let mut cat = Cat::new(p.instance.grid.num_cells());
        let mut paths: Vec<SharedPath> = Vec::with_capacity(n);
        let mut lbs = Vec::with_capacity(n);
        let (fixed, mut path_bytes) = (p.fixed_bytes(), 0u64);
        for a in 0..n {
            self.main.cons.reset(p.instance.goals[a], chain_of(chain.as_deref(), a as u32));
            let found = self.plan(a, Some(&cat), budget)?;
            path_bytes += (found.path.len() * std::mem::size_of::<Cell>()) as u64;
            if a % 64 == 63 {
                budget.progress(|q| q.root(a + 1, n));
                // the memory budget also holds while the root is built (its table grows)
                let held = || fixed + path_bytes + (cat.bytes() + self.main.search.bytes()) as u64;
                budget.check_held(0, held).map_err(Failure::Stopped)?;
            }
            cat.add_path(&found.path);
            lbs.push(found.lb);
            paths.push(found.path.into());
        }
        let conflicts = all_conflicts(&paths, &p.instance.goals, p.instance.grid.num_cells());
        self.counters.generated += 1;
        let mut root = HlNode::root(paths, lbs, conflicts);
        root.constraints = chain;
        Ok(root)
    }

    /// Gives a root its heuristic (nothing without [`Expander::heuristic`]): the loop
    /// calls it on every root, the expander's or a [`crate::BeforeExpand::root`]'s.
    pub fn evaluate_root(&mut self, root: &mut HlNode, budget: &Budget) {
        if self.heuristic != HlHeuristic::Zero {
            self.hl.evaluate(self.heuristic, &self.problem, root, 0, budget);
        }
    }

    /// Gives a popped node its heuristic if it waits for it ([`HlNode::stale`]: a
    /// child, generated with its parent's lower bound). Returns whether its `lb` rose, in
    /// which case the caller puts it back in the queue instead of expanding it.
    pub fn evaluate(&mut self, node: &mut HlNode, budget: &Budget) -> bool {
        if node.stale.is_none() || self.heuristic == HlHeuristic::Zero || node.conflicts.is_empty() {
            return false;
        }
        let before = node.lb;
        self.hl.evaluate(self.heuristic, &self.problem, node, before, budget);
        node.lb > before
    }

    /// The two branches of the split of `node` on `conflict`: the target split, the
    /// corridor split or the rectangle split, the first in that order that
    /// [`Expander::reasoning`] asks for and that applies, else the plain one.
    fn branches(&mut self, conflict: &Conflict, node: &HlNode) -> [Branch; 2] {
        if self.reasoning.target
            && let Some([crosser, rester]) = reasoning::target_branches(conflict, &node.paths, self.goals())
        {
            self.counters.target_splits += 1;
            let guard = self.reasoning.target_guard.then_some(rester.0);
            let first = Branch { guard, ..Branch::from(crosser) };
            return [first, Branch::from(rester)];
        }
        if self.reasoning.corridor {
            let p = &*self.problem;
            let (cons, arrival) = (&mut self.main.cons, &mut self.arrival);
            let inst = &p.instance;
            // the agent whose constraints `cons` holds
            let mut holds = None;
            let earliest = |x: u32, target, not_from, limit| {
                if holds != Some(x) {
                    cons.reset(inst.goals[x as usize], node.constraints_of(x));
                    holds = Some(x);
                }
                let start = inst.starts[x as usize];
                arrival.earliest(&ArrivalQuery { grid: &inst.grid, start, target, constraints: cons, not_from, limit })
            };
            if let Some(b) = corridor::corridor_branches(conflict, &inst.grid, &inst.starts, &node.paths, earliest) {
                self.counters.corridor_splits += 1;
                return b.map(Branch::from);
            }
        }
        if self.reasoning.rectangle {
            let inst = &self.problem.instance;
            if let Some(b) = rectangle::rectangle_branches(conflict, &inst.grid, &inst.starts, &node.paths) {
                self.counters.rectangle_splits += 1;
                return b.map(Branch::barrier);
            }
        }
        conflict.branches().map(Branch::from)
    }

    /// Replans, in `child`, each agent of `guarded` (their paths break the child's guard)
    /// under its constraints in the child, against the child's other paths as they
    /// stand, and updates the child's cost, bounds and conflicts (not its `lb`). Returns
    /// false when one of them has no path (the child has no plan).
    fn replan_guarded(&mut self, child: &mut HlNode, guarded: &[u32], budget: &Budget) -> Result<bool, Stop> {
        for &x in guarded {
            let xi = x as usize;
            let goal = self.problem.instance.goals[xi];
            self.main.cons.reset(goal, child.constraints_of(x));
            self.main.cat.sync(&child.paths, Some(xi), same_path);
            let found = match self.plan(xi, None, budget) {
                Ok(f) => f,
                Err(Failure::NoPath) => return Ok(false),
                Err(Failure::Stopped(s)) => return Err(s),
            };
            let path: SharedPath = found.path.into();
            child.conflicts.retain(|c| !c.involves(x));
            child.conflicts.extend(conflicts_of(x, &path, &child.paths, self.main.cat.cat()));
            child.conflicts.sort_unstable();
            child.cost = child.cost - (child.paths[xi].len() as u64 - 1) + found.cost as u64;
            child.lbs[xi] = found.lb.max(child.lbs[xi]);
            child.paths[xi] = path;
        }
        Ok(true)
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
        let branches = self.branches(&conflict, &node);
        // With a second scratch, both children's searches run at once, up front.
        let mut ahead = [None, None];
        if let Some((join, second)) = self.second.as_mut() {
            let p = &*self.problem;
            let ([b0, b1], cap) = (&branches, self.effort_cap);
            let (main, node) = (&mut self.main, &node);
            let [r0, r1] = &mut ahead;
            // Each side syncs its own CAT: the first sync builds a whole table.
            join(
                &mut || {
                    main.prepare(p, node, b0);
                    *r0 = Some(main.plan(p, b0.agent as usize, None, cap, budget));
                },
                &mut || {
                    second.prepare(p, node, b1);
                    *r1 = Some(second.plan(p, b1.agent as usize, None, cap, budget));
                },
            );
            self.counters.ll_searches += 2;
        }
        for (i, branch) in branches.into_iter().enumerate() {
            let agent = branch.agent;
            let a = agent as usize;
            let planned = match ahead[i].take() {
                Some(r) => r,
                None => {
                    self.main.prepare(&self.problem, &node, &branch);
                    self.plan(a, None, budget)
                }
            };
            let found = match planned {
                Ok(f) => f,
                Err(Failure::NoPath) => continue,
                Err(Failure::Stopped(s)) => return Err(s),
            };
            // The CAT this child's path was planned against (the node's other agents):
            // the second scratch's for the second child when there is one.
            let cat = match &self.second {
                Some((_, second)) if i == 1 => second.cat.cat(),
                _ => self.main.cat.cat(),
            };
            let new_path: SharedPath = found.path.into();
            let mut conflicts: Vec<Conflict> = node.conflicts.iter().filter(|c| !c.involves(agent)).copied().collect();
            conflicts.extend(conflicts_of(agent, &new_path, &node.paths, cat));
            conflicts.sort_unstable();
            let lb_a = found.lb.max(node.lbs[a]);
            let cost = node.cost_with(a, found.cost as u64);
            self.counters.generated += 1;
            let guarded = branch.guarded(&node);
            let fewer = || (node.conflicts.len(), conflicts.len());
            if self.bypass
                && guarded.is_empty()
                && let Admission::Adopt { .. } =
                    bypass::admit(&node, a, found.cost as u64, self.problem.w, threshold, fewer)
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
            let Branch { constraint, more, guard, .. } = branch;
            let (owner, others) = (guard.unwrap_or(agent), guard.is_some());
            let link =
                Arc::new(ConstraintLink { agent: owner, others, constraint, more, parent: node.constraints.clone() });
            let mut child = HlNode {
                lb: 0, // below, once every replanned agent has its bound
                h: 0,
                mdds: None,
                pairs: None,
                stale: None,
                cost,
                paths,
                lbs,
                conflicts,
                constraints: Some(link),
                depth: node.depth + 1,
            };
            let replanned = || std::iter::once(agent).chain(guarded.iter().copied()).map(|x| x as usize);
            if !guarded.is_empty() {
                if !self.replan_guarded(&mut child, &guarded, budget)? {
                    continue;
                }
                let costs: Vec<(usize, u64)> = replanned().map(|x| (x, child.paths[x].len() as u64 - 1)).collect();
                let fewer = || (node.conflicts.len(), child.conflicts.len());
                if self.bypass
                    && let Admission::Adopt { .. } = bypass::admit_all(&node, &costs, self.problem.w, threshold, fewer)
                {
                    node.paths = child.paths;
                    node.cost = child.cost;
                    node.conflicts = child.conflicts;
                    self.counters.bypasses += 1;
                    return Ok(Expansion::Bypassed(node));
                }
            }
            let raised: u64 = replanned().map(|x| (child.lbs[x] - node.lbs[x]) as u64).sum();
            child.lb = node.lb - node.h + raised;
            if self.heuristic != HlHeuristic::Zero {
                // the other agents' constraints are the parent's, and so are their MDDs
                // and the bounds of their pairs
                // (shared until the child is evaluated, which drops the replanned ones')
                child.mdds = node.mdds.clone();
                child.pairs = node.pairs.clone();
                child.stale = Some(replanned().map(|x| x as u32).collect());
                // the child's plans are some of the parent's; its own heuristic waits
                // until it is popped (`Expander::evaluate`)
                let sum = child.lb;
                child.lb = sum.max(node.lb);
                child.h = child.lb - sum;
            }
            children.push(child);
        }
        Ok(Expansion::Children(children))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::conflict::ConflictKind;
    use mapf_core::Grid;

    /// A target split's guard child replans every agent that crosses the resting
    /// agent's goal at the conflict's time or later, not only the one in the conflict,
    /// and its constraint is on every agent but the resting one.
    #[test]
    fn a_target_split_guards_the_goal_against_every_later_crossing() {
        // two rows of seven; agent 0 rests on (3, 0) from the start, agent 1 crosses it
        // at t = 3 and agent 2 at t = 2 along the top row (w = 1: shortest paths only)
        let grid = Arc::new(Grid::from_ascii(".......\n......."));
        let starts = [(3, 0), (0, 0), (1, 0)];
        let goals = [(3, 0), (6, 0), (5, 0)];
        let instance = Instance::from_coords("guard", "two rows", grid.clone(), &starts, &goals).unwrap();
        let goal = grid.cell_at(3, 0).unwrap();
        let mut ex = Expander::new(Arc::new(Problem::new(instance, 1.0)), false, None);
        ex.reasoning = Reasoning { target: true, target_guard: true, ..Reasoning::default() };
        let budget = Budget::unlimited();
        let root = ex.root(&budget).unwrap();
        let on_goal_from = |p: &SharedPath, t: usize| p.iter().skip(t).any(|&c| c == goal);
        assert!(on_goal_from(&root.paths[1], 3) && on_goal_from(&root.paths[2], 2), "{:?}", root.paths);
        let first = root.choose_conflict(ConflictChoice::Earliest).unwrap();
        assert_eq!((first.a, first.b, first.t, first.kind), (2, 0, 2, ConflictKind::Target { cell: goal }));
        let lb = root.lb;
        let Ok(Expansion::Children(children)) = ex.expand(root, lb, &budget) else { panic!("no split") };
        assert_eq!(children.len(), 2);
        let guard = &children[0];
        // both crossing agents go round by the bottom row: 4 + 2 and 6 + 2 moves
        assert!(!on_goal_from(&guard.paths[1], 2) && !on_goal_from(&guard.paths[2], 2), "{:?}", guard.paths);
        assert_eq!(guard.lbs, vec![0, 8, 6]);
        assert_eq!((guard.lb, guard.cost), (14, 14));
        assert!(guard.conflicts.is_empty(), "{:?}", guard.conflicts);
        let avoid = Constraint::AvoidFrom { cell: goal, t: 2 };
        for (agent, has) in [(0, false), (1, true), (2, true)] {
            assert_eq!(guard.constraints_of(agent).any(|c| c == avoid), has, "agent {agent}");
        }
        // the other child lets the resting agent arrive later instead, and keeps the rest
        let later = &children[1];
        assert_eq!(later.constraints_of(0).collect::<Vec<_>>(), vec![Constraint::ArriveAfter { t: 2 }]);
        assert_eq!(later.constraints_of(1).count() + later.constraints_of(2).count(), 0);
    }
}

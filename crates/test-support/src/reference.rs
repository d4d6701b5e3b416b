//! An exact reference solver for tiny instances (docs/design.md section 1): the test oracle
//! that property and regression tests compare ECBS against. It shares no code with ECBS
//! or the low level; it only uses the `mapf-core` vocabulary.
//!
//! # Limits
//!
//! At most [`MAX_AGENTS`] agents and [`MAX_CELLS`] free cells (a 5x5 grid). Larger
//! instances are refused without searching: the outcome is
//! `ResourceLimit(Limit::Expansions)` (the joint state space would not fit the solver's
//! budget), with `hl_expanded = 0`. [`ExactSolver::accepts`] says in advance which
//! instances it takes. An instance with a goal outside its start's component is
//! `Infeasible` at any size.
//!
//! # Method: A* over (joint positions, finished agents)
//!
//! A state is the cell of every agent plus the set `F` of *finished* agents: agents that
//! have made their final arrival and stand on their goal for good. Two kinds of
//! transitions:
//!
//! - *finish* agent `i` (cost 0): allowed when `i` is not finished and stands on its goal;
//!   the positions do not change and no time passes.
//! - *step* (cost = number of unfinished agents): one timestep. Every unfinished agent
//!   waits or moves to a 4-neighbour, finished agents stay; the new cells are pairwise
//!   distinct (no vertex conflict, and nobody enters a finished agent's goal, which is
//!   the target conflict) and no two agents swap along an edge. Following is allowed.
//!
//! The search starts from (starts, {}) and ends at the first state with every agent
//! finished. Time never enters a state: nothing in the rules depends on the clock, only
//! on where the agents are and who has finished.
//!
//! *Why the cheapest such run costs exactly OPT.* A run pays, for every timestep, one
//! unit per unfinished agent, so its cost is `sum_i f_i` where `f_i` is the time agent
//! `i` finishes.
//! (1) Every valid solution of cost S gives a run of cost S: at each time t finish the
//! agents whose final arrival is t, then step to the solution's cells at t + 1. A finished
//! agent really stays on its goal (that is what a final arrival means), and the steps are
//! collision-free because the solution is valid, so `f_i = arrival_i` and the cost is S.
//! (2) Every run of cost C gives a valid solution of SOC <= C: take the cells of each
//! step as the paths, an agent waiting on its goal after it finished. The step rule
//! excludes every vertex, edge and target conflict, and each agent's final arrival is at
//! most its finish time, so SOC <= sum f_i = C.
//! Hence the cheapest run costs OPT, and the solution read off it has SOC <= OPT, so it
//! is optimal. The all-finished state is reachable exactly when the all-goals joint
//! position is reachable by collision-free joint moves; so when the search runs out of
//! states, the instance is `Infeasible`, and that verdict is exact.
//!
//! *Why A* is exact here.* The heuristic `h = sum of BFS distances to the goal over the
//! unfinished agents` is consistent: a step costs one per unfinished agent and lowers
//! each one's distance by at most one; a finish costs 0 and removes a term that is 0.
//! With a consistent heuristic the first time a state is expanded its cost is final, so
//! the first all-finished state popped is optimal. A state whose unfinished agent cannot
//! reach its goal at all is dropped (it can never finish).
//!
//! The state space has at most `25^3 * 2^3 = 125_000` states; each state is expanded at
//! most once, with at most `5^3` joint steps.

use mapf_core::{Budget, Cell, Grid, Infeasibility, Instance, Limit, Outcome, Solution, SolveReport, Solver, Stats};
use std::cmp::Reverse;
use std::collections::{BinaryHeap, VecDeque};
use std::time::Instant;

/// The most agents [`ExactSolver`] accepts.
pub const MAX_AGENTS: usize = 3;
/// The most free cells [`ExactSolver`] accepts.
pub const MAX_CELLS: usize = 25;

/// Distance of a cell that cannot reach the goal.
const FAR: u32 = u32::MAX;
/// No parent (the start state).
const ROOT: u32 = u32::MAX;

/// Exact optimal-SOC solver for tiny instances (see the module documentation).
/// Its `stats.hl_expanded` counts expanded joint states.
#[derive(Clone, Debug, Default)]
pub struct ExactSolver;

impl ExactSolver {
    pub fn new() -> ExactSolver {
        ExactSolver
    }

    /// Whether `instance` is small enough to be searched (otherwise `solve` refuses it).
    pub fn accepts(instance: &Instance) -> bool {
        instance.num_agents() <= MAX_AGENTS && instance.grid.num_cells() <= MAX_CELLS
    }
}

impl Solver for ExactSolver {
    fn name(&self) -> String {
        "exact".into()
    }

    fn solve(&mut self, instance: &Instance, budget: &Budget) -> SolveReport {
        let started = Instant::now();
        let mut stats =
            Stats { solver: self.name(), agents: instance.num_agents(), w: 1.0, threads: 1, ..Stats::default() };
        let outcome = if let Some(why) = Infeasibility::unreachable(instance) {
            Outcome::Infeasible(why)
        } else if !ExactSolver::accepts(instance) {
            Outcome::ResourceLimit(Limit::Expansions)
        } else {
            let mut search = JointSearch::new(instance);
            let result = search.run(budget);
            stats.hl_expanded = search.expanded;
            stats.hl_generated = search.generated;
            match result {
                Ok(Some(solution)) => {
                    stats.soc = solution.soc(&instance.goals);
                    stats.makespan = solution.makespan(&instance.goals);
                    stats.lb = stats.soc;
                    Outcome::Solved(solution)
                }
                Ok(None) => Outcome::Infeasible(Infeasibility::NoJointPlan { explored: search.expanded }),
                Err(stop) => stop.into(),
            }
        };
        stats.status = Some(outcome.status());
        stats.runtime_ms = started.elapsed().as_secs_f64() * 1e3;
        SolveReport { outcome, stats }
    }
}

/// BFS distances from `goal` to every cell.
fn distances(grid: &Grid, goal: Cell) -> Vec<u32> {
    let mut dist = vec![FAR; grid.num_cells()];
    let mut queue = VecDeque::from([goal]);
    dist[goal.idx()] = 0;
    while let Some(c) = queue.pop_front() {
        for n in grid.neighbors(c) {
            if dist[n.idx()] == FAR {
                dist[n.idx()] = dist[c.idx()] + 1;
                queue.push_back(n);
            }
        }
    }
    dist
}

/// A decoded state: every agent's cell and the bit set of finished agents.
#[derive(Clone, Debug, PartialEq, Eq)]
struct State {
    pos: Vec<Cell>,
    finished: u32,
}

/// The A* of the module documentation, over densely numbered states.
struct JointSearch<'a> {
    grid: &'a Grid,
    goals: &'a [Cell],
    starts: &'a [Cell],
    dist: Vec<Vec<u32>>,
    /// Best known cost of every state (`u32::MAX`: not reached).
    g: Vec<u32>,
    parent: Vec<u32>,
    closed: Vec<bool>,
    expanded: u64,
    generated: u64,
}

impl<'a> JointSearch<'a> {
    fn new(instance: &'a Instance) -> JointSearch<'a> {
        let grid = &*instance.grid;
        let k = instance.num_agents();
        let total = grid.num_cells().pow(k as u32) << k;
        JointSearch {
            grid,
            goals: &instance.goals,
            starts: &instance.starts,
            dist: instance.goals.iter().map(|&g| distances(grid, g)).collect(),
            g: vec![u32::MAX; total],
            parent: vec![ROOT; total],
            closed: vec![false; total],
            expanded: 0,
            generated: 0,
        }
    }

    fn agents(&self) -> usize {
        self.goals.len()
    }

    fn encode(&self, s: &State) -> u32 {
        let n = self.grid.num_cells() as u32;
        let joint = s.pos.iter().fold(0u32, |acc, c| acc * n + c.0);
        (joint << self.agents()) | s.finished
    }

    fn decode(&self, id: u32) -> State {
        let n = self.grid.num_cells() as u32;
        let k = self.agents();
        let finished = id & ((1 << k) - 1);
        let mut joint = id >> k;
        let mut pos = vec![Cell(0); k];
        for p in pos.iter_mut().rev() {
            *p = Cell(joint % n);
            joint /= n;
        }
        State { pos, finished }
    }

    fn is_finished(s: &State, agent: usize) -> bool {
        s.finished & (1 << agent) != 0
    }

    /// The heuristic, or `None` for a dead state (an unfinished agent cut off from its goal).
    fn h(&self, s: &State) -> Option<u32> {
        let mut sum = 0;
        for (a, &c) in s.pos.iter().enumerate() {
            if !Self::is_finished(s, a) {
                let d = self.dist[a][c.idx()];
                if d == FAR {
                    return None;
                }
                sum += d;
            }
        }
        Some(sum)
    }

    /// Returns the optimal solution, `None` if none exists, or why the budget stopped it.
    fn run(&mut self, budget: &Budget) -> Result<Option<Solution>, mapf_core::Stop> {
        let all = (1u32 << self.agents()) - 1;
        let start = State { pos: self.starts.to_vec(), finished: 0 };
        let Some(h0) = self.h(&start) else { return Ok(None) };
        let start_id = self.encode(&start);
        self.g[start_id as usize] = 0;
        let mut open = BinaryHeap::from([Reverse((h0, start_id))]);
        let mut succ = Vec::new();
        while let Some(Reverse((_, id))) = open.pop() {
            if self.closed[id as usize] {
                continue;
            }
            budget.check(self.expanded, 0)?;
            self.closed[id as usize] = true;
            self.expanded += 1;
            let state = self.decode(id);
            if state.finished == all {
                return Ok(Some(self.reconstruct(id)));
            }
            succ.clear();
            self.successors(&state, &mut succ);
            let g = self.g[id as usize];
            for (next, cost) in succ.drain(..) {
                let Some(h) = self.h(&next) else { continue };
                let nid = self.encode(&next);
                let ng = g + cost;
                if !self.closed[nid as usize] && ng < self.g[nid as usize] {
                    self.g[nid as usize] = ng;
                    self.parent[nid as usize] = id;
                    self.generated += 1;
                    open.push(Reverse((ng + h, nid)));
                }
            }
        }
        Ok(None)
    }

    /// Every finish and every collision-free joint step out of `s`, with its cost.
    fn successors(&self, s: &State, out: &mut Vec<(State, u32)>) {
        let k = self.agents();
        for a in 0..k {
            if !Self::is_finished(s, a) && s.pos[a] == self.goals[a] {
                out.push((State { pos: s.pos.clone(), finished: s.finished | 1 << a }, 0));
            }
        }
        let active = (0..k).filter(|&a| !Self::is_finished(s, a)).count() as u32;
        let mut next = Vec::with_capacity(k);
        self.steps(s, &mut next, active, out);
    }

    /// Extends the joint move `next` (the new cells of agents `0..next.len()`) by one
    /// agent at a time, keeping only collision-free prefixes.
    fn steps(&self, s: &State, next: &mut Vec<Cell>, cost: u32, out: &mut Vec<(State, u32)>) {
        let a = next.len();
        if a == self.agents() {
            out.push((State { pos: next.clone(), finished: s.finished }, cost));
            return;
        }
        let here = s.pos[a];
        let options: Vec<Cell> = if Self::is_finished(s, a) {
            vec![here]
        } else {
            std::iter::once(here).chain(self.grid.neighbors(here)).collect()
        };
        for to in options {
            let clash = (0..a).any(|b| next[b] == to || (next[b] == here && to == s.pos[b]));
            if !clash {
                next.push(to);
                self.steps(s, next, cost, out);
                next.pop();
            }
        }
    }

    /// The paths along the parent chain of the goal state `id`, trimmed.
    fn reconstruct(&self, id: u32) -> Solution {
        let mut chain = vec![id];
        while let Some(&last) = chain.last() {
            let p = self.parent[last as usize];
            if p == ROOT {
                break;
            }
            chain.push(p);
        }
        chain.reverse();
        let states: Vec<State> = chain.iter().map(|&i| self.decode(i)).collect();
        let mut paths: Vec<Vec<Cell>> = states[0].pos.iter().map(|&c| vec![c]).collect();
        for pair in states.windows(2) {
            // A finish changes the finished set and nothing else; a step keeps it.
            if pair[0].finished == pair[1].finished {
                for (path, &c) in paths.iter_mut().zip(&pair[1].pos) {
                    path.push(c);
                }
            }
        }
        let solution = Solution::new(paths).trimmed(self.goals);
        debug_assert_eq!(solution.soc(self.goals), Some(self.g[id as usize] as u64), "run cost is the SOC");
        solution
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mapf_core::Status;
    use mapf_core::validate::validate;
    use std::sync::Arc;

    /// An agent's start and goal, `(x, y)` each.
    type Endpoints = ((u32, u32), (u32, u32));

    /// Solves the instance on `pic` with agents `(start, goal)` and checks the status and,
    /// for a solved one, the SOC, the validity of the plan and `lb == soc`.
    fn check(pic: &str, agents: &[Endpoints], expected: Option<u64>) -> SolveReport {
        let grid = Arc::new(Grid::from_ascii(pic));
        let starts: Vec<_> = agents.iter().map(|a| a.0).collect();
        let goals: Vec<_> = agents.iter().map(|a| a.1).collect();
        let inst = Instance::from_coords("t", "t.map", grid, &starts, &goals).unwrap();
        let report = ExactSolver.solve(&inst, &Budget::unlimited());
        match expected {
            Some(soc) => {
                let sol = report.outcome.solution().unwrap_or_else(|| panic!("not solved: {:?}", report.outcome));
                assert_eq!(validate(&inst, sol), vec![]);
                assert_eq!(report.stats.soc, Some(soc));
                assert_eq!(sol.soc(&inst.goals), Some(soc));
                assert_eq!(report.stats.lb, Some(soc));
            }
            None => assert_eq!(report.outcome.status(), Status::Infeasible, "{:?}", report.outcome),
        }
        report
    }

    #[test]
    fn start_equals_goal_costs_nothing() {
        check("...", &[((1, 0), (1, 0))], Some(0));
        check("..\n..", &[((0, 0), (0, 0)), ((1, 1), (1, 1))], Some(0));
        check("....", &[((0, 0), (3, 0))], Some(3));
    }

    #[test]
    fn swap_in_a_t_junction() {
        // One agent ducks into the stem (2 + 2 = 4), the other slips through while it is
        // there (arrives at 3): 7. Swapping along the top row directly is an edge conflict.
        let r = check("...\n@.@", &[((0, 0), (2, 0)), ((2, 0), (0, 0))], Some(7));
        assert_eq!(r.stats.makespan, Some(4));
    }

    #[test]
    fn leaves_its_goal_and_comes_back() {
        // A rests in the middle of the top row; B crosses. A steps into the pocket at
        // t = 1 while B follows into the middle, B moves on at t = 2 and A follows back:
        // A's final arrival is 2, B's is 2.
        let r = check("...\n@.@", &[((1, 0), (1, 0)), ((0, 0), (2, 0))], Some(4));
        let sol = r.outcome.solution().unwrap();
        assert_eq!(sol.paths[0].len(), 3, "A leaves and returns: {:?}", sol.paths[0]);
        // Without the pocket B cannot pass.
        check("...", &[((1, 0), (1, 0)), ((0, 0), (2, 0))], None);
    }

    #[test]
    fn a_goal_on_the_others_way() {
        // A path graph (0,1)-(0,0)-(1,0)-(2,0): A goes from one end to (1,0), B from the
        // other end to A's start. Nobody can pass anybody: infeasible.
        check("...\n.@@", &[((0, 1), (1, 0)), ((2, 0), (0, 1))], None);
        // .@.     A (0,2) -> (1,1), B (2,1) -> (0,2). A climbs to (0,1) at 1 and ducks into
        // ...     (0,0) at 2 while B follows into (0,1); B reaches (0,2) at 3, A follows
        // .@@     back to (0,1) at 3 and reaches (1,1) at 4: 4 + 3 = 7. (B ducking instead
        //         costs 4 + 5.)
        let r = check(".@.\n...\n.@@", &[((0, 2), (1, 1)), ((2, 1), (0, 2))], Some(7));
        assert_eq!(r.stats.makespan, Some(4));
    }

    #[test]
    fn infeasible_swaps_and_components() {
        check("..", &[((0, 0), (1, 0)), ((1, 0), (0, 0))], None);
        check("....", &[((0, 0), (3, 0)), ((3, 0), (0, 0))], None);
        let r = check(".@.", &[((0, 0), (2, 0))], None);
        let Outcome::Infeasible(reason) = r.outcome else { unreachable!() };
        assert!(reason.to_string().contains("agent(s) 0"), "{reason}");
    }

    #[test]
    fn refuses_large_instances_and_honours_the_budget() {
        let grid = Arc::new(Grid::from_ascii("......\n......\n......\n......\n......"));
        let inst = Instance::from_coords("t", "m", grid.clone(), &[(0, 0)], &[(5, 4)]).unwrap();
        assert!(!ExactSolver::accepts(&inst));
        let r = ExactSolver.solve(&inst, &Budget::unlimited());
        assert!(matches!(r.outcome, Outcome::ResourceLimit(Limit::Expansions)));
        let four = Instance::from_coords(
            "t",
            "m",
            Arc::new(Grid::from_ascii("...\n...")),
            &[(0, 0), (1, 0), (2, 0), (0, 1)],
            &[(1, 0), (2, 0), (0, 1), (0, 0)],
        )
        .unwrap();
        assert!(!ExactSolver::accepts(&four));
        let small = Instance::from_coords("t", "m", Arc::new(Grid::from_ascii(".....")), &[(0, 0)], &[(4, 0)]).unwrap();
        let r = ExactSolver.solve(&small, &Budget::unlimited().with_expansions(2));
        assert!(matches!(r.outcome, Outcome::ResourceLimit(Limit::Expansions)), "{:?}", r.outcome);
        assert_eq!(r.stats.hl_expanded, 2);
    }

    #[test]
    fn single_agent_cost_is_its_distance() {
        let pic = "....@\n.@...\n.@.@.\n...@.\n@....";
        let grid = Grid::from_ascii(pic);
        let goal = (4, 4);
        let d = distances(&grid, grid.cell_at(goal.0, goal.1).unwrap());
        for (c, &dist) in d.iter().enumerate() {
            let s = grid.coords(Cell(c as u32));
            if s != goal {
                check(pic, &[(s, goal)], Some(dist as u64));
            }
        }
    }

    /// A second, differently built oracle for the tests below: a breadth-first sweep over
    /// time layers of `(positions, since)`, where `since[i]` is the time agent `i` last
    /// entered its goal (`NONE` while it is elsewhere). A state whose agents all stand on
    /// their goals is a complete plan of cost `sum since`; a state is pruned when its lower
    /// bound (`since[i]` on the goal, `t + dist` elsewhere) reaches the best plan found.
    /// Joint reachability of the all-goals position decides feasibility first.
    fn layered_opt(inst: &Instance) -> Option<u64> {
        const NONE: u32 = u32::MAX;
        let grid = &*inst.grid;
        let (starts, goals) = (&inst.starts, &inst.goals);
        let moves = |pos: &[Cell]| -> Vec<Vec<Cell>> {
            let mut out = vec![Vec::new()];
            for (a, &here) in pos.iter().enumerate() {
                let mut longer = Vec::new();
                for prefix in &out {
                    for to in std::iter::once(here).chain(grid.neighbors(here)) {
                        let swap = |b: usize| prefix[b] == here && pos[b] == to;
                        if (0..a).all(|b| prefix[b] != to && !swap(b)) {
                            let mut p = prefix.clone();
                            p.push(to);
                            longer.push(p);
                        }
                    }
                }
                out = longer;
            }
            out
        };
        let mut seen = std::collections::BTreeSet::from([starts.clone()]);
        let mut queue = VecDeque::from([starts.clone()]);
        while let Some(pos) = queue.pop_front() {
            for next in moves(&pos) {
                if seen.insert(next.clone()) {
                    queue.push_back(next);
                }
            }
        }
        if !seen.contains(goals) {
            return None;
        }
        let dist: Vec<Vec<u32>> = goals.iter().map(|&g| distances(grid, g)).collect();
        let since0 = starts.iter().zip(goals).map(|(s, g)| if s == g { 0 } else { NONE }).collect::<Vec<_>>();
        let mut layer = std::collections::BTreeSet::from([(starts.clone(), since0)]);
        let mut best = u64::MAX;
        let mut t = 0u32;
        let bound = |pos: &[Cell], since: &[u32], t: u32| -> u64 {
            (0..pos.len())
                .map(|a| if since[a] != NONE { since[a] as u64 } else { (t + dist[a][pos[a].idx()]) as u64 })
                .sum()
        };
        while !layer.is_empty() {
            for (_, since) in &layer {
                if since.iter().all(|&s| s != NONE) {
                    best = best.min(since.iter().map(|&s| s as u64).sum());
                }
            }
            let mut next_layer = std::collections::BTreeSet::new();
            for (pos, since) in &layer {
                if bound(pos, since, t) >= best {
                    continue;
                }
                for next in moves(pos) {
                    let s: Vec<u32> = (0..next.len())
                        .map(|a| match (next[a] == goals[a], pos[a] == goals[a]) {
                            (false, _) => NONE,
                            (true, true) => since[a],
                            (true, false) => t + 1,
                        })
                        .collect();
                    if dist.iter().zip(&next).all(|(d, c)| d[c.idx()] != FAR) && bound(&next, &s, t + 1) < best {
                        next_layer.insert((next, s));
                    }
                }
            }
            layer = next_layer;
            t += 1;
        }
        Some(best)
    }

    fn tiny_instance() -> impl proptest::strategy::Strategy<Value = Instance> {
        use proptest::prelude::*;
        (2..=4u32, 1..=4u32)
            .prop_flat_map(|(w, h)| {
                proptest::collection::vec(proptest::bool::weighted(0.8), (w * h) as usize)
                    .prop_map(move |mask| Grid::from_mask(w, h, &mask))
            })
            .prop_filter("two free cells", |g| g.num_cells() >= 2)
            .prop_flat_map(|g| {
                let cells: Vec<Cell> = (0..g.num_cells() as u32).map(Cell).collect();
                let k = 1..=g.num_cells().min(MAX_AGENTS);
                (Just(Arc::new(g)), k, Just(cells.clone()).prop_shuffle(), Just(cells).prop_shuffle())
            })
            .prop_map(|(g, k, s, t)| Instance::new("p", "p.map", g, s[..k].to_vec(), t[..k].to_vec()).unwrap())
    }

    proptest::proptest! {
        #![proptest_config(proptest::test_runner::Config { cases: 300, ..Default::default() })]

        /// The A* over finished sets and the layered sweep agree on every tiny instance,
        /// and every plan is valid and costs what the solver says.
        #[test]
        fn agrees_with_a_layered_sweep(inst in tiny_instance()) {
            let report = ExactSolver.solve(&inst, &Budget::unlimited());
            let expected = layered_opt(&inst);
            match report.outcome.solution() {
                Some(sol) => {
                    proptest::prop_assert_eq!(validate(&inst, sol), vec![]);
                    proptest::prop_assert_eq!(sol.soc(&inst.goals), report.stats.soc);
                    proptest::prop_assert_eq!(report.stats.soc, expected);
                }
                None => {
                    proptest::prop_assert_eq!(report.outcome.status(), Status::Infeasible);
                    proptest::prop_assert_eq!(expected, None);
                }
            }
        }
    }
}

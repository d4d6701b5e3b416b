//! The high level's admissible heuristics (docs/design.md section 2.10), in the form
//! EECBS adds them to its lower bound: a node's `lb` becomes the sum of its agents'
//! `lbs` plus `h`, a lower bound on what every plan of the node's subtree costs beyond
//! that sum.
//!
//! A conflict between agents `a` and `b` is *cardinal* when every optimal path of `a`
//! under the node's constraints and every optimal path of `b` under its own take part in
//! it (the levels of their MDDs at the conflict hold the one cell each:
//! `lowlevel::mdd`). Then no plan of the subtree gives both agents their optimal costs.
//!
//! - CG: over the graph of cardinal conflicts, a plan pays one extra step for every
//!   vertex of some vertex cover, so `h` is the size of a minimum cover.
//! - WDG: each cardinal pair's extra cost is bounded by a search of the two agents
//!   alone under their constraints ([`PairBound`]), and `h` is the minimum cover of
//!   those weights (`x_a + x_b >= extra` for each pair, `sum(x)` least).
//!
//! Both raise `lbs[a]` to the exact optimal cost `c*_a` of the agents they look at,
//! which the weights are counted from. A child's `lb` is at least its parent's: the
//! child's plans are some of the parent's. The MDDs and pair bounds are kept in the
//! node and shared with the children whose splits do not constrain their agents. The
//! cover is exact on small components within a search budget and a matching's weight
//! (below it) otherwise ([`min_vertex_cover`]), so `h` is admissible either way.

use crate::conflict::{Conflict, ConflictKind};
use crate::ecbs::{BeforeExpand, HighLevel};
use crate::expand::{Expander, Problem};
use crate::node::{ConstraintLink, HlNode};
use crate::reasoning::Reasoning;
use hashbrown::HashMap;
use lowlevel::{Constraint, ConstraintSet, Failure, MddBuilder, MddQuery, Singles};
use mapf_core::{Budget, Instance, Outcome, Stats, Stop};
use std::hash::{DefaultHasher, Hash, Hasher};
use std::sync::Arc;

/// Which admissible heuristic the high level adds to a node's lower bound.
#[derive(Copy, Clone, Debug, Default, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum HlHeuristic {
    /// None: a node's lower bound is the sum of its agents' lower bounds.
    #[default]
    Zero,
    /// The minimum vertex cover of the cardinal conflicts.
    Cg,
    /// The minimum cover of the pairs' extra costs: each conflicting pair's optimal joint
    /// cost, found by a small search of its own ([`PairBound`]), for the pairs in a
    /// cardinal conflict (the others count as 0).
    Wdg,
    /// [`HlHeuristic::Wdg`] over every pair in conflict, cardinal or not: a search for
    /// each, and a higher bound where pairs without a cardinal conflict still cost more
    /// together than alone. Where they seldom do, it turns into `Wdg` ([`LOOSE_WINDOW`]).
    #[serde(rename = "wdg-all")]
    WdgAll,
}

impl HlHeuristic {
    pub const ALL: [HlHeuristic; 4] = [HlHeuristic::Zero, HlHeuristic::Cg, HlHeuristic::Wdg, HlHeuristic::WdgAll];

    pub fn name(self) -> &'static str {
        match self {
            HlHeuristic::Zero => "zero",
            HlHeuristic::Cg => "cg",
            HlHeuristic::Wdg => "wdg",
            HlHeuristic::WdgAll => "wdg-all",
        }
    }

    pub fn parse(s: &str) -> Option<HlHeuristic> {
        HlHeuristic::ALL.into_iter().find(|h| h.name() == s)
    }
}

/// One agent's MDD as the heuristic keeps it: its single-cell levels at its optimal
/// cost, or `None` when they were not found (the MDD was too large to build).
pub type AgentMdd = Arc<Option<Singles>>;

/// The most `(cell, t)` states one MDD may take: past it the agent counts as having no
/// cardinal conflict.
pub const MAX_MDD_STATES: usize = 1 << 20;

/// What the WDG heuristic knows of agents `a < b` under a node's constraints: their
/// optimal costs alone, `ca` and `cb`, and `extra`, a lower bound on how much more than
/// `ca + cb` the two cost together in any plan without a collision between them.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Hash)]
pub struct PairBound {
    pub a: u32,
    pub b: u32,
    pub ca: u32,
    pub cb: u32,
    pub extra: u32,
}

/// The high-level expansions one pair's search may make: past them the pair's bound is
/// its search's lower bound so far.
pub const PAIR_EXPANSIONS: u64 = 4;

/// The most pairs the cache keeps (it is emptied when full).
const PAIR_CACHE: usize = 1 << 16;

/// Work counters of the heuristic.
#[derive(Copy, Clone, Debug, Default)]
pub struct HeuristicCounters {
    /// MDDs built.
    pub mdds: u64,
    /// Two-agent searches run, and pairs found in the cache.
    pub pair_searches: u64,
    pub pair_hits: u64,
    /// Searches of pairs without a cardinal conflict (`wdg-all`), and those that found
    /// an extra cost.
    pub loose_searches: u64,
    pub loose_paid: u64,
    /// Whether `wdg-all` has stopped searching such pairs ([`LOOSE_WINDOW`]).
    pub loose_stopped: bool,
    /// Nodes whose lower bound the heuristic raised.
    pub raised: u64,
}

/// `wdg-all` stops searching the pairs without a cardinal conflict once fewer than one
/// in [`LOOSE_YIELD`] of a window of `LOOSE_WINDOW` such searches (one after another)
/// found an extra cost: from then on the search is `wdg`'s (those pairs count 0, a valid
/// bound), as cheap per node where they would not have paid.
pub const LOOSE_WINDOW: u64 = 1000;
pub const LOOSE_YIELD: u64 = 10;

/// The key of a pair in the cache: the agents and a hash of each one's constraints.
type PairKey = (u32, u32, u64, u64);

/// The heuristic's scratch space (one per expander).
#[derive(Debug, Default)]
pub struct Heuristic {
    mdd: MddBuilder,
    cons: ConstraintSet,
    /// The two-agent search of the WDG heuristic, kept between pairs.
    pair: Option<Box<Expander>>,
    cache: HashMap<PairKey, PairBound>,
    /// `loose_paid` when the current window of [`LOOSE_WINDOW`] began.
    window_paid: u64,
    pub counters: HeuristicCounters,
}

impl Heuristic {
    /// Approximate bytes held.
    pub fn bytes(&self) -> usize {
        self.mdd.bytes()
            + self.pair.as_ref().map_or(0, |e| e.scratch_bytes() as usize)
            + self.cache.capacity() * (std::mem::size_of::<(PairKey, PairBound)>() + 1)
    }

    /// The two-agent search's expander, once it has run.
    pub fn pair_expander(&self) -> Option<&Expander> {
        self.pair.as_deref()
    }

    /// Sets `node.lb` to the sum of its `lbs` plus the heuristic `kind`, and at least
    /// `floor` (the parent's `lb`; 0 for a root). `node.h` is what `lb` adds to the sum.
    /// Raises the `lbs` of the agents whose optimal cost it finds. With
    /// [`HlHeuristic::Cg`] it builds the MDDs `node` lacks for the agents in its
    /// conflicts; with [`HlHeuristic::Wdg`] it bounds the pairs in a cardinal conflict it
    /// has no bound for (with [`HlHeuristic::WdgAll`], every pair in conflict), each
    /// search within `budget`'s time.
    pub fn evaluate(&mut self, kind: HlHeuristic, p: &Problem, node: &mut HlNode, floor: u64, budget: &Budget) {
        // the node's own copies of the tables it shares with its parent, without the
        // replanned agent's
        let n = node.paths.len();
        let mut mdds: Vec<Option<AgentMdd>> = node.mdds.as_deref().map_or_else(|| vec![None; n], <[_]>::to_vec);
        let mut pairs: Vec<PairBound> = node.pairs.as_deref().unwrap_or(&[]).to_vec();
        for x in node.stale.take().unwrap_or_default() {
            if let Some(m) = mdds.get_mut(x as usize) {
                *m = None;
            }
            pairs.retain(|q| q.a != x && q.b != x);
        }
        let edges = match kind {
            HlHeuristic::Zero => Vec::new(),
            HlHeuristic::Cg => self.cardinal_edges(p, node, &mut mdds, budget),
            HlHeuristic::Wdg => self.pair_edges(p, node, &mut mdds, &mut pairs, false, budget),
            HlHeuristic::WdgAll => self.pair_edges(p, node, &mut mdds, &mut pairs, true, budget),
        };
        node.mdds = Some(mdds.into());
        if matches!(kind, HlHeuristic::Wdg | HlHeuristic::WdgAll) {
            node.pairs = Some(pairs.into());
        }
        let sum: u64 = node.lbs.iter().map(|&l| l as u64).sum();
        let lb = (sum + min_vertex_cover(&edges)).max(floor);
        if lb > node.lb {
            self.counters.raised += 1;
        }
        node.lb = lb;
        node.h = lb - sum;
    }

    /// The cardinal conflicts of `node`, as edges of weight 1.
    /// Past `budget`'s time the conflicts left are not looked at (a lower `h`).
    fn cardinal_edges(
        &mut self,
        p: &Problem,
        node: &mut HlNode,
        mdds: &mut [Option<AgentMdd>],
        budget: &Budget,
    ) -> Vec<(u32, u32, u32)> {
        let mut edges = Vec::new();
        for i in 0..node.conflicts.len() {
            if budget.check_time().is_err() {
                break;
            }
            let c = node.conflicts[i];
            let (a, b) = (self.mdd_of(p, node, mdds, c.a), self.mdd_of(p, node, mdds, c.b));
            if let (Some(a), Some(b)) = (a.as_ref(), b.as_ref())
                && is_cardinal(&c, a, b)
            {
                let (a, b) = c.pair();
                edges.push((a, b, 1));
            }
        }
        edges
    }

    /// Agent `x`'s MDD in `node`, built if it is not there yet.
    fn mdd_of(&mut self, p: &Problem, node: &mut HlNode, mdds: &mut [Option<AgentMdd>], x: u32) -> AgentMdd {
        let xi = x as usize;
        if let Some(m) = &mdds[xi] {
            return m.clone();
        }
        let inst = &p.instance;
        self.cons.reset(inst.goals[xi], node.constraints_of(x));
        let q = MddQuery {
            grid: &inst.grid,
            dist: &p.dist[xi],
            start: inst.starts[xi],
            goal: inst.goals[xi],
            constraints: &self.cons,
            lo: node.lbs[xi],
            hi: node.paths[xi].len() as u32 - 1,
            max_states: MAX_MDD_STATES,
        };
        self.counters.mdds += 1;
        let singles = self.mdd.singles(&q);
        if let Some(s) = &singles {
            node.lbs[xi] = node.lbs[xi].max(s.cost);
        }
        let m: AgentMdd = Arc::new(singles);
        mdds[xi] = Some(m.clone());
        m
    }

    /// The pairs of `node` (its own conflicts' and those it inherited), as edges
    /// weighted by their extra costs; raises the agents' `lbs` to their optimal costs.
    /// Only the pairs in a cardinal conflict are searched, or, with `every`, all pairs
    /// in conflict. Past `budget`'s time no more pairs are bounded.
    fn pair_edges(
        &mut self,
        p: &Problem,
        node: &mut HlNode,
        mdds: &mut [Option<AgentMdd>],
        pairs: &mut Vec<PairBound>,
        every: bool,
        budget: &Budget,
    ) -> Vec<(u32, u32, u32)> {
        for i in 0..node.conflicts.len() {
            if budget.check_time().is_err() {
                break;
            }
            let c = node.conflicts[i];
            let (a, b) = c.pair();
            if pairs.iter().any(|q| (q.a, q.b) == (a, b)) {
                continue;
            }
            // by default only the pairs in a cardinal conflict are searched (the others'
            // extra cost counts as 0): they are the ones sure to pay, at least 1 each
            // (CG's argument), and a search costs about as much as a few expansions
            let (ma, mb) = (self.mdd_of(p, node, mdds, c.a), self.mdd_of(p, node, mdds, c.b));
            let cardinal = match (ma.as_ref(), mb.as_ref()) {
                (Some(ma), Some(mb)) => is_cardinal(&c, ma, mb),
                _ if every => false,
                _ => continue,
            };
            if !cardinal && (!every || self.counters.loose_stopped) {
                continue;
            }
            if let Some(q) = self.pair_bound(p, node, a, b, cardinal, budget) {
                pairs.push(q);
            }
        }
        for q in pairs.iter() {
            node.lbs[q.a as usize] = node.lbs[q.a as usize].max(q.ca);
            node.lbs[q.b as usize] = node.lbs[q.b as usize].max(q.cb);
        }
        // an extra cost counts over the agents' optimal costs, which `lbs` now hold
        pairs
            .iter()
            .filter(|q| q.extra > 0 && node.lbs[q.a as usize] == q.ca && node.lbs[q.b as usize] == q.cb)
            .map(|q| (q.a, q.b, q.extra))
            .collect()
    }

    /// The bound of pair `a < b` under `node`'s constraints: from the cache, or by an
    /// optimal search of the two agents alone (CBS with every symmetry reasoning, w = 1,
    /// at most [`PAIR_EXPANSIONS`] expansions). With `cardinal` (the pair has a cardinal
    /// conflict) its extra cost is at least 1. `None` when the search cannot even plan
    /// the agents alone.
    fn pair_bound(
        &mut self,
        p: &Problem,
        node: &HlNode,
        a: u32,
        b: u32,
        cardinal: bool,
        budget: &Budget,
    ) -> Option<PairBound> {
        let at_least = |q: PairBound| PairBound { extra: q.extra.max(u32::from(cardinal)), ..q };
        let (ca_list, cb_list) = (sorted(node.constraints_of(a)), sorted(node.constraints_of(b)));
        let key = (a, b, hash_of(&ca_list), hash_of(&cb_list));
        if let Some(&q) = self.cache.get(&key) {
            self.counters.pair_hits += 1;
            return Some(at_least(q));
        }
        self.counters.pair_searches += 1;
        let inst = &p.instance;
        let (ai, bi) = (a as usize, b as usize);
        let pair = Instance {
            name: String::new(),
            map_file: String::new(),
            grid: inst.grid.clone(),
            starts: vec![inst.starts[ai], inst.starts[bi]],
            goals: vec![inst.goals[ai], inst.goals[bi]],
        };
        let tables = Arc::new(vec![p.dist[ai].clone(), p.dist[bi].clone()]);
        let problem = Arc::new(Problem::with_tables(pair, tables, 1.0));
        let ex = self.pair.get_or_insert_with(|| {
            let mut ex = Expander::new(problem.clone(), true, Some(crate::ecbs::DEFAULT_LL_EFFORT_CAP));
            ex.reasoning = Reasoning::ALL;
            Box::new(ex)
        });
        ex.problem = problem;
        ex.counters = Default::default();
        let link = |agent: u32, list: &[Constraint], parent: Option<Arc<ConstraintLink>>| match list.split_first() {
            None => parent,
            Some((&constraint, more)) => {
                Some(Arc::new(ConstraintLink { agent, others: false, constraint, more: more.into(), parent }))
            }
        };
        let chain = link(1, &cb_list, link(0, &ca_list, None));
        let mut hook = PairSearch { chain, alone: None, best: 0 };
        let limits = Budget {
            deadline: budget.deadline,
            cancel: budget.cancel.clone(),
            resident: budget.resident.clone(),
            max_expansions: Some(PAIR_EXPANSIONS),
            ..Budget::default()
        };
        let mut stats = Stats::default();
        let outcome = crate::ecbs::run_with(ex, HighLevel::Focal, &limits, &mut stats, &mut hook);
        let (ca, cb) = hook.alone?;
        // solved at w = 1: the plan's cost is at most the lower bound it was popped at
        let joint = match outcome {
            Outcome::Solved(_) => hook.best.max(stats.lb.unwrap_or(0)),
            _ => hook.best,
        };
        let extra = joint.saturating_sub(ca as u64 + cb as u64).min(u32::MAX as u64) as u32;
        if !cardinal {
            self.count_loose(extra > 0);
        }
        // the cache keeps what the search found; a pair with a cardinal conflict under
        // these constraints pays at least 1 (`at_least`)
        let q = PairBound { a, b, ca, cb, extra };
        if self.cache.len() >= PAIR_CACHE {
            self.cache.clear();
        }
        self.cache.insert(key, q);
        Some(at_least(q))
    }

    /// Counts a search of a pair without a cardinal conflict, and whether it `paid` (found
    /// an extra cost); at the end of each window of [`LOOSE_WINDOW`] such searches, stops
    /// them for good if fewer than one in [`LOOSE_YIELD`] paid.
    fn count_loose(&mut self, paid: bool) {
        let c = &mut self.counters;
        c.loose_searches += 1;
        c.loose_paid += u64::from(paid);
        if c.loose_searches.is_multiple_of(LOOSE_WINDOW) {
            let in_window = c.loose_paid - std::mem::replace(&mut self.window_paid, c.loose_paid);
            if in_window * LOOSE_YIELD < LOOSE_WINDOW {
                c.loose_stopped = true;
            }
        }
    }
}

/// The two-agent search's root and what it learns: the root plans each agent alone under
/// the node's constraints (`chain`) at w = 1, so its `lbs` are their optimal costs
/// (`alone`), and `best` is the highest lower bound the search has popped at.
struct PairSearch {
    chain: Option<Arc<ConstraintLink>>,
    alone: Option<(u32, u32)>,
    best: u64,
}

impl BeforeExpand for PairSearch {
    fn before_expand(&mut self, _: &mut HlNode, lb_min: u64, _: &mut Expander, _: &Budget) -> Result<(), Stop> {
        self.best = self.best.max(lb_min);
        Ok(())
    }

    fn root(&mut self, ex: &mut Expander, budget: &Budget) -> Option<Result<HlNode, Failure>> {
        let root = ex.root_under(self.chain.take(), budget);
        if let Ok(r) = &root {
            self.alone = Some((r.lbs[0], r.lbs[1]));
            self.best = r.lb;
        }
        Some(root)
    }
}

fn sorted(cs: impl Iterator<Item = Constraint>) -> Vec<Constraint> {
    let mut v: Vec<Constraint> = cs.collect();
    v.sort_unstable();
    v.dedup();
    v
}

fn hash_of(cs: &[Constraint]) -> u64 {
    let mut h = DefaultHasher::new();
    cs.hash(&mut h);
    h.finish()
}

/// Whether every optimal path of `c`'s agent `a` (`first`) or `b` (its MDD `m`) takes
/// part in `c`.
pub fn pins(c: &Conflict, m: &Singles, first: bool) -> bool {
    let t = c.t;
    match c.kind {
        ConflictKind::Vertex { cell } | ConflictKind::Target { cell } => m.at(t) == Some(cell),
        // `a` moves `from -> to` and `b` `to -> from`, arriving at `t >= 1`
        ConflictKind::Edge { from, to } => {
            let (u, v) = if first { (from, to) } else { (to, from) };
            t >= 1 && m.at(t - 1) == Some(u) && m.at(t) == Some(v)
        }
    }
}

/// Whether `c` is cardinal given the MDDs of its agents.
fn is_cardinal(c: &Conflict, a: &Singles, b: &Singles) -> bool {
    pins(c, a, true) && pins(c, b, false)
}

/// How many of `c`'s two agents every optimal path of theirs pins to it (2: cardinal, 1:
/// semi-cardinal), by the MDDs `mdds` holds (an agent without one counts as not pinned).
pub fn cardinality(c: &Conflict, mdds: &[Option<AgentMdd>]) -> u8 {
    let pinned = |x: u32, first| {
        mdds.get(x as usize).and_then(|m| m.as_deref()).and_then(|m| m.as_ref()).is_some_and(|m| pins(c, m, first))
    };
    u8::from(pinned(c.a, true)) + u8::from(pinned(c.b, false))
}

/// The calls an exact cover of one component may make before it settles for a
/// matching.
const COVER_CALLS: u32 = 1 << 14;

/// The most vertices of a component the exact cover is tried on.
const COVER_VERTICES: usize = 16;

/// A lower bound on the minimum vertex cover of the graph with `edges` `(a, b, d)`, each
/// asking `x_a + x_b >= d` of whole numbers `x >= 0`, minimizing `sum(x)` (with every
/// `d = 1`, the plain minimum vertex cover): exact for each component of up to
/// [`COVER_VERTICES`] vertices whose search ends within [`COVER_CALLS`] calls; otherwise
/// the weight of a matching, which no cover is below (the matched edges share no
/// vertex, so a cover pays each one's `d` apart).
pub fn min_vertex_cover(edges: &[(u32, u32, u32)]) -> u64 {
    let edges: Vec<(u32, u32, u32)> = edges.iter().copied().filter(|&(a, b, d)| a != b && d > 0).collect();
    if edges.is_empty() {
        return 0;
    }
    let mut verts: Vec<u32> = edges.iter().flat_map(|&(a, b, _)| [a, b]).collect();
    verts.sort_unstable();
    verts.dedup();
    let id = |v: u32| verts.binary_search(&v).expect("an edge's vertex");
    let k = verts.len();
    // adjacency with the largest demand of each pair
    let mut adj: Vec<Vec<(usize, u32)>> = vec![Vec::new(); k];
    for &(a, b, d) in &edges {
        let (a, b) = (id(a), id(b));
        match adj[a].iter().position(|&(u, _)| u == b) {
            Some(i) => {
                adj[a][i].1 = adj[a][i].1.max(d);
                let j = adj[b].iter().position(|&(u, _)| u == a).expect("symmetric");
                adj[b][j].1 = adj[b][j].1.max(d);
            }
            None => {
                adj[a].push((b, d));
                adj[b].push((a, d));
            }
        }
    }
    let mut seen = vec![false; k];
    let mut total = 0u64;
    for s in 0..k {
        if seen[s] {
            continue;
        }
        let mut members = vec![s];
        seen[s] = true;
        let mut i = 0;
        while i < members.len() {
            for &(v, _) in &adj[members[i]] {
                if !seen[v] {
                    seen[v] = true;
                    members.push(v);
                }
            }
            i += 1;
        }
        total += component_cover(&mut members, &adj);
    }
    total
}

/// The cover of one component (its vertices `members`).
fn component_cover(members: &mut [usize], adj: &[Vec<(usize, u32)>]) -> u64 {
    // the heaviest edges first, each taken if its ends are free
    let matching = |members: &[usize]| {
        let mut es: Vec<(u32, usize, usize)> = members
            .iter()
            .flat_map(|&v| adj[v].iter().filter(move |&&(u, _)| u > v).map(move |&(u, d)| (d, v, u)))
            .collect();
        es.sort_unstable_by(|x, y| y.cmp(x));
        let mut used = vec![false; adj.len()];
        let mut m = 0u64;
        for (d, v, u) in es {
            if !used[v] && !used[u] {
                used[v] = true;
                used[u] = true;
                m += d as u64;
            }
        }
        m
    };
    if members.len() > COVER_VERTICES {
        return matching(members);
    }
    members.sort_unstable_by_key(|&v| std::cmp::Reverse(adj[v].len()));
    let mut x = vec![None; adj.len()];
    let mut search = Cover { adj, order: members, x: &mut x, best: u64::MAX, calls: COVER_CALLS };
    if search.run(0, 0) { search.best } else { matching(members) }
}

/// The exact search of [`component_cover`]: the vertices in `order` are given their
/// values one at a time, each from the least its given neighbours force up to the most
/// any of its edges asks.
struct Cover<'a> {
    adj: &'a [Vec<(usize, u32)>],
    order: &'a [usize],
    x: &'a mut [Option<u32>],
    best: u64,
    calls: u32,
}

impl Cover<'_> {
    /// Whether the search finished within its calls.
    fn run(&mut self, i: usize, cost: u64) -> bool {
        if cost >= self.best {
            return true;
        }
        let Some(&v) = self.order.get(i) else {
            self.best = cost;
            return true;
        };
        let (mut lo, mut hi) = (0u32, 0u32);
        for &(u, d) in &self.adj[v] {
            match self.x[u] {
                Some(xu) => lo = lo.max(d.saturating_sub(xu)),
                None => hi = hi.max(d),
            }
        }
        for value in lo..=hi.max(lo) {
            if self.calls == 0 {
                return false;
            }
            self.calls -= 1;
            self.x[v] = Some(value);
            let done = self.run(i + 1, cost + value as u64);
            self.x[v] = None;
            if !done {
                return false;
            }
        }
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The cover by trying every assignment of values up to the largest demand: the
    /// reference.
    fn brute(edges: &[(u32, u32, u32)], k: u32) -> u64 {
        let top = edges.iter().map(|e| e.2).max().unwrap_or(0) + 1;
        let mut best = u64::MAX;
        let mut x = vec![0u32; k as usize];
        loop {
            if edges.iter().all(|&(a, b, d)| a == b || x[a as usize] + x[b as usize] >= d) {
                best = best.min(x.iter().map(|&v| v as u64).sum());
            }
            let mut i = 0;
            while i < x.len() && x[i] + 1 == top {
                x[i] = 0;
                i += 1;
            }
            if i == x.len() {
                return best;
            }
            x[i] += 1;
        }
    }

    #[test]
    fn the_cover_is_exact_on_small_graphs() {
        assert_eq!(min_vertex_cover(&[]), 0);
        assert_eq!(min_vertex_cover(&[(3, 9, 1)]), 1);
        // a triangle and a separate edge
        assert_eq!(min_vertex_cover(&[(0, 1, 1), (1, 2, 1), (2, 0, 1), (7, 8, 1)]), 3);
        // a star
        assert_eq!(min_vertex_cover(&[(0, 1, 1), (0, 2, 1), (0, 3, 1), (0, 4, 1)]), 1);
        // weighted: a path 0 - 1 - 2 asking 3 and 2: x_1 = 3
        assert_eq!(min_vertex_cover(&[(0, 1, 3), (1, 2, 2)]), 3);
        // a triangle asking 2 of each pair: 1 + 1 + 1
        assert_eq!(min_vertex_cover(&[(0, 1, 2), (1, 2, 2), (0, 2, 2)]), 3);
        let mut seed = 11u64;
        let mut next = move |n: u64| {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            seed % n
        };
        for _ in 0..300 {
            let k = 2 + next(5) as u32;
            let edges: Vec<(u32, u32, u32)> =
                (0..next(9)).map(|_| (next(k as u64) as u32, next(k as u64) as u32, next(4) as u32)).collect();
            assert_eq!(min_vertex_cover(&edges), brute(&edges, k), "{edges:?}");
        }
    }

    /// The window rule of `wdg-all` (`LOOSE_WINDOW`): windows where one search in ten or
    /// more found an extra cost keep the searches of pairs without a cardinal conflict
    /// going; the first window with fewer stops them, at its end.
    #[test]
    fn wdg_all_stops_searching_loose_pairs_after_a_window_that_seldom_paid() {
        let mut h = Heuristic::default();
        // windows in which one in ten pays, or more, keep the searches going
        for i in 0..3 * LOOSE_WINDOW {
            h.count_loose(i % LOOSE_YIELD == 0);
        }
        assert!(!h.counters.loose_stopped);
        assert_eq!(
            (h.counters.loose_searches, h.counters.loose_paid),
            (3 * LOOSE_WINDOW, 3 * LOOSE_WINDOW / LOOSE_YIELD)
        );
        // one that pays one fewer stops them, and only at its end
        for i in 0..LOOSE_WINDOW {
            assert!(!h.counters.loose_stopped, "before the window's end ({i})");
            h.count_loose(i % LOOSE_YIELD == 0 && i > 0);
        }
        assert!(h.counters.loose_stopped);
    }

    /// A node with MDDs splits a cardinal conflict before an earlier one that is not.
    #[test]
    fn a_cardinal_conflict_is_split_first() {
        use crate::node::{ConflictChoice, HlNode, SharedPath};
        use lowlevel::DistTable;
        use mapf_core::{Cell, Grid};
        // agents 2 and 3 cross a corridor head on: every shortest path meets at (2, 0)
        let g = Grid::from_ascii(".....");
        let c = |x| g.cell_at(x, 0).unwrap();
        let mdd = |s: Cell, goal: Cell| {
            let dist = DistTable::bfs(&g, goal);
            let cons = ConstraintSet::new(goal, []);
            let q = MddQuery {
                grid: &g,
                dist: &dist,
                start: s,
                goal,
                constraints: &cons,
                lo: 0,
                hi: 4,
                max_states: 1 << 10,
            };
            Some(Arc::new(MddBuilder::new().singles(&q)))
        };
        let paths: Vec<SharedPath> = (0..4).map(|_| vec![c(0)].into()).collect();
        let early = Conflict { t: 1, a: 0, b: 1, kind: ConflictKind::Vertex { cell: c(1) } };
        let cardinal = Conflict { t: 2, a: 2, b: 3, kind: ConflictKind::Vertex { cell: c(2) } };
        let mut node = HlNode::root(paths, vec![0; 4], vec![early, cardinal]);
        assert_eq!(node.choose_conflict(ConflictChoice::Earliest), Some(early), "no MDDs: the earliest");
        let mdds = vec![None, None, mdd(c(0), c(4)), mdd(c(4), c(0))];
        assert_eq!(cardinality(&cardinal, &mdds), 2);
        assert_eq!(cardinality(&early, &mdds), 0);
        node.mdds = Some(mdds.into());
        assert_eq!(node.choose_conflict(ConflictChoice::Earliest), Some(cardinal));
        assert_eq!(node.choose_conflict(ConflictChoice::Seeded { seed: 3, first: 0 }), Some(cardinal));
    }

    #[test]
    fn a_large_component_falls_back_to_a_matching_below_the_cover() {
        // a path of 100 vertices: cover 50, and a maximal matching of it has at most 50
        let path: Vec<(u32, u32, u32)> = (0..99).map(|v| (v, v + 1, 1)).collect();
        let c = min_vertex_cover(&path);
        assert!((25..=50).contains(&c), "{c}");
    }
}

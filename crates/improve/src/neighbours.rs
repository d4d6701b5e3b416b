//! The neighbourhoods of the replanning loop: who is taken out of the plan and planned
//! again together with a delayed agent. MAPF-LNS's destroy heuristics (Li, Chen,
//! Harabor, Stuckey and Koenig, "Anytime multi-agent path finding via large
//! neighborhood search", IJCAI 2021, section 4.2: agent-based, intersection-based and
//! random), in forms fitted to a reservation table, and the agents that cross a goal.
//!
//! Every generator adds to `members` (which holds the delayed agent first) distinct
//! agents, up to `size` in all, none of them in `taken` (the members of the other
//! groups of a round).

use crate::replan::Setting;
use crate::reserve::Reservations;
use mapf_core::Cell;
use mapf_core::generate::below;
use rand_chacha::ChaCha8Rng;

/// The ways of picking a group round a delayed agent.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Generator {
    /// The delayed agent alone.
    Alone,
    /// The agents on one of its shortest paths from the start, at the times it would pass.
    Blockers,
    /// MAPF-LNS's agent-based neighbourhood: random walks from random states of its
    /// path, each step to a neighbour (or a wait) from which it could still arrive
    /// earlier than it does, collecting whoever stands there then.
    Walk,
    /// The agents that cross its goal after it could be there, the latest first.
    Passers,
    /// MAPF-LNS's intersection-based neighbourhood: the agents that pass a crossing (a
    /// cell of three or more neighbours) on its path, the nearest in time first, then
    /// those of the crossings next to it.
    Crossing,
    /// MAPF-LNS's random neighbourhood: delayed agents picked at random.
    Random,
}

impl Generator {
    /// Every generator, in the order of the adaptive choice's weights.
    pub const ALL: [Generator; 6] = [
        Generator::Alone,
        Generator::Blockers,
        Generator::Walk,
        Generator::Passers,
        Generator::Crossing,
        Generator::Random,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Generator::Alone => "alone",
            Generator::Blockers => "blockers",
            Generator::Walk => "walk",
            Generator::Passers => "passers",
            Generator::Crossing => "crossing",
            Generator::Random => "random",
        }
    }
}

/// What a generator reads: the instance, the plan's table and its paths, who is
/// delayed, and the members of the other groups of the round.
pub(crate) struct Pool<'a> {
    pub(crate) s: Setting<'a>,
    pub(crate) table: &'a Reservations,
    pub(crate) paths: &'a [Vec<Cell>],
    pub(crate) delayed: &'a [usize],
    pub(crate) taken: &'a [usize],
}

impl Pool<'_> {
    fn free(&self, x: usize, members: &[usize]) -> bool {
        !members.contains(&x) && !self.taken.contains(&x)
    }
}

/// Adds to `members` (holding the delayed agent `members[0]`) the group `g` picks, up to
/// `size` agents in all. Returns how many of the members, from the first, must be
/// planned in the order given (the others are shuffled by the caller): 1 for
/// [`Generator::Passers`] (the agent before those who cross its goal), else 0.
/// [`Generator::Passers`] with nobody crossing the goal falls back on
/// [`Generator::Blockers`].
pub(crate) fn collect(
    g: Generator,
    pool: &Pool<'_>,
    rng: &mut ChaCha8Rng,
    size: usize,
    members: &mut Vec<usize>,
) -> usize {
    let (a, s, table) = (members[0], pool.s, pool.table);
    match g {
        Generator::Alone => {}
        Generator::Blockers => blockers(s, a, table, rng, size, pool.taken, members),
        Generator::Walk => walk(pool, rng, size, members),
        Generator::Passers => {
            if passers(s, a, table, size, pool.taken, members) {
                return 1;
            }
            members.truncate(1);
            blockers(s, a, table, rng, size, pool.taken, members);
        }
        Generator::Crossing => crossing(pool, rng, size, members),
        Generator::Random => {
            // A few draws more than the room, as some hit members or other groups.
            for _ in 0..4 * size {
                if members.len() >= size {
                    break;
                }
                let x = pool.delayed[below(rng, pool.delayed.len())];
                if pool.free(x, members) {
                    members.push(x);
                }
            }
        }
    }
    0
}

/// Adds to `members` (up to `size`) the agents found on one of `a`'s shortest paths
/// from its start (a random one), at the times `a` would be there or one step later,
/// leaving out those in `taken`.
pub(crate) fn blockers(
    s: Setting<'_>,
    a: usize,
    table: &Reservations,
    rng: &mut ChaCha8Rng,
    size: usize,
    taken: &[usize],
    members: &mut Vec<usize>,
) {
    let (goal, dist) = (s.goals[a], &s.dist[a]);
    let (mut c, mut t) = (s.starts[a], 0u32);
    let mut closer = Vec::with_capacity(4);
    while members.len() < size {
        for dt in 0..2 {
            if let Some(x) = table.occupant(c, t + dt)
                && members.len() < size
                && !members.contains(&(x as usize))
                && !taken.contains(&(x as usize))
            {
                members.push(x as usize);
            }
        }
        if c == goal {
            break;
        }
        let d = dist.get(c);
        closer.clear();
        closer.extend(s.grid.neighbors(c).filter(|&m| dist.get(m) < d));
        c = closer[below(rng, closer.len())];
        t += 1;
    }
}

/// Adds to `members` (up to `size`) the agents other than `a` that stand on `a`'s goal
/// at or after the time `a` could first be there, the latest first, leaving out those
/// in `taken`.
/// Returns whether it found any.
pub(crate) fn passers(
    s: Setting<'_>,
    a: usize,
    table: &Reservations,
    size: usize,
    taken: &[usize],
    members: &mut Vec<usize>,
) -> bool {
    let goal = s.goals[a];
    let Some(last) = table.last_pass(goal) else { return false };
    // The latest first: only with those out of the way can `a` arrive any earlier.
    for t in (s.dist[a].get(s.starts[a])..=last).rev() {
        if members.len() >= size {
            break;
        }
        if let Some(x) = table.occupant(goal, t).map(|x| x as usize)
            && !members.contains(&x)
            && !taken.contains(&x)
        {
            members.push(x);
        }
    }
    members.len() > 1
}

/// How far from an agent's goal [`held_at_goal`] looks for agents resting nearby.
pub(crate) const NEAR_GOAL: u32 = 6;

/// The group of an agent held back at its goal: the agent, the latest of those who
/// cross its goal after it could be there ([`passers`]), then, of the agents that rest
/// within [`NEAR_GOAL`] steps of its goal, the one that arrives there last. A late
/// crosser often passes the goal because others resting round it close every other
/// way to where it goes; with the latest of them out as well, the crosser may go round,
/// and that one arrive after it has passed. Returns whether anyone crosses the goal
/// (else the group is the agent alone).
pub(crate) fn held_at_goal(
    s: Setting<'_>,
    a: usize,
    table: &Reservations,
    size: usize,
    taken: &[usize],
    members: &mut Vec<usize>,
) -> bool {
    if !passers(s, a, table, size.saturating_sub(1).max(2), taken, members) {
        return false;
    }
    if members.len() >= size {
        return true;
    }
    let goal = s.goals[a];
    let (mut seen, mut next) = (vec![(goal, 0u32)], 0);
    // the latest arrival; on a tie the first found
    let mut latest: Option<(u32, usize)> = None;
    while let Some(&(c, d)) = seen.get(next) {
        next += 1;
        if let Some((from, x)) = table.resting_on(c)
            && !members.contains(&(x as usize))
            && !taken.contains(&(x as usize))
            && latest.is_none_or(|(t, _)| from > t)
        {
            latest = Some((from, x as usize));
        }
        if d < NEAR_GOAL {
            for m in s.grid.neighbors(c) {
                if !seen.iter().any(|&(v, _)| v == m) {
                    seen.push((m, d + 1));
                }
            }
        }
    }
    members.extend(latest.map(|(_, x)| x));
    true
}

/// Walks started from the agent's path before giving up on filling the group.
const WALKS_PER_MEMBER: usize = 4;

/// MAPF-LNS's agent-based neighbourhood: random walks, each from a random state
/// `(path[t], t)` of the agent's path, stepping to a random neighbour or staying, among
/// the moves after which it could still arrive before it does now (`t + 1 + dist <
/// cost`); whoever stands on a state it reaches joins, up to `size`.
fn walk(pool: &Pool<'_>, rng: &mut ChaCha8Rng, size: usize, members: &mut Vec<usize>) {
    let (a, s, table) = (members[0], pool.s, pool.table);
    let (path, dist) = (&pool.paths[a], &s.dist[a]);
    let cost = (path.len() - 1) as u32;
    let mut next = Vec::with_capacity(5);
    for _ in 0..WALKS_PER_MEMBER * size {
        if members.len() >= size || cost == 0 {
            break;
        }
        let mut t = below(rng, cost as usize) as u32;
        let mut c = path[t as usize];
        loop {
            next.clear();
            next.extend(
                s.grid.neighbors(c).chain(std::iter::once(c)).filter(|&m| (t + 1).saturating_add(dist.get(m)) < cost),
            );
            if next.is_empty() {
                break;
            }
            c = next[below(rng, next.len())];
            t += 1;
            if let Some(x) = table.occupant(c, t).map(|x| x as usize)
                && x != a
                && pool.free(x, members)
            {
                members.push(x);
                if members.len() >= size {
                    break;
                }
            }
        }
    }
}

/// How far in time from the agent's pass the crossing generator looks.
const CROSSING_WINDOW: u32 = 24;

/// The crossings visited before giving up on filling the group.
const CROSSINGS: usize = 8;

/// MAPF-LNS's intersection-based neighbourhood, in time too: a random crossing (a cell
/// of three or more neighbours) on the agent's path, the agents on it within
/// [`CROSSING_WINDOW`] steps of the agent's pass, the nearest in time first; then the
/// same round the next crossings found by a breadth-first search from it.
fn crossing(pool: &Pool<'_>, rng: &mut ChaCha8Rng, size: usize, members: &mut Vec<usize>) {
    let (a, s, table) = (members[0], pool.s, pool.table);
    let path = &pool.paths[a];
    let is_crossing = |c: Cell| s.grid.neighbors(c).count() >= 3;
    let on_path: Vec<u32> = (0..path.len() as u32).filter(|&t| is_crossing(path[t as usize])).collect();
    if on_path.is_empty() {
        return blockers(s, a, table, rng, size, pool.taken, members);
    }
    let t0 = on_path[below(rng, on_path.len())];
    // Crossings in breadth-first order from the first, through any cells, with the time
    // an agent would reach each from the agent's pass.
    let mut queue = std::collections::VecDeque::from([(path[t0 as usize], t0)]);
    let mut seen = vec![path[t0 as usize]];
    let mut visited = 0;
    while let Some((c, t)) = queue.pop_front() {
        if members.len() >= size || visited >= CROSSINGS {
            break;
        }
        if is_crossing(c) {
            visited += 1;
            for dt in 0..=CROSSING_WINDOW {
                for at in [t.checked_sub(dt), t.checked_add(dt).filter(|_| dt > 0)].into_iter().flatten() {
                    if let Some(x) = table.occupant(c, at).map(|x| x as usize)
                        && members.len() < size
                        && pool.free(x, members)
                    {
                        members.push(x);
                    }
                }
            }
        }
        for m in s.grid.neighbors(c) {
            if !seen.contains(&m) && seen.len() < 64 {
                seen.push(m);
                queue.push_back((m, t + 1));
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mapf_core::{Grid, Instance, Solution};
    use std::sync::Arc;

    /// The instance of a valid hand-made plan (each path from its start to its goal),
    /// its distance tables, and the plan's reservation table.
    fn tabled(grid: &Arc<Grid>, plan: &[Vec<Cell>]) -> (Instance, Vec<lowlevel::DistTable>, Reservations) {
        let starts: Vec<Cell> = plan.iter().map(|p| p[0]).collect();
        let goals: Vec<Cell> = plan.iter().map(|p| *p.last().unwrap()).collect();
        let inst = Instance::new("t", "t.map", grid.clone(), starts, goals).unwrap();
        assert!(mapf_core::validate::validate(&inst, &Solution::new(plan.to_vec())).is_empty());
        let mut table = Reservations::new(grid.num_cells(), 8);
        for (a, p) in plan.iter().enumerate() {
            table.insert(a as u32, p);
        }
        let dist = lowlevel::build_all(grid, &inst.goals);
        (inst, dist, table)
    }

    #[test]
    fn passers_of_a_goal_come_latest_first() {
        // Agent 0 waits at (0,0) until agents 1 and 2 have crossed its goal (2,0), at
        // t = 2 and t = 3, and arrives at t = 5 (distance 2).
        let grid = Arc::new(Grid::from_ascii(".....\n....."));
        let c = |x, y| grid.cell_at(x, y).unwrap();
        let plan = [
            vec![c(0, 0), c(0, 0), c(0, 0), c(0, 0), c(1, 0), c(2, 0)],
            vec![c(4, 0), c(3, 0), c(2, 0), c(1, 0), c(1, 1)],
            vec![c(4, 1), c(3, 1), c(3, 0), c(2, 0), c(2, 1)],
        ];
        let (inst, dist, table) = tabled(&grid, &plan);
        let s = Setting { grid: &grid, dist: &dist, starts: &inst.starts, goals: &inst.goals };
        let found = |size: usize, taken: &[usize]| {
            let mut members = vec![0];
            let any = passers(s, 0, &table, size, taken, &mut members);
            (any, members)
        };
        assert_eq!(found(8, &[]), (true, vec![0, 2, 1]));
        assert_eq!(found(2, &[]), (true, vec![0, 2]));
        assert_eq!(found(8, &[2]), (true, vec![0, 1]), "a member of another group of the round");
        assert_eq!(found(8, &[1, 2]), (false, vec![0]));
        let mut members = vec![1];
        assert!(!passers(s, 1, &table, 8, &[], &mut members), "nobody crosses (1,1)");
    }

    #[test]
    fn a_held_agents_group_takes_its_crossers_and_the_last_to_rest_near_its_goal() {
        // Agent 0 waits at (0,0) until agent 1 has crossed its goal (2,0) at t = 2. Agents
        // 2 and 3 rest 3 steps from that goal, from t = 1 and t = 3; agent 4 rests 7 steps
        // away, from t = 5.
        let grid = Arc::new(Grid::from_ascii(".........\n........."));
        let c = |x, y| grid.cell_at(x, y).unwrap();
        let plan = [
            vec![c(0, 0), c(0, 0), c(0, 0), c(0, 0), c(1, 0), c(2, 0)],
            vec![c(4, 0), c(3, 0), c(2, 0), c(2, 1)],
            vec![c(5, 1), c(4, 1)],
            vec![c(8, 0), c(7, 0), c(6, 0), c(5, 0)],
            vec![c(7, 1), c(7, 1), c(7, 1), c(7, 1), c(7, 1), c(8, 1)],
        ];
        let (inst, dist, table) = tabled(&grid, &plan);
        let s = Setting { grid: &grid, dist: &dist, starts: &inst.starts, goals: &inst.goals };
        let found = |a: usize, size: usize, taken: &[usize]| {
            let mut members = vec![a];
            let any = held_at_goal(s, a, &table, size, taken, &mut members);
            (any, members)
        };
        assert_eq!(found(0, 8, &[]), (true, vec![0, 1, 3]), "the crosser, then the last to rest within reach");
        assert_eq!(found(0, 8, &[3]), (true, vec![0, 1, 2]), "agent 3 is in another group of the round");
        assert_eq!(found(0, 2, &[]), (true, vec![0, 1]), "no room left");
        assert_eq!(found(0, 8, &[1]), (false, vec![0]), "its only crosser is taken");
        assert_eq!(found(3, 8, &[]), (false, vec![3]), "nobody crosses (5,0)");
    }

    #[test]
    fn every_generator_returns_distinct_agents_within_the_size() {
        use rand_core::SeedableRng;
        let mut grown = [0usize; Generator::ALL.len()];
        for seed in 0..8 {
            let (inst, paths) = crate::replan::tests::random_plan(14, 60, seed);
            let n = inst.num_agents();
            let dist = lowlevel::build_all(&inst.grid, &inst.goals);
            let s = Setting { grid: &inst.grid, dist: &dist, starts: &inst.starts, goals: &inst.goals };
            let mut table = Reservations::new(inst.grid.num_cells(), 64);
            for (a, p) in paths.iter().enumerate() {
                table.insert(a as u32, p);
            }
            let delayed: Vec<usize> =
                (0..n).filter(|&a| paths[a].len() - 1 > dist[a].get(inst.starts[a]) as usize).collect();
            assert!(!delayed.is_empty());
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            for round in 0..40 {
                // Some agents already in other groups of the round.
                let taken: Vec<usize> = (0..n).filter(|&x| (x + round) % 5 == 0).collect();
                let a = *delayed.iter().find(|a| !taken.contains(a)).unwrap_or(&delayed[0]);
                let pool = Pool { s, table: &table, paths: &paths, delayed: &delayed, taken: &taken };
                for (i, g) in Generator::ALL.into_iter().enumerate() {
                    for size in [1, 2, 8, 32] {
                        let mut members = vec![a];
                        let fixed = collect(g, &pool, &mut rng, size, &mut members);
                        assert_eq!(members[0], a, "{g:?}: the delayed agent stays first");
                        assert!(members.len() <= size.max(1), "{g:?}, size {size}: {members:?}");
                        let mut sorted = members.clone();
                        sorted.sort_unstable();
                        sorted.dedup();
                        assert_eq!(sorted.len(), members.len(), "{g:?}: repeated agents {members:?}");
                        assert!(members[1..].iter().all(|x| !taken.contains(x) && *x < n), "{g:?}: {members:?}");
                        assert!(fixed <= 1 && fixed < members.len().max(1), "{g:?}: {fixed} of {members:?}");
                        if members.len() > 1 {
                            grown[i] += 1;
                        }
                    }
                }
            }
        }
        // Every generator but the lone agent finds company on these crowded maps.
        for (g, n) in Generator::ALL.into_iter().zip(grown) {
            assert_eq!(n > 0, g != Generator::Alone, "{g:?} made {n} groups of two or more");
        }
    }
}

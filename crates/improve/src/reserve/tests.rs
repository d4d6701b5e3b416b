//! Tests of the reservation table and of the safe-interval search on it, against the
//! space-time A* (`astar`) and a breadth-first search.

use super::*;
use crate::astar::ShortestSafe;
use lowlevel::{DistTable, UNREACHABLE};
use mapf_core::Grid;

fn cells(grid: &Grid, xy: &[(u32, u32)]) -> Vec<Cell> {
    xy.iter().map(|&(x, y)| grid.cell_at(x, y).unwrap()).collect()
}

/// Searches from `s` to `g` on `grid` among `others` (agent i on path i).
fn plan(grid: &Grid, others: &[Vec<Cell>], window: usize, s: (u32, u32), g: (u32, u32), limit: u32) -> Safe {
    let mut table = Reservations::new(grid.num_cells(), window);
    for (a, p) in others.iter().enumerate() {
        table.insert(a as u32, p);
    }
    let (s, g) = (grid.cell_at(s.0, s.1).unwrap(), grid.cell_at(g.0, g.1).unwrap());
    ShortestSafe::new().search(grid, &DistTable::bfs(grid, g), (s, g), &table, limit, 100_000)
}

#[test]
fn table_answers_who_is_where_and_forgets_removed_paths() {
    let grid = Grid::from_ascii("....\n....");
    // window 2: the states at t >= 2 go to the hash map
    let mut table = Reservations::new(grid.num_cells(), 2);
    let p = cells(&grid, &[(0, 0), (1, 0), (2, 0), (3, 0)]);
    table.insert(7, &p);
    assert_eq!(table.occupant(p[1], 1), Some(7));
    assert_eq!(table.occupant(p[2], 2), Some(7), "a hashed state");
    assert_eq!(table.occupant(p[1], 2), None);
    assert_eq!(table.occupant(p[3], 2), None, "not there yet");
    assert_eq!(table.occupant(p[3], 3), Some(7));
    assert_eq!(table.occupant(p[3], 1000), Some(7), "rests on its last cell");
    assert_eq!(table.last_pass(p[2]), Some(2));
    assert_eq!(table.last_pass(p[3]), None, "resting is not passing");
    // swap: moving (2,0) -> (1,0) between t = 1 and 2 meets agent 7 moving the other way
    assert!(table.blocked(p[2], p[1], 1));
    assert!(!table.blocked(p[2], p[2], 0), "waiting where 7 arrives only at t = 2");
    assert!(table.blocked(p[1], p[2], 1), "vertex at (2,0), t = 2");
    // a longer path grows the occupancy bits
    let mut waiting = vec![grid.cell_at(0, 1).unwrap(); 30];
    waiting.push(grid.cell_at(1, 1).unwrap());
    table.insert(8, &waiting);
    assert_eq!(table.occupant(waiting[0], 29), Some(8));
    assert_eq!(table.occupant(waiting[0], 30), None);
    assert_eq!(table.last_pass(waiting[0]), Some(29));
    assert_eq!(table.occupant(p[1], 1), Some(7), "the first path is still there");
    table.remove(8, &waiting);
    assert_eq!(table.last_pass(waiting[0]), None);
    table.remove(7, &p);
    for t in 0..5 {
        for &c in &p {
            assert_eq!(table.occupant(c, t), None);
        }
    }
}

#[test]
fn a_table_of_crossing_paths_keeps_a_shared_state_until_all_have_left() {
    // Paths that share states (the repair's table of a plan with conflicts), one of them
    // hashed (window 1): a shared state answers with its lowest-numbered agent and stays
    // taken until every agent there has left, and the answers do not depend on the
    // order of the insertions and removals.
    let grid = Grid::from_ascii("...\n...");
    let a = cells(&grid, &[(0, 0), (1, 0), (2, 0)]);
    let b = cells(&grid, &[(1, 1), (1, 0), (1, 1), (0, 1)]);
    let c = cells(&grid, &[(2, 1), (2, 1), (1, 1), (1, 0), (0, 0)]);
    let all: Vec<Cell> = (0..grid.num_cells()).map(|i| Cell(i as u32)).collect();
    let answers = |table: &Reservations| {
        let mut out = Vec::new();
        for t in 0..6 {
            for &from in &all {
                out.push((
                    table.occupant(from, t),
                    all.iter().map(|&to| table.blocked(from, to, t)).collect::<Vec<_>>(),
                ));
            }
        }
        out
    };
    for window in [1, 4] {
        let mut table = Reservations::new(grid.num_cells(), window);
        table.insert_crossing(1, &b);
        table.insert_crossing(0, &a);
        assert_eq!(table.occupant(a[1], 1), Some(0), "the lowest-numbered agent");
        assert!(table.blocked(a[2], a[1], 1), "0 moves (1,0) -> (2,0) at 1");
        let mut other = Reservations::new(grid.num_cells(), window);
        other.insert_crossing(0, &a);
        other.insert_crossing(2, &c);
        other.insert_crossing(1, &b);
        other.remove(2, &c);
        assert_eq!(answers(&other), answers(&table), "the same paths in another order");
        table.remove(0, &a);
        assert_eq!(table.occupant(a[1], 1), Some(1), "held by the agent that stays");
        assert!(table.blocked(b[2], a[1], 1), "1 moves (1,0) -> (1,1) at 1");
        assert!(!table.blocked(a[2], a[1], 1), "nobody moves (1,0) -> (2,0) any more");
        table.insert_crossing(2, &c);
        assert_eq!(table.occupant(b[2], 2), Some(1), "a second shared state");
        table.remove(1, &b);
        assert_eq!(table.occupant(b[2], 2), Some(2));
        assert_eq!(table.occupant(a[1], 1), None);
        table.remove(2, &c);
        assert!(answers(&table).iter().all(|(who, blocked)| who.is_none() && !blocked.contains(&true)), "empty");
        assert!(table.bytes() > 0);
    }
}

#[test]
fn a_free_map_gives_a_shortest_path() {
    let grid = Grid::from_ascii("....\n....\n....");
    for window in [0, 3, 100] {
        let Safe::Path(p) = plan(&grid, &[], window, (0, 0), (3, 2), 50) else { panic!("no path") };
        assert_eq!(p.len(), 6);
    }
}

#[test]
fn waits_for_a_passing_agent_and_arrives_after_the_last_pass() {
    // A corridor with a side pocket at (3,1). The passer walks along the corridor
    // from (0,0) (at (3,0) at t = 3) and rests at (5,0).
    let grid = Grid::from_ascii("......\n@@@.@@");
    let passer = cells(&grid, &[(0, 0), (1, 0), (2, 0), (3, 0), (4, 0), (5, 0)]);
    // From the pocket to (1,0): the way out meets the passer, so the agent lets it
    // by and leaves the pocket at t = 4, reaching (1,0) at t = 6.
    let Safe::Path(p) = plan(&grid, std::slice::from_ref(&passer), 64, (3, 1), (1, 0), 50) else { panic!("no path") };
    let mut table = Reservations::new(grid.num_cells(), 64);
    table.insert(0, &passer);
    for t in 0..p.len() - 1 {
        assert!(!table.blocked(p[t], p[t + 1], t as u32), "collision at t = {t}: {p:?}");
    }
    assert_eq!(p.len() - 1, 6, "{p:?}");
    // To (4,0), which the passer crosses at t = 4: not before t = 5.
    let Safe::Path(p) = plan(&grid, std::slice::from_ref(&passer), 64, (3, 1), (4, 0), 50) else { panic!("no path") };
    assert_eq!(p.len() - 1, 5, "{p:?}");
    // Starting on the cell the passer will rest on, with the passer coming down the
    // only corridor: there is no way past it.
    let corridor = Grid::from_ascii(".....");
    let other = cells(&corridor, &[(0, 0), (1, 0), (2, 0), (3, 0), (4, 0)]);
    assert_eq!(plan(&corridor, &[other], 64, (4, 0), (3, 0), 50), Safe::NoPath);
}

#[test]
fn no_path_when_the_start_is_taken_or_the_limit_is_too_tight() {
    let grid = Grid::from_ascii("....");
    let other = cells(&grid, &[(1, 0), (0, 0)]);
    assert_eq!(plan(&grid, &[other], 8, (1, 0), (3, 0), 50), Safe::NoPath, "start taken at t = 0");
    assert_eq!(plan(&grid, &[], 8, (0, 0), (3, 0), 2), Safe::NoPath, "3 steps needed");
    assert!(matches!(plan(&grid, &[], 8, (0, 0), (3, 0), 3), Safe::Path(_)));
}

/// A small deterministic generator of numbers below `n` (the tests need no more).
fn xorshift(mut state: u64) -> impl FnMut(u64) -> u32 {
    move |n| {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state % n) as u32
    }
}

/// A random map of 3-6 x 2-5 cells, one cell in `one_in` blocked on average.
fn small_grid(rand: &mut impl FnMut(u64) -> u32, one_in: u64) -> Grid {
    let (w, h) = (3 + rand(4), 2 + rand(4));
    let free: Vec<bool> = (0..w * h).map(|_| rand(one_in) > 0).collect();
    Grid::from_mask(w, h, &free)
}

/// Up to `count` agents with random endpoints (no cell a start or goal twice), each
/// planned against those before it with arrival by `limit`, in a table with a dense
/// part of `window` steps; those without such a path are left out.
fn plan_others(
    grid: &Grid,
    rand: &mut impl FnMut(u64) -> u32,
    count: u32,
    window: usize,
    limit: u32,
) -> (Reservations, Vec<Vec<Cell>>) {
    let cells = grid.num_cells() as u64;
    let mut table = Reservations::new(grid.num_cells(), window);
    let mut search = ShortestSafe::new();
    let (mut used, mut paths): (Vec<Cell>, Vec<Vec<Cell>>) = (Vec::new(), Vec::new());
    for _ in 0..count {
        let (s, g) = (Cell(rand(cells)), Cell(rand(cells)));
        if used.contains(&s) || used.contains(&g) {
            continue;
        }
        if let Safe::Path(p) = search.search(grid, &DistTable::bfs(grid, g), (s, g), &table, limit, 100_000) {
            table.insert(paths.len() as u32, &p);
            used.extend([s, g]);
            paths.push(p);
        }
    }
    (table, paths)
}

#[test]
fn admits_agrees_with_the_validator() {
    use mapf_core::{Instance, Solution, validate::validate};
    use std::sync::Arc;
    let mut rand = xorshift(0x9E37_79B9_7F4A_7C15);
    let (mut admitted, mut refused) = (0, 0);
    for case in 0..400 {
        let grid = Arc::new(small_grid(&mut rand, 6));
        let cells: Vec<Cell> = (0..grid.num_cells() as u32).map(Cell).collect();
        if cells.len() < 4 {
            continue;
        }
        // A valid plan of others, then one more agent on a random walk that ends with
        // a shortest way to its goal.
        let count = 1 + rand(4);
        let (table, mut paths) = plan_others(&grid, &mut rand, count, case % 4, 30);
        let mut starts: Vec<Cell> = paths.iter().map(|p| p[0]).collect();
        let mut goals: Vec<Cell> = paths.iter().map(|p| *p.last().unwrap()).collect();
        let (s, g) = (cells[rand(cells.len() as u64) as usize], cells[rand(cells.len() as u64) as usize]);
        let dist = DistTable::bfs(&grid, g);
        if starts.contains(&s) || goals.contains(&g) || dist.get(s) == UNREACHABLE {
            continue;
        }
        let mut walk = vec![s];
        for _ in 0..rand(8) {
            let c = *walk.last().unwrap();
            let moves: Vec<Cell> = std::iter::once(c).chain(grid.neighbors(c)).collect();
            walk.push(moves[rand(moves.len() as u64) as usize]);
        }
        while let Some(&c) = walk.last()
            && c != g
        {
            walk.push(grid.neighbors(c).find(|&m| dist.get(m) < dist.get(c)).unwrap());
        }
        starts.push(s);
        goals.push(g);
        paths.push(walk.clone());
        let inst = Instance::new("t", "t.map", grid.clone(), starts, goals).unwrap();
        let valid = validate(&inst, &Solution::new(paths)).is_empty();
        assert_eq!(table.admits(&walk), valid, "case {case}: {walk:?}");
        if valid {
            admitted += 1;
        } else {
            refused += 1;
        }
    }
    assert!(admitted > 50 && refused > 50, "admitted {admitted}, refused {refused}");
}

/// The shortest arrival by brute force: breadth-first over `(cell, t)` up to `limit`.
fn brute_force(grid: &Grid, table: &Reservations, start: Cell, goal: Cell, limit: u32) -> Option<u32> {
    if table.occupant(start, 0).is_some() || table.resting[goal.idx()].1 != NOBODY {
        return None;
    }
    let earliest = table.last_pass(goal).map_or(0, |t| t + 1);
    let mut layer = vec![start];
    for t in 0..=limit {
        if t >= earliest && layer.contains(&goal) {
            return Some(t);
        }
        let mut next: Vec<Cell> = Vec::new();
        for &c in &layer {
            for n in std::iter::once(c).chain(grid.neighbors(c)) {
                if !table.blocked(c, n, t) && !next.contains(&n) {
                    next.push(n);
                }
            }
        }
        layer = next;
    }
    None
}

#[test]
fn searches_match_brute_force_through_every_table_layout() {
    let mut rand = xorshift(0x2545_F491_4F6C_DD1D);
    let (mut compared, mut found) = (0, 0);
    for case in 0..300 {
        let grid = small_grid(&mut rand, 5);
        let cells: Vec<Cell> = (0..grid.num_cells() as u32).map(Cell).collect();
        if cells.len() < 3 {
            continue;
        }
        // Others (window 0 to 4: the dense part covers none, some or all of the paths).
        let count = rand(4);
        let (table, _) = plan_others(&grid, &mut rand, count, case % 5, 40);
        let (s, g) = (cells[rand(cells.len() as u64) as usize], cells[rand(cells.len() as u64) as usize]);
        let dist = DistTable::bfs(&grid, g);
        if dist.get(s) == UNREACHABLE {
            continue;
        }
        let limit = rand(30);
        let expected = brute_force(&grid, &table, s, g, limit);
        let mut wrapping = ShortestSafe::new();
        wrapping.near_wrap();
        let searchers = [
            ShortestSafe::new(),
            ShortestSafe::with_dense_cap(0),
            ShortestSafe::with_dense_cap(grid.num_cells() * 3),
            wrapping,
        ];
        for mut searcher in searchers {
            for _ in 0..2 {
                let got = match searcher.search(&grid, &dist, (s, g), &table, limit, 1_000_000) {
                    Safe::Path(p) => {
                        for t in 0..p.len() - 1 {
                            assert!(!table.blocked(p[t], p[t + 1], t as u32), "case {case}: collision in {p:?}");
                        }
                        assert_eq!((p[0], *p.last().unwrap()), (s, g));
                        assert!(table.admits(&p), "case {case}: the table refuses its own search's {p:?}");
                        Some(p.len() as u32 - 1)
                    }
                    Safe::NoPath => None,
                    Safe::GaveUp => panic!("case {case}: gave up"),
                };
                assert_eq!(got, expected, "case {case}: {}x{}, limit {limit}", grid.width(), grid.height());
            }
        }
        let mut sipp = crate::sipp::Sipp::new();
        for _ in 0..2 {
            let got = match sipp.search(&grid, &dist, (s, g), &table, limit, 1_000_000) {
                Safe::Path(p) => {
                    assert_eq!((p[0], *p.last().unwrap()), (s, g));
                    assert!(p.windows(2).all(|m| m[0] == m[1] || grid.adjacent(m[0], m[1])), "case {case}: {p:?}");
                    assert!(table.admits(&p), "case {case}: SIPP's {p:?} collides");
                    Some(p.len() as u32 - 1)
                }
                Safe::NoPath => None,
                Safe::GaveUp => panic!("case {case}: SIPP gave up"),
            };
            assert_eq!(got, expected, "case {case}: SIPP, {}x{}, limit {limit}", grid.width(), grid.height());
        }
        compared += 1;
        found += u32::from(expected.is_some());
    }
    assert!(compared > 100 && found > 30 && found < compared, "{compared} compared, {found} with a path");
}

#[test]
fn timelines_follow_inserts_and_removes() {
    let mut rand = xorshift(0x1234_5678_9ABC_DEF1);
    for case in 0..100 {
        let grid = small_grid(&mut rand, 6);
        if grid.num_cells() < 4 {
            continue;
        }
        let (mut table, paths) = plan_others(&grid, &mut rand, 5, case % 3, 30);
        let mut fresh = Reservations::new(grid.num_cells(), case % 3);
        let mut kept = Vec::new();
        for (a, p) in paths.iter().enumerate() {
            if rand(2) == 0 {
                table.remove(a as u32, p);
            } else {
                fresh.insert(a as u32, p);
                kept.push(p);
            }
        }
        // who moves where and when, by the paths themselves
        let moving = |c: Cell, t: u32| kept.iter().any(|p| (t as usize) + 1 < p.len() && p[t as usize] == c);
        for c in (0..grid.num_cells() as u32).map(Cell) {
            assert_eq!(table.last_pass(c), fresh.last_pass(c), "case {case}");
            assert_eq!(table.last_pass(c), (0..70).rev().find(|&t| moving(c, t)), "case {case}");
            for t in 0..70 {
                assert_eq!(table.bit(c, t), moving(c, t), "case {case}: {c:?} at {t}");
                assert_eq!(table.next_free(c, t), (t..).find(|&u| !moving(c, u)).unwrap(), "case {case}");
                assert_eq!(table.next_busy(c, t), (t..70).find(|&u| moving(c, u)), "case {case}");
            }
        }
    }
}

/// Up to `count` agents on random walks of up to `steps` moves that avoid the table,
/// each inserted if the table admits it (then it rests on its last cell).
fn walk_others(
    grid: &Grid,
    rand: &mut impl FnMut(u64) -> u32,
    count: u32,
    steps: u32,
    window: usize,
) -> (Reservations, Vec<Vec<Cell>>) {
    let mut table = Reservations::new(grid.num_cells(), window);
    let mut paths = Vec::new();
    for _ in 0..count {
        let start = Cell(rand(grid.num_cells() as u64));
        if table.taken(start, 0) {
            continue;
        }
        let mut walk = vec![start];
        for t in 0..rand(steps as u64 + 1) {
            let c = *walk.last().unwrap();
            let moves: Vec<Cell> =
                std::iter::once(c).chain(grid.neighbors(c)).filter(|&m| !table.blocked(c, m, t)).collect();
            let Some(&m) = moves.get(rand(moves.len().max(1) as u64) as usize) else { break };
            walk.push(m);
        }
        if table.admits(&walk) {
            table.insert(paths.len() as u32, &walk);
            paths.push(walk);
        }
    }
    (table, paths)
}

/// Both searches give the same arrival as each other on tables whose paths run past
/// one and two 64-step slots and past the dense part, with resting agents and after
/// removals, at limits of the answer, one less and none; and a swap is exactly an
/// agent moving the other way (by agent lookup).
#[test]
fn long_horizons_and_swaps_agree_with_the_reference() {
    let mut rand = xorshift(0x0DDB_1A5E_5BAD_5EED);
    let (mut compared, mut long) = (0, 0);
    for case in 0..60u32 {
        let (w, h) = (6 + rand(10), 3 + rand(6));
        let free: Vec<bool> = (0..w * h).map(|_| rand(9) > 0).collect();
        let grid = Grid::from_mask(w, h, &free);
        if grid.num_cells() < 6 {
            continue;
        }
        let window = [0, 63, 64, 65, 129][case as usize % 5];
        let count = 2 + rand(6);
        let (mut table, paths) = walk_others(&grid, &mut rand, count, 300, window);
        for round in 0..2 {
            if round == 1 {
                for (a, p) in paths.iter().enumerate() {
                    if rand(3) == 0 {
                        table.remove(a as u32, p);
                    }
                }
            }
            for c in (0..grid.num_cells() as u32).map(Cell) {
                for to in grid.neighbors(c) {
                    for t in 0..table.horizon + 2 {
                        let by_lookup = table.mover(to, t).is_some_and(|x| table.occupant(c, t + 1) == Some(x));
                        assert_eq!(table.swapped(c, to, t), by_lookup, "case {case}: {c:?} <- {to:?} at {t}");
                    }
                }
            }
            for _ in 0..6 {
                let (s, g) = (Cell(rand(grid.num_cells() as u64)), Cell(rand(grid.num_cells() as u64)));
                let dist = DistTable::bfs(&grid, g);
                if dist.get(s) == UNREACHABLE {
                    continue;
                }
                let arrival = |r: Safe| match r {
                    Safe::Path(p) => {
                        assert!(table.admits(&p) && p[0] == s && *p.last().unwrap() == g, "case {case}: {p:?}");
                        Some(p.len() as u32 - 1)
                    }
                    Safe::NoPath => None,
                    Safe::GaveUp => panic!("case {case}: gave up"),
                };
                let (mut astar, mut sipp) = (ShortestSafe::new(), crate::sipp::Sipp::new());
                let reference = arrival(astar.search(&grid, &dist, (s, g), &table, u32::MAX, 50_000_000));
                assert_eq!(arrival(sipp.search(&grid, &dist, (s, g), &table, u32::MAX, 50_000_000)), reference);
                if let Some(answer) = reference {
                    let mut at = |limit| arrival(sipp.search(&grid, &dist, (s, g), &table, limit, 50_000_000));
                    assert_eq!(at(answer), Some(answer), "case {case}: limit = the answer");
                    if answer > 0 {
                        assert_eq!(at(answer - 1), None, "case {case}: limit one less");
                    }
                    long += u32::from(answer > 64);
                }
                compared += 1;
            }
        }
    }
    assert!(compared > 300 && long > 20, "{compared} compared, {long} past 64 steps");
}

#[test]
fn growing_the_bits_keeps_them() {
    let grid = Grid::from_ascii("....");
    let mut table = Reservations::new(grid.num_cells(), 4);
    let mut long = vec![Cell(0); 300];
    long.push(Cell(1));
    table.insert(0, &[Cell(3), Cell(2)]);
    table.insert(1, &long);
    assert!(table.bit(Cell(3), 0) && table.bit(Cell(0), 299) && !table.bit(Cell(0), 300));
    assert_eq!((table.next_free(Cell(0), 5), table.next_busy(Cell(3), 1)), (300, None));
    assert_eq!((table.last_pass(Cell(0)), table.last_pass(Cell(3))), (Some(299), Some(0)));
    assert_eq!(table.next_free(Cell(2), 10_000), 10_000, "beyond the bits: free");
}

#[test]
fn a_resting_agent_in_the_only_corridor_blocks_the_way() {
    let grid = Grid::from_ascii(".....");
    let rester = cells(&grid, &[(2, 0)]);
    assert_eq!(plan(&grid, &[rester], 16, (0, 0), (4, 0), 200), Safe::NoPath);
}

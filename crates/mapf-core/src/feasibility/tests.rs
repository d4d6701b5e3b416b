//! Unit tests of [`super`]: each class on the instances it is about, the classes against
//! the joint search where both apply, and the rule the classes rest on (the validator
//! accepts a rotation). The comparison with the exact solver is in
//! `crates/ecbs-serial/tests/feasibility.rs`.

use super::*;
use crate::solution::Solution;
use crate::validate::validate;
use std::sync::Arc;

type Agents<'a> = &'a [((u32, u32), (u32, u32))];

fn instance(rows: &str, agents: Agents<'_>) -> Instance {
    let grid = Arc::new(Grid::from_ascii(rows));
    let (s, g): (Vec<_>, Vec<_>) = agents.iter().copied().unzip();
    Instance::from_coords("t", "t.map", grid, &s, &g).unwrap()
}

/// The proof of `proofs` for the instance, and (so that a class never disagrees with
/// the exact search where that can run) the joint search's verdict alone must match its
/// being `Some`.
fn check(rows: &str, agents: Agents<'_>, proofs: Proofs) -> Option<Infeasibility> {
    let inst = instance(rows, agents);
    let why = prove_with(&inst, proofs);
    let joint = prove_with(&inst, Proofs { joint_states: JOINT_STATES, ..Proofs::NONE });
    if let Some(j) = &joint {
        assert!(matches!(j, Infeasibility::NoJointConfiguration { .. }), "{j}");
    }
    assert_eq!(why.is_some(), joint.is_some(), "class says {why:?}, the joint search {joint:?}");
    why
}

const ONLY_A: Proofs = Proofs { corridor: true, ..Proofs::NONE };
const ONLY_B: Proofs = Proofs { ring: true, ..Proofs::NONE };
const ONLY_C: Proofs = Proofs { tree: true, ..Proofs::NONE };
const ONLY_D: Proofs = Proofs { dead_end: true, ..Proofs::NONE };

#[test]
fn a_corridor_swap_is_proved_and_an_ordered_corridor_is_not() {
    let why = check(".....", &[((0, 0), (4, 0)), ((4, 0), (0, 0))], ONLY_A);
    assert_eq!(why, Some(Infeasibility::Corridor { agents: (0, 1), ends: ((0, 0), (4, 0)) }));
    let text = why.unwrap().to_string();
    assert!(text.contains("agents 0 and 1 must pass each other in the corridor from (0,0) to (4,0)"), "{text}");
    // A bent corridor with three agents, the last two crossed.
    let rows = "...\n@@.\n@@.";
    let why = check(rows, &[((0, 0), (0, 0)), ((1, 0), (2, 2)), ((2, 1), (2, 0))], ONLY_A);
    assert_eq!(why, Some(Infeasibility::Corridor { agents: (1, 2), ends: ((0, 0), (2, 2)) }));
    assert_eq!(check(rows, &[((0, 0), (1, 0)), ((1, 0), (2, 1)), ((2, 1), (2, 2))], ONLY_A), None);
    // Two agents in line on the two-cell map.
    assert!(check("..", &[((0, 0), (1, 0)), ((1, 0), (0, 0))], ONLY_A).is_some());
}

#[test]
fn parts_are_independent() {
    // Ordered in the left corridor; in the right one the pair is crossed.
    let rows = "...@...";
    let ok = [((0, 0), (1, 0)), ((1, 0), (2, 0))];
    assert_eq!(check(rows, &ok, Proofs::ALL), None);
    let why = check(rows, &[ok[0], ok[1], ((4, 0), (6, 0)), ((5, 0), (4, 0))], Proofs::ALL);
    assert_eq!(why, Some(Infeasibility::Corridor { agents: (2, 3), ends: ((4, 0), (6, 0)) }));
    // One agent alone in each corridor: nothing to prove.
    assert_eq!(check(rows, &[((0, 0), (2, 0)), ((6, 0), (4, 0))], Proofs::ALL), None);
}

#[test]
fn the_validator_accepts_a_rotation_so_a_full_ring_turns() {
    // Four agents turn one cell around a 2x2 block in one step: no vertex or swap
    // conflict, every agent follows another.
    let inst = instance("..\n..", &[((0, 0), (1, 0)), ((1, 0), (1, 1)), ((1, 1), (0, 1)), ((0, 1), (0, 0))]);
    let cells = |pts: &[(u32, u32)]| pts.iter().map(|&(x, y)| inst.grid.cell_at(x, y).unwrap()).collect::<Vec<_>>();
    let plan = Solution::new(vec![
        cells(&[(0, 0), (1, 0)]),
        cells(&[(1, 0), (1, 1)]),
        cells(&[(1, 1), (0, 1)]),
        cells(&[(0, 1), (0, 0)]),
    ]);
    assert_eq!(validate(&inst, &plan), vec![]);
    assert_eq!(prove(&inst), None);
    // The joint search finds that turn (there is no free cell to move into).
    assert_eq!(prove_with(&inst, Proofs { joint_states: JOINT_STATES, ..Proofs::NONE }), None);
}

#[test]
fn b_rings_keep_their_order() {
    // Full 2x2 ring: two agents exchanged while the others stay is no turn.
    let full = [((0, 0), (1, 1)), ((1, 0), (1, 0)), ((1, 1), (0, 0)), ((0, 1), (0, 1))];
    let why = check("..\n..", &full, ONLY_B);
    assert_eq!(why, Some(Infeasibility::Ring { agents: vec![0, 1], cells: 4, at: (0, 0), full: true }));
    // Turned by two: fine.
    let turned = [((0, 0), (1, 1)), ((1, 0), (0, 1)), ((1, 1), (0, 0)), ((0, 1), (1, 0))];
    assert_eq!(check("..\n..", &turned, ONLY_B), None);
    // An 8-cell ring with three agents: two of them exchanged breaks the cyclic order,
    // all three moved on by three cells keeps it.
    let ring = "...\n.@.\n...";
    let why = check(ring, &[((0, 0), (2, 0)), ((2, 0), (0, 0)), ((2, 2), (2, 2))], ONLY_B);
    let Some(Infeasibility::Ring { agents, cells: 8, full: false, .. }) = &why else { panic!("{why:?}") };
    assert_eq!(agents.len(), 3);
    assert!(why.unwrap().to_string().contains("must change their order around the ring of 8 cells"));
    assert_eq!(check(ring, &[((0, 0), (2, 0)), ((2, 0), (2, 2)), ((2, 2), (0, 2))], ONLY_B), None);
    // Two agents on a ring can always exchange.
    assert_eq!(check(ring, &[((0, 0), (2, 0)), ((2, 0), (0, 0))], Proofs::ALL), None);
}

#[test]
fn c_trees_with_one_free_cell_have_one_configuration_per_free_cell() {
    // A T: the stem (1,1), (1,2) under the middle of the top row.
    let t = "...\n@.@\n@.@";
    // Full: nobody moves.
    let full = [((0, 0), (0, 0)), ((1, 0), (1, 0)), ((2, 0), (1, 1)), ((1, 1), (2, 0)), ((1, 2), (1, 2))];
    let why = check(t, &full, ONLY_C);
    assert_eq!(why, Some(Infeasibility::Tree { agent: 2, free: 0, cells: 5, at: (0, 0) }));
    assert!(why.unwrap().to_string().contains("agent 2 cannot move"));
    // One free cell: every goal configuration with the free cell at (1,2), tried
    // against what sliding the free cell there gives (exact: `check` compares it with
    // the joint search).
    let starts = [(0, 0), (2, 0), (1, 0), (1, 1)];
    let mut proofs = 0;
    for perm in permutations(&starts) {
        let agents: Vec<_> = starts.iter().copied().zip(perm.iter().copied()).collect();
        proofs += usize::from(check(t, &agents, ONLY_C).is_some());
    }
    // 24 arrangements, of which exactly one is reachable with the free cell there.
    assert_eq!(proofs, 23);
}

fn permutations(items: &[(u32, u32)]) -> Vec<Vec<(u32, u32)>> {
    if items.len() <= 1 {
        return vec![items.to_vec()];
    }
    let mut out = Vec::new();
    for i in 0..items.len() {
        let mut rest = items.to_vec();
        let first = rest.remove(i);
        for mut p in permutations(&rest) {
            p.insert(0, first);
            out.push(p);
        }
    }
    out
}

#[test]
fn d_agents_deep_in_a_dead_end_corridor_never_leave() {
    // A corridor of four cells (0,0)..(3,0) opening at the junction (4,0), which has
    // two more cells (5,0) and (4,1); 7 cells.
    let map = "......\n@@@@.@";
    let others = [((5, 0), (5, 0)), ((4, 1), (4, 1))];
    // Four agents leave 3 free cells: the deepest one never leaves, so the pair behind
    // it cannot swap.
    let swap = [((0, 0), (1, 0)), ((1, 0), (0, 0)), others[0], others[1]];
    let why = check(map, &swap, ONLY_D);
    let expected =
        Infeasibility::DeadEnd { stuck: 0, other: Some(1), ends: ((0, 0), (3, 0)), cells: 4, deeper: 0, free: 3 };
    assert_eq!(why, Some(expected));
    let text = why.unwrap().to_string();
    assert!(text.contains("agent 0 can never leave the dead-end corridor from (0,0) to its opening (3,0)"), "{text}");
    assert!(text.contains("so agent 1 cannot get past it"), "{text}");
    // Its goal outside the corridor.
    let out = [((0, 0), (4, 0)), ((1, 0), (1, 0)), others[0], others[1]];
    let why = check(map, &out, ONLY_D);
    assert!(matches!(why, Some(Infeasibility::DeadEnd { stuck: 0, other: None, .. })), "{why:?}");
    // Agents kept in their order: no claim, and the joint search agrees it is solvable.
    let kept = [((0, 0), (1, 0)), ((1, 0), (2, 0)), others[0], others[1]];
    assert_eq!(check(map, &kept, ONLY_D), None);
}

#[test]
fn d_a_dead_end_off_an_open_area_is_left_and_reentered() {
    // The same corridor off a 2x3 room: enough room outside, so no claim; the joint
    // search finds the swap (leave, reorder in the room, come back).
    let map = "@@@@..\n......\n@@@@..";
    let agents = [((0, 1), (1, 1)), ((1, 1), (0, 1))];
    assert_eq!(check(map, &agents, ONLY_D), None);
    assert_eq!(check(map, &agents, Proofs::ALL), None);
}

#[test]
fn e_the_joint_search_proves_small_parts_and_skips_large_ones() {
    let why = check("..", &[((0, 0), (1, 0)), ((1, 0), (0, 0))], Proofs { joint_states: 10, ..Proofs::NONE });
    assert_eq!(why, Some(Infeasibility::NoJointConfiguration { agents: vec![0, 1], states: 1 }));
    let text = why.unwrap().to_string();
    assert!(text.contains("complete search over 1 state of agent(s) 0, 1"), "{text}");
    // The side pocket lets them pass.
    let pocket = ".....\n@@.@@";
    assert_eq!(check(pocket, &[((0, 0), (4, 0)), ((4, 0), (0, 0))], Proofs::ALL), None);
    // 3 x 2 arrangements on the 3-cell corridor, all reached except those out of order.
    let why = prove_with(&instance("...", &[((0, 0), (2, 0)), ((2, 0), (0, 0))]), Proofs::ALL);
    assert!(matches!(why, Some(Infeasibility::Corridor { .. })), "{why:?}");
    let only_e = Proofs { joint_states: JOINT_STATES, ..Proofs::NONE };
    let why = prove_with(&instance("...", &[((0, 0), (2, 0)), ((2, 0), (0, 0))]), only_e);
    assert_eq!(why, Some(Infeasibility::NoJointConfiguration { agents: vec![0, 1], states: 3 }));
    // 25 cells and 4 agents have 303600 arrangements: over the budget, skipped.
    let open = ".....\n.....\n.....\n.....\n.....";
    let four = [((0, 0), (4, 4)), ((4, 0), (0, 4)), ((0, 4), (4, 0)), ((4, 4), (0, 0))];
    assert_eq!(prove_with(&instance(open, &four), Proofs { joint_states: 300_000, ..Proofs::NONE }), None);
}

#[test]
fn e_the_parts_share_one_budget() {
    // The left part reaches its goals after 2 configurations; the right part's swap
    // needs all of its 6 arrangements' room: 7 leave it 5, too few, and 8 enough.
    let inst = instance("...@...", &[((0, 0), (1, 0)), ((1, 0), (2, 0)), ((4, 0), (6, 0)), ((6, 0), (4, 0))]);
    assert_eq!(prove_with(&inst, Proofs { joint_states: 7, ..Proofs::NONE }), None);
    let why = prove_with(&inst, Proofs { joint_states: 8, ..Proofs::NONE });
    assert_eq!(why, Some(Infeasibility::NoJointConfiguration { agents: vec![2, 3], states: 3 }));
}

#[test]
fn unreachable_goals_are_left_to_the_reachability_check() {
    let inst = instance("..@..", &[((0, 0), (4, 0)), ((1, 0), (0, 0))]);
    assert!(Infeasibility::unreachable(&inst).is_some());
    assert_eq!(prove(&inst), None);
}

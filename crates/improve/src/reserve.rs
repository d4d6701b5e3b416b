//! The reservation table of a conflict-free plan, which the safe-interval search
//! ([`crate::sipp`]) plans one agent against so that it collides with none of the
//! others (vertex, edge or target conflicts). This is the replanning step of a
//! solution-improvement phase: take agents out of a valid plan, plan them again one
//! after another, keep the new paths if they cost less.
//!
//! The table holds, per agent, its path `p` as states `(p[t], t)` for `t < p.len() - 1`
//! and from `t = p.len() - 1` on the agent rests on its last cell (its goal). Agents
//! that are in the table never conflict with each other (callers insert only paths
//! planned against it).

use hashbrown::HashMap;
use hashbrown::hash_map::Entry;
use lowlevel::focal::state_key;
use mapf_core::Cell;

pub(crate) const NOBODY: u32 = u32::MAX;

/// At most this many entries (4 bytes each) in the dense part of a [`Reservations`].
pub const DENSE_STATES: usize = 1 << 22;

/// Who is where, when: the paths of the agents currently in the plan.
#[derive(Debug, Clone)]
pub struct Reservations {
    cells: usize,
    /// `dense[t * cells + cell]`: the agent there, for `t < window` (a time-major array
    /// sized by the first paths and [`DENSE_STATES`]); later states are in `moving`.
    dense: Vec<u32>,
    window: u32,
    /// `(cell, t) -> agent` for the states at `t >= window` before an agent's last step.
    moving: HashMap<u64, u32>,
    /// The moving states, cell-major: `words` [`Slot`]s of 64 timesteps per cell, slot
    /// `cell * words + t / 64` for `t` (grown as paths get longer). The common answer
    /// "nobody there" comes without a hash probe, and a cell's whole timeline, whose
    /// gaps are its safe intervals ([`crate::sipp`]), is a few cache lines.
    slots: Vec<Slot>,
    words: usize,
    /// Per cell, one past the last time someone moves there (0: nobody ever does).
    until: Vec<u32>,
    /// Per cell: `(from t, agent)` of the agent that rests there for good.
    pub(crate) resting: Vec<(u32, u32)>,
    /// An upper bound on every `t` an agent moves at (never lowered).
    pub(crate) horizon: u32,
    /// The states that two or more paths share ([`Reservations::insert_crossing`]):
    /// `(cell, t) ->` every agent there with its [`step_code`]; the state itself holds
    /// the lowest-numbered of them, whatever the order they came and went in.
    crossing: HashMap<u64, Vec<(u32, u64)>>,
}

impl Reservations {
    /// An empty table for a map of `cells` cells whose paths are mostly shorter than
    /// `window` steps (longer ones are kept too, in a hash map).
    pub fn new(cells: usize, window: usize) -> Reservations {
        let window = window.min(DENSE_STATES / cells.max(1));
        Reservations {
            cells,
            dense: vec![NOBODY; window * cells],
            window: window as u32,
            moving: HashMap::new(),
            slots: Vec::new(),
            words: 0,
            until: vec![0; cells],
            resting: vec![(u32::MAX, NOBODY); cells],
            horizon: 0,
            crossing: HashMap::new(),
        }
    }

    /// The slots of `cell`, one per 64 timesteps.
    #[inline]
    fn row(&self, cell: Cell) -> &[Slot] {
        &self.slots[cell.idx() * self.words..][..self.words]
    }

    #[inline]
    fn bit(&self, cell: Cell, t: u32) -> bool {
        self.row(cell).get((t / 64) as usize).is_some_and(|s| s.busy & (1 << (t % 64)) != 0)
    }

    /// Marks the state `(cell, t)`, below the capacity ([`Reservations::room_until`]),
    /// as moving on to `next` (`Some`: busy, with [`step_code`]`(cell, next)`) or free.
    #[inline]
    fn set_state(&mut self, cell: Cell, t: u32, next: Option<Cell>) {
        self.set_code(cell, t, next.map(|n| step_code(cell, n)));
    }

    /// [`Reservations::set_state`] with the step code given.
    #[inline]
    fn set_code(&mut self, cell: Cell, t: u32, code: Option<u64>) {
        let slot = &mut self.slots[cell.idx() * self.words + (t / 64) as usize];
        let bit = 1u64 << (t % 64);
        let busy = code.is_some();
        let code = code.unwrap_or(0);
        if busy {
            slot.busy |= bit;
        } else {
            slot.busy &= !bit;
        }
        for (p, word) in slot.next.iter_mut().enumerate() {
            if code >> p & 1 != 0 {
                *word |= bit;
            } else {
                *word &= !bit;
            }
        }
    }

    /// Makes room for times below `end`: at least twice the slots per cell when it
    /// grows, so that paths growing a step at a time do not regrow each time.
    fn room_until(&mut self, end: usize) {
        let need = end.div_ceil(64);
        if need <= self.words {
            return;
        }
        let words = need.max(2 * self.words);
        let mut slots = vec![Slot::default(); self.cells * words];
        if self.words > 0 {
            for (to, from) in slots.chunks_exact_mut(words).zip(self.slots.chunks_exact(self.words)) {
                to[..self.words].copy_from_slice(from);
            }
        }
        self.slots = slots;
        self.words = words;
    }

    /// Whether someone moves from `to` at `t` to its neighbour `from` at `t + 1`
    /// (`from != to`). Only moving states have a non-zero code, so the code alone
    /// tells; it sits next to the busy bits the search has just read.
    #[inline]
    pub(crate) fn swapped(&self, from: Cell, to: Cell, t: u32) -> bool {
        self.code(to, t) == step_code(to, from)
    }

    /// The [`step_code`] of the state `(cell, t)` (0 when it is free).
    #[inline]
    fn code(&self, cell: Cell, t: u32) -> u64 {
        let Some(slot) = self.row(cell).get((t / 64) as usize) else { return 0 };
        let b = t % 64;
        (slot.next[0] >> b & 1) | (slot.next[1] >> b & 1) << 1 | (slot.next[2] >> b & 1) << 2
    }

    /// The first time from `t` on at which nobody moves on `cell` (a resting agent is
    /// not looked at).
    #[inline]
    pub(crate) fn next_free(&self, cell: Cell, t: u32) -> u32 {
        let row = self.row(cell);
        let mut w = (t / 64) as usize;
        // the clear bits of the slot of `t`, from `t` on
        let mut free = match row.get(w) {
            Some(s) => !s.busy & (u64::MAX << (t % 64)),
            None => return t,
        };
        loop {
            if free != 0 {
                return w as u32 * 64 + free.trailing_zeros();
            }
            w += 1;
            match row.get(w) {
                Some(s) => free = !s.busy,
                None => return w as u32 * 64,
            }
        }
    }

    /// The first time from `t` on at which someone moves on `cell`, if any.
    #[inline]
    pub(crate) fn next_busy(&self, cell: Cell, t: u32) -> Option<u32> {
        if t >= self.until[cell.idx()] {
            return None;
        }
        let row = self.row(cell);
        let w = (t / 64) as usize;
        let first = row.get(w)?.busy & (u64::MAX << (t % 64));
        if first != 0 {
            return Some(w as u32 * 64 + first.trailing_zeros());
        }
        let i = row[w + 1..].iter().position(|s| s.busy != 0)? + w + 1;
        Some(i as u32 * 64 + row[i].busy.trailing_zeros())
    }

    #[inline]
    fn slot(&mut self, cell: Cell, t: u32) -> Option<&mut u32> {
        if t < self.window { Some(&mut self.dense[t as usize * self.cells + cell.idx()]) } else { None }
    }

    #[inline]
    fn mover(&self, cell: Cell, t: u32) -> Option<u32> {
        if !self.bit(cell, t) {
            None
        } else if t < self.window {
            let a = self.dense[t as usize * self.cells + cell.idx()];
            (a != NOBODY).then_some(a)
        } else {
            self.moving.get(&state_key(cell, t)).copied()
        }
    }

    /// Adds `agent` on `path` (non-empty). The path must not conflict with the table.
    pub fn insert(&mut self, agent: u32, path: &[Cell]) {
        self.put(agent, path, true);
    }

    /// Adds `agent` on `path` (non-empty), which may conflict with the paths in the
    /// table: the plan of a search node that still has conflicts, which a safe-interval
    /// search plans a few agents against (PB-ECBS's root and group repair). A state two agents
    /// share is taken until both have left; it answers [`Reservations::occupant`] and
    /// the swap test with the lowest-numbered agent there, so the answers depend on who
    /// is in the table and not on the order of the insertions and removals. Resting cells stay one agent's (goals
    /// are distinct).
    pub fn insert_crossing(&mut self, agent: u32, path: &[Cell]) {
        self.put(agent, path, false);
    }

    /// Bytes held by the table's arrays.
    pub fn bytes(&self) -> usize {
        self.dense.capacity() * 4
            + self.slots.capacity() * std::mem::size_of::<Slot>()
            + self.moving.capacity() * 16
            + (self.until.capacity() * 4 + self.resting.capacity() * 8)
            + self.crossing.values().map(|v| 24 + v.capacity() * 16).sum::<usize>()
    }

    fn put(&mut self, agent: u32, path: &[Cell], exclusive: bool) {
        let end = path.len() - 1;
        self.room_until(end);
        for (t, &c) in path[..end].iter().enumerate() {
            let t = t as u32;
            // the agent the state holds, with its move
            let mut held = (agent, step_code(c, path[t as usize + 1]));
            if !exclusive && self.bit(c, t) {
                let there = (self.mover(c, t).unwrap_or(NOBODY), self.code(c, t));
                let all = self.crossing.entry(state_key(c, t)).or_insert_with(|| vec![there]);
                all.push(held);
                held = *all.iter().min().expect("a shared state has two agents or more");
            }
            self.set_code(c, t, Some(held.1));
            let until = &mut self.until[c.idx()];
            *until = (*until).max(t + 1);
            let prev = match self.slot(c, t) {
                Some(e) => std::mem::replace(e, held.0),
                None => self.moving.insert(state_key(c, t), held.0).unwrap_or(NOBODY),
            };
            debug_assert!(!exclusive || prev == NOBODY, "vertex conflict at {c:?}, t = {t}");
        }
        let last = path[end];
        debug_assert_eq!(self.resting[last.idx()].1, NOBODY, "two agents rest on {last:?}");
        self.resting[last.idx()] = (end as u32, agent);
        self.horizon = self.horizon.max(end as u32);
    }

    /// Removes `agent`, which was inserted on `path`.
    pub fn remove(&mut self, agent: u32, path: &[Cell]) {
        let end = path.len() - 1;
        for (t, &c) in path[..end].iter().enumerate() {
            let t = t as u32;
            if !self.crossing.is_empty() && self.leave_crossing(agent, c, t) {
                continue;
            }
            let mine = match self.slot(c, t) {
                Some(e) if *e == agent => {
                    *e = NOBODY;
                    true
                }
                Some(_) => false,
                None => match self.moving.entry(state_key(c, t)) {
                    Entry::Occupied(e) if *e.get() == agent => {
                        e.remove();
                        true
                    }
                    _ => false,
                },
            };
            if mine {
                self.set_state(c, t, None);
                if self.until[c.idx()] == t + 1 {
                    let row = self.row(c);
                    self.until[c.idx()] = row
                        .iter()
                        .rposition(|s| s.busy != 0)
                        .map_or(0, |w| w as u32 * 64 + 64 - row[w].busy.leading_zeros());
                }
            }
        }
        let last = path[end];
        if self.resting[last.idx()].1 == agent {
            self.resting[last.idx()] = (u32::MAX, NOBODY);
        }
    }

    /// Takes `agent` out of the shared state `(cell, t)`, if it is one of its agents:
    /// the state then holds the lowest-numbered of the others, and stops being shared
    /// when one is left. `false`: the state is not shared by `agent`.
    fn leave_crossing(&mut self, agent: u32, cell: Cell, t: u32) -> bool {
        let key = state_key(cell, t);
        let Some(all) = self.crossing.get_mut(&key) else { return false };
        let Some(i) = all.iter().position(|&(a, _)| a == agent) else { return false };
        all.remove(i);
        let (last, code) = *all.iter().min().expect("a shared state has two agents or more");
        if all.len() == 1 {
            self.crossing.remove(&key);
        }
        match self.slot(cell, t) {
            Some(e) => *e = last,
            None => {
                self.moving.insert(key, last);
            }
        }
        self.set_code(cell, t, Some(code));
        true
    }

    /// The agent at `cell` at time `t`, if any.
    #[inline]
    pub fn occupant(&self, cell: Cell, t: u32) -> Option<u32> {
        let (from, agent) = self.resting[cell.idx()];
        if from <= t {
            return Some(agent);
        }
        self.mover(cell, t)
    }

    /// Whether someone is at `cell` at time `t` (no agent lookup: one bit, or the
    /// resting cell).
    #[inline]
    pub(crate) fn taken(&self, cell: Cell, t: u32) -> bool {
        self.resting[cell.idx()].0 <= t || self.bit(cell, t)
    }

    /// Whether moving `from -> to` between `t` and `t + 1` collides with someone: a
    /// vertex conflict at `(to, t + 1)` or a swap with the agent moving at `to` at `t`
    /// (agents are looked up only when both states are taken).
    #[inline]
    pub fn blocked(&self, from: Cell, to: Cell, t: u32) -> bool {
        if self.taken(to, t + 1) {
            return true;
        }
        from != to && self.swapped(from, to, t)
    }

    /// `limit` (an arrival time) cut to what a shortest path can need: once nobody moves
    /// any more, a shortest path needs fewer steps than there are cells, so no later
    /// arrival is ever the shortest.
    pub(crate) fn search_limit(&self, limit: u32, cells: usize) -> u32 {
        limit.min(self.horizon.saturating_add(cells as u32).saturating_add(1))
    }

    /// The agent that rests on `cell` for good, and from when.
    pub(crate) fn resting_on(&self, cell: Cell) -> Option<(u32, u32)> {
        let (from, agent) = self.resting[cell.idx()];
        (agent != NOBODY).then_some((from, agent))
    }

    /// The last time someone other than a resting agent stands on `cell` (`None`: nobody
    /// passes it).
    pub fn last_pass(&self, cell: Cell) -> Option<u32> {
        self.until[cell.idx()].checked_sub(1)
    }

    /// Whether an agent on `path` (non-empty, resting on its last cell from its last
    /// step on) would collide with nobody in the table: the rules the search
    /// ([`crate::sipp::Sipp`]) plans by. Used to check a path planned against an older state of the table.
    pub fn admits(&self, path: &[Cell]) -> bool {
        let end = path.len() - 1;
        let goal = path[end];
        !self.taken(path[0], 0)
            && !path.windows(2).enumerate().any(|(t, m)| self.blocked(m[0], m[1], t as u32))
            && self.resting[goal.idx()].1 == NOBODY
            && self.last_pass(goal).is_none_or(|t| t < end as u32)
    }
}

/// 64 timesteps of one cell: who moves there (`busy`, bit `t % 64`) and where each goes
/// next (three bit planes of [`step_code`]: 0 it stays, 1-4 which neighbour). A swap is
/// one look at the planes, with no agent looked up: swaps are common (every move against
/// oncoming traffic is checked for one), and the planes share a cache line with the bits.
#[derive(Clone, Copy, Debug, Default)]
#[repr(C, align(32))]
struct Slot {
    busy: u64,
    next: [u64; 3],
}

/// Which way a step from `c` to `next` (the same cell or a 4-neighbour) goes: 0 it stays,
/// 1-4 by how `next`'s id compares with `c`'s. Cells are numbered row-major over the free
/// cells (`mapf_core::Cell`), so the cell just before `c` is its left neighbour if that
/// is free, the one just after its right; only the neighbour above can be lower still
/// and only the one below higher. The code tells `c`'s neighbours apart exactly.
#[inline]
fn step_code(c: Cell, next: Cell) -> u64 {
    let (c, n) = (c.0 as u64, next.0 as u64);
    if n == c {
        0
    } else if n + 1 < c {
        1
    } else if n + 1 == c {
        2
    } else if n == c + 1 {
        3
    } else {
        4
    }
}

/// What a search among reserved paths ([`crate::sipp::Sipp`]) found out.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Safe {
    /// A shortest path that collides with no one in the table.
    Path(Vec<Cell>),
    /// No such path arrives by the limit: none exists at all (the start is taken, the
    /// goal is another agent's resting cell, walls of reserved states), or every one is
    /// longer than the limit.
    NoPath,
    /// The expansion limit was reached first.
    GaveUp,
}

#[cfg(test)]
mod tests;

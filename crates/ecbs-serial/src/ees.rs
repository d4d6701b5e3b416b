//! The high-level queue of EECBS (Li, Ruml and Koenig 2021; docs/design.md section
//! 2.9): Explicit Estimation Search over three orders of the same open nodes.
//!
//! - CLEANUP by `lb`: its head gives `LB_min`.
//! - OPEN by `f_hat = cost + h_hat`, where `h_hat = d * eps_h / (1 - eps_d)` estimates
//!   the cost still to pay from a node with `d` conflicts, from one-step errors learned
//!   online ([`Estimate`]). `h_hat` is worked out when an item is pushed and kept, so
//!   every heap's keys are fixed.
//! - FOCAL: the open items with `f_hat <= w * f_hat_min`, by conflicts, then `f_hat`,
//!   then age. A fourth heap keeps the items not yet admitted, by `f_hat`, so that a
//!   rising `f_hat_min` admits them without a scan; a falling one leaves FOCAL a
//!   superset, which costs only some focus.
//!
//! [`EesQueue::pop`] takes FOCAL's head if its cost is within the caller's threshold
//! (`floor(w * LB_min)`), else OPEN's head if its cost is, else CLEANUP's head. Heap
//! entries are deleted lazily, by a sequence number per slot.

use crate::queue::{self, Slots};
use std::cmp::Reverse;
use std::collections::BinaryHeap;

/// The largest `eps_d` the estimate uses: at or above 1 the learned errors say a step
/// removes no conflict, and `d / (1 - eps_d)` would be infinite; capped here it is
/// `100 * d`.
pub const MAX_EPS_D: f64 = 0.99;

/// The running averages of the one-step errors, from which `h_hat` is estimated.
///
/// A step is a node `P` and its best child `C` (fewest conflicts, then lowest cost).
/// Our admissible cost-to-go heuristic is 0, so the cost error of the step is
/// `cost(C) - cost(P)`; a perfect distance estimate would have `d(C) = d(P) - 1`, so
/// its distance error is `d(C) - (d(P) - 1)`.
#[derive(Copy, Clone, Debug, Default, PartialEq)]
pub struct Estimate {
    cost_errors: f64,
    distance_errors: f64,
    steps: u64,
}

impl Estimate {
    /// Records one step from a parent of `(cost, conflicts)` to its best child.
    pub fn learn(&mut self, parent: (u64, u64), child: (u64, u64)) {
        self.cost_errors += child.0 as f64 - parent.0 as f64;
        self.distance_errors += child.1 as f64 - (parent.1 as f64 - 1.0);
        self.steps += 1;
    }

    /// Steps recorded.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// The mean cost error per step (0 before the first step).
    pub fn eps_h(&self) -> f64 {
        if self.steps == 0 { 0.0 } else { self.cost_errors / self.steps as f64 }
    }

    /// The mean distance error per step (0 before the first step).
    pub fn eps_d(&self) -> f64 {
        if self.steps == 0 { 0.0 } else { self.distance_errors / self.steps as f64 }
    }

    /// The estimated cost still to pay from a node with `conflicts` conflicts:
    /// `d_hat * eps_h` with `d_hat = d / (1 - eps_d)`, `eps_d` capped at [`MAX_EPS_D`]
    /// and `eps_h` taken as at least 0 (a child may cost less than its parent, since the
    /// low level returns any path within the bound, but the cost still to pay is not
    /// negative). Finite and `>= 0`.
    pub fn h_hat(&self, conflicts: u64) -> f64 {
        let eps_d = self.eps_d().min(MAX_EPS_D);
        let d_hat = conflicts as f64 / (1.0 - eps_d);
        d_hat * self.eps_h().max(0.0)
    }
}

/// Which order [`EesQueue::pop`] took its item from.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum Pick {
    Focal,
    Open,
    Cleanup,
}

#[derive(Debug)]
struct Slot<T> {
    item: T,
    cost: u64,
    conflicts: u64,
    /// `f_hat` as [`key`] bits.
    f_hat: u64,
    in_focal: bool,
}

/// A non-negative finite `f64` as bits that order as the numbers do.
fn key(f: f64) -> u64 {
    debug_assert!(f >= 0.0 && f.is_finite(), "f_hat {f} out of range");
    f.to_bits()
}

/// An entry `(key, seq, slot)`'s sequence number and slot.
fn seq_slot<K>((_, seq, idx): (K, u64, usize)) -> (u64, usize) {
    (seq, idx)
}

/// CLEANUP, OPEN and FOCAL over items with a lower bound, a cost and a conflict count.
#[derive(Debug)]
pub struct EesQueue<T> {
    w: f64,
    slots: Slots<Slot<T>>,
    /// `(lb, seq, slot)`.
    cleanup: BinaryHeap<Reverse<(u64, u64, usize)>>,
    /// `(f_hat, seq, slot)`.
    open: BinaryHeap<Reverse<(u64, u64, usize)>>,
    /// The items not in FOCAL, `(f_hat, seq, slot)`.
    pending: BinaryHeap<Reverse<(u64, u64, usize)>>,
    /// `(conflicts, f_hat, seq, slot)`.
    focal: BinaryHeap<Reverse<(u64, u64, u64, usize)>>,
    /// The `f_hat` up to which items are admitted to FOCAL: `w * f_hat_min` at the last
    /// [`EesQueue::pop`].
    bound: f64,
    estimate: Estimate,
}

impl<T> EesQueue<T> {
    /// An empty queue with FOCAL's factor `w` (`>= 1`).
    pub fn new(w: f64) -> Self {
        EesQueue {
            w,
            slots: Slots::default(),
            cleanup: BinaryHeap::new(),
            open: BinaryHeap::new(),
            pending: BinaryHeap::new(),
            focal: BinaryHeap::new(),
            bound: 0.0,
            estimate: Estimate::default(),
        }
    }

    pub fn len(&self) -> usize {
        self.slots.len()
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The estimate pushes use.
    pub fn estimate(&self) -> &Estimate {
        &self.estimate
    }

    /// Records a step for the estimate of later pushes (items already queued keep their
    /// `f_hat`).
    pub fn learn(&mut self, parent: (u64, u64), child: (u64, u64)) {
        self.estimate.learn(parent, child);
    }

    /// Adds an item, its `f_hat` from the current estimate; returns its sequence number
    /// (the final tie-break: older first).
    pub fn push(&mut self, item: T, lb: u64, cost: u64, conflicts: u64) -> u64 {
        let f = cost as f64 + self.estimate.h_hat(conflicts);
        let (f_hat, in_focal) = (key(f), f <= self.bound);
        let (seq, idx) = self.slots.insert(Slot { item, cost, conflicts, f_hat, in_focal });
        self.cleanup.push(Reverse((lb, seq, idx)));
        self.open.push(Reverse((f_hat, seq, idx)));
        if in_focal {
            self.focal.push(Reverse((conflicts, f_hat, seq, idx)));
        } else {
            self.pending.push(Reverse((f_hat, seq, idx)));
        }
        seq
    }

    /// The smallest lower bound among the items, or `None` when empty.
    pub fn lb_min(&mut self) -> Option<u64> {
        self.slots.head(&mut self.cleanup, seq_slot)?;
        self.cleanup.peek().map(|&Reverse((lb, _, _))| lb)
    }

    /// The smallest `f_hat` among the items, or `None` when empty.
    pub fn f_hat_min(&mut self) -> Option<f64> {
        let idx = self.slots.head(&mut self.open, seq_slot)?;
        Some(f64::from_bits(self.slots.at(idx).f_hat))
    }

    /// Admits the pending items with `f_hat <= bound` to FOCAL.
    fn admit(&mut self, bound: f64) {
        self.bound = bound;
        while let Some(&Reverse((f_hat, seq, idx))) = self.pending.peek() {
            if f64::from_bits(f_hat) > bound {
                break;
            }
            self.pending.pop();
            if let Some(s) = self.slots.get_mut(idx, seq)
                && !s.in_focal
            {
                s.in_focal = true;
                self.focal.push(Reverse((s.conflicts, s.f_hat, seq, idx)));
            }
        }
    }

    /// Pops by EES's rule, with `threshold` the largest cost the caller may take
    /// (`floor(w * LB_min)`): FOCAL's head (fewest conflicts among the items with
    /// `f_hat <= w * f_hat_min`) if its cost is within it, else OPEN's head (the
    /// smallest `f_hat`) if its cost is, else CLEANUP's head (the smallest `lb`).
    /// `None` when empty.
    pub fn pop(&mut self, threshold: u64) -> Option<(T, Pick)> {
        let f_min = self.f_hat_min()?;
        self.admit(self.w * f_min);
        let focal = self.slots.head(&mut self.focal, |(_, _, s, i)| (s, i));
        let open = self.slots.head(&mut self.open, seq_slot);
        for (head, pick) in [(focal, Pick::Focal), (open, Pick::Open)] {
            if let Some(i) = head
                && self.slots.at(i).cost <= threshold
            {
                return Some((self.slots.take(i).item, pick));
            }
        }
        let item = self.slots.pop(&mut self.cleanup, seq_slot).expect("not empty").item;
        Some((item, Pick::Cleanup))
    }

    /// Estimated bytes of the queue's own tables beyond the items it holds, counted as
    /// `FocalQueue::overhead_bytes` counts its own: slots, empty slots and the four
    /// heaps' entries in use (deleted lazily, so there may be more of them than items).
    pub fn overhead_bytes(&self) -> u64 {
        let triples = self.cleanup.len() + self.open.len() + self.pending.len();
        self.slots.overhead_bytes(std::mem::size_of::<T>(), triples, self.focal.len())
    }

    /// Gives the queue back to the allocator, a large one on the background thread of
    /// [`crate::reap`].
    pub fn free(self)
    where
        T: Send + 'static,
    {
        let large = self.slots.is_large();
        queue::free(self, large);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A queue whose estimate is `h_hat = 2 * d` (every step costs 2 and removes one
    /// conflict).
    fn learned(w: f64) -> EesQueue<&'static str> {
        let mut q = EesQueue::new(w);
        q.learn((10, 5), (12, 4));
        assert_eq!((q.estimate().eps_h(), q.estimate().eps_d()), (2.0, 0.0));
        q
    }

    /// Three items with `w = 1.5` and `h_hat = 2 * d`: f_hat a 10 + 8 = 18, b 12 + 2 =
    /// 14, c 20 + 0 = 20, so FOCAL (`f_hat <= 21`) holds all three, c at its head.
    fn three() -> EesQueue<&'static str> {
        let mut q = learned(1.5);
        q.push("a", 10, 10, 4);
        q.push("b", 11, 12, 1);
        q.push("c", 12, 20, 0);
        assert_eq!(q.f_hat_min(), Some(14.0));
        q
    }

    #[test]
    fn the_focal_head_is_taken_when_its_cost_is_within_the_threshold() {
        // c has the fewest conflicts and costs 20 <= 20
        assert_eq!(three().pop(20), Some(("c", Pick::Focal)));
    }

    #[test]
    fn the_open_head_is_taken_when_focals_costs_too_much() {
        let mut q = three();
        // c (FOCAL's head) costs over 15; b has the smallest f_hat and costs 12
        assert_eq!(q.pop(15), Some(("b", Pick::Open)));
        // then: FOCAL's head c still too dear, OPEN's head a (18) costs 10
        assert_eq!(q.pop(15), Some(("a", Pick::Open)));
    }

    #[test]
    fn the_cleanup_head_is_taken_when_neither_is_within_the_threshold() {
        let mut q = learned(2.0);
        // f_hat: a 30 + 0, b 16 + 2 = 18, lb order: a 9, b 15
        q.push("a", 9, 30, 0);
        q.push("b", 15, 16, 1);
        assert_eq!(q.lb_min(), Some(9));
        assert_eq!(q.pop(12), Some(("a", Pick::Cleanup)));
        assert_eq!(q.lb_min(), Some(15));
        assert_eq!(q.pop(12), Some(("b", Pick::Cleanup)));
        assert_eq!(q.pop(12), None);
        assert!(q.is_empty());
    }

    #[test]
    fn popped_items_leave_every_order() {
        let mut q = learned(1.2);
        for (i, name) in ["a", "b", "c", "d", "e"].into_iter().enumerate() {
            let i = i as u64;
            q.push(name, 10 + i, 10 + 2 * i, 5 - i);
        }
        // threshold 0: only CLEANUP's heads come out, in lb order
        assert_eq!(q.pop(0), Some(("a", Pick::Cleanup)));
        assert_eq!(q.pop(0), Some(("b", Pick::Cleanup)));
        // the rest by FOCAL's rule, never one twice
        let mut seen = vec![];
        while let Some((x, _)) = q.pop(u64::MAX) {
            seen.push(x);
        }
        seen.sort_unstable();
        assert_eq!(seen, ["c", "d", "e"]);
        assert!(q.overhead_bytes() > 0, "the lazily deleted entries count");
        assert_eq!(q.lb_min(), None);
        assert_eq!(q.f_hat_min(), None);
    }

    #[test]
    fn a_rising_f_hat_min_admits_pending_items_and_ties_go_by_f_hat_then_age() {
        let mut q = learned(1.5);
        q.push("low", 10, 10, 3); // f_hat 16
        q.push("far", 10, 30, 0); // f_hat 30, over 1.5 * 16
        q.push("tie-old", 10, 20, 1); // f_hat 22
        q.push("tie-new", 10, 20, 1); // f_hat 22
        assert_eq!(q.pop(100), Some(("tie-old", Pick::Focal)));
        assert_eq!(q.pop(100), Some(("tie-new", Pick::Focal)));
        assert_eq!(q.pop(100), Some(("low", Pick::Focal)));
        // f_hat_min is now 30: "far" is admitted
        assert_eq!(q.pop(100), Some(("far", Pick::Focal)));
    }

    #[test]
    fn the_estimate_learns_running_averages_and_stays_finite() {
        let mut e = Estimate::default();
        assert_eq!(e.h_hat(7), 0.0, "nothing learned: h_hat is 0");
        e.learn((10, 4), (13, 4)); // cost +3, distance error 1
        e.learn((13, 4), (14, 2)); // cost +1, distance error -1
        assert_eq!((e.eps_h(), e.eps_d(), e.steps()), (2.0, 0.0, 2));
        assert_eq!(e.h_hat(3), 6.0);
        // a step that leaves every conflict: eps_d = 1 / 3 after a third
        e.learn((14, 2), (14, 3));
        assert!((e.eps_d() - 2.0 / 3.0).abs() < 1e-12);
        assert!((e.h_hat(3) - 3.0 * (4.0 / 3.0) / (1.0 / 3.0)).abs() < 1e-9);
        // steps that never remove a conflict: eps_d >= 1 is capped
        let mut stuck = Estimate::default();
        stuck.learn((5, 1), (6, 3));
        assert!(stuck.eps_d() >= 1.0);
        let h = stuck.h_hat(2);
        assert!(h.is_finite() && (h - 2.0 / (1.0 - MAX_EPS_D)).abs() < 1e-9, "{h}");
        // children that cost less: h_hat is not negative
        let mut cheaper = Estimate::default();
        cheaper.learn((9, 2), (7, 1));
        assert_eq!(cheaper.h_hat(4), 0.0);
    }

    #[test]
    fn h_hat_is_fixed_when_an_item_is_pushed() {
        let mut q = EesQueue::new(1.0);
        q.push("before", 10, 10, 4); // f_hat 10: nothing learned
        q.learn((10, 4), (15, 3)); // h_hat = 5 * d from now on
        q.push("after", 10, 11, 1); // f_hat 16
        assert_eq!(q.f_hat_min(), Some(10.0));
        assert_eq!(q.pop(100), Some(("before", Pick::Focal)));
        assert_eq!(q.f_hat_min(), Some(16.0));
    }
}

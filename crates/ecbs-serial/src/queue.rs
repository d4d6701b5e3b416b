//! The high-level OPEN/FOCAL queue of ECBS (docs/design.md section 2): OPEN ordered by `lb`
//! gives `LB_min`; FOCAL holds the open nodes with `cost <= threshold` (the caller passes
//! `floor(w * LB)`), ordered by conflicts, then cost, then age. A third heap keeps the
//! open nodes not yet admitted, by cost, so raising the threshold admits nodes without
//! scanning. Heap entries are deleted lazily.

use std::cmp::Reverse;
use std::collections::BinaryHeap;

/// Slots from which [`FocalQueue::free`] frees in the background.
const REAP_FROM: usize = 4096;

#[derive(Debug)]
struct Slot<T> {
    item: T,
    seq: u64,
    cost: u64,
    conflicts: u64,
    in_focal: bool,
}

/// OPEN and FOCAL over items with a lower bound, a cost and a conflict count.
#[derive(Debug)]
pub struct FocalQueue<T> {
    slots: Vec<Option<Slot<T>>>,
    free: Vec<usize>,
    open: BinaryHeap<Reverse<(u64, u64, usize)>>,
    pending: BinaryHeap<Reverse<(u64, u64, usize)>>,
    focal: BinaryHeap<Reverse<(u64, u64, u64, usize)>>,
    threshold: u64,
    seq: u64,
    len: usize,
}

impl<T> Default for FocalQueue<T> {
    fn default() -> Self {
        FocalQueue {
            slots: Vec::new(),
            free: Vec::new(),
            open: BinaryHeap::new(),
            pending: BinaryHeap::new(),
            focal: BinaryHeap::new(),
            threshold: 0,
            seq: 0,
            len: 0,
        }
    }
}

impl<T> FocalQueue<T> {
    pub fn new() -> Self {
        Self::default()
    }

    pub fn len(&self) -> usize {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Adds an item; returns its sequence number (the final tie-break: older first).
    pub fn push(&mut self, item: T, lb: u64, cost: u64, conflicts: u64) -> u64 {
        let seq = self.seq;
        self.seq += 1;
        let in_focal = cost <= self.threshold;
        let slot = Slot { item, seq, cost, conflicts, in_focal };
        let idx = match self.free.pop() {
            Some(i) => {
                self.slots[i] = Some(slot);
                i
            }
            None => {
                self.slots.push(Some(slot));
                self.slots.len() - 1
            }
        };
        self.open.push(Reverse((lb, seq, idx)));
        if in_focal {
            self.focal.push(Reverse((conflicts, cost, seq, idx)));
        } else {
            self.pending.push(Reverse((cost, seq, idx)));
        }
        self.len += 1;
        seq
    }

    fn live(&self, idx: usize, seq: u64) -> bool {
        matches!(&self.slots[idx], Some(s) if s.seq == seq)
    }

    /// The smallest lower bound among the items, or `None` when empty.
    pub fn lb_min(&mut self) -> Option<u64> {
        while let Some(&Reverse((lb, seq, idx))) = self.open.peek() {
            if self.live(idx, seq) {
                return Some(lb);
            }
            self.open.pop();
        }
        None
    }

    /// Sets the cost threshold of FOCAL. Raising it admits pending items; lowering it
    /// (never needed by a sound, monotone bound) rebuilds FOCAL.
    pub fn set_threshold(&mut self, threshold: u64) {
        if threshold < self.threshold {
            let entries: Vec<_> = std::mem::take(&mut self.focal).into_vec();
            for Reverse((conflicts, cost, seq, idx)) in entries {
                if !self.live(idx, seq) {
                    continue;
                }
                if cost <= threshold {
                    self.focal.push(Reverse((conflicts, cost, seq, idx)));
                } else {
                    self.slots[idx].as_mut().expect("live").in_focal = false;
                    self.pending.push(Reverse((cost, seq, idx)));
                }
            }
        }
        self.threshold = threshold;
        while let Some(&Reverse((cost, seq, idx))) = self.pending.peek() {
            if cost > threshold {
                break;
            }
            self.pending.pop();
            if let Some(s) = self.slots[idx].as_mut()
                && s.seq == seq
                && !s.in_focal
            {
                s.in_focal = true;
                self.focal.push(Reverse((s.conflicts, s.cost, seq, idx)));
            }
        }
    }

    fn take(&mut self, idx: usize) -> T {
        let s = self.slots[idx].take().expect("live slot");
        self.free.push(idx);
        self.len -= 1;
        s.item
    }

    /// Pops the best item of FOCAL (fewest conflicts, then cost, then oldest).
    pub fn pop_focal(&mut self) -> Option<T> {
        while let Some(Reverse((_, _, seq, idx))) = self.focal.pop() {
            if self.live(idx, seq) {
                return Some(self.take(idx));
            }
        }
        None
    }

    /// Pops the item with the smallest lower bound (oldest first among ties).
    pub fn pop_open(&mut self) -> Option<T> {
        while let Some(Reverse((_, seq, idx))) = self.open.pop() {
            if self.live(idx, seq) {
                return Some(self.take(idx));
            }
        }
        None
    }

    /// Estimated bytes of the queue's own tables beyond the items it holds: every slot's
    /// bookkeeping, the empty slots, and the three heaps' entries (deleted lazily, so
    /// there may be more of them than items). Entries in use, not capacities: a large
    /// table's unused capacity is address space the system has not given memory to yet.
    pub fn overhead_bytes(&self) -> u64 {
        let slot = std::mem::size_of::<Option<Slot<T>>>();
        let item = std::mem::size_of::<T>();
        let bytes = self.slots.len() * slot - self.len * item
            + self.free.len() * std::mem::size_of::<usize>()
            + (self.open.len() + self.pending.len()) * std::mem::size_of::<Reverse<(u64, u64, usize)>>()
            + self.focal.len() * std::mem::size_of::<Reverse<(u64, u64, u64, usize)>>();
        bytes as u64
    }

    /// Gives the queue back to the allocator: a large one on the background thread of
    /// [`crate::reap`], so that a search that stops does not spend its time freeing.
    pub fn free(self)
    where
        T: Send + 'static,
    {
        if self.slots.len() >= REAP_FROM {
            crate::reap::drop_later(self);
        }
    }

    /// Removes and returns every item (for handing work to another thread).
    pub fn drain(&mut self) -> Vec<T> {
        self.open.clear();
        self.pending.clear();
        self.focal.clear();
        self.free.clear();
        self.len = 0;
        self.slots.drain(..).flatten().map(|s| s.item).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn focal_admits_by_cost_and_orders_by_conflicts() {
        let mut q = FocalQueue::new();
        q.set_threshold(0);
        q.push("a", 10, 10, 5);
        q.push("b", 12, 14, 1);
        q.push("c", 11, 30, 0);
        assert_eq!(q.lb_min(), Some(10));
        // w = 1.5: threshold 15 admits a and b but not c
        q.set_threshold(15);
        assert_eq!(q.pop_focal(), Some("b"));
        assert_eq!(q.pop_focal(), Some("a"));
        assert_eq!(q.pop_focal(), None);
        assert_eq!(q.lb_min(), Some(11));
        q.set_threshold(33);
        assert_eq!(q.pop_focal(), Some("c"));
        assert!(q.is_empty());
        assert_eq!(q.lb_min(), None);
    }

    #[test]
    fn ties_go_to_lower_cost_then_older() {
        let mut q = FocalQueue::new();
        q.set_threshold(100);
        q.push(1, 1, 9, 2);
        q.push(2, 1, 8, 2);
        q.push(3, 1, 8, 2);
        assert_eq!(q.pop_focal(), Some(2));
        assert_eq!(q.pop_focal(), Some(3));
        assert_eq!(q.pop_focal(), Some(1));
    }

    #[test]
    fn lowering_threshold_moves_items_back() {
        let mut q = FocalQueue::new();
        q.set_threshold(100);
        q.push('x', 5, 50, 0);
        q.push('y', 5, 7, 9);
        q.set_threshold(10);
        assert_eq!(q.pop_focal(), Some('y'));
        assert_eq!(q.pop_focal(), None);
        assert_eq!(q.pop_open(), Some('x'));
        assert_eq!(q.len(), 0);
    }

    #[test]
    fn slots_are_reused_safely() {
        let mut q = FocalQueue::new();
        q.set_threshold(10);
        for i in 0..50 {
            q.push(i, i, i % 10, 0);
            if i % 3 == 0 {
                q.pop_open();
            }
        }
        let mut n = 0;
        while q.pop_focal().is_some() {
            n += 1;
        }
        assert_eq!(n + q.len(), 50 - 17);
        assert_eq!(q.drain().len(), q.len());
    }
}

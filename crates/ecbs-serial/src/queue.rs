//! The high-level OPEN/FOCAL queue of ECBS (docs/design.md section 2): OPEN ordered by `lb`
//! gives `LB_min`; FOCAL holds the open nodes with `cost <= threshold` (the caller passes
//! `floor(w * LB)`), ordered by conflicts, then cost, then age. A third heap keeps the
//! open nodes not yet admitted, by cost, so raising the threshold admits nodes without
//! scanning. Heap entries are deleted lazily.

use std::cmp::Reverse;
use std::collections::BinaryHeap;

/// Slots from which a queue's `free` frees in the background.
const REAP_FROM: usize = 4096;

/// The items of a queue whose heap entries are deleted lazily: one slot per item, reused
/// once emptied, each tagged with its item's sequence number (every heap's final
/// tie-break: older first), so that an entry naming `(seq, slot)` is live while the slot
/// holds that number. [`FocalQueue`] and [`crate::ees::EesQueue`] keep their items here.
#[derive(Debug)]
pub(crate) struct Slots<S> {
    slots: Vec<Option<(u64, S)>>,
    free: Vec<usize>,
    seq: u64,
    len: usize,
}

impl<S> Default for Slots<S> {
    fn default() -> Self {
        Slots { slots: Vec::new(), free: Vec::new(), seq: 0, len: 0 }
    }
}

impl<S> Slots<S> {
    pub(crate) fn len(&self) -> usize {
        self.len
    }

    /// Stores `s` under the next sequence number; returns the number and the slot.
    pub(crate) fn insert(&mut self, s: S) -> (u64, usize) {
        let seq = self.seq;
        self.seq += 1;
        let idx = match self.free.pop() {
            Some(i) => {
                self.slots[i] = Some((seq, s));
                i
            }
            None => {
                self.slots.push(Some((seq, s)));
                self.slots.len() - 1
            }
        };
        self.len += 1;
        (seq, idx)
    }

    /// The item of entry `(seq, idx)` if the entry is live.
    pub(crate) fn get(&self, idx: usize, seq: u64) -> Option<&S> {
        match &self.slots[idx] {
            Some((s, item)) if *s == seq => Some(item),
            _ => None,
        }
    }

    /// [`Slots::get`], mutable.
    pub(crate) fn get_mut(&mut self, idx: usize, seq: u64) -> Option<&mut S> {
        match &mut self.slots[idx] {
            Some((s, item)) if *s == seq => Some(item),
            _ => None,
        }
    }

    /// The item in slot `idx`, which must be live.
    pub(crate) fn at(&self, idx: usize) -> &S {
        &self.slots[idx].as_ref().expect("live slot").1
    }

    /// Empties slot `idx`, which must be live.
    pub(crate) fn take(&mut self, idx: usize) -> S {
        let (_, s) = self.slots[idx].take().expect("live slot");
        self.free.push(idx);
        self.len -= 1;
        s
    }

    /// Drops the dead entries on top of `heap` and returns the live head's slot; `at`
    /// reads an entry's `(seq, slot)`.
    pub(crate) fn head<K: Ord + Copy>(
        &self,
        heap: &mut BinaryHeap<Reverse<K>>,
        at: impl Fn(K) -> (u64, usize),
    ) -> Option<usize> {
        while let Some(&Reverse(k)) = heap.peek() {
            let (seq, idx) = at(k);
            if self.get(idx, seq).is_some() {
                return Some(idx);
            }
            heap.pop();
        }
        None
    }

    /// Pops `heap`'s live head and empties its slot.
    pub(crate) fn pop<K: Ord + Copy>(
        &mut self,
        heap: &mut BinaryHeap<Reverse<K>>,
        at: impl Fn(K) -> (u64, usize),
    ) -> Option<S> {
        let idx = self.head(heap, at)?;
        heap.pop();
        Some(self.take(idx))
    }

    /// Estimated bytes of a queue's tables beyond `item` bytes per item held: every
    /// slot's tag and keys, the empty slots, the free list, and the queue's heap entries,
    /// `triples` of `(key, seq, slot)` and `quads` of `(conflicts, key, seq, slot)`
    /// (deleted lazily, so there may be more of them than items). Entries in use, not
    /// capacities: a large table's unused capacity is address space the system has not
    /// given memory to yet.
    pub(crate) fn overhead_bytes(&self, item: usize, triples: usize, quads: usize) -> u64 {
        let bytes = self.slots.len() * std::mem::size_of::<Option<(u64, S)>>() - self.len * item
            + self.free.len() * std::mem::size_of::<usize>()
            + triples * std::mem::size_of::<Reverse<(u64, u64, usize)>>()
            + quads * std::mem::size_of::<Reverse<(u64, u64, u64, usize)>>();
        bytes as u64
    }

    /// Whether a queue of these slots is worth freeing in the background ([`free`]).
    pub(crate) fn is_large(&self) -> bool {
        self.slots.len() >= REAP_FROM
    }

    /// Removes and returns every item, in slot order.
    pub(crate) fn drain(&mut self) -> impl Iterator<Item = S> + '_ {
        self.free.clear();
        self.len = 0;
        self.slots.drain(..).flatten().map(|(_, s)| s)
    }
}

/// Gives `queue` back to the allocator: on the background thread of [`crate::reap`]
/// when it is `large` ([`Slots::is_large`]), so that a search that stops does not spend
/// its time freeing.
pub(crate) fn free<Q: Send + 'static>(queue: Q, large: bool) {
    if large {
        crate::reap::drop_later(queue);
    }
}

#[derive(Debug)]
struct Slot<T> {
    item: T,
    cost: u64,
    conflicts: u64,
    in_focal: bool,
}

/// OPEN and FOCAL over items with a lower bound, a cost and a conflict count.
#[derive(Debug)]
pub struct FocalQueue<T> {
    slots: Slots<Slot<T>>,
    /// `(lb, seq, slot)`.
    open: BinaryHeap<Reverse<(u64, u64, usize)>>,
    /// The items not in FOCAL, `(cost, seq, slot)`.
    pending: BinaryHeap<Reverse<(u64, u64, usize)>>,
    /// `(conflicts, cost, seq, slot)`.
    focal: BinaryHeap<Reverse<(u64, u64, u64, usize)>>,
    threshold: u64,
}

impl<T> Default for FocalQueue<T> {
    fn default() -> Self {
        FocalQueue {
            slots: Slots::default(),
            open: BinaryHeap::new(),
            pending: BinaryHeap::new(),
            focal: BinaryHeap::new(),
            threshold: 0,
        }
    }
}

impl<T> FocalQueue<T> {
    pub fn new() -> Self {
        Self::default()
    }

    pub fn len(&self) -> usize {
        self.slots.len()
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Adds an item; returns its sequence number (the final tie-break: older first).
    pub fn push(&mut self, item: T, lb: u64, cost: u64, conflicts: u64) -> u64 {
        let in_focal = cost <= self.threshold;
        let (seq, idx) = self.slots.insert(Slot { item, cost, conflicts, in_focal });
        self.open.push(Reverse((lb, seq, idx)));
        if in_focal {
            self.focal.push(Reverse((conflicts, cost, seq, idx)));
        } else {
            self.pending.push(Reverse((cost, seq, idx)));
        }
        seq
    }

    /// The smallest lower bound among the items, or `None` when empty.
    pub fn lb_min(&mut self) -> Option<u64> {
        self.slots.head(&mut self.open, |(_, s, i)| (s, i))?;
        self.open.peek().map(|&Reverse((lb, _, _))| lb)
    }

    /// Sets the cost threshold of FOCAL. Raising it admits pending items; lowering it
    /// (never needed by a sound, monotone bound) rebuilds FOCAL.
    pub fn set_threshold(&mut self, threshold: u64) {
        if threshold < self.threshold {
            let entries: Vec<_> = std::mem::take(&mut self.focal).into_vec();
            for Reverse((conflicts, cost, seq, idx)) in entries {
                let Some(s) = self.slots.get_mut(idx, seq) else { continue };
                if cost <= threshold {
                    self.focal.push(Reverse((conflicts, cost, seq, idx)));
                } else {
                    s.in_focal = false;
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
            if let Some(s) = self.slots.get_mut(idx, seq)
                && !s.in_focal
            {
                s.in_focal = true;
                self.focal.push(Reverse((s.conflicts, s.cost, seq, idx)));
            }
        }
    }

    /// Pops the best item of FOCAL (fewest conflicts, then cost, then oldest).
    pub fn pop_focal(&mut self) -> Option<T> {
        self.slots.pop(&mut self.focal, |(_, _, s, i)| (s, i)).map(|s| s.item)
    }

    /// Pops the item with the smallest lower bound (oldest first among ties).
    pub fn pop_open(&mut self) -> Option<T> {
        self.slots.pop(&mut self.open, |(_, s, i)| (s, i)).map(|s| s.item)
    }

    /// Estimated bytes of the queue's own tables beyond the items it holds: every slot's
    /// bookkeeping, the empty slots, and the three heaps' entries (deleted lazily, so
    /// there may be more of them than items).
    pub fn overhead_bytes(&self) -> u64 {
        let triples = self.open.len() + self.pending.len();
        self.slots.overhead_bytes(std::mem::size_of::<T>(), triples, self.focal.len())
    }

    /// Gives the queue back to the allocator: a large one on the background thread of
    /// [`crate::reap`], so that a search that stops does not spend its time freeing.
    pub fn free(self)
    where
        T: Send + 'static,
    {
        let large = self.slots.is_large();
        free(self, large);
    }

    /// Removes and returns every item (for handing work to another thread).
    pub fn drain(&mut self) -> Vec<T> {
        self.open.clear();
        self.pending.clear();
        self.focal.clear();
        self.slots.drain().map(|s| s.item).collect()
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

//! Scratch space kept per thread of a rayon pool (docs/design.md section 6: arenas, heaps and
//! tables allocated once, not per search).

use std::sync::{Mutex, MutexGuard, PoisonError};

/// One `T` per thread of the pool the caller runs in, picked by
/// `rayon::current_thread_index()` (slot 0 outside any pool). Inside a pool of at most
/// `len` threads each thread has its own slot, so the locks are never contended; with
/// more threads, slots are shared and the lock keeps that safe.
#[derive(Debug)]
pub struct PerThread<T>(Vec<Mutex<T>>);

impl<T> PerThread<T> {
    /// `len` slots (at least one), each made by `make`.
    pub fn new(len: usize, mut make: impl FnMut() -> T) -> PerThread<T> {
        PerThread((0..len.max(1)).map(|_| Mutex::new(make())).collect())
    }

    /// The calling thread's slot.
    pub fn mine(&self) -> MutexGuard<'_, T> {
        let i = rayon::current_thread_index().unwrap_or(0) % self.0.len();
        // A panic while a slot was held ends the run anyway; the data is scratch.
        self.0[i].lock().unwrap_or_else(PoisonError::into_inner)
    }

    /// Every slot, for work between parallel sections.
    pub fn iter_mut(&mut self) -> impl Iterator<Item = &mut T> {
        self.0.iter_mut().map(|m| m.get_mut().unwrap_or_else(PoisonError::into_inner))
    }

    /// Every slot, locked one after another.
    pub fn each(&self) -> impl Iterator<Item = MutexGuard<'_, T>> {
        self.0.iter().map(|m| m.lock().unwrap_or_else(PoisonError::into_inner))
    }

    /// Slot 0 (the slot of a caller outside any pool).
    pub fn first_mut(&mut self) -> &mut T {
        self.0[0].get_mut().unwrap_or_else(PoisonError::into_inner)
    }

    pub fn len(&self) -> usize {
        self.0.len()
    }

    pub fn is_empty(&self) -> bool {
        false
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_pool_thread_gets_its_own_slot() {
        let slots = PerThread::new(3, Vec::<usize>::new);
        let pool = rayon::ThreadPoolBuilder::new().num_threads(3).build().unwrap();
        pool.broadcast(|ctx| slots.mine().push(ctx.index()));
        let seen: Vec<Vec<usize>> = slots.each().map(|s| s.clone()).collect();
        assert_eq!(seen, [vec![0], vec![1], vec![2]]);
        // outside any pool: slot 0
        slots.mine().push(9);
        assert_eq!(*slots.each().next().unwrap(), [0, 9]);
        assert_eq!(PerThread::new(0, || 0u8).len(), 1);
    }
}

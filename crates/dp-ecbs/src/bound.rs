//! The shared state of DP-ECBS and its global lower bound (docs/design.md section 3; the
//! protocol and its proof are in `docs/dp-ecbs-lower-bound.md`).
//!
//! Each thread `i` publishes `published[i]`, a value that is never above the `lb` of a
//! node it is responsible for: the nodes in its OPEN and inbox, and the node it is
//! expanding until that node's children are delivered. Senders lower the receiver's
//! value under the receiver's inbox lock before pushing; only the owner raises it, after
//! draining its inbox under the same lock and while holding `raise_lock`; readers take
//! the minimum while holding `raise_lock`, so no raise happens during a read.

use ecbs_serial::{FocalQueue, HlNode, PushNode};
use mapf_core::Stop;
use parking_lot::{Condvar, Mutex};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::Duration;

/// How a run ended, as decided by the first thread to decide.
#[derive(Debug)]
pub enum Finish {
    /// A conflict-free node within `w * lb`, with the `lb` read when it was popped.
    Solved(Box<HlNode>, u64),
    Stopped(Stop),
    /// No live node anywhere: the search space is exhausted.
    Exhausted,
    /// The root could not be built (an agent has no path).
    NoRoot,
}

/// One thread's inbox.
#[derive(Debug, Default)]
pub struct Inbox {
    pub nodes: Mutex<Vec<HlNode>>,
    pub ready: Condvar,
}

/// Everything the worker threads share.
#[derive(Debug)]
pub struct Shared {
    pub inboxes: Vec<Inbox>,
    published: Vec<AtomicU64>,
    raise_lock: Mutex<()>,
    /// Nodes in OPENs, in inboxes, in flight, or being expanded (or being built: the root).
    pub live: AtomicU64,
    /// High-level expansions started, all threads.
    pub expansions: AtomicU64,
    /// Estimated bytes of the live nodes, and the most seen.
    pub bytes: AtomicU64,
    pub peak_bytes: AtomicU64,
    pub peak_live: AtomicU64,
    pub done: AtomicBool,
    finish: Mutex<Option<Finish>>,
}

impl Shared {
    /// State for `threads` workers; the root counts as live from the start.
    pub fn new(threads: usize) -> Shared {
        Shared {
            inboxes: (0..threads).map(|_| Inbox::default()).collect(),
            // Thread 0 builds the root, whose lb is at least 0.
            published: (0..threads).map(|i| AtomicU64::new(if i == 0 { 0 } else { u64::MAX })).collect(),
            raise_lock: Mutex::new(()),
            live: AtomicU64::new(1),
            expansions: AtomicU64::new(0),
            bytes: AtomicU64::new(0),
            peak_bytes: AtomicU64::new(0),
            peak_live: AtomicU64::new(1),
            done: AtomicBool::new(false),
            finish: Mutex::new(None),
        }
    }

    pub fn threads(&self) -> usize {
        self.inboxes.len()
    }

    /// The global lower bound: no live node anywhere has a smaller `lb`.
    pub fn global_lb(&self) -> u64 {
        let _g = self.raise_lock.lock();
        self.published.iter().map(|p| p.load(Ordering::SeqCst)).min().unwrap_or(u64::MAX)
    }

    /// Drains thread `me`'s inbox into its OPEN and then raises its published bound to
    /// the smallest `lb` in OPEN, all under its inbox lock (so no send slips between).
    /// Returns the number of nodes received.
    pub fn drain_and_raise(&self, me: usize, open: &mut FocalQueue<HlNode>) -> usize {
        let mut inbox = self.inboxes[me].nodes.lock();
        let n = inbox.len();
        for node in inbox.drain(..) {
            open.push_node(node);
        }
        let bound = open.lb_min().unwrap_or(u64::MAX);
        let _g = self.raise_lock.lock();
        self.published[me].store(bound, Ordering::SeqCst);
        n
    }

    /// Delivers `node` to thread `to`: lowers its bound, then pushes, under its lock.
    pub fn send(&self, to: usize, node: HlNode) {
        let inbox = &self.inboxes[to];
        let mut q = inbox.nodes.lock();
        self.published[to].fetch_min(node.lb, Ordering::SeqCst);
        q.push(node);
        drop(q);
        inbox.ready.notify_one();
    }

    /// Delivers a copy of `node` to thread `to`: one more live node (the original stays
    /// with the sender), counted before it can be retired.
    pub fn send_copy(&self, to: usize, node: &HlNode) {
        self.add_live(1);
        self.add_bytes(node.bytes());
        self.send(to, node.clone());
    }

    /// Blocks thread `me` until its inbox has work, the run is over, or `timeout`.
    pub fn wait_for_work(&self, me: usize, timeout: Duration) {
        let inbox = &self.inboxes[me];
        let mut q = inbox.nodes.lock();
        if q.is_empty() && !self.done.load(Ordering::SeqCst) {
            inbox.ready.wait_for(&mut q, timeout);
        }
    }

    /// Records the end of the run (the first call wins) and wakes every thread.
    pub fn finish(&self, f: Finish) {
        {
            let mut slot = self.finish.lock();
            if slot.is_none() {
                *slot = Some(f);
            }
        }
        self.done.store(true, Ordering::SeqCst);
        for inbox in &self.inboxes {
            let _q = inbox.nodes.lock();
            inbox.ready.notify_all();
        }
    }

    pub fn is_done(&self) -> bool {
        self.done.load(Ordering::SeqCst)
    }

    pub fn take_finish(&self) -> Option<Finish> {
        self.finish.lock().take()
    }

    pub fn add_bytes(&self, b: u64) {
        let now = self.bytes.fetch_add(b, Ordering::Relaxed) + b;
        self.peak_bytes.fetch_max(now, Ordering::Relaxed);
    }

    pub fn sub_bytes(&self, b: u64) {
        self.bytes.fetch_sub(b, Ordering::Relaxed);
    }

    /// `live += n` (children made), before the parent is retired with [`Shared::retire`].
    pub fn add_live(&self, n: u64) {
        let now = self.live.fetch_add(n, Ordering::SeqCst) + n;
        self.peak_live.fetch_max(now, Ordering::Relaxed);
    }

    /// A node is fully handled (its children, if any, were counted first). Returns the
    /// live count after.
    pub fn retire(&self) -> u64 {
        self.live.fetch_sub(1, Ordering::SeqCst) - 1
    }
}

//! Freeing a search tree off the caller's thread. A tree of a million nodes takes a
//! good part of a second to free, node by node; a search that stops at its time limit
//! must not spend that after the limit. [`drop_later`] hands such a value to one
//! background thread that frees it, so the solver returns at once; a program that
//! exits right after does not wait for it.

use std::any::Any;
use std::sync::OnceLock;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{Sender, channel};

type Garbage = Box<dyn Any + Send>;

static REAPER: OnceLock<Option<Sender<Garbage>>> = OnceLock::new();

static HANDED_OVER: AtomicU64 = AtomicU64::new(0);

/// How many values [`drop_later`] has been given in this process.
pub fn handed_over() -> u64 {
    HANDED_OVER.load(Ordering::Relaxed)
}

/// Drops `value` on the background thread (started on first use), or here if that
/// thread cannot be started.
pub fn drop_later<T: Send + 'static>(value: T) {
    let reaper = REAPER.get_or_init(|| {
        let (tx, rx) = channel::<Garbage>();
        let started = std::thread::Builder::new().name("mapf-reaper".into()).spawn(move || {
            // ends when the process does: the sender lives in a static
            for garbage in rx {
                drop(garbage);
            }
        });
        started.ok().map(|_| tx)
    });
    HANDED_OVER.fetch_add(1, Ordering::Relaxed);
    let garbage: Garbage = Box::new(value);
    if let Some(Err(back)) = reaper.as_ref().map(|tx| tx.send(garbage)) {
        drop(back.0);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Arc;
    use std::time::{Duration, Instant};

    /// A value handed over is dropped, on another thread.
    #[test]
    fn what_is_handed_over_is_dropped_elsewhere() {
        struct Marker(Arc<std::sync::Mutex<Option<std::thread::ThreadId>>>);
        impl Drop for Marker {
            fn drop(&mut self) {
                *self.0.lock().unwrap() = Some(std::thread::current().id());
            }
        }
        let seen = Arc::new(std::sync::Mutex::new(None));
        drop_later(Marker(seen.clone()));
        let t = Instant::now();
        while seen.lock().unwrap().is_none() {
            assert!(t.elapsed() < Duration::from_secs(10), "never dropped");
            std::thread::sleep(Duration::from_millis(1));
        }
        assert_ne!(*seen.lock().unwrap(), Some(std::thread::current().id()));
    }
}

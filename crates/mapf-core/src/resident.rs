//! The process's resident memory, as the kernel counts it: what a memory limit given on
//! the command line is about. The search's own byte estimates ([`crate::Budget::max_memory_bytes`])
//! leave out what the allocator keeps for itself; a [`ResidentWatch`] checks the real
//! figure as well. It also tells how long the process will take to exit: the system
//! takes back a large process's memory page by page, which at a few GiB takes longer
//! than a deadline may be missed by.
//!
//! Linux only (it reads `/proc/self/status`); elsewhere [`resident_bytes`] is `None`, a
//! watch never fires and reserves no time.

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

/// The process's resident set size now, in bytes (`VmRSS`), where the system tells it.
pub fn resident_bytes() -> Option<u64> {
    status_kb("VmRSS:").map(|kb| kb * 1024)
}

/// The resident bytes and the thread count of the process, read at once.
fn resident_and_threads() -> Option<(u64, u64)> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    Some((field(&status, "VmRSS:")? * 1024, field(&status, "Threads:")?))
}

/// The process's peak resident set size so far, in KiB (`VmHWM`), where the system tells it.
pub fn peak_resident_kb() -> Option<u64> {
    status_kb("VmHWM:")
}

fn status_kb(key: &str) -> Option<u64> {
    field(&std::fs::read_to_string("/proc/self/status").ok()?, key)
}

/// The number on `key`'s line of a `/proc/*/status` text (in kB for sizes).
fn field(status: &str, key: &str) -> Option<u64> {
    let line = status.lines().find(|l| l.starts_with(key))?;
    line[key.len()..].trim().trim_end_matches("kB").trim().parse().ok()
}

/// How often a watch reads the resident size: often enough that a search growing at a
/// few hundred MB/s adds only a few MB between two reads, rarely enough to cost nothing
/// measurable (one read takes about 11 microseconds: 0.2% of one thread).
const PERIOD_NS: u64 = 5_000_000;

/// The time the system takes to take back a process's memory when it exits, per GiB
/// resident: about 170 ms measured on a 2-core Linux machine with 4 KiB pages, rounded
/// up. A run that must end by its deadline stops this much earlier.
const EXIT_NS_PER_GIB: u64 = 200_000_000;

/// The same for each of its threads: 512 threads took about 90 ms to end there.
const EXIT_NS_PER_THREAD: u64 = 300_000;

/// The process's resident size, read at most every 5 ms by whichever thread checks
/// first, with its thread count: a cap on it (once over, it stays over, so that every
/// thread stops), and the time the process will need to exit with that much memory and
/// that many threads ([`ResidentWatch::exit_reserve`]).
#[derive(Debug)]
pub struct ResidentWatch {
    cap: Option<u64>,
    origin: Instant,
    next_ns: AtomicU64,
    last: AtomicU64,
    threads: AtomicU64,
    over: AtomicBool,
}

impl ResidentWatch {
    /// A watch that fires once the resident size reaches `cap` bytes (never, with `None`).
    pub fn new(cap: Option<u64>) -> ResidentWatch {
        ResidentWatch {
            cap,
            origin: Instant::now(),
            next_ns: AtomicU64::new(0),
            last: AtomicU64::new(0),
            threads: AtomicU64::new(0),
            over: AtomicBool::new(false),
        }
    }

    pub fn cap(&self) -> Option<u64> {
        self.cap
    }

    /// Whether the process has reached the cap, reading the resident size if the last
    /// read is older than the period (`now` is the caller's clock reading).
    #[inline]
    pub fn over(&self, now: Instant) -> bool {
        if self.over.load(Ordering::Relaxed) {
            return true;
        }
        let at = now.saturating_duration_since(self.origin).as_nanos() as u64;
        let due = self.next_ns.load(Ordering::Relaxed);
        if at < due {
            return false;
        }
        // one thread reads per period; the others go on
        if self.next_ns.compare_exchange(due, at + PERIOD_NS, Ordering::Relaxed, Ordering::Relaxed).is_err() {
            return false;
        }
        let Some((rss, threads)) = resident_and_threads() else { return false };
        self.last.store(rss, Ordering::Relaxed);
        self.threads.store(threads, Ordering::Relaxed);
        let over = self.cap.is_some_and(|cap| rss >= cap);
        if over {
            self.over.store(true, Ordering::Relaxed);
        }
        over
    }

    /// The time the process would take to exit with the resident size and the threads
    /// last read.
    pub fn exit_reserve(&self) -> Duration {
        let bytes = self.last.load(Ordering::Relaxed);
        let threads = self.threads.load(Ordering::Relaxed);
        Duration::from_nanos(((bytes as u128 * EXIT_NS_PER_GIB as u128) >> 30) as u64 + threads * EXIT_NS_PER_THREAD)
    }
}

/// Address space a started thread takes beside its stack: guard pages and the signal
/// stack the standard library maps for it as it starts.
const THREAD_EXTRA_BYTES: usize = 256 << 10;

/// Address space kept free beyond the threads' own, for what they allocate first.
const THREAD_HEADROOM_BYTES: usize = 32 << 20;

/// Whether the process has the address space to start `threads` threads with the
/// standard library's stack size (2 MiB, or `RUST_MIN_STACK`), found by reserving it
/// and handing it back at once (the pages are never touched). A start the system
/// refuses is an error the caller can report; but a thread whose stack fits and whose
/// signal stack then does not ends the process as it starts, before any code of ours
/// runs. Asking first turns that case into a refusal too.
pub fn room_for_threads(threads: usize) -> bool {
    let stack = std::env::var("RUST_MIN_STACK").ok().and_then(|s| s.trim().parse().ok()).unwrap_or(2 << 20);
    let bytes = threads.saturating_mul(stack + THREAD_EXTRA_BYTES).saturating_add(THREAD_HEADROOM_BYTES);
    let mut probe: Vec<u8> = Vec::new();
    probe.try_reserve_exact(bytes).is_ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    #[cfg(target_os = "linux")]
    fn a_watch_fires_at_its_cap_stays_fired_and_reserves_exit_time() {
        let rss = resident_bytes().expect("Linux tells the resident size");
        assert!(rss > 0);
        assert!(peak_resident_kb().expect("and the peak") * 1024 >= rss / 2);
        let low = ResidentWatch::new(Some(rss / 2));
        assert_eq!(low.exit_reserve(), Duration::ZERO, "nothing read yet");
        assert!(low.over(Instant::now()));
        assert!(low.over(Instant::now()), "it stays over");
        assert!(low.exit_reserve() > Duration::ZERO);
        let none = ResidentWatch::new(None);
        assert!(!none.over(Instant::now()));
        // within the period nothing is read again
        assert!(!none.over(Instant::now()));
        let one_gib = ResidentWatch::new(None);
        one_gib.last.store(1 << 30, Ordering::Relaxed);
        assert_eq!(one_gib.exit_reserve(), Duration::from_nanos(EXIT_NS_PER_GIB));
    }

    #[test]
    fn there_is_room_for_a_few_threads_and_not_for_an_address_space_of_threads() {
        assert!(room_for_threads(4));
        // more threads' stacks than there are addresses
        assert!(!room_for_threads(usize::MAX / 4096));
    }
}

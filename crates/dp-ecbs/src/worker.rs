//! DP-ECBS under the paper's rules (Guo and Yu, Alg. 1; docs/design.md section 3) and the
//! leader rule: [`search`] runs one worker thread per expander, each with its own OPEN
//! and FOCAL, inbox and expander (CAT and low-level scratch); a worker drains its inbox,
//! raises its published bound, reads the global bound, pops from FOCAL and sends
//! children away by the distribution rule.

use crate::bound::{Finish, Shared};
use crate::{Distribution, DpConfig, RootFigures, on_threads, record_threads, thread_seed};
use ecbs_serial::shell;
use ecbs_serial::{Expander, Expansion, FocalQueue, HlNode, Problem, PushNode};
use lowlevel::{Failure, threshold_of};
use mapf_core::{Budget, Infeasibility, Limit, Outcome, Stats, ThreadStats};
use rand_chacha::ChaCha8Rng;
use rand_core::{Rng, SeedableRng};
use std::sync::Arc;
use std::sync::atomic::Ordering::{Relaxed, SeqCst};
use std::time::{Duration, Instant};

/// How long an idle thread sleeps before it looks at the budget again.
const IDLE_WAIT: Duration = Duration::from_millis(10);

/// DP-ECBS on `problem` under `rule` (not [`Distribution::Portfolio`], which is a solver
/// of its own), with `config.threads` workers; fills in `stats` and returns the outcome.
pub fn search(
    problem: &Arc<Problem>,
    config: &DpConfig,
    rule: Distribution,
    budget: &Budget,
    stats: &mut Stats,
) -> Outcome {
    debug_assert!(!rule.is_portfolio(), "the portfolio rules run as their own solver");
    let threads = config.threads.max(1);
    let shared = Shared::new(threads);
    let mut expanders: Vec<Expander> = (0..threads).map(|_| shell::expander(problem.clone(), &config.ecbs)).collect();
    let figures = match on_threads(&mut expanders, |i, ex| work(i, &shared, ex, budget, rule, config.seed)) {
        Ok(f) => f,
        Err(_) => return Outcome::ResourceLimit(Limit::Threads { asked: threads }),
    };
    record_threads(stats, &expanders, figures);
    stats.peak_nodes = shared.peak_live.load(Relaxed);
    stats.peak_node_bytes = shared.peak_bytes.load(Relaxed);
    match shared.take_finish() {
        Some(Finish::Solved(node, lb)) => shell::solved(stats, &problem.instance, &node, lb),
        Some(Finish::Stopped(s)) => s.into(),
        Some(Finish::Exhausted) => Outcome::Infeasible(Infeasibility::Exhausted),
        Some(Finish::NoRoot) => Outcome::Infeasible(Infeasibility::NoRootPath),
        None => unreachable!("every worker ends only after a finish is recorded"),
    }
}

/// Runs thread `me` to the end of the search and returns its figures (thread 0's also
/// say how it built the root, if it did).
pub fn work(
    me: usize,
    shared: &Shared,
    ex: &mut Expander,
    budget: &Budget,
    rule: Distribution,
    seed: u64,
) -> (ThreadStats, Option<RootFigures>) {
    let n = shared.threads();
    let w = ex.problem.w;
    let mut stats = ThreadStats::default();
    let mut open: FocalQueue<HlNode> = FocalQueue::new();
    let mut rng = (rule == Distribution::Random).then(|| ChaCha8Rng::seed_from_u64(thread_seed(seed, me)));
    // The leader's next helper (the leader rule only).
    let mut next_helper = 1;
    let mut root_figures = None;
    if me == 0 {
        let t = Instant::now();
        match ex.root(budget) {
            Ok(root) => {
                let ms = t.elapsed().as_secs_f64() * 1e3;
                root_figures = Some(RootFigures { ms, conflicts: root.conflicts.len() as u64 });
                shared.add_bytes(root.bytes());
                open.push_node(root);
            }
            Err(Failure::Stopped(s)) => shared.finish(Finish::Stopped(s)),
            Err(Failure::NoPath) => shared.finish(Finish::NoRoot),
        }
    }
    while !shared.is_done() {
        let received = shared.drain_and_raise(me, &mut open);
        stats.received += received as u64;
        // every thread has scratch space and queue tables like this one's
        let held = || {
            ex.problem.fixed_bytes()
                + (ex.scratch_bytes() + open.overhead_bytes()) * n as u64
                + shared.bytes.load(Relaxed)
        };
        if let Err(s) = budget.check_held(shared.expansions.load(Relaxed), held) {
            shared.finish(Finish::Stopped(s));
            break;
        }
        if shared.live.load(SeqCst) == 0 {
            shared.finish(Finish::Exhausted);
            break;
        }
        if open.is_empty() {
            let t = Instant::now();
            shared.wait_for_work(me, IDLE_WAIT);
            stats.idle_ms += t.elapsed().as_secs_f64() * 1e3;
            continue;
        }
        let lb = shared.global_lb();
        let threshold = threshold_of(w, lb);
        open.set_threshold(threshold);
        let node = open.pop_focal().or_else(|| open.pop_open()).expect("open is not empty");
        budget.progress(|p| p.search(shared.expansions.load(Relaxed), node.conflicts.len(), lb));
        if node.conflicts.is_empty() {
            if node.cost <= threshold {
                shared.sub_bytes(node.bytes());
                shared.finish(Finish::Solved(Box::new(node), lb));
                break;
            }
            // Not yet provably within the bound: keep it until the bound rises.
            open.push_node(node);
            let t = Instant::now();
            shared.wait_for_work(me, IDLE_WAIT);
            stats.idle_ms += t.elapsed().as_secs_f64() * 1e3;
            continue;
        }
        shared.sub_bytes(node.freed_bytes());
        shared.expansions.fetch_add(1, Relaxed);
        stats.expanded += 1;
        match ex.expand(node, lb, budget) {
            Err(s) => {
                shared.finish(Finish::Stopped(s));
                break;
            }
            Ok(Expansion::Bypassed(node)) => {
                shared.add_bytes(node.bytes());
                open.push_node(node);
            }
            Ok(Expansion::Children(children)) => {
                shared.add_live(children.len() as u64);
                // The deterministic rule keeps the child FOCAL would take first (fewer
                // conflicts, then lower cost; the first on a tie), so each thread dives
                // as serial ECBS does, and hands the sibling to the next thread.
                let keep =
                    children.iter().enumerate().min_by_key(|(_, c)| (c.conflicts.len(), c.cost)).map_or(0, |(k, _)| k);
                if rule == Distribution::Leader && me == 0 && n > 1 {
                    for (k, child) in children.iter().enumerate() {
                        if k != keep {
                            stats.sent += 1;
                            shared.send_copy(next_helper, child);
                            next_helper = next_helper % (n - 1) + 1;
                        }
                    }
                }
                for (k, child) in children.into_iter().enumerate() {
                    let to = match &mut rng {
                        Some(r) => (r.next_u64() % n as u64) as usize,
                        None if k == keep || rule == Distribution::Leader => me,
                        None => (me + 1) % n,
                    };
                    shared.add_bytes(child.bytes());
                    if to == me {
                        open.push_node(child);
                    } else {
                        stats.sent += 1;
                        shared.send(to, child);
                    }
                }
                shared.retire();
            }
        }
    }
    open.free();
    (stats, root_figures)
}

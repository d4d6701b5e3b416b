//! The registry of solvers: the `--algo` values and the one function that turns the
//! command-line parameters into a `Box<dyn Solver>`. A new solver (DP-ECBS, PB-ECBS of
//! design.md sections 3 and 4) is one variant here and one arm in [`build`].

use crate::exit::{CliResult, Failure};
use clap::ValueEnum;
use dp_ecbs::{Distribution, DpConfig, DpEcbs};
use ecbs_serial::{Ecbs, EcbsConfig};
use improve::{ImproveConfig, Improving};
use mapf_core::Solver;
use pb_ecbs::{PbConfig, PbEcbs, RootOrder};
use std::time::Duration;

/// The solvers `--algo` accepts.
#[derive(Copy, Clone, Debug, PartialEq, Eq, ValueEnum)]
pub enum Algo {
    /// Serial ECBS (Barer et al. 2014), with bypass unless --no-bypass
    Ecbs,
    /// Decentralized parallel ECBS (Guo and Yu, Alg. 1): --threads workers exploring
    /// different branches, children sent by --distribution
    DpEcbs,
    /// ECBS with parallel bypass of disjoint conflicts and parallel conflict counting
    /// (Guo and Yu, Alg. 2) on --threads threads, for nodes with at least --alpha conflicts
    PbEcbs,
}

/// How DP-ECBS distributes the children of a node (`--distribution`).
#[derive(Copy, Clone, Debug, PartialEq, Eq, ValueEnum)]
pub enum DistributionArg {
    /// Each child to a random thread (seeded by --seed)
    Random,
    /// The child with fewer conflicts stays, the other goes to the next thread
    Deterministic,
    /// Thread 0 runs serial ECBS and sends copies of the children it leaves for later to
    /// the other threads
    Leader,
    /// Each thread searches its own tree from thread 0's root, splitting on conflicts in
    /// its own order (thread 0 as serial ECBS); the first solution ends the run
    Portfolio,
}

/// The solver parameters of `mapf solve`, already range-checked by the parser.
#[derive(Clone, Debug, PartialEq)]
pub struct Params {
    /// Suboptimality bound, finite and `>= 1`.
    pub w: f64,
    pub bypass: bool,
    /// Low-level effort cap in expansions per search; 0 means unlimited.
    pub ll_cap: u64,
    /// Worker threads, `>= 1`.
    pub threads: usize,
    /// Recorded, and passed to the solvers that draw random numbers.
    pub seed: u64,
    /// DP-ECBS's distribution rule.
    pub distribution: DistributionArg,
    /// PB-ECBS: parallel bypass runs on nodes with at least this many conflicts.
    pub alpha: Option<usize>,
    /// PB-ECBS: the root's batch (`>= 1`), its effort cap (0: `ll_cap`'s) and the
    /// phase's least yield (in `[0, 1]`). `None`: not given (the solver's defaults); given
    /// with another algorithm, they are bad input.
    pub root_batch: Option<usize>,
    pub root_cap: Option<u64>,
    pub min_yield: Option<f64>,
    /// PB-ECBS: the root's planning order (`None`: the solver's default).
    pub root_order: Option<RootOrder>,
    /// The low level's FOCAL order (`None`: the solver's default: 0 for ECBS and
    /// DP-ECBS, [`pb_ecbs::DEFAULT_GREED`] for PB-ECBS).
    pub ll_greed: Option<u32>,
    /// Time for improving the solution after the search (zero: none).
    pub improve: Duration,
    /// Threads of the improvement (`>= 1`; `None`: `threads`).
    pub improve_threads: Option<usize>,
}

/// The solver `algo` with `params`, or a bad-input error when a parameter does not
/// apply to it.
pub fn build(algo: Algo, params: &Params) -> CliResult<Box<dyn Solver>> {
    let solver = search(algo, params)?;
    if params.improve.is_zero() {
        if let Some(n) = params.improve_threads {
            return Err(Failure::input(format!(
                "--improve-threads {n}: there is no improvement to run it on (add --improve SECONDS)"
            )));
        }
        return Ok(solver);
    }
    let config = ImproveConfig {
        time: params.improve,
        seed: params.seed,
        threads: params.improve_threads.unwrap_or(params.threads),
        ..ImproveConfig::default()
    };
    Ok(Box::new(Improving { inner: solver, config }))
}

/// The search `algo` with `params`.
fn search(algo: Algo, params: &Params) -> CliResult<Box<dyn Solver>> {
    if algo != Algo::PbEcbs {
        let given = [
            params.alpha.map(|a| format!("--alpha {a}")),
            params.root_batch.map(|b| format!("--root-batch {b}")),
            params.root_cap.map(|c| format!("--root-cap {c}")),
            params.min_yield.map(|y| format!("--min-yield {y}")),
            params.root_order.map(|o| format!("--root-order {}", o.name())),
        ];
        if let Some(flag) = given.into_iter().flatten().next() {
            return Err(Failure::input(format!("{flag}: this option is for --algo pb-ecbs only")));
        }
    }
    match algo {
        Algo::Ecbs => {
            if params.threads != 1 {
                return Err(Failure::input(format!(
                    "--threads {}: ecbs is serial and runs on 1 thread only (use --algo dp-ecbs for \
                     a parallel search)",
                    params.threads
                )));
            }
            Ok(Box::new(Ecbs::new(ecbs_config(params, default_greed(algo)))))
        }
        Algo::DpEcbs => {
            let distribution = match params.distribution {
                DistributionArg::Random => Distribution::Random,
                DistributionArg::Deterministic => Distribution::Deterministic,
                DistributionArg::Leader => Distribution::Leader,
                DistributionArg::Portfolio => Distribution::Portfolio,
            };
            let ecbs = ecbs_config(params, default_greed(algo));
            Ok(Box::new(DpEcbs::new(DpConfig { ecbs, threads: params.threads, distribution, seed: params.seed })))
        }
        Algo::PbEcbs => Ok(Box::new(PbEcbs::new(PbConfig {
            ecbs: ecbs_config(params, default_greed(algo)),
            threads: params.threads,
            alpha: params.alpha.unwrap_or(pb_ecbs::DEFAULT_ALPHA),
            root_batch: params.root_batch.unwrap_or(pb_ecbs::DEFAULT_ROOT_BATCH),
            root_effort_cap: params.root_cap.map_or(pb_ecbs::DEFAULT_ROOT_EFFORT_CAP, |c| (c > 0).then_some(c)),
            min_yield: params.min_yield.unwrap_or(pb_ecbs::DEFAULT_MIN_YIELD),
            root_order: params.root_order.unwrap_or(pb_ecbs::DEFAULT_ROOT_ORDER),
            ..PbConfig::default()
        }))),
    }
}

/// `--ll-greed` when it is not given: each solver's own default.
fn default_greed(algo: Algo) -> u32 {
    match algo {
        Algo::Ecbs | Algo::DpEcbs => EcbsConfig::default().ll_greed,
        Algo::PbEcbs => PbConfig::default().ecbs.ll_greed,
    }
}

/// The ECBS part of a solver's configuration; `greed` is the solver's default
/// `--ll-greed`.
fn ecbs_config(params: &Params, greed: u32) -> EcbsConfig {
    let ll_effort_cap = (params.ll_cap > 0).then_some(params.ll_cap);
    let ll_greed = params.ll_greed.unwrap_or(greed);
    EcbsConfig { w: params.w, bypass: params.bypass, ll_effort_cap, ll_greed, ..EcbsConfig::default() }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::exit::Code;

    fn params() -> Params {
        Params {
            w: 1.5,
            bypass: false,
            ll_cap: 0,
            threads: 1,
            seed: 3,
            distribution: DistributionArg::Random,
            alpha: None,
            root_batch: None,
            root_cap: None,
            min_yield: None,
            root_order: None,
            ll_greed: None,
            improve: Duration::ZERO,
            improve_threads: None,
        }
    }

    #[test]
    fn every_algo_builds_with_its_name() {
        for algo in Algo::value_variants() {
            let name = algo.to_possible_value().unwrap().get_name().to_string();
            assert_eq!(build(*algo, &params()).unwrap().name(), name);
        }
    }

    #[test]
    fn ecbs_rejects_threads() {
        let Err(e) = build(Algo::Ecbs, &Params { threads: 2, ..params() }) else { panic!("threads = 2 accepted") };
        assert_eq!(e.code, Code::BadInput);
        assert!(e.error.to_string().contains("--threads 2"), "{:#}", e.error);
    }

    #[test]
    fn improve_threads_need_an_improvement() {
        let Err(e) = build(Algo::Ecbs, &Params { improve_threads: Some(2), ..params() }) else {
            panic!("--improve-threads without --improve accepted")
        };
        assert_eq!(e.code, Code::BadInput);
        assert!(e.error.to_string().contains("--improve-threads 2"), "{:#}", e.error);
        // serial ECBS with a parallel improvement is fine
        let with = Params { improve: Duration::from_secs(1), improve_threads: Some(2), ..params() };
        assert!(build(Algo::Ecbs, &with).is_ok());
    }

    #[test]
    fn pb_ecbs_options_are_for_pb_ecbs_only() {
        for (algo, name) in [(Algo::Ecbs, "ecbs"), (Algo::DpEcbs, "dp-ecbs")] {
            let cases = [
                (Params { alpha: Some(4), ..params() }, "--alpha 4"),
                (Params { root_batch: Some(1), ..params() }, "--root-batch 1"),
                (Params { root_cap: Some(0), ..params() }, "--root-cap 0"),
                (Params { min_yield: Some(0.25), ..params() }, "--min-yield 0.25"),
                (Params { root_order: Some(RootOrder::Index), ..params() }, "--root-order index"),
            ];
            for (p, flag) in cases {
                let Err(e) = build(algo, &p) else { panic!("{flag} accepted with {name}") };
                assert_eq!(e.code, Code::BadInput);
                assert!(e.error.to_string().contains(flag), "{:#}", e.error);
            }
        }
        let all = Params {
            alpha: Some(4),
            root_batch: Some(1),
            root_cap: Some(0),
            min_yield: Some(0.0),
            root_order: Some(RootOrder::Index),
            ..params()
        };
        assert_eq!(build(Algo::PbEcbs, &all).unwrap().name(), "pb-ecbs");
    }

    /// `--ll-greed` applies to every solver; without it each keeps its own default (the
    /// one `search` passes: 0 for ECBS and DP-ECBS, as their libraries have it, and
    /// PB-ECBS's 33).
    #[test]
    fn ll_greed_defaults_per_solver_and_applies_to_all() {
        assert_eq!(default_greed(Algo::Ecbs), 0);
        assert_eq!(default_greed(Algo::DpEcbs), 0);
        assert_eq!(default_greed(Algo::PbEcbs), pb_ecbs::DEFAULT_GREED);
        assert_ne!(pb_ecbs::DEFAULT_GREED, 0, "the defaults differ, so a mix-up shows");
        for algo in [Algo::Ecbs, Algo::DpEcbs, Algo::PbEcbs] {
            assert_eq!(ecbs_config(&params(), default_greed(algo)).ll_greed, default_greed(algo));
            let given = Params { ll_greed: Some(5), ..params() };
            assert_eq!(ecbs_config(&given, default_greed(algo)).ll_greed, 5);
            let p = Params { threads: if algo == Algo::Ecbs { 1 } else { 2 }, ..given };
            assert!(build(algo, &p).is_ok());
        }
    }
}

//! [`SolverSpec`]: every parameter of a solver configuration, declared once. Its clap
//! attributes make the `mapf solve` flags, its serde attributes the keys of experiment
//! files and sweep records, and [`SolverSpec::given`] says which solvers take each one,
//! so a parameter given to a solver that does not take it is refused in one place.

use crate::auto::Auto;
use crate::parse;
use clap::ArgAction;
use dp_ecbs::{Distribution, DpConfig, DpEcbs};
use ecbs_serial::{Ecbs, EcbsConfig, HighLevel, HlHeuristic, Reasoning};
use improve::{ImproveConfig, Improving, Neighbourhoods};
use mapf_core::Solver;
use pb_ecbs::{PbConfig, PbEcbs, RootOrder};
use serde::{Deserialize, Serialize};
use std::fmt;
use std::time::Duration;

/// The help heading of the tuning knobs: they change how a solver searches, never what it
/// guarantees, and `docs/tuning.md` explains each.
pub const TUNING: &str = "Tuning (see docs/tuning.md)";

/// The solvers.
#[derive(Copy, Clone, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum Algo {
    /// Measure the instance and pick the solver, its rule and its threads (docs/auto.md)
    #[default]
    Auto,
    /// Serial ECBS with bypass
    Ecbs,
    /// DP-ECBS: threads explore different branches of the search (dense instances)
    DpEcbs,
    /// PB-ECBS: parallel bypass and conflict counting (large instances)
    PbEcbs,
    /// EECBS: serial ECBS with explicit estimation search at the high level
    Eecbs,
    /// DP-EECBS: DP-ECBS's portfolio with EECBS's high level on every thread
    DpEecbs,
    /// PB-EECBS: PB-ECBS with EECBS's high level
    PbEecbs,
}

impl Algo {
    pub const ALL: [Algo; 7] =
        [Algo::Auto, Algo::Ecbs, Algo::DpEcbs, Algo::PbEcbs, Algo::Eecbs, Algo::DpEecbs, Algo::PbEecbs];

    /// The name on command lines, in files and in reports.
    pub fn name(self) -> &'static str {
        match self {
            Algo::Auto => "auto",
            Algo::Ecbs => "ecbs",
            Algo::DpEcbs => "dp-ecbs",
            Algo::PbEcbs => "pb-ecbs",
            Algo::Eecbs => "eecbs",
            Algo::DpEecbs => "dp-eecbs",
            Algo::PbEecbs => "pb-eecbs",
        }
    }

    /// The solver underneath and its high level: an EECBS form is its ECBS form with
    /// [`HighLevel::Ees`].
    pub fn base(self) -> (Algo, HighLevel) {
        match self {
            Algo::Eecbs => (Algo::Ecbs, HighLevel::Ees),
            Algo::DpEecbs => (Algo::DpEcbs, HighLevel::Ees),
            Algo::PbEecbs => (Algo::PbEcbs, HighLevel::Ees),
            other => (other, HighLevel::Focal),
        }
    }
}

impl fmt::Display for Algo {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// One solver configuration. `None` and the serde defaults mean "the solver's own
/// default"; records keep what was given, so a default that changes shows.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, clap::Args)]
#[serde(deny_unknown_fields)]
pub struct SolverSpec {
    /// The solver; auto picks one for the instance
    #[arg(long, value_enum, default_value_t = Algo::Auto)]
    #[serde(default)]
    pub algo: Algo,

    /// Suboptimality bound: SOC <= w * LB <= w * OPT (finite, >= 1)
    #[arg(short = 'w', long = "w", visible_alias = "suboptimality", value_name = "W", default_value = "2",
          allow_hyphen_values = true, value_parser = parse::w)]
    #[serde(default = "default_w")]
    pub w: f64,

    /// Worker threads; more than the cores is fine [default: every core; 1 for ecbs and eecbs]
    #[arg(long, value_name = "N", allow_negative_numbers = true, value_parser = parse::count)]
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub threads: Option<usize>,

    /// After the search, spend up to SECONDS lowering the SOC (the bound still holds); 0 = off
    #[arg(long, value_name = "SECONDS", default_value = "0", allow_hyphen_values = true,
          value_parser = parse::seconds_or_zero)]
    #[serde(default, rename = "improve_s", skip_serializing_if = "is_zero")]
    pub improve: f64,

    /// Seed of the randomized parts (DP-ECBS's random rule, the improvement)
    #[arg(short = 's', long, default_value_t = 0, allow_negative_numbers = true, value_parser = parse_seed)]
    #[serde(default, skip_serializing_if = "is_zero_u64")]
    pub seed: u64,

    /// Never adopt a child's path into its parent (bypass); always split
    #[arg(long = "no-bypass", action = ArgAction::SetFalse, help_heading = TUNING)]
    #[serde(default = "yes", skip_serializing_if = "is_true")]
    pub bypass: bool,

    /// Expansions one low-level search spends on fewer conflicts (0: no cap) [default: 16384]
    #[arg(long, value_name = "N", help_heading = TUNING, allow_negative_numbers = true,
          value_parser = parse::count_or_zero)]
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ll_cap: Option<u64>,

    /// Low-level order among equal conflicts: 0 by f, K by g + K/(K-1) h [default: 33 with pb-ecbs and pb-eecbs, else 0]
    #[arg(long, value_name = "K", help_heading = TUNING, allow_negative_numbers = true, value_parser = parse::greed)]
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ll_greed: Option<u32>,

    /// Split a conflict with a resting agent by its arrival time and a range (docs/design.md 2.6) [default: off; odd DP-ECBS threads: on]
    #[arg(long, value_name = "on|off", help_heading = TUNING, value_parser = parse::on_off())]
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub target_reasoning: Option<bool>,

    /// Target splits keep every other agent off the resting agent's goal (docs/design.md 2.6) [default: off]
    #[arg(long, value_name = "on|off", help_heading = TUNING, value_parser = parse::on_off())]
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub target_guard: Option<bool>,

    /// Split a conflict of two agents crossing a corridor by ranges on its ends (docs/design.md 2.7) [default: off; odd DP-ECBS threads: on]
    #[arg(long, value_name = "on|off", help_heading = TUNING, value_parser = parse::on_off())]
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub corridor_reasoning: Option<bool>,

    /// Split two agents crossing a rectangle at right angles by a barrier on each (docs/design.md 2.8) [default: off; odd DP-ECBS threads: on]
    #[arg(long, value_name = "on|off", help_heading = TUNING, value_parser = parse::on_off())]
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rectangle_reasoning: Option<bool>,

    /// Add an admissible heuristic to each node's LB (docs/design.md 2.10) [default: zero; odd DP-EECBS threads: wdg-all]
    #[arg(long, value_name = "H", help_heading = TUNING, value_parser = parse::hl_heuristic())]
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub hl_heuristic: Option<HlHeuristic>,

    /// The odd DP portfolio threads' heuristic [default: --hl-heuristic's, else wdg-all for dp-eecbs]
    #[arg(long, value_name = "H", help_heading = TUNING, value_parser = parse::hl_heuristic())]
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub helper_heuristic: Option<HlHeuristic>,

    /// how DP threads share the search (dp-eecbs: portfolio, mixed) [default: portfolio]
    #[arg(long, value_name = "RULE", help_heading = TUNING, value_parser = parse::distribution())]
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub distribution: Option<Distribution>,

    /// pb-ecbs, pb-eecbs: run the parallel bypass on nodes with at least A conflicts [default: 8]
    #[arg(long, value_name = "A", help_heading = TUNING, allow_negative_numbers = true,
          value_parser = parse::count)]
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub alpha: Option<usize>,

    /// pb-ecbs, pb-eecbs: skip the parallel bypass once it adopts less than this share (0: never) [default: 0.5]
    #[arg(long, value_name = "Y", help_heading = TUNING, allow_hyphen_values = true, value_parser = parse::share)]
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub min_yield: Option<f64>,

    /// pb-ecbs, pb-eecbs: agents the root plans at once, each batch against those before [default: 32]
    #[arg(long, value_name = "N", help_heading = TUNING, allow_negative_numbers = true, value_parser = parse::count)]
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub root_batch: Option<usize>,

    /// pb-ecbs, pb-eecbs: effort cap of the root's searches (0: --ll-cap's) [default: 0]
    #[arg(long, value_name = "N", help_heading = TUNING, allow_negative_numbers = true,
          value_parser = parse::count_or_zero)]
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub root_cap: Option<u64>,

    /// pb-ecbs, pb-eecbs: the order in which the root plans the agents [default: shortest]
    #[arg(long, value_name = "ORDER", help_heading = TUNING, value_parser = parse::root_order())]
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub root_order: Option<RootOrder>,

    /// pb-ecbs, pb-eecbs: once the root is dense, its searches' backstop weighs a conflict as P steps (0: never) [default: 8]
    #[arg(long, value_name = "P", help_heading = TUNING, allow_negative_numbers = true,
          value_parser = parse::penalty)]
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub root_penalty: Option<u32>,

    /// pb-ecbs, pb-eecbs: each root search first tries for a path that collides with nobody planned before, within N safe intervals (0: never) [default: 65536]
    #[arg(long, value_name = "N", help_heading = TUNING, allow_negative_numbers = true,
          value_parser = parse::root_safe)]
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub root_safe: Option<u64>,

    /// pb-ecbs, pb-eecbs: when the search stalls, replan groups of up to N agents in conflict together (0: never) [default: 8]
    #[arg(long, value_name = "N", help_heading = TUNING, allow_negative_numbers = true,
          value_parser = parse::count_or_zero)]
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub repair_group: Option<u64>,

    /// pb-ecbs, pb-eecbs: nodes popped between two looks at whether the search has stalled [default: 64]
    #[arg(long, value_name = "N", help_heading = TUNING, allow_negative_numbers = true, value_parser = parse::count_u64)]
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub repair_window: Option<u64>,

    /// Threads of --improve [default: --threads]
    #[arg(long, value_name = "N", help_heading = TUNING, allow_negative_numbers = true, value_parser = parse::count)]
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub improve_threads: Option<usize>,

    /// How --improve picks the agents it replans together [default: adaptive]
    #[arg(long, value_name = "RULE", help_heading = TUNING, value_parser = parse::improve_rule())]
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub improve_rule: Option<Neighbourhoods>,

    /// The most agents --improve replans together [default: 8]
    #[arg(long, value_name = "N", help_heading = TUNING, allow_negative_numbers = true, value_parser = parse::count)]
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub improve_group: Option<usize>,
}

fn default_w() -> f64 {
    2.0
}

fn yes() -> bool {
    true
}

fn is_true(b: &bool) -> bool {
    *b
}

fn is_zero(t: &f64) -> bool {
    *t == 0.0
}

fn is_zero_u64(n: &u64) -> bool {
    *n == 0
}

fn parse_seed(s: &str) -> Result<u64, String> {
    s.trim().parse().map_err(|_| format!("must be a whole number >= 0, not '{s}'"))
}

impl Default for SolverSpec {
    /// `auto`, w = 2, everything else the solvers' defaults.
    fn default() -> SolverSpec {
        SolverSpec {
            algo: Algo::Auto,
            w: default_w(),
            threads: None,
            improve: 0.0,
            seed: 0,
            bypass: true,
            ll_cap: None,
            ll_greed: None,
            target_reasoning: None,
            target_guard: None,
            corridor_reasoning: None,
            rectangle_reasoning: None,
            hl_heuristic: None,
            helper_heuristic: None,
            distribution: None,
            alpha: None,
            min_yield: None,
            root_batch: None,
            root_cap: None,
            root_order: None,
            root_penalty: None,
            root_safe: None,
            repair_group: None,
            repair_window: None,
            improve_threads: None,
            improve_rule: None,
            improve_group: None,
        }
    }
}

/// Why a specification cannot be built. Options are named by their flag, which is also
/// their key in experiment files with `-` for `_`.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum SpecError {
    #[error("{option}: this option is for --algo {takes} only (not {algo})")]
    WrongSolver { option: String, algo: Algo, takes: String },
    #[error("{option}: {reason}")]
    BadValue { option: String, reason: String },
}

/// The most threads a solver or the improvement may be given: each thread holds its own
/// search scratch space, and a count the OS cannot start would fail mid-run instead of
/// before it.
pub const MAX_THREADS: usize = 256;

const EVERY: &[Algo] = &Algo::ALL;
const PARALLEL: &[Algo] = &[Algo::Auto, Algo::DpEcbs, Algo::PbEcbs, Algo::DpEecbs, Algo::PbEecbs];
const DP: &[Algo] = &[Algo::DpEcbs, Algo::DpEecbs];
/// The distribution rules other than the portfolio's two have queues of their own,
/// which are ECBS's only.
const DP_WORKERS: &[Algo] = &[Algo::DpEcbs];
const PB: &[Algo] = &[Algo::PbEcbs, Algo::PbEecbs];

impl SolverSpec {
    /// Serial ECBS with everything else at its default.
    pub fn of(algo: Algo) -> SolverSpec {
        SolverSpec { algo, ..SolverSpec::default() }
    }

    /// Every option given a value other than its default, as `--flag value`, with the
    /// solvers that take it. The one list of which option belongs to which solver.
    pub fn given(&self) -> Vec<(String, &'static [Algo])> {
        fn opt<T: fmt::Display>(flag: &str, v: Option<T>) -> Option<String> {
            v.map(|v| format!("--{flag} {v}"))
        }
        [
            (opt("threads", self.threads.filter(|&t| t > 1)), PARALLEL),
            ((!self.bypass).then(|| "--no-bypass".to_string()), EVERY),
            (opt("ll-cap", self.ll_cap), EVERY),
            (opt("ll-greed", self.ll_greed), EVERY),
            (opt("target-reasoning", self.target_reasoning.map(parse::on_off_name)), EVERY),
            (opt("target-guard", self.target_guard.map(parse::on_off_name)), EVERY),
            (opt("corridor-reasoning", self.corridor_reasoning.map(parse::on_off_name)), EVERY),
            (opt("rectangle-reasoning", self.rectangle_reasoning.map(parse::on_off_name)), EVERY),
            (opt("hl-heuristic", self.hl_heuristic.map(HlHeuristic::name)), EVERY),
            (opt("helper-heuristic", self.helper_heuristic.map(HlHeuristic::name)), DP),
            (
                opt("distribution", self.distribution.map(Distribution::name)),
                if self.distribution.is_none_or(Distribution::is_portfolio) { DP } else { DP_WORKERS },
            ),
            (opt("alpha", self.alpha), PB),
            (opt("min-yield", self.min_yield), PB),
            (opt("root-batch", self.root_batch), PB),
            (opt("root-cap", self.root_cap), PB),
            (opt("root-order", self.root_order.map(RootOrder::name)), PB),
            (opt("root-penalty", self.root_penalty), PB),
            (opt("root-safe", self.root_safe), PB),
            (opt("repair-group", self.repair_group), PB),
            (opt("repair-window", self.repair_window), PB),
        ]
        .into_iter()
        .filter_map(|(flag, algos)| flag.map(|f| (f, algos)))
        .collect()
    }

    /// Refuses an option given to a solver that does not take it, and values out of
    /// range (the command line's parsers check them too; files come through serde).
    pub fn check(&self) -> Result<(), SpecError> {
        for (option, takes) in self.given() {
            if !takes.contains(&self.algo) {
                let takes = takes.iter().map(|a| a.name()).collect::<Vec<_>>().join(" or ");
                return Err(SpecError::WrongSolver { option, algo: self.algo, takes });
            }
        }
        let bad = |option: &str, reason: &str| {
            Err(SpecError::BadValue { option: option.to_string(), reason: reason.to_string() })
        };
        if parse::check_w(self.w).is_err() {
            return bad(&format!("--w {}", self.w), "must be a finite number >= 1");
        }
        if parse::check_seconds_or_zero(self.improve).is_err() {
            return bad(&format!("--improve {}", self.improve), "must be a finite number of seconds >= 0");
        }
        let zero = |v: Option<usize>| v == Some(0);
        if [self.threads, self.alpha, self.root_batch, self.improve_threads, self.improve_group].into_iter().any(zero) {
            return bad("threads, alpha, root-batch, improve-threads, improve-group", "must be at least 1");
        }
        if self.repair_window == Some(0) {
            return bad("--repair-window 0", "must be at least 1");
        }
        for (flag, n) in [("threads", self.threads), ("improve-threads", self.improve_threads)] {
            if let Some(n) = n.filter(|&n| n > MAX_THREADS) {
                return bad(&format!("--{flag} {n}"), &format!("at most {MAX_THREADS} threads"));
            }
        }
        if self.min_yield.is_some_and(|y| !(0.0..=1.0).contains(&y)) {
            return bad("--min-yield", "must be a number from 0 to 1");
        }
        if self.ll_greed.is_some_and(|k| k > parse::MAX_GREED) {
            return bad("--ll-greed", &format!("must be at most {}", parse::MAX_GREED));
        }
        if self.root_penalty.is_some_and(|k| k > parse::MAX_GREED) {
            return bad("--root-penalty", &format!("must be at most {}", parse::MAX_GREED));
        }
        if self.helper_heuristic.is_some() && self.distribution.is_some_and(|d| d != Distribution::Portfolio) {
            return bad("--helper-heuristic", "only --distribution portfolio has helper threads");
        }
        if self.root_safe.is_some_and(|n| n > parse::MAX_ROOT_SAFE) {
            return bad("--root-safe", &format!("must be at most {}", parse::MAX_ROOT_SAFE));
        }
        let improve_knobs = [
            self.improve_threads.map(|n| format!("--improve-threads {n}")),
            self.improve_rule.map(|r| format!("--improve-rule {}", r.name())),
            self.improve_group.map(|n| format!("--improve-group {n}")),
        ];
        if let Some(flag) = improve_knobs.into_iter().flatten().next()
            && self.improve == 0.0
        {
            return bad(&flag, "there is no improvement to run it on (add --improve SECONDS)");
        }
        Ok(())
    }

    /// The threads the search runs on: as given, else 1 for serial ECBS and every core
    /// for the others.
    pub fn threads(&self) -> usize {
        match (self.algo, self.threads) {
            (Algo::Ecbs | Algo::Eecbs, _) => 1,
            (_, Some(n)) => n,
            (_, None) => std::thread::available_parallelism().map_or(1, |n| n.get()),
        }
    }

    /// The solver: the search (for `auto`, the one it will pick per instance), with the
    /// improvement after it when `improve > 0`.
    pub fn build(&self) -> Result<Box<dyn Solver>, SpecError> {
        self.check()?;
        let search = self.search(self.algo, self.threads());
        if self.improve == 0.0 {
            return Ok(search);
        }
        let config = ImproveConfig {
            time: Duration::from_secs_f64(self.improve),
            seed: self.seed,
            threads: self.improve_threads.unwrap_or(self.threads()),
            rule: self.improve_rule.unwrap_or_default(),
            group: self.improve_group.unwrap_or(improve::replan::DEFAULT_GROUP),
            ..ImproveConfig::default()
        };
        Ok(Box::new(Improving { inner: search, config }))
    }

    /// The search `algo` on `threads` threads with this specification's options (`auto`:
    /// the solver that picks per instance, then calls this with its pick).
    pub(crate) fn search(&self, algo: Algo, threads: usize) -> Box<dyn Solver> {
        let (algo, high_level) = algo.base();
        // each solver's own defaults for what is not given (PB-ECBS has its own greed)
        let defaults = if algo == Algo::PbEcbs { PbConfig::default().ecbs } else { EcbsConfig::default() };
        let ecbs = EcbsConfig {
            w: self.w,
            bypass: self.bypass,
            ll_effort_cap: self.ll_cap.map_or(defaults.ll_effort_cap, |cap| (cap > 0).then_some(cap)),
            ll_greed: self.ll_greed.unwrap_or(defaults.ll_greed),
            reasoning: Reasoning {
                target: self.target_reasoning.unwrap_or(defaults.reasoning.target),
                corridor: self.corridor_reasoning.unwrap_or(defaults.reasoning.corridor),
                rectangle: self.rectangle_reasoning.unwrap_or(defaults.reasoning.rectangle),
                target_guard: self.target_guard.unwrap_or(defaults.reasoning.target_guard),
            },
            high_level,
            heuristic: self.hl_heuristic.unwrap_or(defaults.heuristic),
            ..defaults
        };
        match algo {
            Algo::Auto => Box::new(Auto::new(self.clone())),
            Algo::Ecbs | Algo::Eecbs => Box::new(Ecbs::new(ecbs)),
            Algo::DpEcbs | Algo::DpEecbs => Box::new(DpEcbs::new(DpConfig {
                ecbs,
                threads,
                distribution: self.distribution.unwrap_or_default(),
                seed: self.seed,
                // the portfolio's helpers split with the reasonings not turned off
                helper_reasoning: Reasoning {
                    target: self.target_reasoning.unwrap_or(dp_ecbs::DEFAULT_HELPER_REASONING.target),
                    corridor: self.corridor_reasoning.unwrap_or(dp_ecbs::DEFAULT_HELPER_REASONING.corridor),
                    rectangle: self.rectangle_reasoning.unwrap_or(dp_ecbs::DEFAULT_HELPER_REASONING.rectangle),
                    target_guard: self.target_guard.unwrap_or(dp_ecbs::DEFAULT_HELPER_REASONING.target_guard),
                },
                helper_heuristic: self
                    .helper_heuristic
                    .or(self.hl_heuristic)
                    .unwrap_or(dp_ecbs::default_helper_heuristic(high_level)),
            })),
            Algo::PbEcbs | Algo::PbEecbs => Box::new(PbEcbs::new(PbConfig {
                ecbs,
                threads,
                alpha: self.alpha.unwrap_or(pb_ecbs::DEFAULT_ALPHA),
                root_batch: self.root_batch.unwrap_or(pb_ecbs::DEFAULT_ROOT_BATCH),
                root_effort_cap: self.root_cap.map_or(pb_ecbs::DEFAULT_ROOT_EFFORT_CAP, |c| (c > 0).then_some(c)),
                min_yield: self.min_yield.unwrap_or(pb_ecbs::DEFAULT_MIN_YIELD),
                root_order: self.root_order.unwrap_or(pb_ecbs::DEFAULT_ROOT_ORDER),
                root_penalty: self.root_penalty.unwrap_or(pb_ecbs::DEFAULT_ROOT_PENALTY),
                root_safe: self.root_safe.unwrap_or(pb_ecbs::DEFAULT_ROOT_SAFE),
                repair_group: self
                    .repair_group
                    .map_or(pb_ecbs::DEFAULT_REPAIR_GROUP, |g| g.min(usize::MAX as u64) as usize),
                repair_window: self.repair_window.unwrap_or(pb_ecbs::DEFAULT_REPAIR_WINDOW),
                ..PbConfig::default()
            })),
        }
    }

    /// `pb-ecbs, 2 threads, w = 2, --alpha 4`: for summaries and tables.
    pub fn describe(&self) -> String {
        match self.algo {
            Algo::Ecbs | Algo::Eecbs => format!("{}, {}", self.algo, self.options()),
            _ => {
                let n = self.threads();
                format!("{}, {n} thread{}, {}", self.algo, if n == 1 { "" } else { "s" }, self.options())
            }
        }
    }

    /// [`SolverSpec::describe`] without the solver and its threads: `w = 2, --alpha 4`.
    pub fn options(&self) -> String {
        let mut s = format!("w = {}", self.w);
        if self.improve > 0.0 {
            s.push_str(&format!(", --improve {}", self.improve));
        }
        if let Some(rule) = self.improve_rule {
            s.push_str(&format!(", --improve-rule {}", rule.name()));
        }
        if let Some(n) = self.improve_group {
            s.push_str(&format!(", --improve-group {n}"));
        }
        for (flag, _) in self.given().into_iter().filter(|(f, _)| !f.starts_with("--threads")) {
            s.push_str(", ");
            s.push_str(&flag);
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser, Debug)]
    struct Cli {
        #[command(flatten)]
        spec: SolverSpec,
    }

    fn parse(args: &str) -> Result<SolverSpec, clap::Error> {
        Cli::try_parse_from(std::iter::once("x").chain(args.split_whitespace())).map(|c| c.spec)
    }

    #[test]
    fn the_command_line_defaults_are_the_specs() {
        <Cli as clap::CommandFactory>::command().debug_assert();
        assert_eq!(parse("").unwrap(), SolverSpec::default());
        let from_toml: SolverSpec = toml::from_str("").unwrap();
        assert_eq!(from_toml, SolverSpec::default());
    }

    #[test]
    fn the_eecbs_forms_are_their_ecbs_forms_with_the_ees_high_level() {
        for algo in Algo::ALL {
            let (base, high) = algo.base();
            let eecbs = [Algo::Eecbs, Algo::DpEecbs, Algo::PbEecbs].contains(&algo);
            assert_eq!(high == HighLevel::Ees, eecbs, "{algo}");
            assert_eq!(high.solver_name(base.name()), algo.name());
            assert_eq!(base.base(), (base, HighLevel::Focal));
        }
        assert_eq!(SolverSpec::of(Algo::Eecbs).threads(), 1);
        assert_eq!(SolverSpec::of(Algo::Eecbs).describe(), "eecbs, w = 2");
    }

    #[test]
    fn every_algo_builds_with_its_name() {
        for algo in Algo::ALL {
            let solver = SolverSpec::of(algo).build().unwrap();
            assert_eq!(solver.name(), algo.name());
            let clap_name = clap::ValueEnum::to_possible_value(&algo).unwrap();
            assert_eq!(clap_name.get_name(), algo.name());
            assert_eq!(serde_json::to_value(algo).unwrap(), serde_json::json!(algo.name()));
        }
    }

    #[test]
    fn an_option_for_another_solver_is_refused_the_same_way_from_flags_and_files() {
        let cases = [
            ("--algo ecbs --threads 2", "--threads 2"),
            ("--algo ecbs --distribution random", "--distribution random"),
            ("--algo pb-ecbs --distribution leader", "--distribution leader"),
            ("--algo ecbs --alpha 4", "--alpha 4"),
            ("--algo dp-ecbs --root-batch 1", "--root-batch 1"),
            ("--algo auto --root-cap 0", "--root-cap 0"),
            ("--algo dp-ecbs --min-yield 0.25", "--min-yield 0.25"),
            ("--algo ecbs --root-order index", "--root-order index"),
            ("--algo dp-ecbs --root-safe 0", "--root-safe 0"),
            ("--algo eecbs --threads 2", "--threads 2"),
            ("--algo eecbs --distribution portfolio", "--distribution portfolio"),
            ("--algo pb-eecbs --distribution portfolio", "--distribution portfolio"),
            ("--algo dp-eecbs --alpha 4", "--alpha 4"),
            ("--algo dp-eecbs --distribution random", "--distribution random"),
            ("--algo dp-eecbs --distribution leader", "--distribution leader"),
            ("--algo dp-eecbs --distribution deterministic", "--distribution deterministic"),
        ];
        for (args, flag) in cases {
            let spec = parse(args).unwrap();
            let Err(e) = spec.build() else { panic!("{args} accepted") };
            assert!(matches!(e, SpecError::WrongSolver { .. }), "{e}");
            assert!(e.to_string().starts_with(flag), "{e}");
            // the same through a file
            let json = serde_json::to_string(&spec).unwrap();
            let back: SolverSpec = serde_json::from_str(&json).unwrap();
            assert_eq!(back, spec);
            assert_eq!(back.check().unwrap_err(), e);
        }
        let all =
            parse("--algo pb-ecbs --threads 2 --alpha 4 --root-batch 1 --root-cap 0 --min-yield 0 --root-order index --root-safe 0")
                .unwrap();
        assert_eq!(all.build().unwrap().name(), "pb-ecbs");
        let dp = parse("--algo dp-ecbs --threads 3 --distribution random --seed 5").unwrap();
        assert_eq!(dp.build().unwrap().name(), "dp-ecbs");
        // the EECBS forms take their ECBS forms' knobs (DP-EECBS the portfolio's two rules only)
        let pb = "--threads 2 --alpha 4 --root-batch 1 --root-cap 0 --min-yield 0 --root-order index";
        assert_eq!(parse(&format!("--algo pb-eecbs {pb}")).unwrap().build().unwrap().name(), "pb-eecbs");
        let dp = parse("--algo dp-eecbs --threads 3 --distribution portfolio --seed 5").unwrap();
        assert_eq!(dp.build().unwrap().name(), "dp-eecbs");
        // and the mixed portfolio, named by thread 0's high level
        for algo in ["dp-ecbs", "dp-eecbs"] {
            let mixed = parse(&format!("--algo {algo} --threads 2 --distribution mixed")).unwrap();
            assert_eq!(mixed.build().unwrap().name(), algo);
        }
        let e = parse("--algo dp-eecbs --distribution random").unwrap().check().unwrap_err().to_string();
        assert_eq!(e, "--distribution random: this option is for --algo dp-ecbs only (not dp-eecbs)");
        for algo in ["ecbs", "dp-ecbs", "pb-ecbs", "auto", "eecbs", "dp-eecbs", "pb-eecbs"] {
            let spec = parse(&format!("--algo {algo} --ll-greed 5 --ll-cap 0 --no-bypass")).unwrap();
            assert!(spec.build().is_ok(), "{algo}");
            for switch in ["on", "off"] {
                let spec = parse(&format!("--algo {algo} --target-reasoning {switch}")).unwrap();
                assert_eq!(spec.target_reasoning, Some(switch == "on"));
                assert!(spec.options().ends_with(&format!("--target-reasoning {switch}")), "{}", spec.options());
                assert!(spec.build().is_ok(), "{algo}");
                let spec = parse(&format!("--algo {algo} --target-guard {switch}")).unwrap();
                assert_eq!(spec.target_guard, Some(switch == "on"));
                assert!(spec.options().ends_with(&format!("--target-guard {switch}")), "{}", spec.options());
                assert!(spec.build().is_ok(), "{algo}");
                let spec = parse(&format!("--algo {algo} --corridor-reasoning {switch}")).unwrap();
                assert_eq!(spec.corridor_reasoning, Some(switch == "on"));
                assert!(spec.options().ends_with(&format!("--corridor-reasoning {switch}")), "{}", spec.options());
                assert!(spec.build().is_ok(), "{algo}");
                let spec = parse(&format!("--algo {algo} --rectangle-reasoning {switch}")).unwrap();
                assert_eq!(spec.rectangle_reasoning, Some(switch == "on"));
                assert!(spec.options().ends_with(&format!("--rectangle-reasoning {switch}")), "{}", spec.options());
                assert!(spec.build().is_ok(), "{algo}");
            }
        }
        for h in HlHeuristic::ALL {
            let spec = parse(&format!("--algo dp-eecbs --hl-heuristic {}", h.name())).unwrap();
            assert_eq!(spec.hl_heuristic, Some(h));
            assert!(spec.options().ends_with(&format!("--hl-heuristic {}", h.name())), "{}", spec.options());
        }
        assert!(parse("--hl-heuristic wdgx").is_err());
        let spec = parse("--algo dp-eecbs --helper-heuristic wdg-all").unwrap();
        assert_eq!(spec.helper_heuristic, Some(HlHeuristic::WdgAll));
        assert!(spec.options().ends_with("--helper-heuristic wdg-all"), "{}", spec.options());
        assert!(spec.build().is_ok());
        let from_toml: SolverSpec = toml::from_str("algo = \"dp-eecbs\"\nhelper_heuristic = \"wdg-all\"\n").unwrap();
        assert_eq!(from_toml, spec);
        for (line, says) in [
            ("--algo eecbs --helper-heuristic wdg", "for --algo dp-ecbs or dp-eecbs only"),
            ("--algo pb-ecbs --helper-heuristic wdg", "for --algo dp-ecbs or dp-eecbs only"),
            ("--algo dp-eecbs --distribution mixed --helper-heuristic wdg", "only --distribution portfolio"),
        ] {
            let err = parse(line).unwrap().build().err().map(|e| e.to_string()).unwrap_or_default();
            assert!(err.contains(says), "{line}: {err}");
        }
        let from_toml: SolverSpec = toml::from_str("algo = \"eecbs\"\nhl_heuristic = \"wdg\"\n").unwrap();
        assert_eq!(from_toml, parse("--algo eecbs --hl-heuristic wdg").unwrap());
        assert!(parse("--target-reasoning yes").is_err());
        assert!(parse("--corridor-reasoning yes").is_err());
        assert!(parse("--rectangle-reasoning yes").is_err());
        let from_toml: SolverSpec = toml::from_str("algo = \"pb-ecbs\"\ntarget_reasoning = true\n").unwrap();
        assert_eq!(from_toml, parse("--algo pb-ecbs --target-reasoning on").unwrap());
        let both: SolverSpec =
            toml::from_str("algo = \"dp-ecbs\"\ntarget_reasoning = true\ncorridor_reasoning = true\n").unwrap();
        assert_eq!(both, parse("--algo dp-ecbs --target-reasoning on --corridor-reasoning on").unwrap());
        let all: SolverSpec =
            toml::from_str("algo = \"ecbs\"\nrectangle_reasoning = true\ncorridor_reasoning = false\n").unwrap();
        assert_eq!(all, parse("--algo ecbs --corridor-reasoning off --rectangle-reasoning on").unwrap());
    }

    #[test]
    fn improve_threads_need_an_improvement() {
        let e = parse("--algo ecbs --improve-threads 2").unwrap().check().unwrap_err();
        assert!(e.to_string().contains("--improve-threads 2"), "{e}");
        // serial ECBS with a parallel improvement is fine
        assert!(parse("--algo ecbs --improve 1 --improve-threads 2").unwrap().build().is_ok());
        let e = parse("--improve-rule adaptive").unwrap().check().unwrap_err();
        assert!(e.to_string().contains("--improve-rule adaptive"), "{e}");
        let e = parse("--improve-group 16").unwrap().check().unwrap_err();
        assert!(e.to_string().contains("--improve-group 16"), "{e}");
        assert!(parse("--improve 1 --improve-group 0").is_err());
        let group: SolverSpec = toml::from_str("improve_s = 1.0\nimprove_group = 0").unwrap();
        assert!(group.check().is_err(), "a group of none");
        let group = parse("--improve 1 --improve-group 16").unwrap();
        assert_eq!(serde_json::to_value(&group).unwrap()["improve_group"], serde_json::json!(16));
        assert!(group.options().ends_with("--improve-group 16") && group.build().is_ok());
    }

    #[test]
    fn the_improvement_rule_is_one_knob_for_flags_files_and_records() {
        for rule in Neighbourhoods::ALL {
            let flags = parse(&format!("--improve 1 --improve-rule {}", rule.name())).unwrap();
            let file: SolverSpec =
                toml::from_str(&format!("improve_s = 1.0\nimprove_rule = \"{}\"", rule.name())).unwrap();
            assert_eq!((flags.improve_rule, &file), (Some(rule), &flags));
            let record = serde_json::to_value(&flags).unwrap();
            assert_eq!(record["improve_rule"], serde_json::json!(rule.name()));
            assert!(flags.options().ends_with(&format!("--improve-rule {}", rule.name())), "{}", flags.options());
            assert!(flags.build().is_ok());
        }
        assert!(parse("--improve 1 --improve-rule best").is_err());
    }

    #[test]
    fn files_are_range_checked_as_flags_are() {
        for (text, what) in [
            ("w = 0.5", "--w"),
            ("threads = 0\nalgo = \"dp-ecbs\"", "threads"),
            ("algo = \"pb-ecbs\"\nmin_yield = 2.0", "--min-yield"),
            ("improve_s = -1.0", "--improve"),
            ("ll_greed = 70000", "--ll-greed"),
            ("algo = \"pb-ecbs\"\nroot_safe = 99999999999", "--root-safe"),
        ] {
            let spec: SolverSpec = toml::from_str(text).unwrap();
            let e = spec.check().unwrap_err();
            assert!(e.to_string().contains(what), "{text}: {e}");
        }
        assert!(toml::from_str::<SolverSpec>("alpah = 3").is_err(), "unknown keys are refused");
        for args in
            ["--algo dp-ecbs --threads 100000", "--algo pb-ecbs --threads 257", "--improve 1 --improve-threads 4000"]
        {
            let e = parse(args).unwrap().check().unwrap_err().to_string();
            assert!(e.contains(&format!("at most {MAX_THREADS} threads")), "{args}: {e}");
        }
        assert!(parse(&format!("--algo dp-ecbs --threads {MAX_THREADS}")).unwrap().check().is_ok());
        for bad in [
            "--w 0.5",
            "--threads 0",
            "--threads -1",
            "--seed -1",
            "--ll-cap -1",
            "--min-yield 2",
            "--root-safe 16777217",
        ] {
            assert!(parse(bad).is_err(), "{bad}");
        }
        let e = parse("--seed -1").unwrap_err().to_string();
        assert!(e.contains("must be a whole number >= 0"), "{e}");
    }

    #[test]
    fn a_spec_round_trips_through_files_with_only_what_was_given() {
        let spec = parse("--algo pb-ecbs --threads 2 --root-order index --improve 1.5 --no-bypass").unwrap();
        let json = serde_json::to_value(&spec).unwrap();
        assert_eq!(
            json,
            serde_json::json!({"algo": "pb-ecbs", "w": 2.0, "threads": 2, "improve_s": 1.5, "bypass": false,
                               "root_order": "index"})
        );
        assert_eq!(serde_json::from_value::<SolverSpec>(json).unwrap(), spec);
        let toml_text = "algo = \"dp-ecbs\"\nthreads = 2\ndistribution = \"leader\"\n";
        let from_toml: SolverSpec = toml::from_str(toml_text).unwrap();
        assert_eq!(from_toml, parse("--algo dp-ecbs --threads 2 --distribution leader").unwrap());
        assert_eq!(from_toml.describe(), "dp-ecbs, 2 threads, w = 2, --distribution leader");
    }

    /// Each solver's defaults when an option is left out: PB-ECBS's own low-level order,
    /// 0 for the others; one thread for ECBS.
    #[test]
    fn defaults_per_solver() {
        assert_eq!(SolverSpec::of(Algo::Ecbs).threads(), 1);
        assert!(SolverSpec::of(Algo::PbEcbs).threads() >= 1);
        assert_eq!(SolverSpec { threads: Some(3), ..SolverSpec::of(Algo::DpEcbs) }.threads(), 3);
        assert_ne!(pb_ecbs::DEFAULT_GREED, 0, "the defaults differ, so a mix-up shows");
    }
}

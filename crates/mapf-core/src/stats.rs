//! What a run measured ([`Stats`]), with the figures of a parallel solver's threads,
//! of each phase's time, of PB-ECBS's parallel phase and of the improvement after the
//! search. One definition serves JSON and CSV alike.

#[cfg(doc)]
use crate::solver::Solver;
use crate::solver::Status;
use serde::{Deserialize, Serialize};

/// Per-thread figures of a parallel solver.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ThreadStats {
    pub expanded: u64,
    pub sent: u64,
    pub received: u64,
    pub idle_ms: f64,
}

/// What a run measured. One definition serves JSON and CSV alike.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Stats {
    pub solver: String,
    pub status: Option<Status>,
    pub agents: usize,
    pub w: f64,
    pub threads: usize,
    pub runtime_ms: f64,
    pub hl_expanded: u64,
    pub hl_generated: u64,
    pub ll_searches: u64,
    pub ll_expanded: u64,
    pub ll_generated: u64,
    /// Bypasses adopted (a child's path taken into its parent instead of a split).
    pub bypasses: u64,
    /// Splits made by target reasoning (docs/design.md section 2.6; runs with it on only).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub target_splits: u64,
    /// Splits made by corridor reasoning (docs/design.md section 2.7; runs with it on only).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub corridor_splits: u64,
    /// Splits made by rectangle reasoning (docs/design.md section 2.8; runs with it on only).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub rectangle_splits: u64,
    pub soc: Option<u64>,
    pub makespan: Option<u64>,
    /// A lower bound on the optimal SOC; a solved run has `soc <= w * lb`.
    pub lb: Option<u64>,
    /// Conflicts at the root node.
    pub root_conflicts: u64,
    /// The most high-level nodes held at once.
    pub peak_nodes: u64,
    /// The most estimated bytes of high-level nodes held at once.
    pub peak_node_bytes: u64,
    /// Wall-clock time spent per phase, in ms.
    pub phase_ms: PhaseTimes,
    pub per_thread: Vec<ThreadStats>,
    /// What the improvement after the search did (runs with one only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub improve: Option<ImproveFigures>,
    /// What PB-ECBS's parallel phase did (its runs only, once the search has started).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pb: Option<PbFigures>,
    /// What `auto` picked for this instance, and why (its runs only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub auto: Option<AutoChoice>,
}

/// Wall-clock time of each phase a run went through, in ms (`None`: the run had no such
/// phase). In JSON an object with one key per phase it had, as the names here.
#[derive(Copy, Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct PhaseTimes {
    /// PB-ECBS: the parallel bypass rounds (searches and acceptance).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub bypass: Option<f64>,
    /// PB-ECBS: the serial part of `bypass`, the acceptance checks.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub bypass_accept: Option<f64>,
    /// PB-ECBS: the parallel conflict recounts after the rounds.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub counting: Option<f64>,
    /// Building the distance tables.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub distances: Option<f64>,
    /// The improvement after the search, its distance tables included when it built them.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub improve: Option<f64>,
    /// Building the root node.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub root: Option<f64>,
    /// PB-ECBS: the group repairs of stalled nodes (their recounts included).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub repair: Option<f64>,
}

/// What PB-ECBS's parallel bypass phase did in one run.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct PbFigures {
    /// Popped nodes on which the phase ran (conflicts `>= alpha`).
    pub phases: u64,
    /// Bypass rounds over all phases.
    pub rounds: u64,
    /// Low-level searches started by the phase.
    pub searches: u64,
    /// Candidate paths adopted.
    pub accepted: u64,
    /// Candidates rejected because the node would exceed `floor(w * LB_min)` or the path
    /// `floor(w * lbs[a])`.
    pub over_bound: u64,
    /// Candidates rejected because the agent's conflicts would not fall (or no path).
    pub not_better: u64,
    /// Node conflicts resolved by the phase (before minus after, summed).
    pub conflicts_resolved: u64,
    /// Searches and adoptions of the first phase (the root's, if it has `>= alpha`
    /// conflicts).
    pub first_phase_searches: u64,
    pub first_phase_accepted: u64,
    /// Low-level searches and expansions of the root (built in parallel batches).
    pub root_searches: u64,
    pub root_ll_expanded: u64,
    /// Root agents planned after the root turned dense (`PbConfig::root_penalty`): their
    /// focal searches take the penalized backstop (those the safe-interval search planned
    /// count too).
    #[serde(default)]
    pub root_penalized: u64,
    /// Root agents whose path the safe-interval search planned (`PbConfig::root_safe`):
    /// a path that collides with none of the agents planned before its batch (and, once
    /// replanned within its batch where it had to be and could, with none before it).
    #[serde(default)]
    pub root_safe: u64,
    /// Low-level expansions of the phase's searches (the parallel part).
    pub bypass_ll_expanded: u64,
    /// Popped nodes with `>= alpha` conflicts that skipped the phase because an earlier
    /// phase adopted too few of its candidates (`PbConfig::min_yield`).
    #[serde(default)]
    pub skipped: u64,
    /// Group repairs of nodes the search stalled on (`PbConfig::repair_group`), the
    /// groups they replanned and adopted, the conflicts they removed, and their searches'
    /// low-level expansions.
    #[serde(default)]
    pub repairs: u64,
    #[serde(default)]
    pub repair_groups: u64,
    #[serde(default)]
    pub repair_adopted: u64,
    #[serde(default)]
    pub repair_resolved: u64,
    #[serde(default)]
    pub repair_ll_expanded: u64,
    /// Repair searches that the safe-interval search answered (a path that collides with
    /// nobody), and the safe intervals it expanded over all repair searches (not in
    /// `repair_ll_expanded`, whose unit is a space-time state).
    #[serde(default)]
    pub repair_safe: u64,
    #[serde(default)]
    pub repair_safe_expanded: u64,
}

/// The improvement after the search (the `improve` crate): `soc` is the improved SOC.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct ImproveFigures {
    /// The search's SOC.
    pub soc_before: u64,
    /// Replanning attempts, and how many lowered the SOC.
    pub tried: u64,
    pub kept: u64,
    /// Expansions of the replanning searches (not in `ll_expanded`, the search's).
    #[serde(default)]
    pub expanded: u64,
    /// Attempts that came out cheaper but whose new paths collided with those of a group
    /// committed before them in the same parallel round (they keep their old paths).
    #[serde(default)]
    pub clashed: u64,
    /// Groups replanned at the same cost and committed (sideways moves: the plan changes,
    /// its SOC does not).
    #[serde(default)]
    pub moved: u64,
    /// The threads it ran on (1 also when the OS refused more; 0 in figures from before
    /// this field).
    #[serde(default)]
    pub threads: u64,
    /// Whether the distance tables came from the search ([`Solver::take_handoff`])
    /// instead of being built again within the improvement's time.
    #[serde(default)]
    pub reused_tables: bool,
    /// The agents' start-goal distances summed: no plan's SOC is lower, so `soc /
    /// sum_dist` bounds how far from optimal the improved plan is (0 in figures from
    /// before this field).
    #[serde(default)]
    pub sum_dist: u64,
    /// Per neighbourhood generator of the adaptive choice (empty with the coin toss):
    /// its groups and what they removed; first, when it tried anything, the pass over
    /// the agents held at their goals (`held-at-goal`).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub generators: Vec<GeneratorFigures>,
    /// The plan's SOC over time: `(ms since the solve began, SOC)`, the search's plan
    /// first, then a point at most every [`TRACE_EVERY_MS`] while the SOC falls, and the
    /// last. The times depend on the clock (and so on the machine's load).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub trace: Vec<(u64, u64)>,
}

/// The spacing of the points of [`ImproveFigures::trace`], milliseconds.
pub const TRACE_EVERY_MS: u64 = 100;

/// One neighbourhood generator's groups in an improvement ([`ImproveFigures::generators`]).
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct GeneratorFigures {
    pub name: String,
    /// Groups it made, how many were kept, and the SOC they removed.
    pub tried: u64,
    pub kept: u64,
    pub gain: u64,
}

/// The solver `auto` picked: `solver` names it as `--algo` does.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct AutoChoice {
    pub solver: String,
    pub threads: usize,
    /// The measurement that decided it, in words.
    pub reason: String,
}

fn is_zero(n: &u64) -> bool {
    *n == 0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn phase_times_read_and_write_as_the_map_they_were() {
        let t = PhaseTimes { distances: Some(1.5), root: Some(2.0), ..PhaseTimes::default() };
        assert_eq!(serde_json::to_string(&t).unwrap(), r#"{"distances":1.5,"root":2.0}"#);
        let old = r#"{"bypass":1.0,"bypass_accept":0.5,"counting":2.0,"distances":3.0,"improve":4.0,"root":5.0}"#;
        let back: PhaseTimes = serde_json::from_str(old).unwrap();
        assert_eq!(serde_json::to_string(&back).unwrap(), old);
        assert_eq!(serde_json::from_str::<PhaseTimes>("{}").unwrap(), PhaseTimes::default());
    }
}

//! `--algo auto`: measure the instance before the search and pick the solver for it, as
//! the paper's "targeted" parallelization asks: DP-ECBS where a few agents interact
//! strongly (its threads explore different branches of a deep tree), PB-ECBS where many
//! agents interact weakly (its threads share the bypass and the conflict counting of wide
//! nodes). The rule and the sweep it comes from are in `docs/auto.md`.

use crate::spec::{Algo, SolverSpec};
use mapf_core::{AutoChoice, Budget, Handoff, Instance, SolveReport, Solver};

/// From this many agents on, an instance is large...
pub const LARGE_AGENTS: usize = 500;
/// ...when its agents cover less than this share of the free cells, or its map has at
/// least [`LARGE_MAP_CELLS`] free cells (otherwise it is dense, however many agents it
/// has).
pub const SPARSE_DENSITY: f64 = 0.15;
/// From this many free cells on, a map is large: many agents on it are PB-ECBS's
/// instance at any density (the 6000-agent warehouse covers 15.5% of its cells).
pub const LARGE_MAP_CELLS: usize = 10_000;

/// What `auto` measures, in O(cells + agents).
#[derive(Clone, Debug, PartialEq)]
pub struct Features {
    pub agents: usize,
    pub free_cells: usize,
    /// Agents per free cell.
    pub density: f64,
}

impl Features {
    pub fn of(instance: &Instance) -> Features {
        let agents = instance.num_agents();
        let free_cells = instance.grid.num_cells();
        Features { agents, free_cells, density: agents as f64 / free_cells.max(1) as f64 }
    }
}

/// A solver picked for an instance.
#[derive(Clone, Debug, PartialEq)]
pub struct Pick {
    /// [`Algo::Ecbs`], [`Algo::DpEcbs`] (its default rule, the portfolio) or
    /// [`Algo::PbEcbs`].
    pub algo: Algo,
    pub threads: usize,
    pub reason: String,
}

/// The rule: PB-ECBS for many agents at low density or on a large map, else DP-ECBS's
/// portfolio, which on one thread is serial ECBS itself.
pub fn pick(f: &Features, threads: usize) -> Pick {
    let (n, d, cells) = (f.agents, f.density, f.free_cells);
    if n >= LARGE_AGENTS && d < SPARSE_DENSITY {
        let reason = format!(
            "{n} agents (>= {LARGE_AGENTS}) on {cells} free cells, density {d:.3} < {SPARSE_DENSITY}: many weakly \
             interacting agents"
        );
        return Pick { algo: Algo::PbEcbs, threads, reason };
    }
    if n >= LARGE_AGENTS && cells >= LARGE_MAP_CELLS {
        let reason = format!(
            "{n} agents (>= {LARGE_AGENTS}) on {cells} free cells (>= {LARGE_MAP_CELLS}), density {d:.3}: many \
             agents on a large map"
        );
        return Pick { algo: Algo::PbEcbs, threads, reason };
    }
    let why = if n < LARGE_AGENTS {
        format!("{n} agents (< {LARGE_AGENTS})")
    } else {
        format!("density {d:.3} (>= {SPARSE_DENSITY}) with {n} agents on {cells} free cells (< {LARGE_MAP_CELLS})")
    };
    if threads == 1 {
        return Pick { algo: Algo::Ecbs, threads, reason: format!("{why} on one thread") };
    }
    Pick { algo: Algo::DpEcbs, threads, reason: format!("{why}: few strongly interacting agents") }
}

/// The `auto` solver: picks per instance, then runs the pick with the specification's
/// other options (the ones every solver takes).
pub struct Auto {
    spec: SolverSpec,
    keep: bool,
    last: Option<Box<dyn Solver>>,
}

impl Auto {
    pub fn new(spec: SolverSpec) -> Auto {
        Auto { spec, keep: false, last: None }
    }
}

impl std::fmt::Debug for Auto {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let last = self.last.as_ref().map(|s| s.name());
        f.debug_struct("Auto").field("spec", &self.spec).field("keep", &self.keep).field("last", &last).finish()
    }
}

impl Solver for Auto {
    fn name(&self) -> String {
        Algo::Auto.name().to_string()
    }

    fn solve(&mut self, instance: &Instance, budget: &Budget) -> SolveReport {
        let p = pick(&Features::of(instance), self.spec.threads());
        let mut inner = self.spec.search(p.algo, p.threads);
        inner.keep_handoff(self.keep);
        let mut report = inner.solve(instance, budget);
        report.stats.auto =
            Some(AutoChoice { solver: p.algo.name().to_string(), threads: p.threads, reason: p.reason });
        self.last = Some(inner);
        report
    }

    fn keep_handoff(&mut self, keep: bool) {
        self.keep = keep;
        if let Some(last) = &mut self.last {
            last.keep_handoff(keep);
        }
    }

    fn take_handoff(&mut self) -> Option<Handoff> {
        self.last.as_mut()?.take_handoff()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mapf_core::{Grid, validate};
    use std::sync::Arc;

    fn features(agents: usize, free_cells: usize) -> Features {
        Features { agents, free_cells, density: agents as f64 / free_cells as f64 }
    }

    #[test]
    fn the_rule_sends_large_sparse_instances_to_pb_and_the_rest_to_dp() {
        // warehouse-20-40-10-2-2 has 38,756 free cells, random-32-32-20 819
        assert_eq!(pick(&features(4000, 38_756), 2).algo, Algo::PbEcbs);
        assert_eq!(pick(&features(1000, 38_756), 2).algo, Algo::PbEcbs);
        assert_eq!(pick(&features(4000, 38_756), 1).algo, Algo::PbEcbs);
        assert_eq!(pick(&features(300, 819), 2).algo, Algo::DpEcbs);
        assert_eq!(pick(&features(300, 819), 1).algo, Algo::Ecbs);
        // many agents, but dense: the 60x60 corner rearrangement
        assert_eq!(pick(&features(1000, 3600), 2).algo, Algo::DpEcbs);
        let p = pick(&features(1000, 3600), 2);
        assert!(p.reason.contains("density 0.278"), "{}", p.reason);
        assert_eq!(p.threads, 2);
        // many agents at any density on a large map: the warehouse at 6000-10,000 agents
        for n in [6000, 8000, 10_000] {
            let p = pick(&features(n, 38_756), 2);
            assert_eq!(p.algo, Algo::PbEcbs, "{n}: {}", p.reason);
            assert!(p.reason.contains("large map"), "{}", p.reason);
        }
        // the edges of each part of the rule
        assert_eq!(pick(&features(499, 38_756), 2).algo, Algo::DpEcbs);
        assert_eq!(pick(&features(2000, LARGE_MAP_CELLS), 2).algo, Algo::PbEcbs);
        assert_eq!(pick(&features(2000, LARGE_MAP_CELLS - 1), 2).algo, Algo::DpEcbs);
    }

    #[test]
    fn auto_reports_its_pick_and_solves() {
        let grid = Arc::new(Grid::from_ascii("....\n....\n...."));
        let inst = Instance::from_coords("3x4", "3x4.map", grid, &[(0, 0), (3, 2)], &[(3, 2), (0, 0)]).unwrap();
        let spec = SolverSpec { threads: Some(2), ..SolverSpec::default() };
        let mut solver = spec.build().unwrap();
        let report = solver.solve(&inst, &Budget::unlimited().with_expansions(1000));
        let solution = report.outcome.solution().expect("solved");
        validate::check(&inst, solution).unwrap();
        let choice = report.stats.auto.expect("auto says what it picked");
        assert_eq!((choice.solver.as_str(), choice.threads), ("dp-ecbs", 2));
        assert!(choice.reason.contains("2 agents"), "{}", choice.reason);
        assert_eq!(report.stats.solver, "dp-ecbs");
    }

    /// The improvement after `auto` reuses the distance tables of the solver it picked.
    #[test]
    fn auto_hands_its_picks_tables_to_the_improvement() {
        let grid = Arc::new(Grid::from_ascii("....\n....\n...."));
        let inst = Instance::from_coords("3x4", "3x4.map", grid, &[(0, 0), (3, 2)], &[(3, 2), (0, 0)]).unwrap();
        for threads in [1, 2] {
            let spec = SolverSpec { threads: Some(threads), improve: 0.2, ..SolverSpec::default() };
            let report = spec.build().unwrap().solve(&inst, &Budget::unlimited().with_expansions(1000));
            validate::check(&inst, report.outcome.solution().expect("solved")).unwrap();
            assert!(report.stats.auto.is_some(), "{threads} threads");
            let improve = report.stats.improve.expect("the improvement ran");
            assert!(improve.reused_tables, "{threads} threads: the tables were built again");
        }
    }
}

//! Fuzz target: the MovingAI `.scen` parser and the scenario-to-instance checks
//! (docs/design.md section 1: map matched by basename, sizes, endpoints on free cells, no
//! shared starts or goals, K no larger than the scenario).
//!
//! Any text either fails with an error whose line lies inside the text, or parses to
//! entries in file order; every K from 0 to one past the scenario then either makes an
//! instance whose endpoints are exactly the first K entries', or a typed error. Nothing
//! may panic.
#![no_main]

use libfuzzer_sys::fuzz_target;
use mapf_core::Grid;
use mapf_core::movingai::{LoadError, instance_from_scenario, parse_scen};
use std::path::Path;
use std::sync::Arc;

/// The map every scenario is loaded against: `m.map`, 4x3, two obstacles.
const MAP: &str = "....\n.@..\n..@.";

fuzz_target!(|data: &[u8]| {
    let text = String::from_utf8_lossy(data);
    let lines = text.split('\n').count();
    let scen = match parse_scen(&text) {
        Ok(s) => s,
        Err(e) => {
            assert!(e.line <= lines, "error on line {} of a {lines}-line text: {e}", e.line);
            let _ = e.with_file("fuzz.scen").to_string();
            return;
        }
    };
    let mut last = 0;
    for e in &scen.entries {
        assert!(e.line > last && e.line <= lines, "entry line {} after {last}", e.line);
        last = e.line;
        assert!(e.optlen.is_finite() && e.optlen >= 0.0);
    }
    let grid = Arc::new(Grid::from_ascii(MAP));
    for k in 0..=scen.len() + 1 {
        match instance_from_scenario(grid.clone(), "m.map", &scen, Path::new("f.scen"), k) {
            Ok(inst) => {
                assert!(k >= 1 && k <= scen.len());
                assert_eq!(inst.num_agents(), k);
                for (a, e) in scen.entries[..k].iter().enumerate() {
                    assert_eq!(grid.coords(inst.starts[a]), e.start);
                    assert_eq!(grid.coords(inst.goals[a]), e.goal);
                }
            }
            Err(e) => {
                let line = match &e {
                    LoadError::Parse(p) => p.line,
                    LoadError::MapMismatch { line, .. }
                    | LoadError::SizeMismatch { line, .. }
                    | LoadError::Instance { line, .. } => *line,
                };
                assert!(line == 0 || scen.entries.iter().any(|x| x.line == line), "{e}");
                let _ = e.to_string();
            }
        }
    }
});

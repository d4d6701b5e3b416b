//! Where `solve` and `validate` get their instance: a MovingAI map and scenario
//! (docs/design.md section 1), a scenario whose map is found in the MovingAI layout, or the
//! built-in default instance of `mapf_core::generate` when no file is given.

use crate::exit::{CliResult, Failure, WithCode};
use mapf_core::movingai::{self, Scenario};
use mapf_core::{Instance, generate};
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// An instance and the files it came from (none for the built-in one).
#[derive(Debug)]
pub struct Loaded {
    pub instance: Instance,
    pub map: Option<PathBuf>,
    pub scen: Option<PathBuf>,
}

impl Loaded {
    pub fn is_builtin(&self) -> bool {
        self.map.is_none()
    }
}

/// The instance of the first `agents` agents (all of them when `None`) of `scen` on
/// `map`. Without `map`, the scenario's map field names the map (see [`find_map`]);
/// without either, the built-in default instance. A map without a scenario is an error.
pub fn load(map: Option<&Path>, scen: Option<&Path>, agents: Option<usize>) -> CliResult<Loaded> {
    let Some(scen_path) = scen else {
        if let Some(map) = map {
            return Err(Failure::input(format!(
                "--map {} needs a scenario (--scen FILE); `mapf gen on-map --map {}` writes one with \
                 random starts and goals",
                map.display(),
                map.display()
            )));
        }
        let builtin = generate::default_instance();
        let instance = match agents {
            Some(k) if k > builtin.num_agents() => {
                return Err(Failure::input(format!(
                    "{k} agents requested but the built-in default instance has only {} agents",
                    builtin.num_agents()
                )));
            }
            Some(k) => builtin.truncated(k).bad_input()?,
            None => builtin,
        };
        return Ok(Loaded { instance, map: None, scen: None });
    };
    let scenario = movingai::read_scen(scen_path).bad_input()?;
    let map_path = match map {
        Some(m) => m.to_path_buf(),
        None => find_map(scen_path, &scenario)?,
    };
    let grid = Arc::new(movingai::read_map(&map_path).bad_input()?);
    let map_file =
        map_path.file_name().map_or_else(|| map_path.display().to_string(), |n| n.to_string_lossy().into_owned());
    let k = agents.unwrap_or(scenario.len());
    let instance = movingai::instance_from_scenario(grid, &map_file, &scenario, scen_path, k).bad_input()?;
    Ok(Loaded { instance, map: Some(map_path), scen: Some(scen_path.to_path_buf()) })
}

/// The map a scenario names, looked up as MovingAI lays files out: the map field as
/// written (if absolute), then relative to the scenario's folder, then its basename in
/// that folder, then in the `maps/` folder beside it (`maps/` and `scens/` siblings).
pub fn find_map(scen_path: &Path, scenario: &Scenario) -> CliResult<PathBuf> {
    let Some(first) = scenario.entries.first() else {
        return Err(Failure::input(format!(
            "{}: the scenario has no agents, so it names no map; give the map with --map",
            scen_path.display()
        )));
    };
    let dir = match scen_path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let name = first.map_basename();
    let mut candidates = Vec::new();
    let field = Path::new(&first.map);
    if field.is_absolute() {
        candidates.push(field.to_path_buf());
    }
    for c in [dir.join(field), dir.join(name), dir.join("..").join("maps").join(name)] {
        if !candidates.contains(&c) {
            candidates.push(c);
        }
    }
    if let Some(found) = candidates.iter().find(|c| c.is_file()) {
        return Ok(found.clone());
    }
    let tried: Vec<String> = candidates.iter().map(|c| c.display().to_string()).collect();
    Err(Failure::input(format!(
        "{}:{}: the scenario's map '{}' was not found (tried {}); give the map with --map",
        scen_path.display(),
        first.line,
        first.map,
        tried.join(", ")
    )))
}

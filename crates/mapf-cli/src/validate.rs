//! `mapf validate`: checks a LaCAM-format solution file, ours or another solver's,
//! against its instance with the independent validator (docs/design.md section 1): the
//! rules, the starts, goals and agent count, and the `soc=` / `makespan=` it claims.
#![allow(clippy::print_stdout, reason = "the report is the command's output")]

use crate::exit::{CliResult, Code, Failure, WithCode};
use crate::load;
use clap::Args;
use mapf_core::InstanceError;
use mapf_core::dist::{DistTable, UNREACHABLE};
use mapf_core::movingai::LoadError;
use mapf_core::solution_file::{self, Mismatch};
use mapf_core::validate::{ViolationKind, validate};
use std::path::PathBuf;

/// How many violations the report lists one by one.
const SHOWN: usize = 50;

#[derive(Args, Debug)]
pub struct ValidateArgs {
    /// MovingAI .map file (default: the scenario's map, found beside it or in ../maps)
    #[arg(short = 'm', long, value_name = "FILE")]
    pub map: Option<PathBuf>,

    /// MovingAI .scen file. Without --map and --scen the solution is read as a plan for
    /// the built-in default instance
    #[arg(short = 'a', visible_short_alias = 'i', long, value_name = "FILE")]
    pub scen: Option<PathBuf>,

    /// The solution file (LaCAM / mapf-visualizer format)
    #[arg(long, visible_alias = "sol", value_name = "FILE")]
    pub solution: PathBuf,

    /// Number of agents of the instance [default: the file's agents=]
    #[arg(short = 'k', visible_short_alias = 'N', long, value_name = "K", allow_negative_numbers = true,
          value_parser = mapf_solvers::parse::count)]
    pub agents: Option<usize>,
}

pub fn run(args: &ValidateArgs) -> CliResult<Code> {
    let file = solution_file::read(&args.solution).bad_input()?;
    let k = args.agents.unwrap_or(file.agents);
    if k == 0 {
        return Err(Failure::input(format!("{}: agents=0: there is nothing to check", args.solution.display())));
    }
    let loaded = load::load(args.map.as_deref(), args.scen.as_deref(), Some(k)).map_err(|mut f| {
        // K came from the file: say so, or "3 agents requested" names no one who asked.
        // (With neither file, the agent count is the only thing loading the built-in
        // instance can fail on.)
        let builtin = args.map.is_none() && args.scen.is_none();
        let too_many = builtin
            || matches!(
                f.error.downcast_ref::<LoadError>(),
                Some(LoadError::Instance { error: InstanceError::TooManyAgents { .. }, .. })
            );
        if args.agents.is_none() && too_many {
            f.error =
                f.error.context(format!("{}: agents={k} (-k checks the first K agents)", args.solution.display()));
        }
        f
    })?;
    let instance = &loaded.instance;
    let shown = args.solution.display();
    println!("checking {shown} against {}", instance.name);

    let mut problems = 0usize;
    for m in file.check_against(instance) {
        match m {
            // Renamed map files are common; the map's content is what the rules check.
            Mismatch::MapFile { .. } => println!("warning: {m}"),
            _ => {
                println!("mismatch: {m}");
                problems += 1;
            }
        }
    }
    if !file.solved && file.steps.is_empty() {
        println!("invalid: the file says solved=0 and holds no solution");
        return Ok(Code::Invalid);
    }
    let solution = match file.to_solution(&instance.grid) {
        Ok(s) => s,
        Err(e) => {
            println!("{}", e.with_file(&args.solution));
            println!("invalid: the solution's steps do not fit the map");
            return Ok(Code::Invalid);
        }
    };
    let violations = validate(instance, &solution);
    for v in violations.iter().take(SHOWN) {
        // The line of the timestep the violation happens at (the count is about no line).
        match file.source.step(v.time()).filter(|_| v.kind() != ViolationKind::WrongAgentCount) {
            Some(line) => println!("violation: {shown}:{line}: {v}"),
            None => println!("violation: {v}"),
        }
    }
    if violations.len() > SHOWN {
        println!("violation: ... and {} more", violations.len() - SHOWN);
    }
    problems += violations.len();

    let soc = solution.soc(&instance.goals);
    let makespan = solution.makespan(&instance.goals);
    for (key, claimed, computed) in [("soc", file.soc, soc), ("makespan", file.makespan, makespan)] {
        if let (Some(c), Some(v)) = (claimed, computed)
            && c != v
        {
            println!("mismatch: the file says {key}={c} but the paths give {v}");
            problems += 1;
        }
    }
    // (a bound for all the file's agents says nothing about the first K of them)
    if let Some(lb) = file.soc_lb.filter(|_| k == file.agents) {
        let at = file.source.key("soc_lb").map_or(String::new(), |line| format!("{shown}:{line}: "));
        match soc {
            Some(soc) if lb > soc => {
                println!(
                    "mismatch: {at}soc_lb={lb} but the plan's SOC is {soc}: no lower bound exceeds a solution's cost"
                );
                problems += 1;
            }
            _ => {
                let distances = sum_of_distances(instance);
                if lb < distances {
                    println!(
                        "warning: {at}soc_lb={lb} is below the sum of the agents' shortest distances, {distances}, \
                         a bound any checker can compute"
                    );
                }
            }
        }
    }
    if !file.solved {
        println!("warning: the file says solved=0 but holds a solution");
    }
    let soc_text = soc.map_or("-".to_string(), |v| v.to_string());
    let lb_text = file.soc_lb.map_or(String::new(), |lb| format!(", soc_lb={lb} in the file"));
    let counts = format!(
        "{} agents, {} timesteps, SOC {soc_text}, makespan {}{lb_text}",
        solution.paths.len(),
        file.steps.len(),
        makespan.map_or("-".to_string(), |v| v.to_string()),
    );
    if problems == 0 {
        println!("valid: {counts}");
        Ok(Code::Ok)
    } else {
        println!("invalid: {problems} problem{}: {counts}", if problems == 1 { "" } else { "s" });
        Ok(Code::Invalid)
    }
}

/// The sum of the agents' shortest start-goal distances: a lower bound on any plan's SOC
/// (an agent that cannot reach its goal adds nothing; its plan is invalid anyway).
fn sum_of_distances(instance: &mapf_core::Instance) -> u64 {
    // one table at a time: a table per goal held at once would be the search's memory
    let distance = |(&start, &goal)| DistTable::bfs(&instance.grid, goal).get(start);
    let reachable = instance.starts.iter().zip(&instance.goals).map(distance).filter(|&d| d != UNREACHABLE);
    reachable.map(u64::from).sum()
}

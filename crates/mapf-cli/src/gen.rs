//! `mapf gen`: writes seeded instances (docs/design.md section 1 and docs/sweeps.md) as MovingAI `.map`
//! and `.scen` files: a random map, random starts and goals on an existing map's largest
//! component, the paper's 60x60 corner rearrangement, and the built-in default instance.
#![allow(clippy::print_stdout, reason = "the written paths are the command's output")]

use crate::exit::{CliResult, Code, Failure, WithCode};
use crate::solve::write_file;
use anyhow::Context;
use clap::{Args, Subcommand};
use mapf_core::movingai::{self, write_map, write_scen};
use mapf_core::{Grid, Instance, generate};
use mapf_solvers::parse::count as parse_count;
use std::path::{Path, PathBuf};
use std::sync::Arc;

#[derive(Args, Debug)]
pub struct GenArgs {
    #[command(subcommand)]
    pub kind: Kind,
}

#[derive(Subcommand, Debug)]
pub enum Kind {
    /// A random map with uniformly placed obstacles, and agents on its largest component
    RandomMap {
        /// Map width (columns)
        #[arg(long, value_name = "W")]
        width: u32,
        /// Map height (rows)
        #[arg(long, value_name = "H")]
        height: u32,
        /// Fraction of blocked cells, in [0, 1)
        #[arg(long, value_name = "RATIO", default_value_t = 0.2)]
        obstacles: f64,
        #[command(flatten)]
        agents: AgentArgs,
        #[command(flatten)]
        out: OutArgs,
    },
    /// Random starts and goals on the largest component of an existing map (writes only
    /// the .scen; solve it with --map MAP)
    OnMap {
        /// The MovingAI .map file
        #[arg(short = 'm', long, value_name = "FILE")]
        map: PathBuf,
        #[command(flatten)]
        agents: AgentArgs,
        #[command(flatten)]
        out: OutArgs,
    },
    /// The 60x60 empty map with every start and goal in the lower-left square (half full)
    Corner {
        #[command(flatten)]
        agents: AgentArgs,
        #[command(flatten)]
        out: OutArgs,
    },
    /// The built-in default instance that `mapf solve` uses without --map
    Default {
        #[command(flatten)]
        out: OutArgs,
    },
}

#[derive(Args, Debug)]
pub struct AgentArgs {
    /// Number of agents
    #[arg(short = 'k', visible_short_alias = 'N', long, value_name = "K", allow_negative_numbers = true,
          value_parser = parse_count)]
    pub agents: usize,
    /// Seed of the generator (ChaCha8)
    #[arg(short = 's', long, default_value_t = 0)]
    pub seed: u64,
}

#[derive(Args, Debug)]
pub struct OutArgs {
    /// Folder to write into (created if missing)
    #[arg(long, value_name = "DIR", default_value = ".")]
    pub out_dir: PathBuf,
    /// File stem of the written files [default: made from the parameters]
    #[arg(long)]
    pub name: Option<String>,
}

pub fn run(args: &GenArgs) -> CliResult<Code> {
    match &args.kind {
        Kind::RandomMap { width, height, obstacles, agents, out } => {
            let grid = generate::random_map(*width, *height, *obstacles, agents.seed).bad_input()?;
            let pct = (obstacles * 100.0).round();
            let name = out.name_or(format!("random-{width}-{height}-{pct}-seed{}-{}", agents.seed, agents.agents));
            let map_name = format!("{name}.map");
            let inst = generate::random_instance(Arc::new(grid), &map_name, agents.agents, agents.seed).bad_input()?;
            write_both(out, &name, &inst)
        }
        Kind::OnMap { map, agents, out } => {
            let grid = Arc::new(movingai::read_map(map).bad_input()?);
            let map_name = movingai::basename(&map.to_string_lossy()).to_string();
            let stem = Path::new(&map_name).file_stem().map_or(String::new(), |s| s.to_string_lossy().into_owned());
            let name = out.name_or(format!("{stem}-seed{}-{}", agents.seed, agents.agents));
            check_name(&name)?;
            if map_name.contains(['\t', '\n', '\r']) {
                return Err(Failure::input(format!(
                    "{}: a map name with tabs or line breaks breaks a .scen",
                    map.display()
                )));
            }
            let inst = generate::random_instance(grid, &map_name, agents.agents, agents.seed).bad_input()?;
            let dir = out.dir()?;
            let scen = dir.join(format!("{name}.scen"));
            write_file(&scen, &write_scen(&map_name, &inst.grid, &inst.starts, &inst.goals))?;
            println!("{}", scen.display());
            Ok(Code::Ok)
        }
        Kind::Corner { agents, out } => {
            let mut inst = generate::corner_instance(agents.agents, agents.seed).bad_input()?;
            let name = out.name_or(format!("corner-60-60-seed{}-{}", agents.seed, agents.agents));
            inst.map_file = format!("{name}.map");
            write_both(out, &name, &inst)
        }
        Kind::Default { out } => {
            let name = out.name_or("default".to_string());
            write_both(out, &name, &generate::default_instance())
        }
    }
}

impl OutArgs {
    fn name_or(&self, default: String) -> String {
        self.name.clone().unwrap_or(default)
    }

    /// The output folder, created if missing.
    fn dir(&self) -> CliResult<&Path> {
        std::fs::create_dir_all(&self.out_dir)
            .with_context(|| format!("cannot create the folder {}", self.out_dir.display()))
            .bad_input()?;
        Ok(&self.out_dir)
    }
}

/// Writes `{name}.map` and `{name}.scen` (whose map field is `{name}.map`) and prints
/// both paths.
fn write_both(out: &OutArgs, name: &str, inst: &Instance) -> CliResult<Code> {
    check_name(name)?;
    let dir = out.dir()?;
    let map = dir.join(format!("{name}.map"));
    let scen = dir.join(format!("{name}.scen"));
    let grid: &Grid = &inst.grid;
    write_file(&map, &write_map(grid))?;
    write_file(&scen, &write_scen(&format!("{name}.map"), grid, &inst.starts, &inst.goals))?;
    println!("{}", map.display());
    println!("{}", scen.display());
    Ok(Code::Ok)
}

/// A name that makes one file in the output folder and one scenario field.
fn check_name(name: &str) -> CliResult<()> {
    if name.is_empty() || name.contains(['/', '\\', '\t', '\n', '\r']) {
        return Err(Failure::input(format!(
            "--name {name:?}: a name must be a non-empty file stem without slashes, tabs or line breaks"
        )));
    }
    Ok(())
}

//! `mapf render`: a solution file drawn for people (docs/render.md). An `.html` output
//! is one self-contained page that plays the plan on a canvas (`page`, with the data
//! packed by `pack`); a `.png` or `.svg` output is a still picture of chosen timesteps
//! with the agents' paths ahead as trails (`still`). Both read the plan and its
//! violations the same way (`plan`), so an invalid plan is drawn too, its violations
//! marked.

mod pack;
mod page;
mod plan;
mod still;

use crate::exit::{CliResult, Code, Failure, WithCode};
use crate::validate::ValidateArgs;
use anyhow::Context;
use clap::Args;
use std::path::{Path, PathBuf};

#[derive(Args, Debug)]
pub struct RenderArgs {
    /// The instance and the solution, as `mapf validate` takes them; with --map alone,
    /// the instance is the solution file's starts= and goals= (or its first and last
    /// timesteps), and -k draws the first K agents
    #[command(flatten)]
    pub input: ValidateArgs,

    /// The output: .html (the page that plays the plan), .png or .svg (a still picture)
    #[arg(short = 'o', long, value_name = "FILE")]
    pub output: PathBuf,

    /// The timesteps a .png or .svg shows, one panel each, side by side [default: 0]
    #[arg(long, value_name = "T", value_delimiter = ',', num_args = 1.., allow_negative_numbers = true,
          value_parser = mapf_solvers::parse::count_or_zero)]
    pub at: Vec<u64>,

    /// Pixels a map cell takes in a .png or .svg [default: fits the picture in about
    /// 1600 x 1000 pixels]
    #[arg(long, value_name = "PX", value_parser = clap::value_parser!(u32).range(1..=64))]
    pub cell: Option<u32>,
}

/// What `-o` asks for, by its extension.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
enum Output {
    Page,
    Png,
    Svg,
}

impl Output {
    fn of(path: &Path) -> CliResult<Output> {
        let ext = path.extension().map(|e| e.to_string_lossy().to_ascii_lowercase());
        match ext.as_deref() {
            Some("html" | "htm") => Ok(Output::Page),
            Some("png") => Ok(Output::Png),
            Some("svg") => Ok(Output::Svg),
            Some(other) => Err(Failure::input(format!(
                "{}: unknown output type '.{other}' (expected .html, .png or .svg)",
                path.display()
            ))),
            None => {
                Err(Failure::input(format!("{}: the output needs an extension: .html, .png or .svg", path.display())))
            }
        }
    }
}

pub fn run(args: &RenderArgs) -> CliResult<Code> {
    let output = Output::of(&args.output)?;
    if output == Output::Page && (!args.at.is_empty() || args.cell.is_some()) {
        let flag = if args.at.is_empty() { "--cell" } else { "--at" };
        return Err(Failure::input(format!(
            "{flag} is for .png and .svg pictures; the page {} shows every timestep at any zoom",
            args.output.display()
        )));
    }
    let plan = plan::Plan::load(&args.input)?;
    let wrote = match output {
        Output::Page => {
            let html = page::html(&plan);
            crate::solve::write_file(&args.output, &html)?;
            format!("{} bytes", html.len())
        }
        Output::Png | Output::Svg => {
            let times: Vec<usize> = if args.at.is_empty() {
                vec![0]
            } else {
                args.at.iter().map(|&t| usize::try_from(t).unwrap_or(usize::MAX)).collect()
            };
            if let Some(&t) = times.iter().find(|&&t| t > plan.last_step()) {
                return Err(Failure::input(format!(
                    "--at {t}: {} has timesteps 0 to {} only",
                    args.input.solution.display(),
                    plan.last_step()
                )));
            }
            let picture = still::Picture::new(&plan, &times, args.cell);
            let bytes = if output == Output::Png { picture.png() } else { picture.svg().map(String::into_bytes) }
                .map_err(|e| Failure::new(Code::Internal, e))?;
            write_bytes(&args.output, &bytes)?;
            format!("{} panel{}, {} px a cell", times.len(), if times.len() == 1 { "" } else { "s" }, picture.cell)
        }
    };
    #[allow(clippy::print_stdout, reason = "the summary is the command's output")]
    {
        let marks = plan.marks.len();
        let what = match marks {
            0 => "valid".to_string(),
            1 => "1 violation marked".to_string(),
            n => format!("{n} violations marked"),
        };
        println!(
            "wrote {} ({wrote}): {} agents, {} timesteps, {what}",
            args.output.display(),
            plan.agents(),
            plan.steps.len()
        );
    }
    Ok(Code::Ok)
}

/// Writes `bytes` to `path` whole or not at all, as `solve::write_file` does text.
fn write_bytes(path: &Path, bytes: &[u8]) -> CliResult<()> {
    let temp = crate::solve::temp_beside(path);
    let written = std::fs::write(&temp, bytes).and_then(|()| std::fs::rename(&temp, path));
    if written.is_err() {
        let _ = std::fs::remove_file(&temp);
    }
    written.with_context(|| format!("cannot write {}", path.display())).bad_input()
}

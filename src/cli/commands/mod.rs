//! Command drivers.

pub mod check;
pub mod compare;
pub mod figures;
pub mod identify;
pub mod live;
pub mod paper_figures;
pub mod perf;
pub mod report;
pub mod run;
pub mod scene;
pub mod sweep;
pub mod tf;
pub mod view;

use super::args::{Cli, Command, SceneArgs, SceneCommand};
use super::exit::BadInput;
use crate::scene::{SceneParams, SceneSource, load_scene};

/// Run the parsed command.
pub fn dispatch(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Run(a) => run::command(a),
        Command::Identify(a) => identify::command(a),
        Command::Tf(a) => tf::command(a),
        Command::Perf(a) => perf::command(a),
        Command::Check(a) => check::command(a),
        Command::Sweep(a) => sweep::command(a),
        Command::Compare(a) => compare::command(a),
        Command::View(a) => view::command(a),
        Command::Report(a) => report::command(a),
        Command::Scene { action } => match action {
            SceneCommand::Show {
                scene,
                specimen,
                sets,
                json,
            } => scene::show(scene.as_deref().unwrap_or("jhu"), &specimen, &sets, json),
        },
    }
}

/// Split `KEY=VALUE` overrides.
pub fn parse_sets(sets: &[String]) -> Result<Vec<(String, String)>, BadInput> {
    sets.iter()
        .map(|s| {
            s.split_once('=')
                .map(|(k, v)| (k.trim().to_string(), v.trim().to_string()))
                .ok_or_else(|| BadInput(format!("--set {s}: expected KEY=VALUE")))
        })
        .collect()
}

/// A comma-separated list (`attc,dfcs`), blanks dropped.
pub fn split_list(s: &str) -> Vec<String> {
    s.split(',')
        .map(str::trim)
        .filter(|x| !x.is_empty())
        .map(String::from)
        .collect()
}

/// Resolve the scene arguments.
pub fn resolve_scene(a: &SceneArgs) -> anyhow::Result<(SceneParams, SceneSource)> {
    let sets = parse_sets(&a.sets)?;
    Ok(load_scene(&a.scene, &a.specimen, &sets)?)
}

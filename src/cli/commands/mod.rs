//! Command drivers.

pub mod check;
pub mod cluster;
pub mod compare;
pub mod ensemble;
pub mod figures;
pub mod identify;
pub mod iterate;
pub mod live;
pub mod paper_figures;
pub mod perf;
pub mod perf_all_in;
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
        Command::Iterate(a) => iterate::command(a),
        Command::Ensemble(a) => ensemble::command(a),
        Command::Task(a) => cluster::task(a),
        Command::Collect(a) => cluster::collect(a),
        Command::Cache { action } => cache(action),
        Command::Scene { action } => match action {
            SceneCommand::Show {
                scene,
                scene_flag,
                specimen,
                sets,
                json,
            } => scene::show(
                scene.or(scene_flag).as_deref().unwrap_or("jhu"),
                &specimen,
                &sets,
                json,
            ),
        },
    }
}

/// `bench cache show|clear`.
fn cache(action: super::args::CacheCommand) -> anyhow::Result<()> {
    let Some(dir) = crate::lab::default_cache_dir() else {
        return Err(BadInput(
            "no cache folder: set SHAKEBENCH_CACHE_DIR, XDG_CACHE_HOME or HOME".into(),
        )
        .into());
    };
    match action {
        super::args::CacheCommand::Clear => {
            let n = crate::lab::clear_cache(&dir)?;
            println!(
                "removed {n} cached identification(s) from {}",
                dir.display()
            );
        }
        super::args::CacheCommand::Show => {
            println!("identification cache: {}", dir.display());
            let mut entries: Vec<_> = std::fs::read_dir(&dir)
                .map(|r| r.flatten().map(|e| e.path()).collect())
                .unwrap_or_default();
            entries.retain(|p: &std::path::PathBuf| {
                p.file_name()
                    .is_some_and(|n| n.to_string_lossy().starts_with("ident-"))
            });
            entries.sort();
            for e in &entries {
                let size = std::fs::metadata(e).map_or(0, |m| m.len());
                println!("  {} ({:.1} MB)", e.display(), size as f64 / 1e6);
            }
            println!(
                "{} entr{}",
                entries.len(),
                if entries.len() == 1 { "y" } else { "ies" }
            );
        }
    }
    Ok(())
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

/// Refuse an output file name that is a folder (`flag` names the option, `example` the
/// file to suggest), before any work: `identify --out DIR` used to identify for a
/// minute and then fail to create it, exit 1.
pub fn require_out_file(flag: &str, p: &std::path::Path, example: &str) -> Result<(), BadInput> {
    if p.is_dir() {
        return Err(BadInput(format!(
            "{flag} {}: is a directory; name the file (e.g. {})",
            p.display(),
            p.join(example).display()
        )));
    }
    Ok(())
}

/// Make the output folder `p` of `flag` (and its parents); a file of that name is bad
/// input (exit 2) naming what the folder is for, not "File exists (os error 17)".
pub fn make_out_dir(flag: &str, p: &std::path::Path, what: &str) -> anyhow::Result<()> {
    require_out_dir(flag, p, what)?;
    std::fs::create_dir_all(p).map_err(|e| anyhow::anyhow!("creating {}: {e}", p.display()))
}

/// The check of [`make_out_dir`] alone, for a command to make before it resolves its runs.
pub fn require_out_dir(flag: &str, p: &std::path::Path, what: &str) -> Result<(), BadInput> {
    if p.exists() && !p.is_dir() {
        return Err(BadInput(format!(
            "{flag} {}: is a file; name a folder for {what}",
            p.display()
        )));
    }
    Ok(())
}

/// A comma list with no name twice (`tf --controller attc,attc` is refused, as `compare`
/// and `sweep` refuse theirs).
pub fn split_unique(flag: &str, s: &str) -> Result<Vec<String>, BadInput> {
    let v = split_list(s);
    for (i, x) in v.iter().enumerate() {
        if v[..i].contains(x) {
            return Err(BadInput(format!("{flag} {s}: {x} is listed twice")));
        }
    }
    Ok(v)
}

/// Resolve the scene arguments.
pub fn resolve_scene(a: &SceneArgs) -> anyhow::Result<(SceneParams, SceneSource)> {
    let sets = parse_sets(&a.sets)?;
    Ok(load_scene(&a.scene, &a.specimen, &sets)?)
}

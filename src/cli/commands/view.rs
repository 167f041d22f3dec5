//! `bench view FILE.h5...`: replay stored runs into Rerun (spawned viewer, a running one,
//! or a `.rrd`), with the same entity paths and layout as a live run.

use super::live::{LaneSpec, Live, Target};
use crate::cli::args::ViewArgs;
use crate::cli::exit::BadInput;
use crate::io::read_run;
use crate::scene::SceneParams;

/// `bench view`.
pub fn command(a: ViewArgs) -> anyhow::Result<()> {
    if let Some(p) = replay(&a)? {
        println!("wrote {}", p.display());
    }
    Ok(())
}

/// Replay stored runs as `bench view` does, one lane per file; the `.rrd` written, if any.
pub fn replay(a: &ViewArgs) -> anyhow::Result<Option<std::path::PathBuf>> {
    let mut runs = Vec::new();
    for f in &a.files {
        let (data, info) = read_run(f).map_err(|e| BadInput(format!("{e}")))?;
        let scene: SceneParams = serde_json::from_str(&info.scene_json).map_err(|e| {
            BadInput(format!(
                "{}: scene_json attribute is not a scene: {e}",
                f.display()
            ))
        })?;
        runs.push((f.clone(), data, info, scene));
    }
    // Lane names: controller if unique, else specimen, else the file stem.
    let unique = |key: &dyn Fn(&crate::io::RunFileInfo) -> String| {
        let names: Vec<String> = runs.iter().map(|r| key(&r.2)).collect();
        let mut sorted = names.clone();
        sorted.sort();
        sorted.dedup();
        (sorted.len() == names.len()).then_some(names)
    };
    let names = unique(&|i| i.controller.clone())
        .or_else(|| unique(&|i| i.specimen.clone()))
        .unwrap_or_else(|| {
            runs.iter()
                .map(|r| {
                    r.0.file_stem()
                        .map(|s| s.to_string_lossy().replace(['.', ' '], "_"))
                        .unwrap_or_default()
                })
                .collect()
        });
    let target = match (&a.save, &a.connect) {
        (Some(_), Some(_)) => {
            return Err(BadInput("use one of --save and --connect".into()).into());
        }
        (Some(p), None) => Target::Save(p.clone()),
        (None, Some(u)) => Target::Connect(u.clone()),
        (None, None) => {
            if !super::live::viewer_on_path() {
                return Err(BadInput(
                    "no `rerun` viewer on PATH (pip install \"rerun-sdk==0.36.3\"); use --save FILE.rrd".into(),
                )
                .into());
            }
            if super::live::display_missing() {
                return Err(BadInput(super::live::no_display("--save", "--connect")).into());
            }
            Target::Spawn
        }
    };
    let lanes: Vec<LaneSpec> = runs
        .iter()
        .zip(&names)
        .map(|(r, n)| LaneSpec::from_scene(n, &r.3))
        .collect();
    let title = runs
        .first()
        .map(|r| format!("{} (stored)", r.2.record))
        .unwrap_or_default();
    let fs = runs.first().map_or(4096.0, |r| r.2.control_rate_hz);
    let view = super::live::ViewOpts::new(a.exaggeration, a.rerun_rate_hz, fs)?;
    let Some(mut live) = Live::open(&target, &title, &lanes, &view)? else {
        return Ok(None);
    };
    for (i, r) in runs.iter().enumerate() {
        live.push(i, &r.1, true);
    }
    live.finish()
}

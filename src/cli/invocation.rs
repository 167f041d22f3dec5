//! How a printed hint names this program, so that a user can paste the command as it is:
//! after the README's `cargo run --release -- run` the binary is `target/release/bench`,
//! and a `bench` on PATH may be missing or another build.

use std::path::{Path, PathBuf};

/// `bench` when PATH finds this very executable under that name; otherwise its path,
/// relative to the working folder when it lies inside it (quoted if it holds a space).
pub fn program() -> String {
    let canon = |p: &Path| p.canonicalize().ok();
    let Some(me) = std::env::current_exe().ok().and_then(|p| canon(&p)) else {
        return "bench".to_string();
    };
    let dirs: Vec<PathBuf> = std::env::var_os("PATH")
        .map(|p| std::env::split_paths(&p).collect())
        .unwrap_or_default();
    // The shell runs the first `bench` on PATH.
    let first = dirs.iter().find_map(|d| canon(&d.join("bench")));
    let cwd = std::env::current_dir().ok().and_then(|c| canon(&c));
    shown(&me, first.as_deref(), cwd.as_deref())
}

fn shown(me: &Path, first_on_path: Option<&Path>, cwd: Option<&Path>) -> String {
    if first_on_path == Some(me) {
        return "bench".to_string();
    }
    let text = match cwd.and_then(|c| me.strip_prefix(c).ok()) {
        Some(rel) => rel.display().to_string(),
        None => me.display().to_string(),
    };
    if text.contains(char::is_whitespace) {
        format!("'{text}'")
    } else {
        text
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Why: a hint must name the binary the user has: `bench` only when PATH runs this
    /// one, otherwise the path that does (after `cargo run`, none is on PATH).
    #[test]
    fn a_hint_names_the_binary_the_shell_would_run() {
        let me = Path::new("/work/shakebench/target/release/bench");
        let cwd = Some(Path::new("/work/shakebench"));
        assert_eq!(shown(me, Some(me), cwd), "bench");
        assert_eq!(shown(me, None, cwd), "target/release/bench");
        let other = Path::new("/root/.cargo/bin/bench");
        assert_eq!(shown(me, Some(other), cwd), "target/release/bench");
        assert_eq!(
            shown(me, None, Some(Path::new("/tmp"))),
            "/work/shakebench/target/release/bench"
        );
        let spaced = Path::new("/my work/target/release/bench");
        assert_eq!(shown(spaced, None, None), "'/my work/target/release/bench'");
    }
}

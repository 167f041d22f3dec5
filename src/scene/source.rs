//! Where a scene's values came from (file and line per key), for error messages.

use std::collections::BTreeMap;

/// Where each resolved key came from, for error messages: key → (file, line).
#[derive(Clone, Debug, Default)]
pub struct SceneSource {
    pub scene_file: String,
    pub specimen_file: String,
    pub origin: BTreeMap<String, (String, usize)>,
}

impl SceneSource {
    /// File and line where `key` was set (line 0 when unknown).
    pub fn locate(&self, key: &str) -> (String, usize) {
        self.origin
            .get(key)
            .cloned()
            .unwrap_or_else(|| (self.scene_file.clone(), 0))
    }
}

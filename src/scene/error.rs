use thiserror::Error;

/// Everything that can be wrong with a scene or specimen description.
#[derive(Debug, Error)]
pub enum SceneError {
    #[error("cannot read {what} file {file}: {source}")]
    Io {
        /// "scene" or "specimen".
        what: &'static str,
        file: String,
        #[source]
        source: std::io::Error,
    },
    #[error("{file}: {message}")]
    Parse { file: String, message: String },
    #[error("{location}: `{key}` = {value}: {reason}")]
    Invalid {
        /// `file:line`, or the `--set KEY=VALUE` that set it.
        location: String,
        key: String,
        value: String,
        reason: String,
    },
    #[error("unknown {what} `{name}`: expected one of {known} or a path to a .toml file")]
    UnknownName {
        what: &'static str,
        name: String,
        known: String,
    },
    #[error("--set {key}: unknown scene key; known keys: {known}")]
    UnknownKey { key: String, known: String },
    #[error("--set {key}={value}: {reason}")]
    BadOverride {
        key: String,
        value: String,
        reason: String,
    },
}

use thiserror::Error;

/// Errors reading or conditioning a record. Every variant names the file.
#[derive(Debug, Error)]
pub enum RecordError {
    #[error("cannot read record {file}: {source}")]
    Io {
        file: String,
        #[source]
        source: std::io::Error,
    },
    #[error("{file}:{line}: {message}")]
    Format {
        file: String,
        line: usize,
        message: String,
    },
    #[error("{file}:{line}: value `{value}` is not a finite number")]
    BadValue {
        file: String,
        line: usize,
        value: String,
    },
    #[error("{file}: header says NPTS = {expected} but the file holds {found} values")]
    Count {
        file: String,
        expected: usize,
        found: usize,
    },
    #[error("{0}")]
    NotFound(String),
    #[error("{file}: {message}")]
    Conditioning { file: String, message: String },
}

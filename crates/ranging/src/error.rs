//! Errors of mlfm-ranging.

/// What can go wrong.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum Error {
    /// A file could not be read or is not what it should be.
    #[error("{path}: {what}")]
    File {
        /// The file.
        path: String,
        /// What is wrong.
        what: String,
    },
}

use std::path::PathBuf;

/// Why a hand could not be loaded. Every variant names the file; `Invalid` also names the
/// element (`joint 'x'`, `link 'y'`, `pads[2]`, ...). Display is one line.
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    /// The file could not be read.
    #[error("{}: cannot read file: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// The URDF is not well-formed XML or not a URDF document.
    #[error("{}: not a valid URDF document: {msg}", path.display())]
    UrdfSyntax {
        /// The file.
        path: PathBuf,
        /// The parser's message, on one line.
        msg: String,
    },
    /// The `hand.toml` is not valid TOML or does not match the schema.
    #[error("{}:{line}:{col}: {msg}", path.display())]
    Toml {
        /// The file.
        path: PathBuf,
        /// 1-based line.
        line: usize,
        /// 1-based column.
        col: usize,
        /// What was wrong, on one line.
        msg: String,
    },
    /// The content parses but is wrong.
    #[error("{}: {element}: {msg}", path.display())]
    Invalid {
        /// The file.
        path: PathBuf,
        /// The element at fault.
        element: String,
        /// What was expected.
        msg: String,
    },
}

impl ModelError {
    pub(crate) fn invalid(
        path: impl Into<PathBuf>,
        element: impl Into<String>,
        msg: impl Into<String>,
    ) -> Self {
        ModelError::Invalid {
            path: path.into(),
            element: element.into(),
            msg: msg.into(),
        }
    }
}

/// Folds a multi-line message onto one line.
pub(crate) fn one_line(s: &str) -> String {
    s.split_whitespace().collect::<Vec<_>>().join(" ")
}

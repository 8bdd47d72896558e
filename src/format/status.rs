//! A run file's `status` attribute (docs/format.md): the one place its four words are
//! spelled. The writer moves a file through them; the reader, `info`, `resume` and
//! `sweep` decide from them.

use std::fmt;

use crate::os::h5::{attr_str, read_attr_str};

/// What state the run a file holds is in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Status {
    /// Being written, or killed before it could say otherwise (a checkpoint, if any,
    /// resumes it).
    Running,
    /// Stopped cleanly by a signal or `--max-hours`, with a checkpoint.
    Interrupted,
    /// Stopped by a failure; the file's `failure` attribute says why.
    Failed,
    /// Finished: the final records are in the file.
    Complete,
}

impl Status {
    pub const ALL: [Status; 4] = [
        Status::Running,
        Status::Interrupted,
        Status::Failed,
        Status::Complete,
    ];

    /// The word the file stores.
    pub const fn as_str(self) -> &'static str {
        match self {
            Status::Running => "running",
            Status::Interrupted => "interrupted",
            Status::Failed => "failed",
            Status::Complete => "complete",
        }
    }

    /// The status a stored word names, if any.
    pub fn parse(word: &str) -> Option<Status> {
        Status::ALL.into_iter().find(|s| s.as_str() == word)
    }

    /// Writes it as `file`'s `status` attribute.
    pub fn write(self, file: &hdf5::File) -> hdf5::Result<()> {
        attr_str(file, "status", self.as_str())
    }

    /// `file`'s status: Err names what the attribute holds when it is none of the four.
    pub fn read(file: &hdf5::File) -> Result<Status, String> {
        let word = read_attr_str(file, "status").map_err(|e| format!("status: {e}"))?;
        Status::parse(&word).ok_or_else(|| {
            format!("status {word:?} is none of running, interrupted, failed, complete")
        })
    }
}

impl fmt::Display for Status {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn words_round_trip_and_unknown_words_are_refused() {
        for s in Status::ALL {
            assert_eq!(Status::parse(s.as_str()), Some(s));
            assert_eq!(s.to_string(), s.as_str());
        }
        assert_eq!(Status::parse("Complete"), None);
        assert_eq!(Status::parse(""), None);
    }
}

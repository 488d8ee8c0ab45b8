//! What can go wrong reading or writing a recording; every variant names
//! the file, the topic or the frame concerned.

use std::path::PathBuf;

use crate::cdr::CdrError;

/// Reads and parses a JSON file, naming the file in either failure.
pub(crate) fn read_json<T: serde::de::DeserializeOwned>(
    path: &std::path::Path,
) -> Result<T, RosError> {
    let text = std::fs::read_to_string(path).map_err(|e| RosError::Io {
        path: path.to_path_buf(),
        source: e,
    })?;
    serde_json::from_str(&text).map_err(|e| RosError::Config {
        path: path.to_path_buf(),
        field: "(file)".into(),
        reason: e.to_string(),
    })
}

/// An error of this crate.
#[derive(Debug, thiserror::Error)]
pub enum RosError {
    /// A file could not be read or written.
    #[error("`{}`: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        #[source]
        source: std::io::Error,
    },
    /// The MCAP container is malformed or truncated.
    #[error("`{}` is not a readable MCAP recording: {reason}", path.display())]
    Container {
        /// The file.
        path: PathBuf,
        /// What the MCAP reader found.
        reason: String,
    },
    /// A topic the configuration needs holds no message.
    #[error("`{}`: no message on topic `{topic}` ({what}); topics in the recording: {present}", path.display())]
    MissingTopic {
        /// The file.
        path: PathBuf,
        /// The topic.
        topic: String,
        /// What the topic was expected to carry.
        what: String,
        /// The topics the recording does hold.
        present: String,
    },
    /// A topic carries another message type or encoding than expected.
    #[error("topic `{topic}`: expected {expected}, found {found}")]
    WrongType {
        /// The topic.
        topic: String,
        /// The type or message encoding expected.
        expected: String,
        /// The type or message encoding found.
        found: String,
    },
    /// An image's pixel encoding is not one the cascade reads.
    #[error("topic `{topic}`: image encoding `{encoding}` is not supported (use {supported})")]
    UnsupportedEncoding {
        /// The topic.
        topic: String,
        /// The encoding found.
        encoding: String,
        /// The encodings this topic accepts.
        supported: String,
    },
    /// A message could not be decoded.
    #[error("topic `{topic}`, message at {stamp_s:.6} s: {source}")]
    Decode {
        /// The topic.
        topic: String,
        /// The message's log time, seconds since the epoch.
        stamp_s: f64,
        /// Why.
        #[source]
        source: CdrError,
    },
    /// A message decodes but its content is inconsistent (sizes, steps,
    /// calibration).
    #[error("topic `{topic}`: {reason}")]
    BadMessage {
        /// The topic.
        topic: String,
        /// What is wrong.
        reason: String,
    },
    /// No set of frames lies within the time window.
    #[error(
        "no synchronised set of frames at or before {time_s:.6} s: the closest set spreads \
         {spread_s:.4} s (topic `{topic}` is the farthest), over the window of {window_s} s"
    )]
    Unsynchronised {
        /// The time asked for, seconds since the epoch.
        time_s: f64,
        /// The topic farthest from the reference colour frame.
        topic: String,
        /// The smallest spread found.
        spread_s: f64,
        /// The window allowed.
        window_s: f64,
    },
    /// No frames at all at or before the time asked for.
    #[error("topic `{topic}` has no message at or before {time_s:.6} s (its first is at {first_s:.6} s)")]
    TooEarly {
        /// The topic.
        topic: String,
        /// The time asked for, seconds since the epoch.
        time_s: f64,
        /// The topic's first header stamp.
        first_s: f64,
    },
    /// The static transforms do not connect a camera's frame to the base.
    #[error("no transform from `{base}` to `{frame}` on `{topic}`{detail}")]
    MissingTransform {
        /// The base frame.
        base: String,
        /// The camera frame.
        frame: String,
        /// The transforms topic (or calibration file) searched.
        topic: String,
        /// What was found instead.
        detail: String,
    },
    /// A configuration or calibration file holds a bad value.
    #[error("`{}`: field `{field}`: {reason}", path.display())]
    Config {
        /// The file.
        path: PathBuf,
        /// The field.
        field: String,
        /// What is wrong.
        reason: String,
    },
    /// The DDS client failed (creating the participant, a topic, a reader
    /// or a writer, or publishing).
    #[error("ROS 2 middleware: {what}: {reason}")]
    Middleware {
        /// What was being done (names the topic where there is one).
        what: String,
        /// The client's message.
        reason: String,
    },
    /// An episode could not be built from the frames.
    #[error(transparent)]
    Episode(#[from] ssr_core::Error),
}

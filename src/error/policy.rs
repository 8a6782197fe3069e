//! The kinds of [`Error::Policy`] (cargo feature `eval`): what is wrong
//! with a policy, where in an evaluation it failed, and tract's error behind it. They live
//! here, beside the crate's error type, so that the error type does not import the evaluation
//! harness; [`crate::eval::policy`] re-exports them.

use crate::error::Error;

/// The accepted policy names, for error messages.
pub const ACCEPTED: &str =
    "builtin:high, builtin:low, builtin:teacher, or the path of an ONNX file (see README \"ONNX policies\")";

/// A wrapped error from tract (or another library), kept as the [`std::error::Error::source`]
/// of a [`PolicyErrorKind`].
pub type Cause = Box<dyn std::error::Error + Send + Sync + 'static>;

/// Where in an evaluation a policy failed: the course, trial and step, as far as known
/// (all `None` for a failure at load). Displayed as `on course C trial T: step S: `.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct PolicyAt {
    /// The course's name.
    pub course: Option<String>,
    /// The trial.
    pub trial: Option<usize>,
    /// The policy step.
    pub step: Option<usize>,
}

impl std::fmt::Display for PolicyAt {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match (&self.course, self.trial) {
            (Some(c), Some(t)) => write!(f, "on course {c} trial {t}: ")?,
            (Some(c), None) => write!(f, "on course {c}: ")?,
            (None, Some(t)) => write!(f, "trial {t}: ")?,
            (None, None) => {}
        }
        match self.step {
            Some(s) => write!(f, "step {s}: "),
            None => Ok(()),
        }
    }
}

/// The stage of tract's work on a model that failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum TractStage {
    /// Turning the decoded protobuf into tract's graph.
    Read,
    /// Setting input facts and selecting outputs.
    SetUp,
    /// Type and shape inference with the contract's input shapes.
    Analyse,
    /// Optimizing the typed model.
    Optimize,
    /// Making the optimized model runnable.
    MakeRunnable,
    /// Starting one episode's session.
    StartSession,
    /// Running one policy step.
    Run,
}

impl std::fmt::Display for TractStage {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            TractStage::Read => "tract cannot read the model",
            TractStage::SetUp => "tract cannot set up the model",
            TractStage::Analyse => {
                "tract cannot analyse the model with the contract's input shapes"
            }
            TractStage::Optimize => "tract cannot optimize the model",
            TractStage::MakeRunnable => "tract cannot make the model runnable",
            TractStage::StartSession => "tract cannot start a session",
            TractStage::Run => "tract failed to run the model",
        })
    }
}

/// What is wrong with a policy, for a caller to match on; every kind's text says what would
/// be accepted.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum PolicyErrorKind {
    /// `builtin:NAME` names no built-in policy.
    #[error("no such built-in policy (accepted: {ACCEPTED})")]
    UnknownBuiltin,
    /// The path is not an existing regular file.
    #[error("no such file{} (accepted: {ACCEPTED})", not_regular_note(.exists))]
    NotFound {
        /// Whether something else (a folder, a device, a FIFO) is at the path.
        exists: bool,
    },
    /// Reading the file failed.
    #[error("cannot read the file: {0}")]
    Read(#[source] std::io::Error),
    /// The file is not an ONNX model, or a corrupt or incomplete one.
    #[error("not a valid ONNX model: {message}")]
    Invalid {
        /// What is wrong and what would be accepted.
        message: String,
        /// The decoder's error, if it gave one.
        #[source]
        cause: Option<Cause>,
    },
    /// The model's inputs or outputs do not fit the I/O contract (names, element types,
    /// shapes), at load or in a step.
    #[error("{message}")]
    Contract {
        /// What is wrong and what the contract accepts.
        message: String,
    },
    /// The model is well formed but tract cannot handle it (an operator or construct it does
    /// not support, or a failure while running).
    #[error("{stage}: {detail}")]
    Unsupported {
        /// What tract was doing.
        stage: TractStage,
        /// tract's reason, briefly (the first line of its error chain).
        detail: String,
        /// tract's error.
        #[source]
        cause: Cause,
    },
    /// A command value came out NaN or infinite.
    #[error(
        "output `command` has a non-finite value {value} at index {index} ({field}); expected \
         six finite numbers"
    )]
    NonFinite {
        /// Index into the command, 0..6.
        index: usize,
        /// Which command value it is (`vx`, `yaw rate`, ...).
        field: &'static str,
        /// The value.
        value: f32,
    },
}

/// The note of [`PolicyErrorKind::NotFound`] when something is at the path.
fn not_regular_note(exists: &bool) -> &'static str {
    if *exists {
        " (it exists, but is not a regular file)"
    } else {
        ""
    }
}

impl PolicyErrorKind {
    /// The [`Error::Policy`] of `policy` (as given) with this kind, at load.
    pub fn of(self, policy: impl Into<String>) -> Error {
        Error::Policy {
            policy: policy.into(),
            at: Box::default(),
            kind: self,
        }
    }
}

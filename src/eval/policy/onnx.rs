//! ONNX policies through tract (being written).

use std::path::Path;

use super::{Policy, PolicySource};
use crate::eval::observe::ObservationConfig;
use crate::{Error, Result};

/// An ONNX policy file checked against the I/O contract.
#[derive(Debug)]
pub struct OnnxPolicy {
    name: String,
}

impl OnnxPolicy {
    /// Loads and checks `path` for observations shaped by `obs`.
    pub fn load(path: &Path, obs: &ObservationConfig) -> Result<OnnxPolicy> {
        let _ = obs;
        Err(Error::Policy {
            policy: path.display().to_string(),
            message: "ONNX policies are not supported yet".into(),
        })
    }
}

impl PolicySource for OnnxPolicy {
    fn name(&self) -> &str {
        &self.name
    }

    fn instance(&self) -> Result<Box<dyn Policy>> {
        Err(Error::Policy {
            policy: self.name.clone(),
            message: "ONNX policies are not supported yet".into(),
        })
    }
}

//! The compute backend, chosen at run time: burn 0.22 selects it by device, so
//! every model here is backend-generic and a GPU device can be added as one arm.

use burn::tensor::Device;
use serde::{Deserialize, Serialize};

use crate::error::ModelError;

#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[serde(rename_all = "lowercase")]
pub enum Backend {
    /// burn's pure-Rust `flex` CPU backend (the faster one here).
    #[default]
    Flex,
    /// burn-ndarray.
    Ndarray,
}

impl Backend {
    pub const ALL: [Backend; 2] = [Backend::Flex, Backend::Ndarray];

    pub fn name(self) -> &'static str {
        match self {
            Backend::Flex => "flex",
            Backend::Ndarray => "ndarray",
        }
    }

    /// The inference device of this backend (`.autodiff()` on it for training).
    pub fn device(self) -> Device {
        match self {
            Backend::Flex => Device::flex(),
            // burn marks NdArray deprecated in favour of flex; our users asked for it.
            #[allow(deprecated)]
            Backend::Ndarray => Device::ndarray(),
        }
    }
}

impl std::str::FromStr for Backend {
    type Err = ModelError;
    fn from_str(s: &str) -> Result<Self, ModelError> {
        Backend::ALL
            .into_iter()
            .find(|b| b.name() == s)
            .ok_or_else(|| ModelError::Config(format!("unknown backend {s:?} (flex or ndarray)")))
    }
}

//! Model directories: `config.json` (a [`ModelCard`]: the network sizes and the robot the model
//! was trained for) and `model.safetensors` (the weights, named by module path as burn's
//! safetensors store writes them; BatchNorm running statistics included; `flashplan_train::checkpoint`
//! writes them). The default model is
//! embedded in the binary, so planning works without any file.
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::config::NetworkConfig;
use crate::hot::{HotNetwork, WeightFile};
use crate::NetworkError;

/// The `format` of every model card this crate reads.
pub const FORMAT: &str = "flashplan-model-v1";
/// The model card's file name in a model directory.
pub const CONFIG_FILE: &str = "config.json";
/// The weights' file name in a model directory.
pub const WEIGHTS_FILE: &str = "model.safetensors";

/// What `config.json` holds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModelCard {
    /// [`FORMAT`].
    pub format: String,
    /// The network's sizes and its post-processing settings.
    pub network: NetworkConfig,
    /// End effector and limit profile of the training data (joint normalization uses the
    /// limits, so a model only fits the robot it was trained for).
    pub end_effector: String,
    /// Limit profile of the training data.
    pub limits: String,
}

impl ModelCard {
    /// A card for a network trained for `end_effector` and `limits`.
    pub fn new(network: NetworkConfig, end_effector: &str, limits: &str) -> ModelCard {
        ModelCard { format: FORMAT.into(), network, end_effector: end_effector.into(), limits: limits.into() }
    }

    /// Parses and validates config.json (`origin` names it in errors).
    pub fn parse(text: &str, origin: &str) -> Result<ModelCard, NetworkError> {
        let err = |problem: String| NetworkError::ModelDir { path: origin.into(), problem };
        let card: ModelCard = serde_json::from_str(text).map_err(|e| err(format!("{CONFIG_FILE}: {e}")))?;
        if card.format != FORMAT {
            return Err(err(format!("{CONFIG_FILE}: format `{}`, expected `{FORMAT}`", card.format)));
        }
        card.network.validate().map_err(|e| err(format!("{CONFIG_FILE}: {e}")))?;
        Ok(card)
    }
}

const EMBEDDED_CONFIG: &str = include_str!("../../../models/default/config.json");
const EMBEDDED_WEIGHTS: &[u8] = include_bytes!("../../../models/default/model.safetensors");
const EMBEDDED_METRICS: &str = include_str!("../../../models/default/metrics.csv");

/// Where a model comes from.
#[derive(Debug, Clone, PartialEq)]
pub enum ModelSource {
    /// The default model shipped in the repository (models/default), embedded at build time.
    Embedded,
    /// A model directory (config.json, model.safetensors, metrics.csv).
    Dir(PathBuf),
}

impl ModelSource {
    /// `dir`, or the embedded model without one.
    pub fn from_option(dir: Option<&Path>) -> ModelSource {
        dir.map_or(ModelSource::Embedded, |d| ModelSource::Dir(d.to_path_buf()))
    }

    /// Where the model comes from, in words.
    pub fn describe(&self) -> String {
        match self {
            ModelSource::Embedded => "the embedded default model (models/default)".into(),
            ModelSource::Dir(d) => d.display().to_string(),
        }
    }

    /// The card and the raw weight bytes.
    pub fn read(&self) -> Result<(ModelCard, Vec<u8>), NetworkError> {
        match self {
            ModelSource::Embedded => {
                Ok((ModelCard::parse(EMBEDDED_CONFIG, "embedded default model")?, EMBEDDED_WEIGHTS.to_vec()))
            }
            ModelSource::Dir(dir) => {
                let origin = dir.display().to_string();
                let err = |problem: String| NetworkError::ModelDir { path: origin.clone(), problem };
                if !dir.is_dir() {
                    return Err(err("not a directory".into()));
                }
                let text = std::fs::read_to_string(dir.join(CONFIG_FILE))
                    .map_err(|e| err(format!("cannot read {CONFIG_FILE}: {e}")))?;
                let card = ModelCard::parse(&text, &origin)?;
                let weights = std::fs::read(dir.join(WEIGHTS_FILE))
                    .map_err(|e| err(format!("cannot read {WEIGHTS_FILE}: {e}")))?;
                Ok((card, weights))
            }
        }
    }

    /// The model's training metrics (metrics.csv), when it has them.
    pub fn metrics_csv(&self) -> Result<String, NetworkError> {
        match self {
            ModelSource::Embedded => Ok(EMBEDDED_METRICS.to_string()),
            ModelSource::Dir(dir) => {
                std::fs::read_to_string(dir.join("metrics.csv")).map_err(|e| NetworkError::ModelDir {
                    path: dir.display().to_string(),
                    problem: format!("cannot read metrics.csv: {e}"),
                })
            }
        }
    }

    /// The hot-path network (BatchNorm folded) and its card.
    pub fn load_hot(&self) -> Result<(HotNetwork, ModelCard), NetworkError> {
        let (card, bytes) = self.read()?;
        let weights = WeightFile::from_bytes(&bytes, &self.describe())
            .map_err(|e| NetworkError::ModelDir { path: self.describe(), problem: e.to_string() })?;
        let net = HotNetwork::from_weights(&card.network, &weights)
            .map_err(|e| NetworkError::ModelDir { path: self.describe(), problem: e.to_string() })?;
        Ok((net, card))
    }
}

//! Burn-side model directories: save a trained [`FlashPlanNet`] and load one back for
//! training or the reference forward (the runtime reads the same files without burn:
//! [`flashplan_learned::store`]).
use std::path::Path;

use burn::store::{ModuleSnapshot, SafetensorsStore};
use burn::tensor::Device;
use flashplan_learned::store::{ModelCard, ModelSource, CONFIG_FILE, WEIGHTS_FILE};

use crate::model::FlashPlanNet;
use crate::NetworkError;

/// The burn model of `source` (eval mode needs nothing more on a plain device).
pub fn load_burn(source: &ModelSource, device: &Device) -> Result<(FlashPlanNet, ModelCard), NetworkError> {
    let (card, bytes) = source.read()?;
    let mut model = FlashPlanNet::new(&card.network, device);
    let mut store = SafetensorsStore::from_bytes(Some(bytes));
    model
        .load_from(&mut store)
        .map_err(|e| NetworkError::ModelDir { path: source.describe(), problem: format!("{WEIGHTS_FILE}: {e}") })?;
    Ok((model, card))
}

/// Writes `config.json` and `model.safetensors` into `dir` (created if needed).
pub fn save(dir: &Path, model: &FlashPlanNet, card: &ModelCard) -> Result<(), NetworkError> {
    let err = |problem: String| NetworkError::ModelDir { path: dir.display().to_string(), problem };
    std::fs::create_dir_all(dir).map_err(|e| err(e.to_string()))?;
    let text = serde_json::to_string_pretty(card).expect("card serializes");
    // The weights first, then the config: a killed save leaves the old model whole.
    let bytes = to_bytes(model)?;
    flashplan_scene::io::write_atomic(&dir.join(WEIGHTS_FILE), &bytes)
        .map_err(|e| err(format!("{WEIGHTS_FILE}: {e}")))?;
    flashplan_scene::io::write_atomic(&dir.join(CONFIG_FILE), (text + "\n").as_bytes())
        .map_err(|e| err(e.to_string()))?;
    Ok(())
}

/// The weights as safetensors bytes (tests, round trips).
pub fn to_bytes(model: &FlashPlanNet) -> Result<Vec<u8>, NetworkError> {
    let mut store = SafetensorsStore::from_bytes(None);
    model.save_into(&mut store).map_err(|e| NetworkError::Weights(e.to_string()))?;
    store.get_bytes().map_err(|e| NetworkError::Weights(e.to_string()))
}

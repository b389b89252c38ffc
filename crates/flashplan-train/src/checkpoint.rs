//! Burn-side model directories: save a trained [`FlashPlanNet`] and load one back for
//! training or the reference forward (the runtime reads the same files without burn:
//! [`flashplan_learned::store`]).
use std::path::Path;

use burn::module::{Module, ModuleMapper, ModuleVisitor, Param, ParamId};
use burn::optim::{AdamConfig, ModuleOptimizer, OptimizerRecord};
use burn::store::{ModuleSnapshot, SafetensorsStore};
use burn::tensor::{Device, Tensor};
use flashplan_learned::store::{ModelCard, ModelSource, CONFIG_FILE, WEIGHTS_FILE};
use serde::{Deserialize, Serialize};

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

/// The training state `train` writes into its output directory after every epoch, from which
/// `train --resume` continues a killed run to the weights of an uninterrupted one: the model
/// and Adam's moments as they are after the epoch, the parameters' ids (Adam's state is keyed
/// by them), the step, the best epoch so far and the metrics rows. The batch order needs no
/// state (the shuffles of the epochs done are replayed) and neither does dropout (its stream is
/// reseeded at every epoch's start).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ResumeState {
    /// The run's options (their debug form): a resume must use the same ones.
    pub options: String,
    /// Epochs done.
    pub epoch: usize,
    /// Optimizer steps done.
    pub step: usize,
    /// The epoch with the lowest validation loss so far, and that loss.
    pub best_epoch: usize,
    /// See `best_epoch` (None before any epoch).
    pub best_val: Option<f64>,
    /// Every epoch's metrics so far.
    pub rows: Vec<crate::train::EpochRow>,
    /// The model's parameter ids in visiting order.
    pub param_ids: Vec<u64>,
    /// FNV-1a of the weights and the optimizer files: a set written by a killed save (one
    /// file new, one old) is refused.
    pub weights_fnv: u64,
    /// See `weights_fnv`.
    pub optimizer_fnv: u64,
}

/// The state file of [`ResumeState`] in the output directory.
pub const RESUME_STATE: &str = "resume.json";
/// The weights beside it (the last epoch's, not the best's).
pub const RESUME_WEIGHTS: &str = "resume-model.safetensors";
/// Adam's moments beside it (burnpack).
pub const RESUME_OPTIMIZER: &str = "resume-optimizer.bpk";

fn fnv(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| (h ^ b as u64).wrapping_mul(0x0100_0000_01b3))
}

struct Ids(Vec<u64>);

impl ModuleVisitor for Ids {
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        self.0.push(param.id.val());
    }
}

struct SetIds<'a>(std::slice::Iter<'a, u64>);

impl ModuleMapper for SetIds<'_> {
    fn map_float<const D: usize>(&mut self, mut param: Param<Tensor<D>>) -> Param<Tensor<D>> {
        if let Some(&id) = self.0.next() {
            param.id = ParamId::from(id);
        }
        param
    }
}

/// Writes the resume state of `model` and `optim` into `dir`: weights and optimizer first,
/// each atomically, then the state file naming both by hash (written last, atomically).
pub fn save_resume(
    dir: &Path,
    model: &FlashPlanNet,
    optim: &ModuleOptimizer,
    mut state: ResumeState,
) -> Result<(), NetworkError> {
    let err = |problem: String| NetworkError::ModelDir { path: dir.display().to_string(), problem };
    let weights = to_bytes(&model.valid())?;
    let optimizer = optim.to_record().into_bytes().map_err(|e| err(format!("{RESUME_OPTIMIZER}: {e}")))?;
    let mut ids = Ids(Vec::new());
    model.visit(&mut ids);
    state.param_ids = ids.0;
    state.weights_fnv = fnv(&weights);
    state.optimizer_fnv = fnv(&optimizer);
    let write = |name: &str, bytes: &[u8]| {
        flashplan_scene::io::write_atomic(&dir.join(name), bytes).map_err(|e| err(format!("{name}: {e}")))
    };
    write(RESUME_WEIGHTS, &weights)?;
    write(RESUME_OPTIMIZER, &optimizer)?;
    write(RESUME_STATE, serde_json::to_string(&state).expect("state serializes").as_bytes())
}

/// The model (on `device`, with its saved parameter ids), Adam and the state `dir` holds;
/// errors name a missing or inconsistent file and options other than `options`.
pub fn load_resume(
    dir: &Path,
    network: &flashplan_learned::NetworkConfig,
    options: &str,
    device: &Device,
) -> Result<(FlashPlanNet, ModuleOptimizer, ResumeState), NetworkError> {
    let err = |problem: String| NetworkError::ModelDir { path: dir.display().to_string(), problem };
    let read = |name: &str| std::fs::read(dir.join(name)).map_err(|e| err(format!("--resume: {name}: {e}")));
    let state: ResumeState =
        serde_json::from_slice(&read(RESUME_STATE)?).map_err(|e| err(format!("--resume: {RESUME_STATE}: {e}")))?;
    if state.options != options {
        return Err(err(format!(
            "--resume: the run in this directory used other options ({}); resume with the same ones",
            state.options
        )));
    }
    let (weights, optimizer) = (read(RESUME_WEIGHTS)?, read(RESUME_OPTIMIZER)?);
    if fnv(&weights) != state.weights_fnv || fnv(&optimizer) != state.optimizer_fnv {
        return Err(err(format!(
            "--resume: {RESUME_WEIGHTS} or {RESUME_OPTIMIZER} is not the one {RESUME_STATE} names (a save was killed half-way)"
        )));
    }
    let mut model = FlashPlanNet::new(network, device);
    let mut store = SafetensorsStore::from_bytes(Some(weights));
    model.load_from(&mut store).map_err(|e| err(format!("--resume: {RESUME_WEIGHTS}: {e}")))?;
    let model = model.map(&mut SetIds(state.param_ids.iter()));
    let record = OptimizerRecord::from_bytes(burn::tensor::Bytes::from_bytes_vec(optimizer))
        .map_err(|e| err(format!("--resume: {RESUME_OPTIMIZER}: {e}")))?;
    let optim = AdamConfig::new().init().load_record(record);
    Ok((model, optim, state))
}

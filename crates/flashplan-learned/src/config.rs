//! The network's sizes, in one struct saved as `config.json` beside the weights.
use serde::{Deserialize, Serialize};

use flashplan_dataset::{CONTEXT_ROWS, GRID, N_POINTS};
use flashplan_robot::DOF;

use crate::NetworkError;

/// Most path hypotheses a configuration may ask for.
pub const MAX_HYPOTHESES: usize = 8;

/// Most rows of a detour library.
pub const MAX_DETOURS: usize = 1024;

/// Sizes of the three sub-networks (SPEC 4). The input shapes (context rows, grid size, N)
/// are stored too, so a model directory says what it was trained on.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NetworkConfig {
    /// Rows of the context tensor (2 + max boxes) and its width (7).
    pub context_rows: usize,
    /// Columns of the context tensor (the 7 joints).
    pub context_cols: usize,
    /// Side of the square occupancy grid.
    pub grid: usize,
    /// Path points N.
    pub n_points: usize,
    /// Channels of the context network (stem and residual blocks, 3x3, padding 1).
    pub context_channels: usize,
    /// Residual blocks of the context network.
    pub residual_blocks: usize,
    /// Output channels of the map network's conv blocks; each halves the resolution (3x3,
    /// stride 2, padding 1).
    pub map_channels: Vec<usize>,
    /// Side of the map network's adaptive average pooling output.
    pub map_pool: usize,
    /// Widths of the shared MLP's hidden layers.
    pub mlp_hidden: Vec<usize>,
    /// Dropout probability (after the second activation of each residual block, and after
    /// every hidden MLP layer).
    pub dropout: f64,
    /// How a label's path is laid on the N output points in training (model directories
    /// written before this field existed were trained on `padded`).
    #[serde(default)]
    pub path_targets: PathTargets,
    /// Path hypotheses of the q head (1 = the paper's single path). With several, training
    /// fits only the hypothesis nearest each label (winner-takes-all), so a query whose expert
    /// detours go left in one sample and right in another gets one hypothesis per side instead
    /// of their average through the obstacle.
    #[serde(default = "one")]
    pub hypotheses: usize,
    /// Whether the exact straight line q_init -> q_goal is a candidate beside the hypotheses
    /// (it has no parameters; the choice head picks it).
    #[serde(default)]
    pub straight_line_candidate: bool,
    /// Post-processing: the straight line is executed when the choice head gives it at least
    /// this probability (the rest is split among the hypotheses). Tuned on the validation split.
    #[serde(default = "half")]
    pub straight_line_threshold: f64,
    /// Whether the map input carries the two straight-line channels after the occupancy grid
    /// ([`flashplan_dataset::encoding::encode_line_channels_into`]: where the robot passes along
    /// q_init -> q_goal and where it hits something). Older model directories have one channel.
    #[serde(default)]
    pub line_channels: bool,
    /// Configurations along the straight line the line channels sample, ends included.
    #[serde(default = "line_samples")]
    pub line_samples: usize,
    /// The detour library: each row a fixed detour, the offsets (normalized by the joint
    /// limits) from the straight line q_init -> q_goal at the N - 2 interior points, row-major
    /// (N - 2) x 7; the k-means centres of the training labels' detours
    /// (`flashplan_train::detour_library::library`). With rows, the detour head scores each row "this detour
    /// is a valid plan here" (multi-label), a classification where the q head regresses.
    /// Empty (older model directories, the `paper` preset): no detour head.
    #[serde(default)]
    pub detours: Vec<Vec<f32>>,
    /// Post-processing: the best-scored detour is executed (the straight line not chosen)
    /// when its score reaches this probability, else the likeliest hypothesis. Tuned on the
    /// validation split.
    #[serde(default = "half")]
    pub detour_threshold: f64,
    /// Width of the detour head's own hidden layer (ReLU) between the shared MLP and the
    /// detour logits; 0 (older model directories): the logits come straight from the shared
    /// MLP, which also has to carry the path points.
    #[serde(default)]
    pub detour_hidden: usize,
    /// Whether the detour head sees a probe of every row in the query's scene
    /// ([`crate::detours::probe_into`]: 1 where one of the row's middle path points collides or
    /// leaves the joint limits, else 0), through its own weights into the detour hidden layer.
    /// The shared features do not say whether a given bend of the arm clears given boxes (the
    /// ranking loss stayed high on the training split); the probe does, as the line channels
    /// do for the straight line. Needs `detour_hidden` > 0. Older model directories: false.
    #[serde(default)]
    pub detour_probe: bool,
    /// The path points the probe tests: interior indices in increasing order, 1, 2 or 4 of them
    /// (whole rows fill a batched collision test). Older model directories: the middle four,
    /// [`crate::detours::PROBE_POINTS`].
    #[serde(default = "probe_points")]
    pub probe_points: Vec<usize>,
}

fn probe_points() -> Vec<usize> {
    crate::detours::PROBE_POINTS.to_vec()
}

fn line_samples() -> usize {
    flashplan_dataset::encoding::LINE_SAMPLES
}

fn half() -> f64 {
    0.5
}

fn one() -> usize {
    1
}

/// The N training targets of a feasible label. Both describe the same polyline; they differ in
/// which point carries which configuration.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PathTargets {
    /// The dataset's labels as stored: the waypoints, then the last one repeated at s = 1.
    /// Point k is a detour waypoint in one sample and the goal in another, so MSE blends them.
    #[default]
    Padded,
    /// The waypoints with points inserted evenly along the segments
    /// ([`flashplan_planning::path::subdivide_to_count`]), s by arc length: point k is always
    /// "about k / (N - 1) of the way", and a straight-line label is the q head's baseline.
    Subdivided,
}

impl PathTargets {
    /// The targets called `name` (`padded`, `subdivided`).
    pub fn parse(name: &str) -> Result<PathTargets, NetworkError> {
        match name {
            "padded" => Ok(PathTargets::Padded),
            "subdivided" => Ok(PathTargets::Subdivided),
            other => Err(NetworkError::Config(format!("unknown path targets `{other}` (padded, subdivided)"))),
        }
    }
}

/// Output widths of the heads (see [`NetworkConfig::head_outputs`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct HeadOutputs {
    /// The feasibility logit (1).
    pub feasibility: usize,
    /// The time head (N).
    pub s: usize,
    /// The path head (K x N x 7).
    pub q: usize,
    /// The choice head (one logit per candidate; 0 with one candidate).
    pub choice: usize,
    /// The detour head (one logit per library row, or its hidden layer's width).
    pub detour: usize,
}

impl HeadOutputs {
    /// All heads stacked.
    pub fn total(&self) -> usize {
        self.feasibility + self.s + self.q + self.choice + self.detour
    }
}

impl NetworkConfig {
    /// The shipped model: sized for a <= 0.25 ms single-query forward on one core (about
    /// 2 M multiply-adds).
    pub fn default_model() -> NetworkConfig {
        NetworkConfig {
            context_rows: CONTEXT_ROWS,
            context_cols: DOF,
            grid: GRID,
            n_points: N_POINTS,
            context_channels: 16,
            residual_blocks: 2,
            map_channels: vec![8, 16, 32, 32],
            map_pool: 2,
            mlp_hidden: vec![256, 256],
            dropout: 0.1,
            path_targets: PathTargets::Subdivided,
            hypotheses: 3,
            straight_line_candidate: true,
            straight_line_threshold: 0.5,
            line_channels: true,
            line_samples: flashplan_dataset::encoding::LINE_SAMPLES,
            detours: Vec::new(),
            detour_threshold: 0.5,
            detour_hidden: 0,
            detour_probe: false,
            probe_points: probe_points(),
        }
    }

    /// A "paper-sized" configuration. The paper gives no layer sizes; this is our reading of
    /// a typical ResNet-style planner of its latency class (1.46 M parameters, 7.6 M multiply-adds).
    pub fn paper() -> NetworkConfig {
        NetworkConfig {
            context_channels: 32,
            residual_blocks: 3,
            map_channels: vec![16, 32, 64, 64],
            map_pool: 2,
            mlp_hidden: vec![512, 512],
            // The paper's map input is the occupancy grid alone.
            line_channels: false,
            ..Self::default_model()
        }
    }

    /// Named presets: `default`, `paper`.
    pub fn preset(name: &str) -> Result<NetworkConfig, NetworkError> {
        match name {
            "default" => Ok(Self::default_model()),
            "paper" => Ok(Self::paper()),
            other => Err(NetworkError::Config(format!("unknown preset `{other}` (default, paper)"))),
        }
    }

    /// Checks that the sizes are usable and match what the encoders produce.
    pub fn validate(&self) -> Result<(), NetworkError> {
        let bad = |m: String| Err(NetworkError::Config(m));
        if (self.context_rows, self.context_cols, self.grid, self.n_points) != (CONTEXT_ROWS, DOF, GRID, N_POINTS) {
            return bad(format!(
                "inputs {}x{} context, {}x{} grid, N = {} do not match this build's encoders ({CONTEXT_ROWS}x{DOF}, {GRID}x{GRID}, N = {N_POINTS})",
                self.context_rows, self.context_cols, self.grid, self.grid, self.n_points
            ));
        }
        if self.context_channels == 0 || self.map_channels.is_empty() || self.map_channels.contains(&0) {
            return bad("channel counts must be positive and map_channels non-empty".into());
        }
        if self.mlp_hidden.is_empty() || self.mlp_hidden.contains(&0) {
            return bad("mlp_hidden must list positive widths".into());
        }
        if self.map_pool == 0 || self.map_pool > self.map_resolution() {
            return bad(format!("map_pool {} must be in 1..={}", self.map_pool, self.map_resolution()));
        }
        if self.hypotheses == 0 || self.hypotheses > MAX_HYPOTHESES {
            return bad(format!("hypotheses {} must be in 1..={MAX_HYPOTHESES}", self.hypotheses));
        }
        if !(self.straight_line_threshold > 0.0 && self.straight_line_threshold <= 1.0) {
            return bad(format!("straight_line_threshold {} must be in (0, 1]", self.straight_line_threshold));
        }
        if self.line_channels && !(2..=256).contains(&self.line_samples) {
            return bad(format!("line_samples {} must be in 2..=256", self.line_samples));
        }
        let detour_len = (self.n_points - 2) * self.context_cols;
        if let Some(row) = self.detours.iter().position(|d| d.len() != detour_len || !d.iter().all(|v| v.is_finite())) {
            return bad(format!("detour {row} must hold {detour_len} finite offsets ((N - 2) x 7)"));
        }
        if self.detours.len() > MAX_DETOURS {
            return bad(format!("{} detours, at most {MAX_DETOURS}", self.detours.len()));
        }
        if !(self.detour_threshold > 0.0 && self.detour_threshold <= 1.0) {
            return bad(format!("detour_threshold {} must be in (0, 1]", self.detour_threshold));
        }
        if self.detour_hidden > 0 && self.detours.is_empty() {
            return bad(format!("detour_hidden {} needs a detour library (detours is empty)", self.detour_hidden));
        }
        if self.detour_probe && self.detour_hidden == 0 {
            return bad("detour_probe needs a detour hidden layer (detour_hidden > 0)".into());
        }
        if let Some(problem) = crate::detours::probe_points_problem(&self.probe_points) {
            return bad(problem);
        }
        if !(0.0..1.0).contains(&self.dropout) {
            return bad(format!("dropout {} must be in [0, 1)", self.dropout));
        }
        Ok(())
    }

    /// Values of the detour probe input per query: one per library row with `detour_probe`, else 0.
    pub fn probe_len(&self) -> usize {
        if self.detour_probe {
            self.detours.len()
        } else {
            0
        }
    }

    /// Channels of the map input: the occupancy grid, and the line channels if any.
    pub fn grid_channels(&self) -> usize {
        if self.line_channels {
            flashplan_dataset::encoding::LINE_GRID_CHANNELS
        } else {
            1
        }
    }

    /// Samples of the line channels, None without them.
    pub fn line_channel_samples(&self) -> Option<usize> {
        self.line_channels.then_some(self.line_samples)
    }

    /// Values of the map input (channels x grid x grid).
    pub fn grid_len(&self) -> usize {
        self.grid_channels() * self.grid * self.grid
    }

    /// Spatial side after the map network's stride-2 blocks.
    pub fn map_resolution(&self) -> usize {
        self.map_channels.iter().fold(self.grid, |side, _| side.div_ceil(2))
    }

    /// Features of the context network (channels x rows x columns).
    pub fn context_features(&self) -> usize {
        self.context_channels * self.context_rows * self.context_cols
    }

    /// Features of the map network after pooling.
    pub fn map_features(&self) -> usize {
        self.map_channels[self.map_channels.len() - 1] * self.map_pool * self.map_pool
    }

    /// Outputs of the heads: 1 feasibility logit, N times, hypotheses x N x 7 configurations,
    /// [`Self::candidates`] choice logits when there is more than one candidate (else 0), and
    /// one detour logit per library row.
    pub fn head_outputs(&self) -> HeadOutputs {
        HeadOutputs {
            feasibility: 1,
            s: self.n_points,
            q: self.hypotheses * self.n_points * self.context_cols,
            choice: if self.candidates() > 1 { self.candidates() } else { 0 },
            detour: self.detours.len(),
        }
    }

    /// Candidate paths the choice head picks from: the straight line (index 0, when
    /// [`Self::straight_line_candidate`]) and then the hypotheses.
    pub fn candidates(&self) -> usize {
        self.hypotheses + self.straight_line_candidate as usize
    }

    /// Multiply-adds of one forward pass (convolutions and linear layers).
    pub fn multiply_adds(&self) -> usize {
        let cells = self.context_rows * self.context_cols;
        let c = self.context_channels;
        let mut total = cells * c * 9 + self.residual_blocks * 2 * cells * c * c * 9;
        let (mut side, mut cin) = (self.grid, self.grid_channels());
        for &cout in &self.map_channels {
            side = side.div_ceil(2);
            total += side * side * cout * cin * 9;
            cin = cout;
        }
        let mut width = self.context_features() + self.map_features();
        for &h in &self.mlp_hidden {
            total += width * h;
            width = h;
        }
        let heads = self.head_outputs();
        if self.detour_hidden > 0 {
            let shared = heads.total() - heads.detour;
            let probe = if self.detour_probe { heads.detour * self.detour_hidden } else { 0 };
            total + width * (shared + self.detour_hidden) + self.detour_hidden * heads.detour + probe
        } else {
            total + width * heads.total()
        }
    }
}

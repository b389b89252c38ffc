//! The FlashPlan network in burn (SPEC 4): context network (conv stem + residual blocks), map
//! network (stride-2 conv blocks + adaptive average pooling), shared MLP and three heads.
//! This is the training model and the reference forward; [`flashplan_learned::hot`] runs the same
//! weights on the planning hot path.
use burn::module::Module;
use burn::nn::conv::{Conv2d, Conv2dConfig};
use burn::nn::pool::{AdaptiveAvgPool2d, AdaptiveAvgPool2dConfig};
use burn::nn::{
    BatchNorm, BatchNormConfig, Dropout, DropoutConfig, Initializer, Linear, LinearConfig, PaddingConfig2d,
};
use burn::tensor::activation::{relu, sigmoid};
use burn::tensor::{Device, Tensor};

use flashplan_learned::config::NetworkConfig;

/// Conv2D -> BatchNorm -> ReLU.
#[derive(Module, Debug)]
pub struct ConvBlock {
    /// The convolution.
    pub conv: Conv2d,
    /// Its batch normalization.
    pub bn: BatchNorm,
}

impl ConvBlock {
    fn new(cin: usize, cout: usize, stride: usize, device: &Device) -> ConvBlock {
        ConvBlock {
            conv: Conv2dConfig::new([cin, cout], [3, 3])
                .with_stride([stride, stride])
                .with_padding(PaddingConfig2d::Explicit(1, 1, 1, 1))
                .init(device),
            bn: BatchNormConfig::new(cout).init(device),
        }
    }

    fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        relu(self.bn.forward(self.conv.forward(x)))
    }
}

/// y = x + Dropout(ReLU(BN(conv(ReLU(BN(conv(x))))))): dropout after the second activation,
/// identity skip (He et al.).
#[derive(Module, Debug)]
pub struct ResidualBlock {
    /// First block.
    pub first: ConvBlock,
    /// Second block.
    pub second: ConvBlock,
    /// Dropout on the residual branch.
    pub dropout: Dropout,
}

impl ResidualBlock {
    fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        let y = self.dropout.forward(self.second.forward(self.first.forward(x.clone())));
        x + y
    }
}

/// The network's raw outputs for a batch.
#[derive(Debug, Clone)]
pub struct Prediction {
    /// Feasibility logit, [B, 1].
    pub feasibility_logit: Tensor<2>,
    /// Path-point times in (0, 1), [B, N] (before sorting/pinning).
    pub s: Tensor<2>,
    /// Path hypotheses normalized by the joint limits, [B, K, N, 7].
    pub q: Tensor<4>,
    /// Choice logits over the candidates (straight line first when it is one, then the K
    /// hypotheses), [B, C]; None with a single candidate.
    pub choice_logits: Option<Tensor<2>>,
    /// Detour logits ("library row k is a valid plan here"), [B, M]; None without a library.
    pub detour_logits: Option<Tensor<2>>,
}

#[derive(Module, Debug)]
/// The FlashPlan network (SPEC 4) for training: context network, map network, shared MLP, heads.
pub struct FlashPlanNet {
    /// First conv block of the context network.
    pub context_stem: ConvBlock,
    /// Its residual blocks.
    pub residual: Vec<ResidualBlock>,
    /// The map network's stride-2 conv blocks.
    pub map: Vec<ConvBlock>,
    /// Pooling of the last map activation.
    pub pool: AdaptiveAvgPool2d,
    /// The shared MLP's layers.
    pub mlp: Vec<Linear>,
    /// Dropout after each MLP layer.
    pub mlp_dropout: Dropout,
    /// Feasibility head.
    pub head_feasibility: Linear,
    /// Time head.
    pub head_s: Linear,
    /// Path head (offsets from the straight line).
    pub head_q: Linear,
    /// Choice head (with several candidates).
    pub head_choice: Option<Linear>,
    /// Detour head (with a detour library).
    pub head_detour: Option<Linear>,
    /// The detour head's own hidden layer (`detour_hidden` > 0), before `head_detour`.
    pub head_detour_hidden: Option<Linear>,
    /// The detour probe's weights into the detour hidden layer (`detour_probe`), [rows, hidden],
    /// no bias; zeros when new, so a model that gains the probe starts as it was.
    pub head_detour_probe: Option<Linear>,
    /// Path points N.
    pub n_points: usize,
    /// Path hypotheses K.
    pub hypotheses: usize,
    /// Joints (7).
    pub dof: usize,
    /// Channels of the map input.
    pub grid_channels: usize,
}

impl FlashPlanNet {
    /// A freshly initialized network (burn's default initializers; seed the device first for
    /// reproducibility).
    pub fn new(config: &NetworkConfig, device: &Device) -> FlashPlanNet {
        let c = config.context_channels;
        let residual = (0..config.residual_blocks)
            .map(|_| ResidualBlock {
                first: ConvBlock::new(c, c, 1, device),
                second: ConvBlock::new(c, c, 1, device),
                dropout: DropoutConfig::new(config.dropout).init(),
            })
            .collect();
        let mut cin = config.grid_channels();
        let map = config
            .map_channels
            .iter()
            .map(|&cout| {
                let block = ConvBlock::new(cin, cout, 2, device);
                cin = cout;
                block
            })
            .collect();
        let mut width = config.context_features() + config.map_features();
        let mlp = config
            .mlp_hidden
            .iter()
            .map(|&h| {
                let layer = LinearConfig::new(width, h).init(device);
                width = h;
                layer
            })
            .collect();
        let heads = config.head_outputs();
        let head = |outputs: usize| LinearConfig::new(width, outputs).init(device);
        FlashPlanNet {
            context_stem: ConvBlock::new(1, c, 1, device),
            residual,
            map,
            pool: AdaptiveAvgPool2dConfig::new([config.map_pool, config.map_pool]).init(),
            mlp,
            mlp_dropout: DropoutConfig::new(config.dropout).init(),
            head_feasibility: head(heads.feasibility),
            head_s: head(heads.s),
            head_q: head(heads.q),
            head_choice: (heads.choice > 0).then(|| head(heads.choice)),
            head_detour: (heads.detour > 0).then(|| match config.detour_hidden {
                0 => head(heads.detour),
                hidden => LinearConfig::new(hidden, heads.detour).init(device),
            }),
            head_detour_hidden: (heads.detour > 0 && config.detour_hidden > 0).then(|| head(config.detour_hidden)),
            head_detour_probe: (heads.detour > 0 && config.detour_hidden > 0 && config.detour_probe).then(|| {
                LinearConfig::new(heads.detour, config.detour_hidden)
                    .with_bias(false)
                    .with_initializer(Initializer::Zeros)
                    .init(device)
            }),
            n_points: config.n_points,
            hypotheses: config.hypotheses,
            dof: config.context_cols,
            grid_channels: config.grid_channels(),
        }
    }

    /// context: [B, 1, rows, 7]; grid: [B, C, G, G] (C = [`NetworkConfig::grid_channels`]);
    /// probe: [B, rows of the library] ([`flashplan_learned::detours::probe_into`]), given when the config
    /// has `detour_probe` (ignored otherwise).
    ///
    /// The q head predicts offsets from the straight line between q_init and q_goal (rows 0
    /// and 1 of the context): path point i of hypothesis k is
    /// q_init + (q_goal - q_init) i / (N - 1) + delta_ki.
    /// A skip connection from input to output, so the network learns the detour, not the
    /// endpoints; its last point is still its own prediction (the goal error is reported).
    pub fn forward(&self, context: Tensor<4>, grid: Tensor<4>, probe: Option<Tensor<2>>) -> Prediction {
        let [batch, _, _, dof] = context.dims();
        let endpoints: Tensor<2> = context.clone().narrow(2, 0, 2).reshape([batch, 2 * dof]);
        let mut x = self.context_stem.forward(context);
        for block in &self.residual {
            x = block.forward(x);
        }
        let x: Tensor<2> = x.flatten(1, 3);
        let mut m = grid;
        for block in &self.map {
            m = block.forward(m);
        }
        let m: Tensor<2> = self.pool.forward(m).flatten(1, 3);
        let mut h = Tensor::cat(vec![x, m], 1);
        for layer in &self.mlp {
            h = self.mlp_dropout.forward(relu(layer.forward(h)));
        }
        let n = self.n_points;
        let q_init: Tensor<3> = endpoints.clone().narrow(1, 0, dof).reshape([batch, 1, dof]);
        let q_goal: Tensor<3> = endpoints.narrow(1, dof, dof).reshape([batch, 1, dof]);
        let fractions: Vec<f32> = (0..n).map(|i| i as f32 / (n - 1) as f32).collect();
        let fractions: Tensor<3> = Tensor::<1>::from_floats(fractions.as_slice(), &h.device()).reshape([1, n, 1]);
        let line: Tensor<3> = q_init.clone() + (q_goal - q_init) * fractions;
        let delta: Tensor<4> = self.head_q.forward(h.clone()).reshape([batch, self.hypotheses, n, dof]);
        let q = delta + line.unsqueeze_dim::<4>(1);
        Prediction {
            feasibility_logit: self.head_feasibility.forward(h.clone()),
            choice_logits: self.head_choice.as_ref().map(|head| head.forward(h.clone())),
            detour_logits: self.head_detour.as_ref().map(|head| match &self.head_detour_hidden {
                Some(hidden) => {
                    let pre = hidden.forward(h.clone());
                    let pre = match (&self.head_detour_probe, probe) {
                        (Some(weights), Some(probe)) => pre + weights.forward(probe),
                        (Some(_), None) => panic!("a model with the detour probe needs the probe input"),
                        (None, _) => pre,
                    };
                    head.forward(relu(pre))
                }
                None => head.forward(h.clone()),
            }),
            s: sigmoid(self.head_s.forward(h)),
            q,
        }
    }
}

impl FlashPlanNet {
    /// This network's detour head (hidden layer, logits and probe weights) on every other layer
    /// of `other` (same config but for `detour_hidden`): fine-tuning a trained model with a new
    /// detour head.
    pub fn with_trunk_of(self, other: FlashPlanNet) -> FlashPlanNet {
        FlashPlanNet {
            head_detour: self.head_detour,
            head_detour_hidden: self.head_detour_hidden,
            head_detour_probe: self.head_detour_probe,
            ..other
        }
    }

    /// This network's (new, zero) probe weights on every layer of `other` (same config but for
    /// `detour_probe`): `other` gains the detour probe with its outputs unchanged.
    pub fn with_probe_on(self, other: FlashPlanNet) -> FlashPlanNet {
        FlashPlanNet { head_detour_probe: self.head_detour_probe, ..other }
    }

    /// burn's forward for one query (`context` rows x 7 and `grid` C x G x G, row-major; `probe`
    /// one value per library row, empty without `detour_probe`) on `device`, as a
    /// [`RawOutput`](flashplan_learned::hot::RawOutput): the framework reference the hot path is held to.
    pub fn forward_one(
        &self,
        context: &[f32],
        grid: &[f32],
        probe: &[f32],
        device: &Device,
    ) -> flashplan_learned::hot::RawOutput {
        use burn::tensor::TensorData;
        let cols = self.dof;
        let rows = context.len() / cols;
        let channels = self.grid_channels;
        let side = ((grid.len() / channels) as f64).sqrt() as usize;
        let c = Tensor::<4>::from_data(TensorData::new(context.to_vec(), [1, 1, rows, cols]), device);
        let g = Tensor::<4>::from_data(TensorData::new(grid.to_vec(), [1, channels, side, side]), device);
        let probe = (!probe.is_empty())
            .then(|| Tensor::<2>::from_data(TensorData::new(probe.to_vec(), [1, probe.len()]), device));
        let p = self.forward(c, g, probe);
        let read = |d: burn::tensor::TensorData| d.as_slice::<f32>().expect("f32 outputs").to_vec();
        flashplan_learned::hot::RawOutput {
            feasibility_logit: read(p.feasibility_logit.into_data())[0],
            s: read(p.s.into_data()),
            q: read(p.q.into_data()),
            choice: p.choice_logits.map(|c| read(c.into_data())).unwrap_or_default(),
            detour: p.detour_logits.map(|c| read(c.into_data())).unwrap_or_default(),
        }
    }
}

//! The planning hot path: the network's eval-mode forward over the SAME safetensors weights as
//! the burn model, without the framework. BatchNorm is folded into the convolutions at load
//! time, a convolution is im2col (row copies: one per input channel, kernel tap and output
//! row, zero where the padding is) + one GEMM (the `gemm` crate, the one burn's CPU backend uses) with the folded bias and ReLU fused, a dense layer is a row-streaming GEMV that skips the zeros ReLU leaves behind, and all
//! buffers live in a reusable [`Workspace`]: a forward allocates nothing.
use std::collections::HashMap;

use safetensors::{Dtype, SafeTensors};

use crate::config::NetworkConfig;
use crate::NetworkError;

/// BatchNorm's epsilon in burn's default configuration (used by the training model).
const BN_EPSILON: f32 = 1e-5;

/// Raw outputs of one forward pass (before post-processing).
#[derive(Debug, Clone, PartialEq)]
pub struct RawOutput {
    pub feasibility_logit: f32,
    /// Sigmoid of the time head, N values.
    pub s: Vec<f32>,
    /// Normalized path points of the K hypotheses, K x N x 7 row-major.
    pub q: Vec<f32>,
    /// Choice logits over the candidates (see [`crate::model::Prediction::choice_logits`]);
    /// empty with a single candidate.
    pub choice: Vec<f32>,
    /// Detour logits, one per library row (see [`crate::model::Prediction::detour_logits`]);
    /// empty without a library.
    pub detour: Vec<f32>,
}

/// Named f32 tensors read from a safetensors file.
pub struct WeightFile {
    tensors: HashMap<String, (Vec<usize>, Vec<f32>)>,
}

impl WeightFile {
    pub fn from_bytes(bytes: &[u8], origin: &str) -> Result<WeightFile, NetworkError> {
        let st = SafeTensors::deserialize(bytes)
            .map_err(|e| NetworkError::Weights(format!("{origin}: not a safetensors file: {e}")))?;
        let mut tensors = HashMap::new();
        for (name, view) in st.tensors() {
            if view.dtype() != Dtype::F32 {
                continue; // step counters and the like
            }
            let data = view.data().chunks_exact(4).map(|c| f32::from_le_bytes(c.try_into().expect("4"))).collect();
            tensors.insert(name, (view.shape().to_vec(), data));
        }
        Ok(WeightFile { tensors })
    }

    /// The tensor `name`, checked against the expected shape.
    pub fn get(&self, name: &str, shape: &[usize]) -> Result<&[f32], NetworkError> {
        let (s, data) =
            self.tensors.get(name).ok_or_else(|| NetworkError::Weights(format!("tensor `{name}` is missing")))?;
        if s != shape {
            return Err(NetworkError::Weights(format!(
                "tensor `{name}` has shape {s:?}, the configuration needs {shape:?}"
            )));
        }
        if data.iter().any(|v| !v.is_finite()) {
            return Err(NetworkError::Weights(format!("tensor `{name}` holds non-finite values")));
        }
        Ok(data)
    }
}

/// A 3x3 convolution (padding 1) with BatchNorm folded in, then ReLU.
#[derive(Debug, Clone)]
struct Conv {
    cin: usize,
    cout: usize,
    in_hw: (usize, usize),
    out_hw: (usize, usize),
    stride: usize,
    /// [cout, cin * 9], row-major.
    weight: Vec<f32>,
    bias: Vec<f32>,
}

impl Conv {
    fn load(
        w: &WeightFile,
        prefix: &str,
        cin: usize,
        cout: usize,
        stride: usize,
        in_hw: (usize, usize),
    ) -> Result<Conv, NetworkError> {
        let kernel = w.get(&format!("{prefix}.conv.weight"), &[cout, cin, 3, 3])?;
        let conv_bias = w.get(&format!("{prefix}.conv.bias"), &[cout])?;
        let gamma = w.get(&format!("{prefix}.bn.gamma"), &[cout])?;
        let beta = w.get(&format!("{prefix}.bn.beta"), &[cout])?;
        let mean = w.get(&format!("{prefix}.bn.running_mean"), &[cout])?;
        let var = w.get(&format!("{prefix}.bn.running_var"), &[cout])?;
        let k = cin * 9;
        let mut weight = kernel.to_vec();
        let mut bias = vec![0.0; cout];
        for o in 0..cout {
            let scale = gamma[o] / (var[o] + BN_EPSILON).sqrt();
            weight[o * k..(o + 1) * k].iter_mut().for_each(|x| *x *= scale);
            bias[o] = (conv_bias[o] - mean[o]) * scale + beta[o];
        }
        let out = |n: usize| (n + 2 - 3) / stride + 1;
        let out_hw = (out(in_hw.0), out(in_hw.1));
        Ok(Conv { cin, cout, in_hw, out_hw, stride, weight, bias })
    }

    fn in_len(&self) -> usize {
        self.cin * self.in_hw.0 * self.in_hw.1
    }

    fn out_len(&self) -> usize {
        self.cout * self.out_hw.0 * self.out_hw.1
    }

    fn cols_len(&self) -> usize {
        self.cin * 9 * self.out_hw.0 * self.out_hw.1
    }

    /// im2col of `input` (cin planes) into `cols`: row (ci, ky, kx) holds input[ci, y, x] at
    /// y = oy * stride + ky - 1, x = ox * stride + kx - 1 for every output (oy, ox), 0 outside.
    /// Copied row segment by row segment: the padding only cuts the ends of a segment.
    fn im2col(&self, input: &[f32], cols: &mut [f32]) {
        let ((ih, iw), (oh, ow), s) = (self.in_hw, self.out_hw, self.stride);
        // Outputs ox whose tap kx lands inside the row: 0 <= ox * s + kx - 1 < iw.
        let span = |kx: usize, len: usize, out: usize| {
            let lo = usize::from(kx == 0);
            let hi = if len + 1 > kx { ((len + 1 - kx).div_ceil(s)).min(out) } else { 0 };
            (lo, hi.max(lo))
        };
        let mut rows = cols[..self.cols_len()].chunks_exact_mut(oh * ow);
        for plane in input[..self.in_len()].chunks_exact(ih * iw) {
            for ky in 0..3 {
                for kx in 0..3 {
                    let dst = rows.next().expect("cin x 9 rows");
                    let (lo, hi) = span(kx, iw, ow);
                    for (oy, row) in dst.chunks_exact_mut(ow).enumerate() {
                        let y = (oy * s + ky) as isize - 1;
                        if y < 0 || y >= ih as isize {
                            row.fill(0.0);
                            continue;
                        }
                        let src = &plane[y as usize * iw..][..iw];
                        row[..lo].fill(0.0);
                        row[hi..].fill(0.0);
                        if s == 1 {
                            row[lo..hi].copy_from_slice(&src[lo + kx - 1..hi + kx - 1]);
                        } else {
                            for (ox, v) in (lo..hi).zip(&mut row[lo..hi]) {
                                *v = src[ox * s + kx - 1];
                            }
                        }
                    }
                }
            }
        }
    }

    /// out = ReLU(W * im2col(input) + b); `cols` is scratch.
    fn forward(&self, input: &[f32], cols: &mut [f32], out: &mut [f32]) {
        let n = self.out_hw.0 * self.out_hw.1;
        let k = self.cin * 9;
        self.im2col(input, cols);
        let cols = &cols[..k * n];
        let out = &mut out[..self.cout * n];
        for (o, row) in out.chunks_exact_mut(n).enumerate() {
            row.fill(self.bias[o]);
        }
        // SAFETY: the slices hold exactly cout x k, k x n and cout x n row-major elements.
        // dst = 1 * dst + 1 * W cols (dst already holds the bias); column stride 1, row stride n.
        unsafe {
            gemm::gemm(
                self.cout,
                n,
                k,
                out.as_mut_ptr(),
                1,
                n as isize,
                true,
                self.weight.as_ptr(),
                1,
                k as isize,
                cols.as_ptr(),
                1,
                n as isize,
                1.0f32,
                1.0f32,
                false,
                false,
                false,
                gemm::Parallelism::None,
            );
        }
        out.iter_mut().for_each(|v| *v = v.max(0.0));
    }
}

/// y = x W + b (burn's layout: W is [d_in, d_out]), optionally ReLU.
#[derive(Debug, Clone)]
struct Dense {
    d_in: usize,
    d_out: usize,
    weight: Vec<f32>,
    bias: Vec<f32>,
}

impl Dense {
    fn load(w: &WeightFile, prefix: &str, d_in: usize, d_out: usize) -> Result<Dense, NetworkError> {
        Ok(Dense {
            d_in,
            d_out,
            weight: w.get(&format!("{prefix}.weight"), &[d_in, d_out])?.to_vec(),
            bias: w.get(&format!("{prefix}.bias"), &[d_out])?.to_vec(),
        })
    }

    /// A layer without bias (burn's `with_bias(false)`): the bias is zero.
    fn load_without_bias(w: &WeightFile, prefix: &str, d_in: usize, d_out: usize) -> Result<Dense, NetworkError> {
        Ok(Dense {
            d_in,
            d_out,
            weight: w.get(&format!("{prefix}.weight"), &[d_in, d_out])?.to_vec(),
            bias: vec![0.0; d_out],
        })
    }

    /// Stacks several layers with the same input into one (the three heads).
    fn concat(parts: &[Dense]) -> Dense {
        let d_in = parts[0].d_in;
        let d_out = parts.iter().map(|p| p.d_out).sum();
        let mut weight = Vec::with_capacity(d_in * d_out);
        for i in 0..d_in {
            for p in parts {
                weight.extend_from_slice(&p.weight[i * p.d_out..(i + 1) * p.d_out]);
            }
        }
        Dense { d_in, d_out, weight, bias: parts.iter().flat_map(|p| p.bias.iter().copied()).collect() }
    }

    fn forward(&self, x: &[f32], y: &mut [f32], relu: bool) {
        let y = &mut y[..self.d_out];
        y.copy_from_slice(&self.bias);
        self.accumulate(x, y);
        if relu {
            y.iter_mut().for_each(|v| *v = v.max(0.0));
        }
    }

    /// y += x W (the bias left out).
    fn accumulate(&self, x: &[f32], y: &mut [f32]) {
        let y = &mut y[..self.d_out];
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx512f") {
                // SAFETY: the CPU supports the features the function is compiled for.
                unsafe { accumulate_rows_avx512(&x[..self.d_in], &self.weight, y) };
            } else if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma") {
                // SAFETY: as above.
                unsafe { accumulate_rows_avx2(&x[..self.d_in], &self.weight, y) };
            } else {
                accumulate_rows(&x[..self.d_in], &self.weight, y);
            }
        }
        #[cfg(not(target_arch = "x86_64"))]
        accumulate_rows(&x[..self.d_in], &self.weight, y);
    }
}

/// y += sum_i x_i W[i, :], skipping the rows of the zeros ReLU leaves behind, four rows per
/// pass over y (a GEMV is bound by memory traffic: this reads and writes y a quarter as often).
#[inline(always)]
fn accumulate_rows(x: &[f32], weight: &[f32], y: &mut [f32]) {
    let d = y.len();
    const BLOCK: usize = 64;
    for (b, block) in x.chunks(BLOCK).enumerate() {
        let mut nonzero = [0usize; BLOCK];
        let mut m = 0;
        for (j, &v) in block.iter().enumerate() {
            if v != 0.0 {
                nonzero[m] = b * BLOCK + j;
                m += 1;
            }
        }
        let mut quads = nonzero[..m].chunks_exact(4);
        for q in &mut quads {
            let (a0, a1, a2, a3) = (x[q[0]], x[q[1]], x[q[2]], x[q[3]]);
            let r0 = &weight[q[0] * d..][..d];
            let r1 = &weight[q[1] * d..][..d];
            let r2 = &weight[q[2] * d..][..d];
            let r3 = &weight[q[3] * d..][..d];
            for j in 0..d {
                y[j] += a0 * r0[j] + a1 * r1[j] + a2 * r2[j] + a3 * r3[j];
            }
        }
        for &i in quads.remainder() {
            let (a, row) = (x[i], &weight[i * d..][..d]);
            for (yj, wj) in y.iter_mut().zip(row) {
                *yj += a * wj;
            }
        }
    }
}

/// [`accumulate_rows`] compiled for AVX2 + FMA (chosen at run time).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn accumulate_rows_avx512(x: &[f32], weight: &[f32], y: &mut [f32]) {
    accumulate_rows(x, weight, y)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn accumulate_rows_avx2(x: &[f32], weight: &[f32], y: &mut [f32]) {
    accumulate_rows(x, weight, y)
}

/// The eval-mode network, ready for the hot path.
#[derive(Debug, Clone)]
pub struct HotNetwork {
    config: NetworkConfig,
    context_stem: Conv,
    residual: Vec<(Conv, Conv)>,
    map: Vec<Conv>,
    mlp: Vec<Dense>,
    /// All heads stacked: feasibility, times, points, choice, and the detour logits or (with
    /// `detour_hidden`) the detour head's hidden layer.
    heads: Dense,
    /// The detour head's output layer after its hidden layer (`detour_hidden` > 0).
    detour_out: Option<Dense>,
    /// The detour probe's weights into that hidden layer (`detour_probe`).
    detour_probe: Option<Dense>,
    /// Outputs of the choice head (where the detour logits start after it).
    heads_choice: usize,
}

/// Reusable buffers for [`HotNetwork::forward`].
#[derive(Debug, Clone)]
pub struct Workspace {
    ctx: [Vec<f32>; 3],
    map: [Vec<f32>; 2],
    cols: Vec<f32>,
    features: Vec<f32>,
    hidden: [Vec<f32>; 2],
    heads: Vec<f32>,
}

impl HotNetwork {
    pub fn from_weights(config: &NetworkConfig, w: &WeightFile) -> Result<HotNetwork, NetworkError> {
        config.validate()?;
        let c = config.context_channels;
        let ctx_hw = (config.context_rows, config.context_cols);
        let context_stem = Conv::load(w, "context_stem", 1, c, 1, ctx_hw)?;
        let residual = (0..config.residual_blocks)
            .map(|b| {
                Ok((
                    Conv::load(w, &format!("residual.{b}.first"), c, c, 1, ctx_hw)?,
                    Conv::load(w, &format!("residual.{b}.second"), c, c, 1, ctx_hw)?,
                ))
            })
            .collect::<Result<_, NetworkError>>()?;
        let mut map = Vec::new();
        let (mut cin, mut hw) = (config.grid_channels(), (config.grid, config.grid));
        for (b, &cout) in config.map_channels.iter().enumerate() {
            let conv = Conv::load(w, &format!("map.{b}"), cin, cout, 2, hw)?;
            hw = conv.out_hw;
            cin = cout;
            map.push(conv);
        }
        let mut width = config.context_features() + config.map_features();
        let mut mlp = Vec::new();
        for (l, &h) in config.mlp_hidden.iter().enumerate() {
            mlp.push(Dense::load(w, &format!("mlp.{l}"), width, h)?);
            width = h;
        }
        let outputs = config.head_outputs();
        let mut heads = vec![
            Dense::load(w, "head_feasibility", width, outputs.feasibility)?,
            Dense::load(w, "head_s", width, outputs.s)?,
            Dense::load(w, "head_q", width, outputs.q)?,
        ];
        if outputs.choice > 0 {
            heads.push(Dense::load(w, "head_choice", width, outputs.choice)?);
        }
        let (mut detour_out, mut detour_probe) = (None, None);
        match (outputs.detour, config.detour_hidden) {
            (0, _) => {}
            (rows, 0) => heads.push(Dense::load(w, "head_detour", width, rows)?),
            (rows, hidden) => {
                heads.push(Dense::load(w, "head_detour_hidden", width, hidden)?);
                detour_out = Some(Dense::load(w, "head_detour", hidden, rows)?);
                if config.detour_probe {
                    detour_probe = Some(Dense::load_without_bias(w, "head_detour_probe", rows, hidden)?);
                }
            }
        }
        let heads = Dense::concat(&heads);
        Ok(HotNetwork {
            config: config.clone(),
            context_stem,
            residual,
            map,
            mlp,
            heads,
            detour_out,
            detour_probe,
            heads_choice: outputs.choice,
        })
    }

    pub fn config(&self) -> &NetworkConfig {
        &self.config
    }

    pub fn workspace(&self) -> Workspace {
        let ctx = self.context_stem.out_len();
        let map_max = self.map.iter().map(Conv::out_len).max().unwrap_or(0);
        let cols = self
            .map
            .iter()
            .chain(std::iter::once(&self.context_stem))
            .chain(self.residual.iter().map(|(a, _)| a))
            .map(Conv::cols_len)
            .max()
            .unwrap_or(0);
        let hidden = self.mlp.iter().map(|d| d.d_out).max().unwrap_or(0);
        Workspace {
            ctx: [vec![0.0; ctx], vec![0.0; ctx], vec![0.0; ctx]],
            map: [vec![0.0; map_max], vec![0.0; map_max]],
            cols: vec![0.0; cols],
            features: vec![0.0; self.config.context_features() + self.config.map_features()],
            hidden: [vec![0.0; hidden], vec![0.0; hidden]],
            heads: vec![0.0; self.heads.d_out],
        }
    }

    /// Values of the detour probe input [`Self::forward`] takes (one per library row with
    /// `detour_probe`, else 0).
    pub fn probe_len(&self) -> usize {
        self.config.probe_len()
    }

    /// One eval-mode forward pass. `context` is rows x 7 and `grid` C x G x G, row-major, and
    /// `probe` [`Self::probe_len`] values, as the encoders produce them. Writes the raw outputs
    /// into `out` (reused between calls).
    pub fn forward(&self, context: &[f32], grid: &[f32], probe: &[f32], ws: &mut Workspace, out: &mut RawOutput) {
        self.forward_before_detours(context, grid, ws, out);
        self.detour_scores(probe, ws, out);
    }

    /// The forward pass up to the detour scores, which need the probe: every output but
    /// `out.detour` (left empty). [`Self::detour_scores`] on the same workspace completes it;
    /// a caller that does not need them (the straight line is chosen) saves the probe.
    pub fn forward_before_detours(&self, context: &[f32], grid: &[f32], ws: &mut Workspace, out: &mut RawOutput) {
        let cfg = &self.config;
        let cells = cfg.context_rows * cfg.context_cols;
        assert_eq!(context.len(), cells, "context must be {} x {}", cfg.context_rows, cfg.context_cols);
        assert_eq!(grid.len(), cfg.grid_len(), "grid must be {} x {1} x {1}", cfg.grid_channels(), cfg.grid);
        // Context network: stem, then residual blocks (x + F(x)).
        let [x, y, z] = &mut ws.ctx;
        let len = self.context_stem.out_len();
        self.context_stem.forward(context, &mut ws.cols, x);
        for (first, second) in &self.residual {
            first.forward(x, &mut ws.cols, y);
            second.forward(y, &mut ws.cols, z);
            x[..len].iter_mut().zip(z.iter()).for_each(|(a, b)| *a += b);
        }
        let ctx_len = cfg.context_features();
        ws.features[..ctx_len].copy_from_slice(&x[..ctx_len]);
        // Map network: stride-2 conv blocks, then adaptive average pooling.
        let [a, b] = &mut ws.map;
        for (i, conv) in self.map.iter().enumerate() {
            match i {
                0 => conv.forward(grid, &mut ws.cols, a),
                _ if i % 2 == 1 => conv.forward(a, &mut ws.cols, b),
                _ => conv.forward(b, &mut ws.cols, a),
            }
        }
        let input: &[f32] = if self.map.len() % 2 == 1 { a } else { b };
        let last = self.map.last().expect("validated: non-empty");
        adaptive_average_pool(input, last.cout, last.out_hw, cfg.map_pool, &mut ws.features[ctx_len..]);
        // Shared MLP and the three heads (one stacked GEMV).
        let [h0, h1] = &mut ws.hidden;
        for (l, layer) in self.mlp.iter().enumerate() {
            match l {
                0 => layer.forward(&ws.features, h0, true),
                _ if l % 2 == 1 => layer.forward(h0, h1, true),
                _ => layer.forward(h1, h0, true),
            }
        }
        let src: &[f32] = if self.mlp.len() % 2 == 1 { h0 } else { h1 };
        self.heads.forward(src, &mut ws.heads, false);
        // The q head is an offset from the straight line q_init -> q_goal (see the burn model).
        let (n, dof, k) = (cfg.n_points, cfg.context_cols, cfg.hypotheses);
        out.feasibility_logit = ws.heads[0];
        out.s.resize(n, 0.0);
        out.q.resize(k * n * dof, 0.0);
        for i in 0..n {
            out.s[i] = sigmoid(ws.heads[1 + i]);
        }
        let deltas = &ws.heads[1 + n..1 + n + k * n * dof];
        for (q, delta) in out.q.chunks_exact_mut(n * dof).zip(deltas.chunks_exact(n * dof)) {
            for i in 0..n {
                let f = i as f32 / (n - 1) as f32;
                for j in 0..dof {
                    let line = context[j] + (context[dof + j] - context[j]) * f;
                    q[i * dof + j] = line + delta[i * dof + j];
                }
            }
        }
        let choice_start = 1 + n + k * n * dof;
        out.choice.clear();
        out.choice.extend_from_slice(&ws.heads[choice_start..choice_start + self.heads_choice]);
        out.detour.clear();
    }

    /// The detour scores into `out.detour`, once after [`Self::forward_before_detours`] on the
    /// same workspace (the probe enters the detour head's hidden layer there, in place).
    pub fn detour_scores(&self, probe: &[f32], ws: &mut Workspace, out: &mut RawOutput) {
        assert_eq!(probe.len(), self.probe_len(), "the detour probe must hold {} values", self.probe_len());
        let cfg = &self.config;
        let detour_start = 1 + cfg.n_points + cfg.hypotheses * cfg.n_points * cfg.context_cols + self.heads_choice;
        out.detour.clear();
        match &self.detour_out {
            None => out.detour.extend_from_slice(&ws.heads[detour_start..]),
            Some(layer) => {
                let hidden = &mut ws.heads[detour_start..];
                if let Some(weights) = &self.detour_probe {
                    weights.accumulate(probe, hidden);
                }
                hidden.iter_mut().for_each(|v| *v = v.max(0.0));
                out.detour.resize(layer.d_out, 0.0);
                layer.forward(hidden, &mut out.detour, false);
            }
        }
    }
}

fn sigmoid(x: f32) -> f32 {
    1.0 / (1.0 + (-x).exp())
}

/// Adaptive average pooling as burn/PyTorch define it: bin i covers rows
/// floor(i H / out) .. ceil((i + 1) H / out).
fn adaptive_average_pool(input: &[f32], channels: usize, (h, w): (usize, usize), side: usize, out: &mut [f32]) {
    for c in 0..channels {
        let plane = &input[c * h * w..(c + 1) * h * w];
        for oy in 0..side {
            let (y0, y1) = (oy * h / side, ((oy + 1) * h).div_ceil(side));
            for ox in 0..side {
                let (x0, x1) = (ox * w / side, ((ox + 1) * w).div_ceil(side));
                let mut sum = 0.0;
                for y in y0..y1 {
                    sum += plane[y * w + x0..y * w + x1].iter().sum::<f32>();
                }
                out[(c * side + oy) * side + ox] = sum / ((y1 - y0) * (x1 - x0)) as f32;
            }
        }
    }
}

impl RawOutput {
    pub fn new() -> RawOutput {
        RawOutput { feasibility_logit: 0.0, s: Vec::new(), q: Vec::new(), choice: Vec::new(), detour: Vec::new() }
    }
}

impl Default for RawOutput {
    fn default() -> Self {
        Self::new()
    }
}

//! The planning hot path: the network's eval-mode forward over the SAME safetensors weights as
//! the burn model, without the framework. BatchNorm is folded into the convolutions at load
//! time; a convolution is computed directly on channels-last activations with a zero border
//! (8 output channels x 8 positions in registers per block, AVX2 + FMA where the CPU has it),
//! with the folded bias and ReLU fused; a dense layer is a row-streaming GEMV that skips the
//! zeros ReLU leaves behind; and all buffers live in a reusable [`Workspace`]: a forward
//! allocates nothing.
use std::collections::HashMap;

use safetensors::{Dtype, SafeTensors};

use crate::config::NetworkConfig;
use crate::NetworkError;

/// BatchNorm's epsilon in burn's default configuration (used by the training model).
const BN_EPSILON: f32 = 1e-5;

/// Raw outputs of one forward pass (before post-processing).
#[derive(Debug, Clone, PartialEq)]
pub struct RawOutput {
    /// Logit of the feasibility head.
    pub feasibility_logit: f32,
    /// Sigmoid of the time head, N values.
    pub s: Vec<f32>,
    /// Normalized path points of the K hypotheses, K x N x 7 row-major.
    pub q: Vec<f32>,
    /// Choice logits over the candidates (see `flashplan_train::model::Prediction::choice_logits`);
    /// empty with a single candidate.
    pub choice: Vec<f32>,
    /// Detour logits, one per library row (see `flashplan_train::model::Prediction::detour_logits`);
    /// empty without a library.
    pub detour: Vec<f32>,
}

/// Named f32 tensors read from a safetensors file.
pub struct WeightFile {
    tensors: HashMap<String, (Vec<usize>, Vec<f32>)>,
}

impl WeightFile {
    /// Parses safetensors bytes (`origin` names them in errors).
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

/// A 3x3 convolution (padding 1) with BatchNorm folded in, then ReLU, computed directly on
/// activations stored channels-last with a one-cell zero border ("padded": (h + 2) x (w + 2) x
/// c), the layout every convolution reads and writes: the padding costs no test, and the 8
/// output channels of a position are one vector store.
#[derive(Debug, Clone)]
struct Conv {
    cin: usize,
    cout: usize,
    in_hw: (usize, usize),
    out_hw: (usize, usize),
    stride: usize,
    /// [cout / 8][ky][kx][cin][8]: cout padded to a multiple of 8 with zeros.
    weight: Vec<f32>,
    /// cout padded to a multiple of 8 with zeros.
    bias: Vec<f32>,
}

/// Output channels per block of the direct convolution (one AVX2 register).
const COUT_BLOCK: usize = 8;
/// Output positions per block: independent accumulators, enough to hide the FMA latency.
const POS_BLOCK: usize = 8;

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
        let blocks = cout.div_ceil(COUT_BLOCK);
        let mut weight = vec![0.0; blocks * 9 * cin * COUT_BLOCK];
        let mut bias = vec![0.0; blocks * COUT_BLOCK];
        for o in 0..cout {
            let scale = gamma[o] / (var[o] + BN_EPSILON).sqrt();
            bias[o] = (conv_bias[o] - mean[o]) * scale + beta[o];
            let (b, j) = (o / COUT_BLOCK, o % COUT_BLOCK);
            for ci in 0..cin {
                for tap in 0..9 {
                    weight[((b * 9 + tap) * cin + ci) * COUT_BLOCK + j] = kernel[(o * cin + ci) * 9 + tap] * scale;
                }
            }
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

    fn padded_in_len(&self) -> usize {
        padded_len(self.in_hw, self.cin)
    }

    fn padded_out_len(&self) -> usize {
        padded_len(self.out_hw, self.cout)
    }

    /// Writes `planes` (cin x H x W, the encoders' layout) padded channels-last into `padded`.
    fn pad_input(&self, planes: &[f32], padded: &mut [f32]) {
        let ((ih, iw), cin) = (self.in_hw, self.cin);
        let padded = &mut padded[..self.padded_in_len()];
        zero_border(padded, self.in_hw, cin);
        let planes = &planes[..self.in_len()];
        // The map input's 3 channels and the context's 1 with the channel count known at
        // compile time (no bounds checks in the gather: it was ~8 % of a fallback query's
        // network stage), any other count through the general loop.
        match cin {
            1 => pad_rows::<1>(planes, padded, self.in_hw),
            2 => pad_rows::<2>(planes, padded, self.in_hw),
            3 => pad_rows::<3>(planes, padded, self.in_hw),
            4 => pad_rows::<4>(planes, padded, self.in_hw),
            _ => {
                // Row by row, each cell's channels gathered: the writes stay contiguous.
                for y in 0..ih {
                    let row = &mut padded[((y + 1) * (iw + 2) + 1) * cin..][..iw * cin];
                    for (x, cell) in row.chunks_exact_mut(cin).enumerate() {
                        for (ci, v) in cell.iter_mut().enumerate() {
                            *v = planes[(ci * ih + y) * iw + x];
                        }
                    }
                }
            }
        }
    }

    /// out = ReLU(conv(input) + b), padded channels-last in and out (the border of `out`
    /// zeroed). For each block of 8 output channels and 8 output positions, 8 x 8 accumulators
    /// over the kernel's 3 rows (each 3 taps x cin adjacent values), each a broadcast input
    /// value times one weight vector: no im2col matrix, and the outputs stay in registers.
    fn forward(&self, input: &[f32], out: &mut [f32]) {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma") {
                // SAFETY: the CPU supports the features the function is compiled for.
                return unsafe { self.forward_avx2(input, out) };
            }
        }
        self.forward_with::<false>(input, out)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn forward_avx2(&self, input: &[f32], out: &mut [f32]) {
        self.forward_with::<true>(input, out)
    }

    #[inline(always)]
    fn forward_with<const FMA: bool>(&self, input: &[f32], out: &mut [f32]) {
        let ((oh, ow), s, (cin, cout)) = (self.out_hw, self.stride, (self.cin, self.cout));
        let input = &input[..self.padded_in_len()];
        let out = &mut out[..self.padded_out_len()];
        zero_border(out, self.out_hw, cout); // the interior is all written below
        let in_row = (self.in_hw.1 + 2) * cin;
        // The kernel's rows: channels-last, a row's three taps are 3 x cin adjacent values.
        let (rows, span): ([usize; 3], usize) = ([0, in_row, 2 * in_row], 3 * cin);
        let n = oh * ow;
        // Output position p (row-major): where its 3x3 window starts in `input`, and where its
        // channels go in `out`.
        let window = |p: usize| (p / ow) * s * in_row + (p % ow) * s * cin;
        let dest = |p: usize| ((p / ow + 1) * (ow + 2) + p % ow + 1) * cout;
        for block in 0..cout.div_ceil(COUT_BLOCK) {
            let weights = &self.weight[block * 9 * cin * COUT_BLOCK..][..9 * cin * COUT_BLOCK];
            let bias: &[f32; COUT_BLOCK] = self.bias[block * COUT_BLOCK..][..COUT_BLOCK].try_into().expect("8");
            let lanes = (cout - block * COUT_BLOCK).min(COUT_BLOCK);
            let mut store = |p: usize, acc: &[f32; COUT_BLOCK]| {
                let d = dest(p) + block * COUT_BLOCK;
                for (o, &v) in out[d..d + lanes].iter_mut().zip(acc) {
                    *o = v.max(0.0);
                }
            };
            let mut p = 0;
            while p + POS_BLOCK <= n {
                let windows: [usize; POS_BLOCK] = std::array::from_fn(|i| window(p + i));
                let acc = if FMA {
                    // SAFETY: FMA is only set on the path compiled for (and checked for) AVX2 + FMA.
                    #[cfg(target_arch = "x86_64")]
                    unsafe {
                        conv_block_avx2(input, span, &rows, &windows, weights, bias)
                    }
                    #[cfg(not(target_arch = "x86_64"))]
                    unreachable!()
                } else {
                    conv_block::<POS_BLOCK, false>(input, span, &rows, &windows, weights, bias)
                };
                acc.iter().enumerate().for_each(|(i, a)| store(p + i, a));
                p += POS_BLOCK;
            }
            for p in p..n {
                let acc = conv_block::<1, FMA>(input, span, &rows, &[window(p)], weights, bias);
                store(p, &acc[0]);
            }
        }
    }
}

/// Values of a padded channels-last activation of `hw` positions and `c` channels.
fn padded_len((h, w): (usize, usize), c: usize) -> usize {
    (h + 2) * (w + 2) * c
}

/// [`Conv::pad_input`]'s gather for `C` channels: rows of the C planes side by side, each
/// cell's C values written together.
fn pad_rows<const C: usize>(planes: &[f32], padded: &mut [f32], (ih, iw): (usize, usize)) {
    for y in 0..ih {
        let rows: [&[f32]; C] = std::array::from_fn(|ci| &planes[(ci * ih + y) * iw..][..iw]);
        let out = &mut padded[((y + 1) * (iw + 2) + 1) * C..][..iw * C];
        for (x, cell) in out.chunks_exact_mut(C).enumerate() {
            for ci in 0..C {
                cell[ci] = rows[ci][x];
            }
        }
    }
}

/// Zeroes the border of a padded channels-last activation (buffers are reused across shapes).
fn zero_border(padded: &mut [f32], (h, w): (usize, usize), c: usize) {
    let row = (w + 2) * c;
    padded[..row].fill(0.0);
    padded[(h + 1) * row..(h + 2) * row].fill(0.0);
    for y in 1..=h {
        padded[y * row..y * row + c].fill(0.0);
        padded[(y + 1) * row - c..(y + 1) * row].fill(0.0);
    }
}

/// The interior of a padded channels-last activation as planes (c x H x W, burn's flatten
/// order) into `planes`.
fn unpad_planes(padded: &[f32], (h, w): (usize, usize), c: usize, planes: &mut [f32]) {
    for y in 0..h {
        for x in 0..w {
            let cell = &padded[((y + 1) * (w + 2) + x + 1) * c..][..c];
            for (ci, &v) in cell.iter().enumerate() {
                planes[(ci * h + y) * w + x] = v;
            }
        }
    }
}

/// [`conv_block`] for 8 positions in AVX2 + FMA registers: 8 accumulators, one weight vector
/// and one broadcast live at a time (16 registers: the compiler's own schedule of the generic
/// kernel spilled).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn conv_block_avx2(
    input: &[f32],
    span: usize,
    rows: &[usize; 3],
    windows: &[usize; POS_BLOCK],
    weights: &[f32],
    bias: &[f32; COUT_BLOCK],
) -> [[f32; COUT_BLOCK]; POS_BLOCK] {
    use std::arch::x86_64::*;
    const _: () = assert!(POS_BLOCK == 8 && COUT_BLOCK == 8);
    let b = _mm256_loadu_ps(bias.as_ptr());
    let (mut a0, mut a1, mut a2, mut a3, mut a4, mut a5, mut a6, mut a7) = (b, b, b, b, b, b, b, b);
    assert!(weights.len() >= 3 * span * COUT_BLOCK);
    for (t, &row) in rows.iter().enumerate() {
        let cell = |i: usize| {
            let c = &input[windows[i] + row..][..span];
            c.as_ptr()
        };
        let (c0, c1, c2, c3, c4, c5, c6, c7) = (cell(0), cell(1), cell(2), cell(3), cell(4), cell(5), cell(6), cell(7));
        let w_tap = weights.as_ptr().add(t * span * COUT_BLOCK);
        for ci in 0..span {
            // SAFETY: each cell holds span values and the row span x 8 weights (checked above).
            let w = _mm256_loadu_ps(w_tap.add(ci * COUT_BLOCK));
            a0 = _mm256_fmadd_ps(_mm256_broadcast_ss(&*c0.add(ci)), w, a0);
            a1 = _mm256_fmadd_ps(_mm256_broadcast_ss(&*c1.add(ci)), w, a1);
            a2 = _mm256_fmadd_ps(_mm256_broadcast_ss(&*c2.add(ci)), w, a2);
            a3 = _mm256_fmadd_ps(_mm256_broadcast_ss(&*c3.add(ci)), w, a3);
            a4 = _mm256_fmadd_ps(_mm256_broadcast_ss(&*c4.add(ci)), w, a4);
            a5 = _mm256_fmadd_ps(_mm256_broadcast_ss(&*c5.add(ci)), w, a5);
            a6 = _mm256_fmadd_ps(_mm256_broadcast_ss(&*c6.add(ci)), w, a6);
            a7 = _mm256_fmadd_ps(_mm256_broadcast_ss(&*c7.add(ci)), w, a7);
        }
    }
    let mut out = [[0.0f32; COUT_BLOCK]; POS_BLOCK];
    for (o, a) in out.iter_mut().zip([a0, a1, a2, a3, a4, a5, a6, a7]) {
        _mm256_storeu_ps(o.as_mut_ptr(), a);
    }
    out
}

/// P output positions x 8 output channels of a direct convolution: bias + the sum over the
/// kernel's 3 rows, each `span` = 3 x cin contiguous input values (channels-last: the row's
/// three taps side by side), of input value x weight vector (`FMA`: fused, compiled where
/// the CPU has it).
#[inline(always)]
fn conv_block<const P: usize, const FMA: bool>(
    input: &[f32],
    span: usize,
    rows: &[usize; 3],
    windows: &[usize; P],
    weights: &[f32],
    bias: &[f32; COUT_BLOCK],
) -> [[f32; COUT_BLOCK]; P] {
    let mut acc = [*bias; P];
    for (t, &row) in rows.iter().enumerate() {
        let cells: [&[f32]; P] = std::array::from_fn(|i| &input[windows[i] + row..][..span]);
        let w_tap = &weights[t * span * COUT_BLOCK..][..span * COUT_BLOCK];
        for (ci, w) in w_tap.chunks_exact(COUT_BLOCK).enumerate() {
            let w: &[f32; COUT_BLOCK] = w.try_into().expect("8 lanes");
            for i in 0..P {
                let v = cells[i][ci];
                for j in 0..COUT_BLOCK {
                    acc[i][j] = if FMA { v.mul_add(w[j], acc[i][j]) } else { acc[i][j] + v * w[j] };
                }
            }
        }
    }
    acc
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

    /// [`Self::forward`] from buffer `src` to buffer `dst` of every workspace, reading each
    /// weight row once for all of them (the weights, not the activations, are the traffic).
    fn forward_batch(&self, ws: &mut [Workspace], src: Buffer, dst: Buffer, relu: bool) {
        for w in ws.iter_mut() {
            w.buffers(src, dst).1[..self.d_out].copy_from_slice(&self.bias);
        }
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx512f") {
                // SAFETY: the CPU supports the features the function is compiled for.
                unsafe { accumulate_batch_avx512(self, ws, src, dst) };
            } else if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma") {
                // SAFETY: as above.
                unsafe { accumulate_batch_avx2(self, ws, src, dst) };
            } else {
                accumulate_batch(self, ws, src, dst);
            }
        }
        #[cfg(not(target_arch = "x86_64"))]
        accumulate_batch(self, ws, src, dst);
        if relu {
            for w in ws.iter_mut() {
                w.buffers(src, dst).1[..self.d_out].iter_mut().for_each(|v| *v = v.max(0.0));
            }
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

/// y_b += sum_i x_b,i W[i, :] for every workspace b: weight row i is read once and added
/// into each y_b whose x_b,i is not a ReLU zero.
#[inline(always)]
fn accumulate_batch(layer: &Dense, ws: &mut [Workspace], src: Buffer, dst: Buffer) {
    let d = layer.d_out;
    for i in 0..layer.d_in {
        let row = &layer.weight[i * d..][..d];
        for w in ws.iter_mut() {
            let (x, y) = w.buffers(src, dst);
            let a = x[i];
            if a != 0.0 {
                for (yj, wj) in y[..d].iter_mut().zip(row) {
                    *yj += a * wj;
                }
            }
        }
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn accumulate_batch_avx512(layer: &Dense, ws: &mut [Workspace], src: Buffer, dst: Buffer) {
    accumulate_batch(layer, ws, src, dst)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn accumulate_batch_avx2(layer: &Dense, ws: &mut [Workspace], src: Buffer, dst: Buffer) {
    accumulate_batch(layer, ws, src, dst)
}

/// The activation buffers of a [`Workspace`] a dense layer reads or writes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Buffer {
    Features,
    Hidden0,
    Hidden1,
    Heads,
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
    /// The network input being convolved, padded channels-last.
    input: Vec<f32>,
    ctx: [Vec<f32>; 3],
    map: [Vec<f32>; 2],
    /// The last map activation as planes, for the pooling.
    planes: Vec<f32>,
    features: Vec<f32>,
    hidden: [Vec<f32>; 2],
    heads: Vec<f32>,
}

impl Workspace {
    /// Buffer `src` to read and buffer `dst` to write (distinct).
    fn buffers(&mut self, src: Buffer, dst: Buffer) -> (&[f32], &mut [f32]) {
        let Workspace { features, hidden: [h0, h1], heads, .. } = self;
        match (src, dst) {
            (Buffer::Features, Buffer::Hidden0) => (features, h0),
            (Buffer::Hidden0, Buffer::Hidden1) => (h0, h1),
            (Buffer::Hidden1, Buffer::Hidden0) => (h1, h0),
            (Buffer::Hidden0, Buffer::Heads) => (h0, heads),
            (Buffer::Hidden1, Buffer::Heads) => (h1, heads),
            (Buffer::Features, Buffer::Heads) => (features, heads),
            _ => unreachable!("a dense layer reads the features or a hidden buffer and writes the next"),
        }
    }
}

impl HotNetwork {
    /// The network from a configuration and its weights (BatchNorm folded into the convolutions).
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

    /// The configuration the network was built from.
    pub fn config(&self) -> &NetworkConfig {
        &self.config
    }

    /// Buffers for one forward pass at a time.
    pub fn workspace(&self) -> Workspace {
        let ctx = self.context_stem.padded_out_len();
        let map_max = self.map.iter().map(Conv::padded_out_len).max().unwrap_or(0);
        let input = self.context_stem.padded_in_len().max(self.map[0].padded_in_len());
        let last = self.map.last().map_or(0, Conv::out_len);
        let hidden = self.mlp.iter().map(|d| d.d_out).max().unwrap_or(0);
        Workspace {
            input: vec![0.0; input],
            ctx: [vec![0.0; ctx], vec![0.0; ctx], vec![0.0; ctx]],
            map: [vec![0.0; map_max], vec![0.0; map_max]],
            planes: vec![0.0; last],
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
        self.features(context, grid, ws);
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
        self.decode(context, ws, out);
    }

    /// [`Self::forward_before_detours`] for several queries at once (a goal set: one start,
    /// several goals), `inputs[b]` = (context, grid) into `ws[b]` and `outs[b]`: the
    /// convolutions per query, then every dense layer (the shared MLP and the stacked heads)
    /// reads its weights once for the whole batch. The outputs equal the single forwards'.
    pub fn forward_batch_before_detours(
        &self,
        inputs: &[(&[f32], &[f32])],
        ws: &mut [Workspace],
        outs: &mut [RawOutput],
    ) {
        assert!(ws.len() >= inputs.len() && outs.len() >= inputs.len(), "one workspace and output per query");
        let (ws, outs) = (&mut ws[..inputs.len()], &mut outs[..inputs.len()]);
        for ((context, grid), w) in inputs.iter().zip(ws.iter_mut()) {
            self.features(context, grid, w);
        }
        for (l, layer) in self.mlp.iter().enumerate() {
            let (src, dst) = match l {
                0 => (Buffer::Features, Buffer::Hidden0),
                _ if l % 2 == 1 => (Buffer::Hidden0, Buffer::Hidden1),
                _ => (Buffer::Hidden1, Buffer::Hidden0),
            };
            layer.forward_batch(ws, src, dst, true);
        }
        let src = if self.mlp.len() % 2 == 1 { Buffer::Hidden0 } else { Buffer::Hidden1 };
        self.heads.forward_batch(ws, src, Buffer::Heads, false);
        for (((context, _), w), out) in inputs.iter().zip(ws.iter()).zip(outs.iter_mut()) {
            self.decode(context, w, out);
        }
    }

    /// The convolutions: the context and map features into `ws.features`.
    fn features(&self, context: &[f32], grid: &[f32], ws: &mut Workspace) {
        let cfg = &self.config;
        let cells = cfg.context_rows * cfg.context_cols;
        assert_eq!(context.len(), cells, "context must be {} x {}", cfg.context_rows, cfg.context_cols);
        assert_eq!(grid.len(), cfg.grid_len(), "grid must be {} x {1} x {1}", cfg.grid_channels(), cfg.grid);
        // Context network: stem, then residual blocks (x + F(x)); activations padded
        // channels-last (see `Conv`), the features in burn's flatten order.
        let [x, y, z] = &mut ws.ctx;
        let stem = &self.context_stem;
        stem.pad_input(context, &mut ws.input);
        stem.forward(&ws.input, x);
        let len = stem.padded_out_len();
        for (first, second) in &self.residual {
            first.forward(x, y);
            second.forward(y, z);
            x[..len].iter_mut().zip(z.iter()).for_each(|(a, b)| *a += b);
        }
        let ctx_len = cfg.context_features();
        unpad_planes(x, stem.out_hw, stem.cout, &mut ws.features[..ctx_len]);
        // Map network: stride-2 conv blocks, then adaptive average pooling.
        let [a, b] = &mut ws.map;
        self.map[0].pad_input(grid, &mut ws.input);
        for (i, conv) in self.map.iter().enumerate() {
            match i {
                0 => conv.forward(&ws.input, a),
                _ if i % 2 == 1 => conv.forward(a, b),
                _ => conv.forward(b, a),
            }
        }
        let input: &[f32] = if self.map.len() % 2 == 1 { a } else { b };
        let last = self.map.last().expect("validated: non-empty");
        unpad_planes(input, last.out_hw, last.cout, &mut ws.planes);
        adaptive_average_pool(&ws.planes, last.cout, last.out_hw, cfg.map_pool, &mut ws.features[ctx_len..]);
    }

    /// The raw outputs from the stacked heads' values in `ws.heads`.
    fn decode(&self, context: &[f32], ws: &Workspace, out: &mut RawOutput) {
        let cfg = &self.config;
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
        let choice_start = self.choice_start();
        out.choice.clear();
        out.choice.extend_from_slice(&ws.heads[choice_start..choice_start + self.heads_choice]);
        out.detour.clear();
    }

    /// Where the choice logits start in the stacked heads' output: after the feasibility
    /// logit, the N times and the K x N x 7 points (the detour head follows the choice).
    fn choice_start(&self) -> usize {
        let cfg = &self.config;
        1 + cfg.n_points + cfg.hypotheses * cfg.n_points * cfg.context_cols
    }

    /// The detour scores into `out.detour`, once after [`Self::forward_before_detours`] on the
    /// same workspace (the probe enters the detour head's hidden layer there, in place).
    pub fn detour_scores(&self, probe: &[f32], ws: &mut Workspace, out: &mut RawOutput) {
        assert_eq!(probe.len(), self.probe_len(), "the detour probe must hold {} values", self.probe_len());
        let detour_start = self.choice_start() + self.heads_choice;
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
    /// Empty outputs (filled by the first forward).
    pub fn new() -> RawOutput {
        RawOutput { feasibility_logit: 0.0, s: Vec::new(), q: Vec::new(), choice: Vec::new(), detour: Vec::new() }
    }
}

impl Default for RawOutput {
    fn default() -> Self {
        Self::new()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A convolution with arbitrary folded weights (no BatchNorm file needed).
    fn conv(cin: usize, cout: usize, stride: usize, in_hw: (usize, usize), seed: u32) -> Conv {
        let mut state = seed;
        let mut next = || {
            state = state.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            (state >> 8) as f32 / (1u32 << 24) as f32 - 0.5
        };
        let blocks = cout.div_ceil(COUT_BLOCK);
        let mut weight = vec![0.0; blocks * 9 * cin * COUT_BLOCK];
        let mut bias = vec![0.0; blocks * COUT_BLOCK];
        for o in 0..cout {
            bias[o] = next();
            for i in 0..9 * cin {
                weight[((o / COUT_BLOCK) * 9 * cin + i) * COUT_BLOCK + o % COUT_BLOCK] = next();
            }
        }
        let out = |n: usize| (n - 1) / stride + 1;
        Conv { cin, cout, in_hw, out_hw: (out(in_hw.0), out(in_hw.1)), stride, weight, bias }
    }

    /// The textbook 3x3 convolution (padding 1) + bias + ReLU on planes.
    fn reference(c: &Conv, planes: &[f32]) -> Vec<f32> {
        let ((ih, iw), (oh, ow)) = (c.in_hw, c.out_hw);
        let mut out = vec![0.0; c.out_len()];
        for o in 0..c.cout {
            for oy in 0..oh {
                for ox in 0..ow {
                    let mut sum = c.bias[o];
                    for ci in 0..c.cin {
                        for tap in 0..9 {
                            let (y, x) =
                                ((oy * c.stride + tap / 3) as isize - 1, (ox * c.stride + tap % 3) as isize - 1);
                            if y >= 0 && x >= 0 && (y as usize) < ih && (x as usize) < iw {
                                let w = c.weight
                                    [((o / COUT_BLOCK) * 9 * c.cin + tap * c.cin + ci) * COUT_BLOCK + o % COUT_BLOCK];
                                sum += w * planes[(ci * ih + y as usize) * iw + x as usize];
                            }
                        }
                    }
                    out[(o * oh + oy) * ow + ox] = sum.max(0.0);
                }
            }
        }
        out
    }

    #[test]
    fn both_kernels_match_the_textbook_convolution() {
        // Odd sizes, a stride of 2, channel counts off the 8-lane blocks, positions off the
        // 8-position blocks: every edge of the blocking.
        for (k, &(cin, cout, stride, hw)) in
            [(1, 16, 1, (8, 7)), (3, 8, 2, (13, 9)), (5, 12, 2, (6, 6)), (16, 32, 1, (3, 1)), (4, 4, 2, (1, 1))]
                .iter()
                .enumerate()
        {
            let c = conv(cin, cout, stride, hw, k as u32 + 1);
            let planes: Vec<f32> = (0..c.in_len()).map(|i| ((i * 37 % 23) as f32 - 11.0) / 7.0).collect();
            let expected = reference(&c, &planes);
            let mut input = vec![f32::NAN; c.padded_in_len()];
            c.pad_input(&planes, &mut input);
            let mut kernels = vec![("portable", false)];
            #[cfg(target_arch = "x86_64")]
            if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma") {
                kernels.push(("avx2", true));
            }
            for (name, fma) in kernels {
                let mut out = vec![f32::NAN; c.padded_out_len()];
                if fma {
                    c.forward(&input, &mut out);
                } else {
                    c.forward_with::<false>(&input, &mut out);
                }
                let mut got = vec![0.0; c.out_len()];
                unpad_planes(&out, c.out_hw, c.cout, &mut got);
                let worst = got.iter().zip(&expected).map(|(a, b)| (a - b).abs()).fold(0.0f32, f32::max);
                assert!(worst < 1e-5, "{name} kernel, case {k}: off by {worst}");
                // The border is zero: the next layer's padding.
                let interior = c.out_len();
                let zeros = out.iter().filter(|&&v| v == 0.0).count();
                assert!(zeros >= out.len() - interior, "{name} kernel, case {k}: border not zeroed");
                assert!(out.iter().all(|v| v.is_finite()), "{name} kernel, case {k}: stale values");
            }
            assert!(expected.iter().any(|&v| v > 0.0), "case {k}: a dead layer proves nothing");
        }
    }
}

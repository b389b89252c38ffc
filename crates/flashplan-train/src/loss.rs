//! The weighted multi-task loss of SPEC 4 / the paper's eq. (5):
//! L = w_f L_f + w_s L_s + w_q L_q + w_g L_g + w_qd L_qd, with w_f = w_s = w_g = 1 and
//! w_q = w_qd = 5. Configurations are compared normalized by the joint limits ([-1, 1]), so
//! every joint weighs the same.
//!
//! With several path hypotheses the path terms (L_q, L_g, L_qd) are relaxed winner-takes-all:
//! each sample's hypothesis with the smallest weighted path loss is its winner and gets
//! 1 - epsilon of the sample's path loss, the others share epsilon (so none stops learning).
//! With several candidates a sixth term L_c, the cross-entropy of the choice head on feasible
//! samples, teaches which one to execute: the straight line where the label is one (the
//! expert went straight), else the winning hypothesis, or with the collision term on, the
//! valid (densely collision-free, within limits) hypothesis nearest the label when there is
//! one ([`loss_with`]). The straight line never takes a
//! label's path loss away from the hypotheses: competing by distance, it would win the blocked
//! queries while the hypotheses are still untrained, and they would never learn detours. With
//! one hypothesis and no straight-line candidate this is exactly the paper's loss. With a
//! detour library a seventh term L_d, the binary cross-entropy of the detour head against
//! each library row's dense validity on the sample's query, teaches it which fixed detours
//! clear the scene, and an eighth, L_r, teaches it which ONE to execute where the label
//! detours: -log of the softmax mass the head puts on the valid rows (so its argmax is a valid
//! row; the per-row BCE alone ranks the rare valid rows poorly: a model trained with it alone put a valid
//! row in its top 16 for ~70 % of the blocked queries but first for 29 %).
use burn::tensor::activation::{log_sigmoid, log_softmax};
use burn::tensor::{Tensor, TensorData};
use serde::{Deserialize, Serialize};

use crate::model::Prediction;

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
/// Weights of the loss terms (the module doc's w_f, w_s, w_q, w_g, w_qd).
pub struct LossWeights {
    /// Feasibility BCE L_f.
    pub feasibility: f64,
    /// Time MSE L_s.
    pub times: f64,
    /// Path-point MSE L_q.
    pub points: f64,
    /// Goal term L_g (the last point at q_goal).
    pub goal: f64,
    /// Smoothness term L_qd (differences of consecutive points).
    pub differences: f64,
    /// Weight of an infeasible sample in L_f relative to a feasible one. The expert finds
    /// ~98 % of random-boxes-v1 queries feasible; without a class weight the head learns to
    /// say "feasible" always. 1 gives the plain BCE of the paper.
    pub infeasible_class: f64,
    /// Weight of the choice head's cross-entropy (only with several candidates).
    #[serde(default = "unit")]
    pub choice: f64,
    /// Weight of the detour head's binary cross-entropy (only with a detour library).
    #[serde(default = "unit")]
    pub detour: f64,
    /// Weight of the detour ranking term L_r (only with a detour library; 0 = off).
    #[serde(default)]
    pub detour_rank: f64,
}

fn unit() -> f64 {
    1.0
}

/// Share of a sample's path loss that the hypotheses other than its winner get.
pub const RELAXED_WTA_EPSILON: f64 = 0.05;

impl Default for LossWeights {
    fn default() -> Self {
        LossWeights {
            feasibility: 1.0,
            times: 1.0,
            points: 5.0,
            goal: 1.0,
            differences: 5.0,
            infeasible_class: 1.0,
            choice: 1.0,
            detour: 1.0,
            detour_rank: 1.0,
        }
    }
}

/// Targets for a batch (same shapes as [`Prediction`]).
#[derive(Debug, Clone)]
pub struct Targets {
    /// 1 feasible, 0 infeasible, [B, 1].
    pub feasible: Tensor<2>,
    /// Normalized times of the path points, [B, N].
    pub s: Tensor<2>,
    /// Normalized path points, [B, N, 7].
    pub q: Tensor<3>,
    /// Normalized q_goal, [B, 7].
    pub q_goal: Tensor<2>,
    /// 1 where library detour k is a valid plan for the sample's query (densely checked with
    /// the joint limits), else 0, [B, M]; None without a library.
    pub detour_valid: Option<Tensor<2>>,
}

/// The terms and their weighted sum (scalar tensors, shape `[1]`); the path terms are the
/// winner-weighted ones, `choice` is 0 with a single candidate.
#[derive(Debug, Clone)]
pub struct LossTerms {
    /// Feasibility BCE.
    pub feasibility: Tensor<1>,
    /// Time MSE.
    pub times: Tensor<1>,
    /// Path-point MSE.
    pub points: Tensor<1>,
    /// Goal term.
    pub goal: Tensor<1>,
    /// Smoothness term.
    pub differences: Tensor<1>,
    /// Choice-head cross-entropy.
    pub choice: Tensor<1>,
    /// Mean BCE of the detour head over the batch and the library (0 without one).
    pub detour: Tensor<1>,
    /// Mean -log of the detour softmax's mass on the valid rows, over the feasible samples
    /// whose label detours and which some row clears (0 without a library or such samples).
    pub detour_rank: Tensor<1>,
    /// The weighted sum.
    pub total: Tensor<1>,
    /// Each sample's choice target (index into the choice logits' candidates).
    pub winners: Vec<usize>,
}

/// Binary cross-entropy on logits (numerically stable through log-sigmoid), mean over the
/// batch, infeasible samples weighted by `w_neg`.
pub fn bce_with_logits(logit: Tensor<2>, target: Tensor<2>, w_neg: f64) -> Tensor<1> {
    let positive = target.clone() * log_sigmoid(logit.clone());
    let negative = (target.neg() + 1.0) * log_sigmoid(logit.neg()) * w_neg;
    (positive + negative).neg().mean()
}

/// Per-sample, per-hypothesis path errors of `q` [B, K, N, 7] against the targets: mean
/// squared point error, goal error of the last point, and difference error, each [B, K].
fn path_errors(q: Tensor<4>, target: &Targets) -> [Tensor<2>; 3] {
    let [batch, k, n, dof] = q.dims();
    let per_sample = |x: Tensor<4>| -> Tensor<2> { x.mean_dim(3).mean_dim(2).reshape([batch, k]) };
    let tq: Tensor<4> = target.q.clone().unsqueeze_dim(1);
    let points = per_sample((q.clone() - tq.clone()).square());
    let goal: Tensor<4> = target.q_goal.clone().reshape([batch, 1, 1, dof]);
    let goal = per_sample((q.clone().narrow(2, n - 1, 1) - goal).square());
    let diff = |q: Tensor<4>| q.clone().narrow(2, 1, n - 1) - q.narrow(2, 0, n - 1);
    let differences = per_sample((diff(q) - diff(tq)).square());
    [points, goal, differences]
}

/// Mean over the samples with `weight` 1 of -log sum_{k valid} softmax(logits)_k, for logits and
/// 0/1 `valid` [B, M]; rows with no valid entry must have weight 0.
pub fn valid_mass_nll(logits: Tensor<2>, valid: Tensor<2>, weight: &[f32]) -> Tensor<1> {
    let [batch, _] = logits.dims();
    let device = logits.device();
    let count = weight.iter().filter(|&&w| w > 0.0).count();
    if count == 0 {
        return Tensor::<1>::zeros([1], &device);
    }
    // log-sum-exp over the valid rows of the log-softmax; invalid rows pushed to exp(-1e4) = 0.
    let masked = log_softmax(logits, 1) + (valid - 1.0) * 1e4;
    let top = masked.clone().max_dim(1).detach();
    let mass = (masked - top.clone()).exp().sum_dim(1).log() + top;
    let weight = Tensor::<2>::from_data(TensorData::new(weight.to_vec(), [batch, 1]), &device);
    (mass * weight).sum().neg() / count as f64
}

fn values<const D: usize>(t: Tensor<D>) -> Vec<f32> {
    t.into_data().as_slice::<f32>().expect("f32 tensor").to_vec()
}

/// Whether each label [B, N, 7] is a straight line: every point on the segment from its first
/// to its last point (within 1e-5 in normalized units; padded and subdivided layouts alike).
fn straight_labels(q: &Tensor<3>) -> Vec<bool> {
    let [batch, n, dof] = q.dims();
    let v = values(q.clone());
    (0..batch)
        .map(|b| {
            let point = |i: usize| &v[(b * n + i) * dof..(b * n + i + 1) * dof];
            let (a, z) = (point(0), point(n - 1));
            let axis: Vec<f32> = z.iter().zip(a).map(|(z, a)| z - a).collect();
            let len2: f32 = axis.iter().map(|x| x * x).sum();
            (1..n - 1).all(|i| {
                let p = point(i);
                let t = if len2 > 0.0 {
                    (p.iter().zip(a).zip(&axis).map(|((p, a), d)| (p - a) * d).sum::<f32>() / len2).clamp(0.0, 1.0)
                } else {
                    0.0
                };
                p.iter().zip(a).zip(&axis).map(|((p, a), d)| (p - a - t * d).powi(2)).sum::<f32>() <= 1e-10
            })
        })
        .collect()
}

/// The loss of a batch (no collision term).
pub fn loss(pred: &Prediction, target: &Targets, w: &LossWeights) -> LossTerms {
    loss_with(pred, target, w, None)
}

/// [`loss`] where `free` ([B, K] row-major, from the collision term) says which hypotheses are
/// valid plans: the choice head is then taught, where the label detours, the valid hypothesis
/// nearest the label (the nearest of all when none is valid), since the point of choosing is
/// to execute a valid path, not the one nearest an arbitrary expert detour.
pub fn loss_with(pred: &Prediction, target: &Targets, w: &LossWeights, free: Option<&[bool]>) -> LossTerms {
    let [batch, k, _, _] = pred.q.dims();
    let device = pred.q.device();
    let feasibility = bce_with_logits(pred.feasibility_logit.clone(), target.feasible.clone(), w.infeasible_class);
    let times = (pred.s.clone() - target.s.clone()).square().mean();
    let weighted = |[p, g, d]: &[Tensor<2>; 3]| p.clone() * w.points + g.clone() * w.goal + d.clone() * w.differences;
    let errors = path_errors(pred.q.clone(), target);
    let learned = values(weighted(&errors));
    let straight = pred.choice_logits.as_ref().is_some_and(|c| c.dims()[1] == k + 1);
    let ranking = pred.detour_logits.is_some() && target.detour_valid.is_some() && w.detour_rank != 0.0;
    let labels_straight = if straight || ranking { straight_labels(&target.q) } else { vec![false; batch] };
    // Winners and the per-hypothesis share of each sample's path loss.
    let mut winners = Vec::with_capacity(batch);
    let mut share = vec![0.0f32; batch * k];
    let eps = RELAXED_WTA_EPSILON;
    for b in 0..batch {
        let row = &learned[b * k..(b + 1) * k];
        let best = (0..k).min_by(|&i, &j| row[i].total_cmp(&row[j])).expect("k >= 1");
        let row_share = &mut share[b * k..(b + 1) * k];
        if k == 1 {
            row_share[0] = 1.0;
        } else {
            row_share.fill((eps / (k - 1) as f64) as f32);
            row_share[best] = (1.0 - eps) as f32;
        }
        let is_free = |i: usize| free.is_some_and(|f| f[b * k + i]);
        let choice = (0..k).filter(|&i| is_free(i)).min_by(|&i, &j| row[i].total_cmp(&row[j])).unwrap_or(best);
        winners.push(if straight && labels_straight[b] { 0 } else { choice + straight as usize });
    }
    let share = Tensor::<2>::from_data(TensorData::new(share, [batch, k]), &device);
    let [points, goal, differences] = errors.map(|e| (e * share.clone()).sum() / batch as f64);
    let choice = match &pred.choice_logits {
        Some(logits) => {
            let c = logits.dims()[1];
            let feasible = values(target.feasible.clone());
            let mut one_hot = vec![0.0f32; batch * c];
            for (b, &winner) in winners.iter().enumerate() {
                if feasible[b] > 0.5 {
                    one_hot[b * c + winner] = 1.0;
                }
            }
            let count = feasible.iter().filter(|&&f| f > 0.5).count().max(1);
            let one_hot = Tensor::<2>::from_data(TensorData::new(one_hot, [batch, c]), &device);
            (log_softmax(logits.clone(), 1) * one_hot).sum().neg() / count as f64
        }
        None => Tensor::<1>::zeros([1], &device),
    };
    // Every sample, every row: whether a detour clears a scene is a fact of the geometry,
    // whatever the expert did there.
    let detour = match (&pred.detour_logits, &target.detour_valid) {
        (Some(logits), Some(valid)) => bce_with_logits(logits.clone(), valid.clone(), 1.0),
        _ => Tensor::<1>::zeros([1], &device),
    };
    // Where the expert detoured (where the planner will not take the line) and some row clears
    // the scene: put the head's first choice on a valid row.
    let detour_rank = match (&pred.detour_logits, &target.detour_valid) {
        (Some(logits), Some(valid)) if ranking => {
            let rows = valid.dims()[1];
            let (feasible, flags) = (values(target.feasible.clone()), values(valid.clone()));
            let weight: Vec<f32> = (0..batch)
                .map(|b| {
                    let cleared = flags[b * rows..(b + 1) * rows].iter().any(|&v| v > 0.5);
                    (feasible[b] > 0.5 && !labels_straight[b] && cleared) as u8 as f32
                })
                .collect();
            valid_mass_nll(logits.clone(), valid.clone(), &weight)
        }
        _ => Tensor::<1>::zeros([1], &device),
    };
    let total = feasibility.clone() * w.feasibility
        + times.clone() * w.times
        + points.clone() * w.points
        + goal.clone() * w.goal
        + differences.clone() * w.differences
        + choice.clone() * w.choice
        + detour.clone() * w.detour
        + detour_rank.clone() * w.detour_rank;
    LossTerms { feasibility, times, points, goal, differences, choice, detour, detour_rank, total, winners }
}

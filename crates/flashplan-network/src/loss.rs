//! The weighted multi-task loss of SPEC 4 / the paper's eq. (5):
//! L = w_f L_f + w_s L_s + w_q L_q + w_g L_g + w_qd L_qd, with w_f = w_s = w_g = 1 and
//! w_q = w_qd = 5. Configurations are compared normalized by the joint limits ([-1, 1]), so
//! every joint weighs the same.
use burn::tensor::activation::log_sigmoid;
use burn::tensor::Tensor;
use serde::{Deserialize, Serialize};

use crate::model::Prediction;

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LossWeights {
    pub feasibility: f64,
    pub times: f64,
    pub points: f64,
    pub goal: f64,
    pub differences: f64,
    /// Weight of an infeasible sample in L_f relative to a feasible one. The expert finds
    /// ~98 % of random-boxes-v1 queries feasible; without a class weight the head learns to
    /// say "feasible" always. 1 gives the plain BCE of the paper.
    pub infeasible_class: f64,
}

impl Default for LossWeights {
    fn default() -> Self {
        LossWeights { feasibility: 1.0, times: 1.0, points: 5.0, goal: 1.0, differences: 5.0, infeasible_class: 1.0 }
    }
}

/// Targets for a batch (same shapes as [`Prediction`]).
#[derive(Debug, Clone)]
pub struct Targets {
    /// 1 feasible, 0 infeasible, [B, 1].
    pub feasible: Tensor<2>,
    pub s: Tensor<2>,
    /// Normalized path points, [B, N, 7].
    pub q: Tensor<3>,
    /// Normalized q_goal, [B, 7].
    pub q_goal: Tensor<2>,
}

/// The five terms and their weighted sum (scalar tensors, shape [1]).
#[derive(Debug, Clone)]
pub struct LossTerms {
    pub feasibility: Tensor<1>,
    pub times: Tensor<1>,
    pub points: Tensor<1>,
    pub goal: Tensor<1>,
    pub differences: Tensor<1>,
    pub total: Tensor<1>,
}

/// Binary cross-entropy on logits (numerically stable through log-sigmoid), mean over the
/// batch, infeasible samples weighted by `w_neg`.
pub fn bce_with_logits(logit: Tensor<2>, target: Tensor<2>, w_neg: f64) -> Tensor<1> {
    let positive = target.clone() * log_sigmoid(logit.clone());
    let negative = (target.neg() + 1.0) * log_sigmoid(logit.neg()) * w_neg;
    (positive + negative).neg().mean()
}

pub fn loss(pred: &Prediction, target: &Targets, w: &LossWeights) -> LossTerms {
    let [batch, n, dof] = pred.q.dims();
    let feasibility = bce_with_logits(pred.feasibility_logit.clone(), target.feasible.clone(), w.infeasible_class);
    let times = (pred.s.clone() - target.s.clone()).square().mean();
    let points = (pred.q.clone() - target.q.clone()).square().mean();
    let last: Tensor<2> = pred.q.clone().narrow(1, n - 1, 1).reshape([batch, dof]);
    let goal = (last - target.q_goal.clone()).square().mean();
    let diff = |q: &Tensor<3>| q.clone().narrow(1, 1, n - 1) - q.clone().narrow(1, 0, n - 1);
    let differences = (diff(&pred.q) - diff(&target.q)).square().mean();
    let total = feasibility.clone() * w.feasibility
        + times.clone() * w.times
        + points.clone() * w.points
        + goal.clone() * w.goal
        + differences.clone() * w.differences;
    LossTerms { feasibility, times, points, goal, differences, total }
}

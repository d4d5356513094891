//! The policy network of Sec. 3.1 (docs/model.md §4) and its critic.
//!
//! Input `[B, N_U, N_V, 12]` (the features of [`uav_model::sim::features`]). A feed-forward
//! embedding 12 -> H of every pair; N stacks of an agent-wise communication layer
//! (self-attention among the N_U UAVs, separately for each target) and a task-wise one
//! (among the N_V targets, separately for each UAV); each communication layer is
//! Z = BN(E + MHA(E)), C = BN(Z + FF(Z)) with h heads of d_k = d_v = H/h and
//! FF = Linear-ReLU-Linear. The policy ends in a linear layer to one logit per pair, masked
//! with -inf where infeasible, log-softmax over all N_U * N_V pairs; the critic, with a trunk
//! of its own, averages the pairs and maps them to one scalar. Nothing depends on N_U or N_V,
//! so one set of weights serves every scale. Weights start random normal with standard
//! deviation 1/sqrt(fan-in); batch norms start at scale 1, shift 0.

use tch::nn::{self, Module, ModuleT};
use tch::{Kind, Tensor};
use uav_model::sim::FEATURES;

pub use uav_plan::NetworkConfig;

fn linear(p: nn::Path, i: i64, o: i64) -> nn::Linear {
    let cfg = nn::LinearConfig {
        ws_init: nn::Init::Randn {
            mean: 0.0,
            stdev: 1.0 / (i as f64).sqrt(),
        },
        bs_init: Some(nn::Init::Const(0.0)),
        bias: true,
    };
    nn::linear(p, i, o, cfg)
}

/// Multi-head self-attention over the middle axis of `[G, S, H]`.
#[derive(Debug)]
struct SelfAttention {
    q: nn::Linear,
    k: nn::Linear,
    v: nn::Linear,
    out: nn::Linear,
    heads: i64,
}

impl SelfAttention {
    fn new(p: nn::Path, c: &NetworkConfig) -> Self {
        SelfAttention {
            q: linear(&p / "q", c.hidden, c.hidden),
            k: linear(&p / "k", c.hidden, c.hidden),
            v: linear(&p / "v", c.hidden, c.hidden),
            out: linear(&p / "out", c.hidden, c.hidden),
            heads: c.heads,
        }
    }

    fn forward(&self, x: &Tensor) -> Tensor {
        let (g, s, h) = x.size3().expect("[groups, set, hidden]");
        let dk = h / self.heads;
        let split = |t: Tensor| t.view([g, s, self.heads, dk]).transpose(1, 2);
        let (q, k, v) = (
            split(self.q.forward(x)),
            split(self.k.forward(x)),
            split(self.v.forward(x)),
        );
        // softmax(q k^T / sqrt(d_k)) v. Over sets of 3 to 50, libtorch's fused kernel is
        // the faster in f32, and two batched products in bfloat16, for inference and for
        // training (`cargo run --release -p uav-policy --example attention`).
        let mixed = if x.kind() == Kind::BFloat16 {
            let scores = q.matmul(&k.transpose(-2, -1)) * (1.0 / (dk as f64).sqrt());
            scores.softmax(-1, Kind::BFloat16).matmul(&v)
        } else {
            Tensor::scaled_dot_product_attention(
                &q,
                &k,
                &v,
                None::<Tensor>,
                0.0,
                false,
                None,
                false,
            )
        };
        let mixed = mixed.transpose(1, 2).contiguous().view([g, s, h]);
        self.out.forward(&mixed)
    }
}

/// Z = BN(E + MHA(E)), C = BN(Z + FF(Z)), over sets of shape `[G, S, H]`.
#[derive(Debug)]
struct CommunicationLayer {
    attention: SelfAttention,
    bn1: nn::BatchNorm,
    ff1: nn::Linear,
    ff2: nn::Linear,
    bn2: nn::BatchNorm,
}

fn batch_norm(p: nn::Path, h: i64) -> nn::BatchNorm {
    let cfg = nn::BatchNormConfig {
        ws_init: nn::Init::Const(1.0),
        bs_init: nn::Init::Const(0.0),
        ..Default::default()
    };
    nn::batch_norm1d(p, h, cfg)
}

/// The statistics a batch norm normalizes with.
#[derive(Clone, Copy)]
pub enum Norm<'a> {
    /// The batch's own (training mode): the learning pass. Updates the running ones.
    Batch,
    /// The running statistics of the layers (evaluation mode).
    Running,
    /// Given statistics, one (mean, variance) per batch norm in [`PolicyNet::norm_names`]'
    /// order (evaluation mode): a scale's own ([`crate::statistics`]).
    Given(&'a [(Tensor, Tensor)]),
    /// The batch's own, written into these (mean, unbiased variance) tensors in place,
    /// in the same order; the layers' running statistics are left alone.
    Record(&'a [(Tensor, Tensor)]),
}

impl From<bool> for Norm<'_> {
    fn from(train: bool) -> Self {
        if train { Norm::Batch } else { Norm::Running }
    }
}

/// The epsilon of every batch norm here (tch's default, which the layers are built with).
const BN_EPS: f64 = 1e-5;

/// Batch norm over the last axis of any tensor; `index` is the layer's place in the
/// network's order of batch norms.
fn bn(layer: &nn::BatchNorm, x: &Tensor, norm: Norm, index: usize) -> Tensor {
    let shape = x.size();
    let h = *shape.last().unwrap();
    let flat = x.reshape([-1, h]);
    // Momentum 1: where the batch's statistics are recorded, the given tensors become them.
    let with = |mean: &Tensor, var: &Tensor, training: bool| {
        flat.batch_norm(
            layer.ws.as_ref(),
            layer.bs.as_ref(),
            Some(mean),
            Some(var),
            training,
            1.0,
            BN_EPS,
            false,
        )
    };
    let out = match norm {
        Norm::Batch => layer.forward_t(&flat, true),
        Norm::Running => layer.forward_t(&flat, false),
        Norm::Given(stats) => {
            let (mean, var) = &stats[index];
            with(&mean.to_kind(x.kind()), &var.to_kind(x.kind()), false)
        }
        Norm::Record(stats) => with(&stats[index].0, &stats[index].1, true),
    };
    out.reshape(shape)
}

impl CommunicationLayer {
    fn new(p: nn::Path, c: &NetworkConfig) -> Self {
        CommunicationLayer {
            attention: SelfAttention::new(&p / "attention", c),
            bn1: batch_norm(&p / "bn1", c.hidden),
            ff1: linear(&p / "ff1", c.hidden, c.ff),
            ff2: linear(&p / "ff2", c.ff, c.hidden),
            bn2: batch_norm(&p / "bn2", c.hidden),
        }
    }

    /// `first` is the place of `bn1` in the network's order of batch norms.
    fn forward_norm(&self, e: &Tensor, norm: Norm, first: usize) -> Tensor {
        let z = bn(&self.bn1, &(e + self.attention.forward(e)), norm, first);
        let ff = self.ff2.forward(&self.ff1.forward(&z).relu());
        bn(&self.bn2, &(&z + ff), norm, first + 1)
    }
}

/// Embedding and stacks: `[B, U, V, 12]` -> `[B, U, V, H]`.
#[derive(Debug)]
pub struct Trunk {
    embedding: nn::Linear,
    /// (agent-wise, task-wise) per stack.
    stacks: Vec<(CommunicationLayer, CommunicationLayer)>,
}

impl Trunk {
    pub fn new(p: nn::Path, c: &NetworkConfig) -> Self {
        assert!(
            c.hidden % c.heads == 0,
            "hidden size must be a multiple of the heads"
        );
        Trunk {
            embedding: linear(&p / "embedding", FEATURES as i64, c.hidden),
            stacks: (0..c.stacks)
                .map(|k| {
                    let s = &p / format!("stack{k}");
                    (
                        CommunicationLayer::new(&s / "agent_wise", c),
                        CommunicationLayer::new(&s / "task_wise", c),
                    )
                })
                .collect(),
        }
    }

    pub fn forward_t(&self, x: &Tensor, train: bool) -> Tensor {
        self.forward_norm(x, train.into())
    }

    pub fn forward_norm(&self, x: &Tensor, norm: Norm) -> Tensor {
        let (b, u, v, _) = x.size4().expect("[batch, uavs, targets, features]");
        let mut e = self.embedding.forward(x);
        let h = e.size()[3];
        for (k, (agent_wise, task_wise)) in self.stacks.iter().enumerate() {
            // Among UAVs, for each target: sets of U.
            let per_target = e.permute([0, 2, 1, 3]).reshape([b * v, u, h]);
            e = agent_wise
                .forward_norm(&per_target, norm, 4 * k)
                .view([b, v, u, h])
                .permute([0, 2, 1, 3]);
            // Among targets, for each UAV: sets of V.
            let per_uav = e.reshape([b * u, v, h]);
            e = task_wise
                .forward_norm(&per_uav, norm, 4 * k + 2)
                .view([b, u, v, h]);
        }
        e
    }

    /// The names of the batch norms (below the trunk's path) in the order [`Norm::Given`]
    /// takes their statistics.
    fn norm_names(&self) -> Vec<String> {
        (0..self.stacks.len())
            .flat_map(|k| {
                ["agent_wise", "task_wise"]
                    .into_iter()
                    .flat_map(move |side| ["bn1", "bn2"].map(|bn| format!("stack{k}.{side}.{bn}")))
            })
            .collect()
    }
}

/// The policy: log-probabilities over all pairs.
#[derive(Debug)]
pub struct PolicyNet {
    trunk: Trunk,
    head: nn::Linear,
}

impl PolicyNet {
    pub fn new(p: nn::Path, c: &NetworkConfig) -> Self {
        PolicyNet {
            trunk: Trunk::new(&p / "trunk", c),
            head: linear(&p / "head", c.hidden, 1),
        }
    }

    /// Logits `[B, U * V]` with infeasible pairs at -inf. `mask` is `[B, U * V]` bool, true =
    /// feasible; a row with no feasible pair is left unmasked (a finished episode).
    pub fn logits(&self, x: &Tensor, mask: &Tensor, train: bool) -> Tensor {
        self.logits_norm(x, mask, train.into())
    }

    /// [`PolicyNet::logits`] with the batch norms' statistics chosen by `norm`.
    pub fn logits_norm(&self, x: &Tensor, mask: &Tensor, norm: Norm) -> Tensor {
        let b = x.size()[0];
        let raw = self
            .head
            .forward(&self.trunk.forward_norm(x, norm))
            .view([b, -1]);
        let any = mask.any_dim(1, true);
        let keep = mask.logical_or(&any.logical_not());
        raw.masked_fill(&keep.logical_not(), f64::NEG_INFINITY)
    }

    /// Log-probabilities `[B, U * V]` (log-softmax over all pairs).
    pub fn log_probs(&self, x: &Tensor, mask: &Tensor, train: bool) -> Tensor {
        self.log_probs_norm(x, mask, train.into())
    }

    pub fn log_probs_norm(&self, x: &Tensor, mask: &Tensor, norm: Norm) -> Tensor {
        self.logits_norm(x, mask, norm).log_softmax(-1, Kind::Float)
    }

    /// The policy's batch norms' variable names (`trunk.stack0.agent_wise.bn1`, ...), in
    /// the order [`Norm::Given`] and [`Norm::Record`] take their statistics.
    pub fn norm_names(&self) -> Vec<String> {
        self.trunk
            .norm_names()
            .into_iter()
            .map(|n| format!("trunk.{n}"))
            .collect()
    }
}

/// The critic: the expected return from a state.
#[derive(Debug)]
pub struct CriticNet {
    trunk: Trunk,
    head: nn::Linear,
}

impl CriticNet {
    pub fn new(p: nn::Path, c: &NetworkConfig) -> Self {
        CriticNet {
            trunk: Trunk::new(&p / "trunk", c),
            head: linear(&p / "head", c.hidden, 1),
        }
    }

    /// Values `[B]`.
    pub fn value(&self, x: &Tensor, train: bool) -> Tensor {
        let e = self.trunk.forward_t(x, train);
        let pooled = e.mean_dim([1i64, 2].as_slice(), false, e.kind());
        self.head.forward(&pooled).squeeze_dim(-1)
    }
}

//! bfloat16 learning with f32 master weights (`precision = "bf16"`, docs/model.md §5).
//!
//! tch's `autocast` is CUDA-only, so the learning pass runs on a copy of the policy and
//! critic whose matrices and biases are bfloat16 and whose batch norms stay f32 (libtorch
//! normalizes a bfloat16 input with f32 parameters and statistics): the matrix products
//! take the CPU's bfloat16 units (AMX, where it has them). Each update copies the f32
//! master weights in, runs the forward and backward passes on the copy, and hands its
//! gradients back in f32 to the master's Adam, and its batch-norm statistics back to the
//! master: the weights, their moments and the statistics are never rounded to bfloat16.

use std::collections::HashMap;

use tch::{Kind, Tensor, nn};

use crate::network::{CriticNet, PolicyNet};
use crate::policy::Policy;

/// The bfloat16 copy a learning pass computes with.
pub struct Bf16Copy {
    policy_vs: nn::VarStore,
    pub net: PolicyNet,
    critic_vs: nn::VarStore,
    pub critic: CriticNet,
}

/// Batch-norm variables (scale, shift, running statistics) stay f32.
fn is_batch_norm(name: &str) -> bool {
    name.split('.').any(|part| part.starts_with("bn"))
}

impl Bf16Copy {
    /// A copy of `policy`'s current weights.
    pub fn new(policy: &Policy) -> Self {
        let policy_vs = nn::VarStore::new(policy.device);
        let critic_vs = nn::VarStore::new(policy.device);
        let net = PolicyNet::new(policy_vs.root(), &policy.config);
        let critic = CriticNet::new(critic_vs.root(), &policy.config);
        tch::no_grad(|| {
            for vs in [&policy_vs, &critic_vs] {
                for (name, mut var) in vs.variables() {
                    if !is_batch_norm(&name) {
                        var.set_data(&var.to_kind(Kind::BFloat16));
                    }
                }
            }
        });
        let copy = Bf16Copy {
            policy_vs,
            net,
            critic_vs,
            critic,
        };
        copy.load_from(policy);
        copy
    }

    fn pairs<'a>(&'a self, policy: &'a Policy) -> [(&'a nn::VarStore, &'a nn::VarStore); 2] {
        [
            (&self.policy_vs, &policy.policy_vs),
            (&self.critic_vs, &policy.critic_vs),
        ]
    }

    /// Copies the master's weights (rounded to bfloat16) and batch-norm statistics in.
    pub fn load_from(&self, policy: &Policy) {
        tch::no_grad(|| {
            for (copy, master) in self.pairs(policy) {
                let master = master.variables();
                for (name, mut var) in copy.variables() {
                    var.copy_(&master[&name]);
                }
            }
        });
    }

    /// Hands the batch-norm running statistics of the passes just run back to the master.
    pub fn store_statistics(&self, policy: &Policy) {
        tch::no_grad(|| {
            for (copy, master) in self.pairs(policy) {
                let mut master = master.variables();
                for (name, var) in copy.variables() {
                    if is_batch_norm(&name) && !var.requires_grad() {
                        master.get_mut(&name).expect("same names").copy_(&var);
                    }
                }
            }
        });
    }

    /// Clears the copy's gradients.
    pub fn zero_grad(&self) {
        for vs in [&self.policy_vs, &self.critic_vs] {
            for mut var in vs.trainable_variables() {
                var.zero_grad();
            }
        }
    }

    /// The policy's and the critic's gradients by variable name, in f32.
    pub fn gradients(&self) -> [HashMap<String, Tensor>; 2] {
        [&self.policy_vs, &self.critic_vs].map(|vs| {
            vs.variables()
                .into_iter()
                .filter(|(_, v)| v.requires_grad() && v.grad().defined())
                .map(|(name, v)| (name, v.grad().to_kind(Kind::Float)))
                .collect()
        })
    }
}

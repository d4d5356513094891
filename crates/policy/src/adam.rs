//! Adam (Kingma & Ba), with the same update as `torch.optim.Adam` (no weight decay, no
//! amsgrad), written out so that its state can be saved and a resumed run continues exactly
//! where it stopped: libtorch's optimizers do not expose their moments through tch.

use tch::{Tensor, nn};

pub struct Adam {
    pub lr: f64,
    beta1: f64,
    beta2: f64,
    eps: f64,
    step: i64,
    /// The trainable variables by name (sorted), with their first and second moments.
    params: Vec<(String, Tensor, Tensor, Tensor)>,
}

impl Adam {
    /// Adam over the trainable variables of `vs` (batch-norm statistics are not trained).
    pub fn new(vs: &nn::VarStore, lr: f64) -> Self {
        let mut vars: Vec<(String, Tensor)> = vs
            .variables()
            .into_iter()
            .filter(|(_, t)| t.requires_grad())
            .collect();
        vars.sort_by(|a, b| a.0.cmp(&b.0));
        let params = vars
            .into_iter()
            .map(|(name, t)| {
                let (m, v) = (t.zeros_like(), t.zeros_like());
                (name, t, m, v)
            })
            .collect();
        Adam {
            lr,
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-8,
            step: 0,
            params,
        }
    }

    /// Updates taken so far.
    pub fn steps(&self) -> i64 {
        self.step
    }

    /// Clears the gradients, back-propagates `loss` and takes one step.
    pub fn backward_step(&mut self, loss: &Tensor) {
        self.zero_grad();
        loss.backward();
        self.step();
    }

    pub fn zero_grad(&mut self) {
        for (_, p, _, _) in &mut self.params {
            p.zero_grad();
        }
    }

    /// One step along the gradients accumulated since [`Adam::zero_grad`].
    pub fn step(&mut self) {
        let grads: Vec<Tensor> = self.params.iter().map(|(_, p, _, _)| p.grad()).collect();
        self.step_along(grads);
    }

    /// One step along `grads`, the gradients of the variables by name (those of a
    /// bfloat16 copy, in f32): a variable without one keeps its value.
    pub fn step_from(&mut self, grads: &std::collections::HashMap<String, Tensor>) {
        let grads: Vec<Tensor> = self
            .params
            .iter()
            .map(|(name, _, _, _)| {
                grads
                    .get(name)
                    .map_or_else(Tensor::new, |g| g.shallow_clone())
            })
            .collect();
        self.step_along(grads);
    }

    fn step_along(&mut self, grads: Vec<Tensor>) {
        self.step += 1;
        let t = self.step as f64;
        let (b1, b2) = (self.beta1, self.beta2);
        let step_size = self.lr / (1.0 - b1.powf(t));
        let bias2 = (1.0 - b2.powf(t)).sqrt();
        tch::no_grad(|| {
            for ((_, p, m, v), g) in self.params.iter_mut().zip(grads) {
                if !g.defined() {
                    continue;
                }
                let _ = m.g_mul_scalar_(b1).g_add_(&(&g * (1.0 - b1)));
                let _ = v.g_mul_scalar_(b2).g_add_(&(g.square() * (1.0 - b2)));
                let denom = v.sqrt() / bias2 + self.eps;
                let _ = p.g_sub_(&(&*m / denom * step_size));
            }
        });
    }

    /// The state as named tensors under `prefix.`: `step`, and `m.NAME`, `v.NAME` per variable.
    pub fn state(&self, prefix: &str) -> Vec<(String, Tensor)> {
        let mut out = vec![(format!("{prefix}.step"), Tensor::from_slice(&[self.step]))];
        for (name, _, m, v) in &self.params {
            out.push((format!("{prefix}.m.{name}"), m.shallow_clone()));
            out.push((format!("{prefix}.v.{name}"), v.shallow_clone()));
        }
        out
    }

    /// Restores what [`Adam::state`] wrote; `get` looks a tensor up by its full name.
    pub fn load_state<'a>(
        &mut self,
        prefix: &str,
        get: impl Fn(&str) -> Option<&'a Tensor>,
    ) -> Result<(), String> {
        let missing = |n: &str| format!("missing tensor `{n}`");
        let name = format!("{prefix}.step");
        let step = get(&name).ok_or_else(|| missing(&name))?;
        self.step = step.int64_value(&[0]);
        tch::no_grad(|| {
            for (var, _, m, v) in &mut self.params {
                for (kind, moment) in [("m", &mut *m), ("v", &mut *v)] {
                    let name = format!("{prefix}.{kind}.{var}");
                    let src = get(&name).ok_or_else(|| missing(&name))?;
                    if src.size() != moment.size() {
                        return Err(format!(
                            "`{name}` has shape {:?}, expected {:?}",
                            src.size(),
                            moment.size()
                        ));
                    }
                    moment.copy_(&src.to_device(moment.device()));
                }
            }
            Ok(())
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tch::nn::OptimizerConfig;
    use tch::{Device, Kind};

    /// A linear layer, with the weights of `like` when given (tests run in parallel, so
    /// libtorch's global seed cannot make two models equal).
    fn model(like: Option<&nn::VarStore>) -> (nn::VarStore, nn::Linear) {
        let mut vs = nn::VarStore::new(Device::Cpu);
        let lin = nn::linear(vs.root() / "lin", 4, 3, Default::default());
        if let Some(src) = like {
            vs.copy(src).unwrap();
        }
        (vs, lin)
    }

    fn loss(lin: &nn::Linear, x: &Tensor) -> Tensor {
        use tch::nn::Module;
        lin.forward(x).square().sum(Kind::Float)
    }

    #[test]
    fn matches_libtorch_adam() {
        let x = Tensor::from_slice(&[0.5f32, -1.0, 2.0, 0.25, 1.0, 0.0, -0.5, 3.0]).view([2, 4]);
        let (vs_a, lin_a) = model(None);
        let (vs_b, lin_b) = model(Some(&vs_a));
        let mut ours = Adam::new(&vs_a, 1e-2);
        let mut theirs = nn::Adam::default().build(&vs_b, 1e-2).unwrap();
        for _ in 0..20 {
            ours.backward_step(&loss(&lin_a, &x));
            theirs.backward_step(&loss(&lin_b, &x));
        }
        let diff = (&lin_a.ws - &lin_b.ws).abs().max().double_value(&[]);
        assert!(diff < 1e-6, "max weight difference {diff}");
        assert_eq!(ours.steps(), 20);
    }

    #[test]
    fn state_round_trip_continues_identically() {
        let x = Tensor::from_slice(&[1.0f32, 2.0, -1.0, 0.5]).view([1, 4]);
        let (vs_a, lin_a) = model(None);
        let mut a = Adam::new(&vs_a, 1e-2);
        for _ in 0..5 {
            a.backward_step(&loss(&lin_a, &x));
        }
        // A copy of the weights and the optimizer state, as a resumed run would load them.
        let (vs_b, lin_b) = model(Some(&vs_a));
        let mut b = Adam::new(&vs_b, 1e-2);
        let state: Vec<(String, Tensor)> = a
            .state("opt")
            .into_iter()
            .map(|(n, t)| (n, t.copy()))
            .collect();
        b.load_state("opt", |n| {
            state.iter().find(|(k, _)| k == n).map(|(_, t)| t)
        })
        .unwrap();
        for _ in 0..5 {
            a.backward_step(&loss(&lin_a, &x));
            b.backward_step(&loss(&lin_b, &x));
        }
        assert!(lin_a.ws.equal(&lin_b.ws));
        assert!(
            b.load_state("nothing", |_| None)
                .unwrap_err()
                .contains("nothing.step")
        );
    }
}

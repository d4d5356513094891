//! Batch-norm statistics per scale: what the decoders normalize a scale's states with, and
//! how a checkpoint stores them.
//!
//! The learning pass normalizes with the statistics of its chunk, and a chunk holds one
//! scale's states, so every scale trains its own normalization. The running statistics a
//! checkpoint carries are one momentum average over all the scales a mixed run trained on,
//! which no scale's pass ever normalized with; [`crate::calibrate`] re-estimates them for
//! each scale alone.
//!
//! A checkpoint stores them as `scale_statistics.{U}x{V}.{batch norm}.running_mean` and
//! `.running_var`; inference ([`crate::Policy::infer_log_probs`]) takes the statistics of
//! the state's scale where the checkpoint has them, its running statistics elsewhere.
//! Training never uses them: they describe the weights they were calibrated on, and
//! [`crate::TrainState::start`] drops them.

use std::collections::BTreeMap;

use tch::{Device, Kind, Tensor};
use uav_model::generator::Layout;

/// One (mean, variance) per batch norm of the policy, in [`crate::PolicyNet::norm_names`]'
/// order.
pub type Statistics = Vec<(Tensor, Tensor)>;

/// Statistics by scale (UAVs, targets).
pub type ScaleStatistics = BTreeMap<(usize, usize), Statistics>;

/// The prefix of the statistics' tensor names in a checkpoint.
pub const PREFIX: &str = "scale_statistics";

/// `statistics` as named tensors for a checkpoint (on the CPU).
pub fn named(statistics: &ScaleStatistics, norm_names: &[String]) -> Vec<(String, Tensor)> {
    let mut out = Vec::new();
    for (&(u, v), layers) in statistics {
        for (name, (mean, var)) in norm_names.iter().zip(layers) {
            let base = format!("{PREFIX}.{u}x{v}.{name}");
            out.push((format!("{base}.running_mean"), mean.to_device(Device::Cpu)));
            out.push((format!("{base}.running_var"), var.to_device(Device::Cpu)));
        }
    }
    out
}

/// The statistics among a checkpoint's `tensors`: none where it has no tensor under
/// [`PREFIX`]; an error naming the tensor where a scale's name does not parse, one of its
/// batch norms is missing or a tensor has another size than `hidden`.
pub fn from_named(
    tensors: &[(String, Tensor)],
    norm_names: &[String],
    hidden: i64,
    device: Device,
) -> Result<ScaleStatistics, String> {
    let mut scales = Vec::new();
    for (name, _) in tensors {
        let Some(rest) = name.strip_prefix(&format!("{PREFIX}.")) else {
            continue;
        };
        let scale_name = rest.split('.').next().unwrap_or_default();
        let scale = Layout::Uniform.parse_scale(scale_name).ok_or_else(|| {
            format!("`{name}`: `{scale_name}` is not a scale (UAVsxTARGETS, for example 10x3)")
        })?;
        if !scales.contains(&scale) {
            scales.push(scale);
        }
    }
    let get = |name: &str| tensors.iter().find(|(n, _)| n == name).map(|(_, t)| t);
    let mut out = ScaleStatistics::new();
    for (u, v) in scales {
        let mut layers = Vec::new();
        for norm in norm_names {
            let mut pair = Vec::new();
            for part in ["running_mean", "running_var"] {
                let name = format!("{PREFIX}.{u}x{v}.{norm}.{part}");
                let t = get(&name).ok_or_else(|| format!("missing tensor `{name}`"))?;
                if t.size() != [hidden] {
                    return Err(format!(
                        "`{name}` has shape {:?}, expected [{hidden}]",
                        t.size()
                    ));
                }
                pair.push(t.to_device(device).to_kind(Kind::Float));
            }
            let var = pair.pop().expect("two");
            layers.push((pair.pop().expect("two"), var));
        }
        out.insert((u, v), layers);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn statistics_round_trip_through_named_tensors_and_bad_names_are_refused() {
        let names: Vec<String> = ["trunk.stack0.agent_wise.bn1", "trunk.stack0.task_wise.bn2"]
            .map(String::from)
            .into();
        // Distinct values in every tensor, so that a mix-up of layers or of mean and
        // variance shows.
        let layer = |first: f64| {
            let values =
                |from: f64| Tensor::linspace(from, from + 1.0, 16, (Kind::Float, Device::Cpu));
            (values(first), values(first + 10.0))
        };
        let mut stats = ScaleStatistics::new();
        stats.insert((4, 3), vec![layer(1.0), layer(2.0)]);
        let tensors = named(&stats, &names);
        assert_eq!(tensors.len(), 2 * names.len());
        let back = from_named(&tensors, &names, 16, Device::Cpu).unwrap();
        assert_eq!(back.keys().collect::<Vec<_>>(), vec![&(4, 3)]);
        for ((m0, v0), (m1, v1)) in stats[&(4, 3)].iter().zip(&back[&(4, 3)]) {
            assert!(m0.equal(m1) && v0.equal(v1));
        }
        let mut missing = named(&stats, &names);
        missing.pop();
        let e = from_named(&missing, &names, 16, Device::Cpu).unwrap_err();
        assert!(e.contains("missing tensor `scale_statistics.4x3."), "{e}");
        let mut bad = tensors;
        bad[0].0 = "scale_statistics.4by3.trunk.stack0.agent_wise.bn1.running_mean".into();
        let e = from_named(&bad, &names, 16, Device::Cpu).unwrap_err();
        assert!(e.contains("`4by3` is not a scale"), "{e}");
    }
}

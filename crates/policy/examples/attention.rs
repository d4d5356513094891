//! Where the attention's time goes, and which form of it is faster: libtorch's fused kernel
//! against two batched products, over the sets the policy attends over (3, 10 and 50), in
//! f32 and bfloat16, for inference (no gradient) and for training (forward and backward).
//! Also a ReLU over a 35 MB activation, where page-ins show: run it once as it is and once
//! with `UAV_SYSTEM_MALLOC=1` to see what [`uav_policy::allocator`] saves.
//!
//! `cargo run --release -p uav-policy --example attention`

use std::time::Instant;

use tch::{Device, Kind, Tensor};

/// Mean milliseconds of `f` over `n` calls after one warm-up; with `backward`, each call
/// also back-propagates the sum of its result.
fn ms(n: usize, backward: bool, f: impl Fn() -> Tensor) -> f64 {
    let _ = f();
    let t = Instant::now();
    for _ in 0..n {
        let y = f();
        if backward {
            y.sum(Kind::Float).backward();
        }
    }
    t.elapsed().as_secs_f64() * 1e3 / n as f64
}

/// softmax(q k^T / sqrt(d_k)) v over `[groups, heads, set, d_k]`.
fn attend(q: &Tensor, k: &Tensor, v: &Tensor, fused: bool) -> Tensor {
    if fused {
        Tensor::scaled_dot_product_attention(q, k, v, None::<Tensor>, 0.0, false, None, false)
    } else {
        let scores = q.matmul(&k.transpose(-2, -1)) * (1.0 / (q.size()[3] as f64).sqrt());
        scores.softmax(-1, q.kind()).matmul(v)
    }
}

fn main() {
    uav_policy::allocator::keep_freed_memory();
    let (heads, dk) = (4i64, 32i64);
    // About 17,000 pair rows per pass: half an update's states at 10x3.
    let rows = 17_280i64;
    println!("| kind | set | mode | fused kernel, ms | two products, ms |\n|---|---|---|---|---|");
    for kind in [Kind::Float, Kind::BFloat16] {
        for set in [3i64, 10, 50] {
            let groups = rows / set;
            for train in [false, true] {
                let qkv = || {
                    Tensor::rand([groups, heads, set, dk], (kind, Device::Cpu))
                        .set_requires_grad(train)
                };
                let (q, k, v) = (qkv(), qkv(), qkv());
                let time = |fused| {
                    if train {
                        ms(5, true, || attend(&q, &k, &v, fused))
                    } else {
                        tch::no_grad(|| ms(5, false, || attend(&q, &k, &v, fused)))
                    }
                };
                println!(
                    "| {kind:?} | {set} | {} | {:.2} | {:.2} |",
                    if train {
                        "forward + backward"
                    } else {
                        "inference"
                    },
                    time(true),
                    time(false)
                );
            }
        }
    }
    let x = Tensor::rand([rows, 512], (Kind::Float, Device::Cpu));
    let relu = tch::no_grad(|| ms(10, false, || x.relu()));
    println!("\nReLU over a {rows} x 512 f32 activation (35 MB): {relu:.2} ms");
}

use std::time::Instant;
use tch::{Device, Kind, Tensor};
fn time(name: &str, n: usize, f: impl Fn() -> Tensor) {
    let _ = f();
    let t = Instant::now();
    for _ in 0..n {
        let y = f();
        y.sum(Kind::Float).backward();
    }
    println!(
        "{name}: {:.3} ms fwd+bwd",
        t.elapsed().as_secs_f64() * 1e3 / n as f64
    );
}
fn main() {
    uav_policy::allocator::keep_freed_memory();
    for kind in [Kind::Float, Kind::BFloat16] {
        println!("== {kind:?}");
        let opts = (kind, Device::Cpu);
        let (b, u, v, h) = (576i64, 10i64, 3i64, 128i64);
        let rows = b * u * v;
        let x = Tensor::rand([b, u, v, h], opts).set_requires_grad(true);
        let w = Tensor::rand([3 * h, h], opts).set_requires_grad(true);
        let wo = Tensor::rand([h, h], opts).set_requires_grad(true);
        let w1 = Tensor::rand([512, h], opts).set_requires_grad(true);
        let w2 = Tensor::rand([h, 512], opts).set_requires_grad(true);
        let bias = Tensor::rand([3 * h], opts).set_requires_grad(true);
        time("qkv linear", 5, || x.linear(&w, Some(&bias)));
        time("out linear", 5, || x.linear(&wo, None::<Tensor>));
        time("ff1 relu ff2", 5, || {
            x.linear(&w1, None::<Tensor>)
                .relu()
                .linear(&w2, None::<Tensor>)
        });
        time("permute-reshape", 5, || {
            x.permute([0, 2, 1, 3]).reshape([b * v, u, h])
        });
        let qkv = x.view([b * v, u, h]);
        time("split+sdpa+merge (S=10)", 5, || {
            let y = qkv
                .linear(&w, Some(&bias))
                .view([b * v, u, 3, 4, 32])
                .permute([2, 0, 3, 1, 4]);
            let m = Tensor::scaled_dot_product_attention(
                &y.get(0),
                &y.get(1),
                &y.get(2),
                None::<Tensor>,
                0.0,
                false,
                None,
                false,
            );
            m.transpose(1, 2).contiguous().view([b * v, u, h])
        });
        time("split+math+merge (S=10)", 5, || {
            let y = qkv
                .linear(&w, Some(&bias))
                .view([b * v, u, 3, 4, 32])
                .permute([2, 0, 3, 1, 4]);
            let s = y.get(0).matmul(&y.get(1).transpose(-2, -1)) * 0.17;
            let m = s.softmax(-1, kind).matmul(&y.get(2));
            m.transpose(1, 2).contiguous().view([b * v, u, h])
        });
        let qkv3 = x.view([b * u, v, h]);
        time("split+math+merge (S=3)", 5, || {
            let y = qkv3
                .linear(&w, Some(&bias))
                .view([b * u, v, 3, 4, 32])
                .permute([2, 0, 3, 1, 4]);
            let s = y.get(0).matmul(&y.get(1).transpose(-2, -1)) * 0.17;
            let m = s.softmax(-1, kind).matmul(&y.get(2));
            m.transpose(1, 2).contiguous().view([b * u, v, h])
        });
        time("split+sdpa+merge (S=3)", 5, || {
            let y = qkv3
                .linear(&w, Some(&bias))
                .view([b * u, v, 3, 4, 32])
                .permute([2, 0, 3, 1, 4]);
            let m = Tensor::scaled_dot_product_attention(
                &y.get(0),
                &y.get(1),
                &y.get(2),
                None::<Tensor>,
                0.0,
                false,
                None,
                false,
            );
            m.transpose(1, 2).contiguous().view([b * u, v, h])
        });
        let bnw = Tensor::ones([h], (Kind::Float, Device::Cpu)).set_requires_grad(true);
        let bnb = Tensor::zeros([h], (Kind::Float, Device::Cpu)).set_requires_grad(true);
        let (rm, rv) = (
            Tensor::zeros([h], (Kind::Float, Device::Cpu)),
            Tensor::ones([h], (Kind::Float, Device::Cpu)),
        );
        let x2 = x.view([rows, h]);
        time("add + bn train", 5, || {
            Tensor::batch_norm(
                &(&x2 + &x2),
                Some(&bnw),
                Some(&bnb),
                Some(&rm),
                Some(&rv),
                true,
                0.1,
                1e-5,
                false,
            )
        });
    }
}

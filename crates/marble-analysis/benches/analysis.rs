//! Analysis throughput: the whole `analyze` pipeline (GK, MSD, drag, block errors, tables,
//! figures) on one trajectory of 10⁶ frames. `cargo bench -p marble-analysis`.

use criterion::{criterion_group, criterion_main, Criterion};
use marble_analysis::input::{Params, Trajectory};
use marble_analysis::{analyze, Settings};

fn trajectory(n: usize) -> Trajectory {
    let mut s = 0x1234_5678_9abc_def1u64;
    let mut next = move || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    let (dt, a) = (0.1, (-0.1f64 / 2.0).exp());
    let mut comp = || {
        let (mut v, mut r, mut x, mut p) = (Vec::with_capacity(n), Vec::with_capacity(n), 0.0, 0.0);
        for _ in 0..n {
            v.push(x);
            r.push(p);
            x = a * x + 0.03 * next();
            p += dt * x;
        }
        (v, r)
    };
    let (c0, c1, c2) = (comp(), comp(), comp());
    Trajectory {
        source: "bench".into(),
        params: Params {
            gamma: 5.0,
            box_length: 20.0,
            box_sides: [20.0; 3],
            radius: 3.0,
            kt: 1.0,
            mass: 339.29,
            inertia: 1221.45,
            density: 3.0,
            coupling: marble_core::scene::Coupling::TunableSlip.name().into(),
            external_force: [1.0, 0.0, 0.0],
            paper_solvent: true,
            lattice: [1; 3],
            colloids: 1,
            colloid: None,
            listed: false,
        },
        dt,
        t: (0..n).map(|k| k as f64 * dt).collect(),
        w: Some([c1.0.clone(), c2.0.clone(), c0.0.clone()]),
        q: None,
        phi: None,
        u: Some([vec![0.0; n], vec![0.0; n], vec![0.0; n]]),
        f: None,
        r: [c0.1, c1.1, c2.1],
        v: [c0.0, c1.0, c2.0],
        warnings: Vec::new(),
        collective: None,
        shared_box: None,
    }
}

fn bench(c: &mut Criterion) {
    let tr = vec![trajectory(1_000_000)];
    let out = std::env::temp_dir().join("marble-analysis-bench");
    let mut g = c.benchmark_group("analyze");
    g.sample_size(10);
    g.bench_function("one_run_1e6_frames", |b| {
        b.iter(|| analyze(&tr, &Settings::default(), &out).unwrap())
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);

//! Criterion benchmarks of the kernels on the paper's L = 20 system (24 000 beads):
//! cell sort, solvent pair forces (half stencil in coloured blocks, as used, and the full
//! stencil), the Shardlow sweep, colloid shell, and a whole step. Threads: RAYON_NUM_THREADS.
//! `cargo bench -p marble-core` (whole-run throughput: `marble bench`).

use criterion::{criterion_group, criterion_main, Criterion};
use marble_core::colloid::{self, ColloidParams, COLLOID_ID};
use marble_core::scene::Scene;
use marble_core::sim::Simulation;
use marble_core::solvent::{forces_cells, forces_half, shardlow_sweep, SweepParams};
use std::hint::black_box;

fn setup(colloid: bool) -> Simulation {
    let sets = if colloid {
        vec![]
    } else {
        vec!["colloid.enabled=false".to_string()]
    };
    let sc = Scene::builtin().with_overrides(&sets).unwrap();
    let mut sim = Simulation::new(&sc).unwrap();
    for _ in 0..20 {
        sim.step(false).unwrap();
    }
    sim
}

fn kernels(c: &mut Criterion) {
    let mut sim = setup(true);
    let n = sim.n_solvent();
    c.bench_function("cell_sort_24k", |b| {
        let mut perm = Vec::new();
        let mut cells = sim.cells.clone();
        b.iter(|| cells.sort(black_box(&sim.x), &sim.y, &sim.z, &mut perm))
    });
    type Kernel = fn(
        &marble_core::cells::CellList,
        &marble_core::solvent::BeadView,
        &marble_core::solvent::PairParams,
        &marble_core::philox::NoiseKey,
        u64,
        &mut [f64],
        &mut [f64],
        &mut [f64],
    ) -> marble_core::solvent::Virial;
    let kernels: [(&str, Kernel); 2] = [
        ("solvent_pair_forces_half_stencil_24k", forces_half::<false>),
        (
            "solvent_pair_forces_full_stencil_24k",
            forces_cells::<false>,
        ),
    ];
    for (name, kernel) in kernels {
        c.bench_function(name, |b| {
            let (mut fx, mut fy, mut fz) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
            b.iter(|| {
                let view = sim.beads();
                kernel(
                    &sim.cells,
                    &view,
                    &sim.pair,
                    &sim.key,
                    black_box(sim.step),
                    &mut fx,
                    &mut fy,
                    &mut fz,
                )
            })
        });
    }
    c.bench_function("solvent_shardlow_sweep_24k", |b| {
        let p = SweepParams {
            cutoff: 1.0,
            gamma: 5.0,
            kt: 1.0,
            dt: 0.03,
        };
        let (mut vx, mut vy, mut vz) = (sim.vx.clone(), sim.vy.clone(), sim.vz.clone());
        b.iter(|| {
            shardlow_sweep::<false>(
                &sim.cells,
                [&sim.x, &sim.y, &sim.z],
                [&mut vx, &mut vy, &mut vz],
                &sim.id,
                &p,
                &sim.key,
                black_box(sim.step),
            )
        })
    });
    c.bench_function("colloid_shell_forces", |b| {
        let spec = sim.scene.colloid.clone().unwrap();
        let p = ColloidParams {
            spec: &spec,
            kt: 1.0,
            dt: 0.01,
            length: [20.0; 3],
            explicit_surface: true,
            id: COLLOID_ID,
        };
        let state = sim.colloids[0].clone();
        let (mut fx, mut fy, mut fz) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        b.iter(|| {
            colloid::forces_cells(
                &p,
                &state,
                &sim.cells,
                &sim.x,
                &sim.y,
                &sim.z,
                [&sim.vx, &sim.vy, &sim.vz],
                &sim.id,
                &sim.key,
                black_box(7),
                [&mut fx, &mut fy, &mut fz],
            )
            .unwrap()
        })
    });
    // Whole steps run inside a pool, as `marble` runs them, so that a step is one parallel
    // region (marble_core::team); called from outside a pool, its loops are plain rayon loops.
    let pool = rayon::ThreadPoolBuilder::new().build().unwrap();
    c.bench_function("whole_step_colloid_24k", |b| {
        pool.install(|| b.iter(|| sim.step(false).unwrap()))
    });
    let mut solvent = setup(false);
    c.bench_function("whole_step_solvent_24k", |b| {
        pool.install(|| b.iter(|| solvent.step(false).unwrap()))
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20);
    targets = kernels
}
criterion_main!(benches);

//! marble's files read by the field's own tools, and other engines' files read by `marble
//! analyze`, through the real binary.
//!
//! Python readers (PyPI packages gsd, MDAnalysis, ASE, pyarrow, pandas) run in a subprocess;
//! .ci/run installs them and sets MARBLE_REQUIRE_GSD, MARBLE_REQUIRE_MDANALYSIS,
//! MARBLE_REQUIRE_ASE and MARBLE_REQUIRE_PYARROW, so that CI fails when one is missing; a local
//! run without a package skips its checks with a printed reason.
#![allow(clippy::needless_range_loop)]

use marble_core::frames::{TrajectoryReader, FRAMES_FILE, SNAPSHOTS_FILE};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Command;

mod common;
use common::{gaussian, marble, tmp};

/// Whether python3 imports `module`; without it, panics when `require` is set in the
/// environment (CI), else prints why the checks are skipped.
fn have(module: &str, require: &str) -> bool {
    let ok = Command::new("python3")
        .args(["-c", &format!("import {module}")])
        .output()
        .is_ok_and(|o| o.status.success());
    if !ok {
        assert!(
            std::env::var(require).is_err(),
            "python package {module} is missing and {require} is set"
        );
        eprintln!("note: python package {module} not installed; its checks are skipped (pip install {module})");
    }
    ok
}

/// Runs a python script with arguments; its stdout parsed as JSON.
fn python(script: &str, args: &[&str]) -> Value {
    let o = Command::new("python3")
        .arg("-c")
        .arg(script)
        .args(args)
        .output()
        .expect("python3 runs");
    assert!(
        o.status.success(),
        "python failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    serde_json::from_slice(&o.stdout)
        .unwrap_or_else(|e| panic!("{e}: {}", String::from_utf8_lossy(&o.stdout)))
}

/// A small run whose colloid, pushed by a constant force, crosses the box faces (L = 11,
/// 1000 steps, frames every 10 steps, snapshots every 50).
fn driven_run(d: &Path) -> PathBuf {
    let run = d.join("run");
    let (code, _, stderr) = marble(&[
        "simulate",
        "--quiet",
        "--set",
        "box.length=11",
        "--set",
        "run.steps=1000",
        "--set",
        "run.equilibration=0",
        "--set",
        "output.every=10",
        "--set",
        "output.snapshot_every=50",
        "--set",
        "colloid.external_force=[400.0,0.0,0.0]",
        "--out",
        run.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{stderr}");
    run
}

/// What the run's files hold: per snapshot (step, t, colloid unwrapped centre, bead 0..K
/// positions and velocities) and the frames' colloid velocity and orientation by step.
struct Truth {
    steps: Vec<u64>,
    colloid: Vec<[f64; 3]>,
    velocity: Vec<[f64; 3]>,
    orientation: Vec<[f64; 4]>,
    beads: Vec<Vec<[f32; 6]>>,
    mass: f64,
}

fn truth(run: &Path) -> Truth {
    let mut s = TrajectoryReader::open(&run.join(SNAPSHOTS_FILE)).unwrap();
    let f = TrajectoryReader::open(&run.join(FRAMES_FILE)).unwrap();
    let idx = |k: &str| f.field(k).unwrap();
    let frames: Vec<_> = f.frames().unwrap().collect();
    let scene = marble_core::scene::Scene::from_toml_str(&s.header.scene).unwrap();
    let mut t = Truth {
        steps: vec![],
        colloid: vec![],
        velocity: vec![],
        orientation: vec![],
        beads: vec![],
        mass: scene.colloid.unwrap().mass,
    };
    for k in 0..s.n_records {
        let snap = s.snapshot(k).unwrap();
        let fr = frames.iter().find(|fr| fr.step == snap.step).unwrap();
        t.velocity
            .push(["vx", "vy", "vz"].map(|n| fr.values[idx(n)]));
        t.orientation
            .push(["qw", "qx", "qy", "qz"].map(|n| fr.values[idx(n)]));
        t.steps.push(snap.step);
        t.colloid.push(snap.colloid);
        t.beads.push(snap.beads[..50].to_vec());
    }
    t
}

/// The nearest-image displacement of a bead's wrapped coordinate between two snapshots: its
/// true displacement while it moves less than L/2 (beads move ~1 σ between these snapshots).
fn min_image(a: f32, b: f32, l: f64) -> f64 {
    let d = b as f64 - a as f64;
    d - l * (d / l).round()
}

const L: f64 = 11.0;

/// GSD read by HOOMD's `gsd` package and by MDAnalysis: type names `solvent`/`colloid` with
/// their masses (MDAnalysis: 1, not sulfur's 32.06) and diameters (colloid 2R = 6); positions
/// in the centred box with images such that position + image·L + L/2 is the colloid's
/// unwrapped centre of the frames (which crosses the box faces: some image ≠ 0) and each
/// bead's unwrapped displacement is its nearest-image one; velocities and the orientation equal
/// the frames' and snapshots' to f32 rounding; configuration/step and log/marble/time = step ·
/// dt per frame.
#[test]
fn gsd_export_read_by_gsd_and_mdanalysis() {
    let d = tmp("interop-gsd");
    let run = driven_run(&d);
    let gsd = run.join("trajectory.gsd");
    let (code, stdout, stderr) = marble(&["export", run.to_str().unwrap(), "--format", "gsd"]);
    assert_eq!(code, 0, "{stderr}");
    assert!(
        stdout.contains("21 frames") && stdout.contains("0.5 τ apart"),
        "{stdout}"
    );
    let truth = truth(&run);
    if have("gsd.hoomd", "MARBLE_REQUIRE_GSD") {
        let script = r#"
import gsd.hoomd, json, sys
out = []
with gsd.hoomd.open(sys.argv[1], 'r') as t:
    for f in t:
        p = f.particles
        out.append(dict(step=int(f.configuration.step), box=[float(x) for x in f.configuration.box],
            time=float(f.log['marble/time'][0]), dt=float(f.log['marble/dt'][0]),
            types=list(p.types), typeid=[int(x) for x in p.typeid[-2:]],
            mass=[float(x) for x in p.mass[-2:]], diameter=[float(x) for x in p.diameter[-2:]],
            pos=p.position[list(range(50)) + [-1]].tolist(), image=p.image[list(range(50)) + [-1]].tolist(),
            vel=p.velocity[list(range(50)) + [-1]].tolist(), q=p.orientation[-1].tolist(),
            inertia=p.moment_inertia[-1].tolist(), n=int(p.N)))
print(json.dumps(out))
"#;
        let frames = python(script, &[gsd.to_str().unwrap()]);
        let frames = frames.as_array().unwrap();
        assert_eq!(frames.len(), truth.steps.len());
        let mut colloid_images = 0;
        let mut bead_images = 0;
        let mut checked = 0;
        for (k, f) in frames.iter().enumerate() {
            let num = |v: &Value| v.as_f64().unwrap();
            assert_eq!(f["step"].as_u64().unwrap(), truth.steps[k]);
            let t_expected: f64 = format!("{:.2}", truth.steps[k] as f64 * 0.01)
                .parse()
                .unwrap();
            assert_eq!(num(&f["time"]), t_expected, "time of frame {k}");
            assert_eq!(num(&f["dt"]), 0.01);
            assert_eq!(f["types"], serde_json::json!(["solvent", "colloid"]));
            assert_eq!(f["typeid"], serde_json::json!([0, 1]));
            assert_eq!(num(&f["mass"][0]), 1.0);
            assert_eq!(num(&f["mass"][1]), truth.mass as f32 as f64);
            assert_eq!(f["diameter"], serde_json::json!([1.0, 6.0]));
            assert_eq!(
                f["box"],
                serde_json::json!([11.0, 11.0, 11.0, 0.0, 0.0, 0.0])
            );
            let pos = f["pos"].as_array().unwrap();
            let img = f["image"].as_array().unwrap();
            let vel = f["vel"].as_array().unwrap();
            for a in 0..3 {
                let p = num(&pos[50][a]);
                let i = num(&img[50][a]);
                assert!(
                    (-5.5..5.5).contains(&p),
                    "colloid position {p} outside the box"
                );
                let u = p + i * L + 0.5 * L;
                assert!(
                    (u - truth.colloid[k][a]).abs() < 2e-5 * truth.colloid[k][a].abs().max(L),
                    "frame {k} axis {a}: unwrapped {u} vs frames {}",
                    truth.colloid[k][a]
                );
                colloid_images += (i != 0.0) as usize;
                let v = num(&vel[50][a]);
                let want = truth.velocity[k][a];
                assert!(
                    (v - want).abs() <= 1e-6 * want.abs().max(1e-3),
                    "{v} vs {want}"
                );
            }
            for (c, want) in f["q"].as_array().unwrap().iter().zip(truth.orientation[k]) {
                assert!((num(c) - want).abs() < 1e-6, "orientation {c} vs {want}");
            }
            assert!((num(&f["inertia"][0]) - 0.4 * truth.mass * 9.0).abs() < 1e-3 * truth.mass);
            for b in 0..50 {
                for a in 0..3 {
                    // As f32: serde_json parses floats to within an ulp of f64.
                    assert_eq!(num(&vel[b][a]) as f32, truth.beads[k][b][3 + a]);
                    bead_images += (num(&img[b][a]) != 0.0) as usize;
                    if k > 0 {
                        let prev = &frames[k - 1];
                        let u = |f: &Value| num(&f["pos"][b][a]) + num(&f["image"][b][a]) * L;
                        let gsd_move = u(f) - u(prev);
                        let true_move =
                            min_image(truth.beads[k - 1][b][a], truth.beads[k][b][a], L);
                        assert!(
                            (gsd_move - true_move).abs() < 1e-5,
                            "bead {b} axis {a} frame {k}: {gsd_move} vs {true_move}"
                        );
                        checked += 1;
                    }
                }
            }
        }
        assert!(
            colloid_images > 0,
            "the colloid never left the box: the test checks no image"
        );
        assert!(
            bead_images > 0,
            "no bead crossed a face: the test checks no bead image"
        );
        eprintln!("gsd: {} frames, {checked} bead moves and the colloid (nonzero image in {colloid_images} frame-axes) unwrapped as the run's", frames.len());
    }
    if have("MDAnalysis", "MARBLE_REQUIRE_MDANALYSIS") {
        let script = r#"
import MDAnalysis as mda, json, sys, warnings
warnings.simplefilter('ignore')
u = mda.Universe(sys.argv[1], dt=0.5)
out = dict(types=sorted(set(u.atoms.types)), masses=[float(u.atoms.masses[0]), float(u.atoms.masses[-1])],
           radius=float(u.atoms.radii[-1]), n_frames=u.trajectory.n_frames, frames=[])
for ts in u.trajectory:
    out['frames'].append(dict(time=float(ts.time), step=int(ts.data['step']), dims=[float(x) for x in ts.dimensions],
                              colloid=[float(x) for x in u.atoms.positions[-1]]))
print(json.dumps(out))
"#;
        let m = python(script, &[gsd.to_str().unwrap()]);
        assert_eq!(m["types"], serde_json::json!(["colloid", "solvent"]));
        let masses: Vec<f64> = m["masses"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect();
        assert_eq!(
            masses[0], 1.0,
            "MDAnalysis mass of a solvent bead (sulfur would be 32.06)"
        );
        assert!((masses[1] - truth.mass).abs() < 1e-3);
        assert_eq!(m["radius"].as_f64().unwrap(), 3.0);
        for (k, f) in m["frames"].as_array().unwrap().iter().enumerate() {
            assert_eq!(f["step"].as_u64().unwrap(), truth.steps[k]);
            // MDAnalysis takes no time from a GSD file: dt= (the snapshot interval the export
            // prints) gives t = frame · dt, the run's time of each snapshot.
            assert!((f["time"].as_f64().unwrap() - truth.steps[k] as f64 * 0.01).abs() < 1e-9);
            assert_eq!(
                f["dims"],
                serde_json::json!([11.0, 11.0, 11.0, 90.0, 90.0, 90.0])
            );
            for a in 0..3 {
                let p = f["colloid"][a].as_f64().unwrap() + 0.5 * L;
                let wrapped = truth.colloid[k][a] - L * (truth.colloid[k][a] / L).floor();
                assert!(
                    (p - wrapped).abs() < 1e-4 || (p - wrapped).abs() > L - 1e-4,
                    "{p} vs {wrapped}"
                );
            }
        }
        eprintln!(
            "MDAnalysis: types {}, masses {masses:?}, {} frames",
            m["types"], m["n_frames"]
        );
    }
    // marble analyze reads its own GSD back: the colloid by its type name, the box, mass and
    // radius from the file, the time from log/marble/time.
    let out = d.join("an-gsd");
    let (code, _, stderr) = marble(&[
        "analyze",
        gsd.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--msd-t-min",
        "1",
        "--gk-cutoff",
        "1",
    ]);
    assert_eq!(code, 0, "{stderr}");
    let a: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("analysis.json")).unwrap()).unwrap();
    let p = &a["groups"][0]["params"];
    assert_eq!(p["box_length"].as_f64().unwrap(), 11.0);
    assert_eq!(p["radius"].as_f64().unwrap(), 3.0);
    assert!(
        (p["mass"].as_f64().unwrap() - truth.mass).abs() < 1e-3,
        "{p}"
    );
    for (args, expected) in [
        (
            vec!["--type", "nosuch"],
            "--type nosuch: no such type (types in the file: solvent (",
        ),
        (vec!["--type", "solvent"], "type solvent has "),
        (
            vec!["--id", "99999"],
            "--id 99999: no such particle (the file has particles 0 to ",
        ),
    ] {
        let mut argv = vec![
            "analyze",
            gsd.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ];
        argv.extend(args);
        let (code, _, stderr) = marble(&argv);
        assert_eq!(code, 2, "{stderr}");
        assert_eq!(stderr.lines().count(), 1, "{stderr}");
        assert!(
            stderr.contains("trajectory.gsd: ") && stderr.contains(expected),
            "{stderr}"
        );
    }
    let _ = std::fs::remove_dir_all(&d);
}

/// Extended XYZ read by ASE: every frame's Time = step · dt, Step, the cubic cell with
/// periodic boundaries, masses (colloid M), velocities (from ASE's momenta and masses) equal to
/// the run's to f32 rounding, and positions + map_shift · L equal to the colloid's unwrapped
/// centre; the comment line names OVITO's properties (velo, radius, map_shift).
#[test]
fn xyz_export_read_by_ase() {
    let d = tmp("interop-xyz");
    let run = driven_run(&d);
    let xyz = run.join("trajectory.xyz");
    let (code, _, stderr) = marble(&["export", run.to_str().unwrap(), "--format", "xyz"]);
    assert_eq!(code, 0, "{stderr}");
    let text = std::fs::read_to_string(&xyz).unwrap();
    let comment = text.lines().nth(1).unwrap();
    assert!(
        comment.contains("Properties=species:S:1:pos:R:3:velo:R:3:radius:R:1:map_shift:I:3")
            && comment.contains("pbc=\"T T T\"")
            && comment.contains("Time=0 Step=0 dt=0.01"),
        "{comment}"
    );
    let truth = truth(&run);
    if !have("ase", "MARBLE_REQUIRE_ASE") {
        return;
    }
    let script = r#"
import ase.io, json, sys
out = []
for a in ase.io.read(sys.argv[1], index=':'):
    v = a.get_velocities()
    out.append(dict(time=float(a.info['Time']), step=int(a.info['Step']), cell=a.cell.lengths().tolist(), pbc=a.pbc.tolist(),
        masses=[float(a.get_masses()[0]), float(a.get_masses()[-1])], symbols=sorted(set(a.get_chemical_symbols())),
        vel=v[list(range(50)) + [-1]].tolist(), velo=a.arrays['velo'][-1].tolist(),
        colloid=(a.positions[-1] + a.arrays['map_shift'][-1] * a.cell.lengths()).tolist()))
print(json.dumps(out))
"#;
    let frames = python(script, &[xyz.to_str().unwrap()]);
    let frames = frames.as_array().unwrap();
    assert_eq!(frames.len(), truth.steps.len());
    for (k, f) in frames.iter().enumerate() {
        let num = |v: &Value| v.as_f64().unwrap();
        let t_expected: f64 = format!("{:.2}", truth.steps[k] as f64 * 0.01)
            .parse()
            .unwrap();
        assert_eq!(num(&f["time"]), t_expected);
        assert_eq!(f["step"].as_u64().unwrap(), truth.steps[k]);
        assert_eq!(f["cell"], serde_json::json!([11.0, 11.0, 11.0]));
        assert_eq!(f["pbc"], serde_json::json!([true, true, true]));
        assert_eq!(
            f["symbols"],
            serde_json::json!(["X"]),
            "ASE's dummy atoms (Z = 0)"
        );
        assert_eq!(num(&f["masses"][0]), 1.0);
        assert!((num(&f["masses"][1]) - truth.mass).abs() < 1e-3);
        for a in 0..3 {
            let want = truth.velocity[k][a];
            for v in [num(&f["vel"][50][a]), num(&f["velo"][a])] {
                assert!(
                    (v - want).abs() <= 1e-6 * want.abs().max(1e-3),
                    "{v} vs {want}"
                );
            }
            for b in 0..50 {
                let want = truth.beads[k][b][3 + a] as f64;
                let v = num(&f["vel"][b][a]);
                assert!(
                    (v - want).abs() <= 1e-6 * want.abs().max(1e-3),
                    "{v} vs {want}"
                );
            }
            let u = num(&f["colloid"][a]);
            assert!(
                (u - truth.colloid[k][a]).abs() < 2e-5 * L.max(u.abs()),
                "{u} vs {}",
                truth.colloid[k][a]
            );
        }
    }
    eprintln!(
        "ase: {} frames, velocities, masses, times and unwrapped colloid as the run's",
        frames.len()
    );
    let _ = std::fs::remove_dir_all(&d);
}

/// Tables read by pyarrow and pandas: no string_view column anywhere (pyarrow before 15 reads
/// them), `inputs` large_string, `group` and `step` int64, the metadata keys in the Parquet
/// schema and in the CSV's sidecar; the colloid table keeps step, the quaternion and the
/// torque, and its times are step · dt as printed (0.3, never 0.30000000000000004).
#[test]
fn tables_read_by_pyarrow_and_pandas() {
    let d = tmp("interop-tables");
    let run = driven_run(&d);
    for f in ["csv", "parquet"] {
        let (code, _, stderr) = marble(&["export", run.to_str().unwrap(), "--format", f]);
        assert_eq!(code, 0, "{stderr}");
    }
    let an = d.join("analysis");
    let (code, _, stderr) = marble(&[
        "analyze",
        run.to_str().unwrap(),
        "--out",
        an.to_str().unwrap(),
        "--msd-t-min",
        "0.5",
        "--gk-cutoff",
        "0.5",
    ]);
    assert_eq!(code, 0, "{stderr}");
    // The CSV's times, as written, carry at most dt's two decimals.
    let csv = std::fs::read_to_string(run.join("colloid.csv")).unwrap();
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    for c in [
        "step", "t", "x", "vx", "wx", "qw", "qz", "tx", "ty", "tz", "fx", "ux",
    ] {
        assert!(header.contains(&c), "colloid table lacks {c}: {header:?}");
    }
    for line in csv.lines().skip(1) {
        let cells: Vec<&str> = line.split(',').collect();
        let (step, t) = (cells[0].parse::<u64>().unwrap(), cells[1]);
        let decimals = t.split_once('.').map_or(0, |x| x.1.len());
        assert!(decimals <= 2, "t = {t}");
        assert_eq!(
            t.parse::<f64>().unwrap(),
            format!("{:.2}", step as f64 * 0.01).parse::<f64>().unwrap()
        );
    }
    for stem in ["vacf", "msd", "green_kubo", "summary", "windows"] {
        let t = std::fs::read_to_string(an.join(format!("{stem}.csv"))).unwrap();
        let col = t
            .lines()
            .next()
            .unwrap()
            .split(',')
            .position(|c| c == "t" || c == "t_start");
        for line in t.lines().skip(1) {
            let cells: Vec<&str> = line.split(',').collect();
            if let Some(c) = col {
                assert!(cells[c].len() <= 12, "{stem}: t = {}", cells[c]);
            }
            let g = header_index(&t, "group");
            assert!(
                cells[g].parse::<i64>().is_ok(),
                "{stem}: group {}",
                cells[g]
            );
        }
        let side: Value = serde_json::from_str(
            &std::fs::read_to_string(an.join(format!("{stem}.csv.meta.json"))).unwrap(),
        )
        .unwrap();
        assert_eq!(
            side["marble.parameters"]["groups"][0]["params"]["box_length"],
            11.0
        );
    }
    let side: Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("colloid.csv.meta.json")).unwrap())
            .unwrap();
    assert_eq!(side["marble.units"]["t"], "τ");
    assert_eq!(side["marble.units"]["tz"], "ε");
    assert_eq!(side["marble.parameters"]["dt"], 0.01);
    if !have("pyarrow", "MARBLE_REQUIRE_PYARROW") {
        return;
    }
    let script = r#"
import pyarrow.parquet as pq, json, sys
out = {}
for p in sys.argv[1:]:
    t = pq.read_table(p)
    md = {k.decode(): v.decode() for k, v in (t.schema.metadata or {}).items()}
    out[p.split('/')[-1]] = dict(types={f.name: str(f.type) for f in t.schema}, keys=sorted(md),
        units=json.loads(md.get('marble.units', '{}')), params=json.loads(md.get('marble.parameters', 'null')), rows=t.num_rows)
print(json.dumps(out))
"#;
    let files: Vec<String> = [
        "summary",
        "vacf",
        "msd",
        "green_kubo",
        "windows",
        "rotation",
    ]
    .iter()
    .map(|s| an.join(format!("{s}.parquet")))
    .chain([run.join("colloid.parquet")])
    .filter(|p| p.exists())
    .map(|p| p.display().to_string())
    .collect();
    let argv: Vec<&str> = files.iter().map(|s| s.as_str()).collect();
    let r = python(script, &argv);
    for (name, t) in r.as_object().unwrap() {
        for (col, ty) in t["types"].as_object().unwrap() {
            assert!(
                !ty.as_str().unwrap().contains("view"),
                "{name}: {col} is {ty}"
            );
        }
        assert_eq!(
            t["keys"],
            serde_json::json!([
                "marble.description",
                "marble.parameters",
                "marble.units",
                "marble.version"
            ]),
            "{name}"
        );
    }
    let s = &r["summary.parquet"];
    assert_eq!(s["types"]["inputs"], "large_string");
    assert_eq!(s["types"]["group"], "int64");
    assert_eq!(s["units"]["d_msd"], "σ²/τ");
    assert_eq!(s["params"]["groups"][0]["params"]["box_length"], 11.0);
    let c = &r["colloid.parquet"];
    assert_eq!(c["types"]["step"], "int64");
    for col in ["qw", "qx", "qy", "qz", "tx", "ty", "tz"] {
        assert_eq!(c["types"][col], "double", "{col}");
    }
    assert_eq!(c["units"]["x"], "σ");
    assert_eq!(c["params"]["box_length"], 11.0);
    assert_eq!(c["rows"], 101);
    if have("pandas", "MARBLE_REQUIRE_PANDAS") {
        let script = r#"
import pandas as pd, json, sys
c = pd.read_csv(sys.argv[1]); p = pd.read_parquet(sys.argv[2])
print(json.dumps(dict(rows=len(c), same=bool((c['t'] == p['t']).all() and (c['step'] == p['step']).all()),
    t3=float(c['t'][3]), group=str(pd.read_parquet(sys.argv[3])['group'].dtype))))
"#;
        let p = python(
            script,
            &[
                run.join("colloid.csv").to_str().unwrap(),
                run.join("colloid.parquet").to_str().unwrap(),
                an.join("summary.parquet").to_str().unwrap(),
            ],
        );
        assert_eq!(p["rows"], 101);
        assert_eq!(p["same"], true);
        assert_eq!(p["t3"], 0.3);
        assert_eq!(p["group"], "int64");
    }
    eprintln!(
        "pyarrow: {} Parquet files, no view types, metadata keys present",
        r.as_object().unwrap().len()
    );
    let _ = std::fs::remove_dir_all(&d);
}

fn header_index(csv: &str, col: &str) -> usize {
    csv.lines()
        .next()
        .unwrap()
        .split(',')
        .position(|c| c == col)
        .unwrap()
}

/// An exact Ornstein–Uhlenbeck colloid (velocity relaxation τ_v = 2 τ, ⟨v_a²⟩ = kT/M = 0.01)
/// with a drift 0.01 σ/τ along x, as from a constant force F = 0.5 with D = 0.02 (kT = 1):
/// D = (kT/M) τ_v = 0.02 σ²/τ. Frames every 0.5 τ (50 steps of dt = 0.01), n frames;
/// returns (unwrapped positions, velocities).
fn ou_colloid(n: usize, seed: u64) -> ([Vec<f64>; 3], [Vec<f64>; 3]) {
    let (dt, tau, s2): (f64, f64, f64) = (0.5, 2.0, 0.01);
    let state = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
    let mut gauss = gaussian(state);
    let a = (-dt / tau).exp();
    let b = (s2 * (1.0 - a * a)).sqrt();
    let drift = 0.5 * s2 * tau;
    let mut r: [Vec<f64>; 3] = Default::default();
    let mut v: [Vec<f64>; 3] = Default::default();
    for c in 0..3 {
        let extra = if c == 0 { drift } else { 0.0 };
        let (mut x, mut pos) = (s2.sqrt() * gauss(), 3.0 + c as f64);
        for _ in 0..n {
            v[c].push(x + extra);
            r[c].push(pos);
            let xn = a * x + b * gauss();
            pos += 0.5 * dt * (x + xn) + extra * dt;
            x = xn;
        }
    }
    (r, v)
}

/// D by the three methods and the box side of an analysis.json.
fn diffusion(out: &Path) -> (Vec<(String, f64, f64)>, f64) {
    let a: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("analysis.json")).unwrap()).unwrap();
    let g = &a["groups"][0];
    let d = ["green_kubo", "msd", "drag"]
        .iter()
        .map(|m| {
            (
                m.to_string(),
                g["diffusion"][m]["value"].as_f64().unwrap(),
                g["diffusion"][m]["stderr"].as_f64().unwrap(),
            )
        })
        .collect();
    (d, g["params"]["box_length"].as_f64().unwrap())
}

/// The known D = 0.02 σ²/τ within 3 standard errors (block errors of one run, 10 blocks), by
/// Green–Kubo, MSD and the drag of the drift under F = 0.5.
fn assert_known_d(d: &[(String, f64, f64)], what: &str) {
    for (m, v, s) in d {
        assert!(
            s.is_finite() && *s > 0.0 && *s < 0.2 * 0.02,
            "{what} {m}: error {s}"
        );
        assert!(
            (v - 0.02).abs() < 3.0 * s,
            "{what} {m}: D = {v} ± {s}, expected 0.02"
        );
        eprintln!("{what}: {m} D = {v:.5} ± {s:.5} (expected 0.02)");
    }
}

const ANALYSE: &[&str] = &[
    "--set",
    "colloid.external_force=[0.5,0.0,0.0]",
    "--blocks",
    "10",
];

/// A LAMMPS `dump custom` written by hand, the colloid (atom 7, type 2) among two solvent
/// atoms, positions wrapped into the box [−10, 10) with ix iy iz (and, in a second file,
/// unwrapped xu yu zu, unsorted atoms): `marble analyze` takes the box from BOX BOUNDS
/// (analysis.json box_length 20), t = timestep · --dt, and recovers the process's D = 0.02
/// by all three methods; bad inputs give one line naming the file, the value and what is
/// allowed.
#[test]
fn analyze_reads_a_lammps_dump() {
    let d = tmp("interop-lammps");
    let n = 40_000;
    let (r, v) = ou_colloid(n, 11);
    let (l, lo) = (20.0, -10.0);
    let mut wrapped = String::new();
    let mut unwrapped = String::new();
    for k in 0..n {
        let head = |cols: &str| {
            format!("ITEM: TIMESTEP\n{}\nITEM: NUMBER OF ATOMS\n3\nITEM: BOX BOUNDS pp pp pp\n{lo} {}\n{lo} {}\n{lo} {}\nITEM: ATOMS {cols}\n", 50 * k, lo + l, lo + l, lo + l)
        };
        wrapped += &head("id type x y z vx vy vz ix iy iz");
        unwrapped += &head("type id xu yu zu vz vy vx");
        wrapped += "1 1 0.5 0.5 0.5 1.0 0.0 0.0 0 0 0\n";
        let mut w = String::from("7 2");
        let mut u = String::from("2 7");
        let mut im = String::new();
        for a in 0..3 {
            let x = r[a][k] + lo;
            let i = ((x - lo) / l).floor();
            w += &format!(" {}", x - i * l);
            im += &format!(" {}", i as i64);
            u += &format!(" {x}");
        }
        w += &format!(" {} {} {}{im}\n", v[0][k], v[1][k], v[2][k]);
        u += &format!(" {} {} {}\n", v[2][k], v[1][k], v[0][k]);
        wrapped += &w;
        wrapped += "3 1 1.5 1.5 1.5 0.0 1.0 0.0 0 0 0\n";
        unwrapped += "1 3 1.5 1.5 1.5 0.0 1.0 0.0\n1 1 0.5 0.5 0.5 0.0 0.0 1.0\n";
        unwrapped += &u;
    }
    let fw = d.join("wrapped.dump");
    let fu = d.join("unwrapped.lammpstrj");
    std::fs::write(&fw, &wrapped).unwrap();
    std::fs::write(&fu, &unwrapped).unwrap();
    for (file, select, what) in [
        (&fw, ["--type", "2"], "dump x+ix, --type 2"),
        (&fu, ["--id", "7"], "dump xu, --id 7"),
    ] {
        let out = d.join(format!(
            "an-{}",
            file.file_name().unwrap().to_str().unwrap()
        ));
        let mut argv = vec![
            "analyze",
            file.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--dt",
            "0.01",
        ];
        argv.extend(select);
        argv.extend(ANALYSE);
        let (code, _, stderr) = marble(&argv);
        assert_eq!(code, 0, "{what}: {stderr}");
        let (ds, box_length) = diffusion(&out);
        assert_eq!(box_length, 20.0, "{what}: the box of BOX BOUNDS");
        assert_known_d(&ds, what);
    }
    let mut bad_cols = String::from("ITEM: TIMESTEP\n0\nITEM: NUMBER OF ATOMS\n1\nITEM: BOX BOUNDS pp pp pp\n0 20\n0 20\n0 20\nITEM: ATOMS id type x y z vx vy\n1 1 0 0 0 0 0\n");
    bad_cols = bad_cols.repeat(3);
    let fb = d.join("bad.dump");
    std::fs::write(&fb, bad_cols).unwrap();
    let fws = fw.to_str().unwrap();
    let missing = d.join("missing.dump");
    let bad_out = d.join("bad-out");
    for (args, expected) in [
        (vec![fws, "--type", "2"], "wrapped.dump: a LAMMPS dump holds timesteps, not times; give --dt DT"),
        (vec![fws, "--dt", "0.01", "--type", "5"], "wrapped.dump: --type 5: no such type (types in the file: 1 (2 atoms), 2 (1 atoms))"),
        (vec![fws, "--dt", "0.01", "--type", "1"], "wrapped.dump: type 1 has 2 atoms, not one; choose the colloid with --id ID"),
        (vec![fws, "--dt", "0.01"], "wrapped.dump: choose the colloid with --id ID or --type TYPE (types in the file: 1 (2 atoms), 2 (1 atoms))"),
        (vec![fws, "--dt", "0.01", "--id", "9"], "wrapped.dump: the frame of timestep 0 has no atom with id 9"),
        (vec![fws, "--dt=-1", "--id", "7"], "--dt -1: must be a finite number > 0"),
        (vec![fb.to_str().unwrap(), "--dt", "0.01", "--id", "1"], "bad.dump: line 9: ITEM: ATOMS has no `vz` column (needed: id, x y z"),
        (vec![missing.to_str().unwrap(), "--dt", "0.01"], "missing.dump: no such file"),
        (vec![fws, "--format", "xtc"], "--format xtc: must be one of run, table, gsd, lammps"),
    ] {
        let mut argv = vec!["analyze"];
        argv.extend(args);
        argv.extend(["--out", bad_out.to_str().unwrap()]);
        let (code, stdout, stderr) = marble(&argv);
        assert_eq!(code, 2, "{argv:?}: {stderr}");
        assert!(stdout.is_empty(), "{stdout}");
        assert_eq!(stderr.lines().count(), 1, "{stderr}");
        assert!(stderr.contains(expected), "{argv:?}:\n{stderr}\nexpected: {expected}");
    }
    let _ = std::fs::remove_dir_all(&d);
}

/// A GSD file written by HOOMD's own `gsd` package from the same process (the colloid is
/// particle 1 of type `B`, beside one of type `A`; HOOMD's centred box of side 20, positions
/// wrapped with `particles/image`, no time, configuration/step = 50 per frame): `marble
/// analyze --type B --dt 0.01` reads the box (box_length 20) and recovers D = 0.02; without
/// --dt it says how to give the time. Needs the python package gsd.
#[test]
fn analyze_reads_a_gsd_file_written_by_hoomds_package() {
    if !have("gsd.hoomd", "MARBLE_REQUIRE_GSD") {
        return;
    }
    let d = tmp("interop-hoomd");
    let n = 40_000;
    let (r, v) = ou_colloid(n, 23);
    let mut rows = String::new();
    for k in 0..n {
        rows += &format!(
            "{} {} {} {} {} {}\n",
            r[0][k], r[1][k], r[2][k], v[0][k], v[1][k], v[2][k]
        );
    }
    let data = d.join("ou.txt");
    std::fs::write(&data, rows).unwrap();
    let gsd = d.join("hoomd.gsd");
    let script = r#"
import gsd.hoomd, numpy as np, sys, json
a = np.loadtxt(sys.argv[1]); L = 20.0
with gsd.hoomd.open(sys.argv[2], 'w') as t:
    for k, row in enumerate(a):
        f = gsd.hoomd.Frame()
        f.configuration.step = 50 * k
        f.configuration.box = [L, L, L, 0, 0, 0]
        f.particles.N = 2
        f.particles.types = ['A', 'B']
        f.particles.typeid = [0, 1]
        u = np.array([[0.5, 0.5, 0.5], row[:3] - L / 2])
        img = np.floor((u + L / 2) / L)
        f.particles.position = (u - img * L).astype(np.float32)
        f.particles.image = img.astype(np.int32)
        f.particles.velocity = np.array([[0, 0, 0], row[3:]], dtype=np.float32)
        f.particles.mass = [1.0, 100.0]
        t.append(f)
print(json.dumps(dict(frames=len(a))))
"#;
    let w = python(script, &[data.to_str().unwrap(), gsd.to_str().unwrap()]);
    assert_eq!(w["frames"], n);
    let out = d.join("an");
    let mut argv = vec![
        "analyze",
        gsd.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--type",
        "B",
        "--dt",
        "0.01",
    ];
    argv.extend(ANALYSE);
    let (code, _, stderr) = marble(&argv);
    assert_eq!(code, 0, "{stderr}");
    let (ds, box_length) = diffusion(&out);
    assert_eq!(box_length, 20.0);
    // Velocities are f32 in GSD: D to f32 rounding of the process.
    assert_known_d(&ds, "hoomd gsd");
    let (code, _, stderr) = marble(&[
        "analyze",
        gsd.to_str().unwrap(),
        "--type",
        "B",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, 2);
    assert!(stderr.contains("hoomd.gsd: the file's frames carry steps, not times (no log/marble/time); give --dt DT"), "{stderr}");
    let (code, _, stderr) = marble(&[
        "analyze",
        gsd.to_str().unwrap(),
        "--dt",
        "0.01",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, 2);
    assert!(stderr.contains("hoomd.gsd: no type `colloid`; choose the colloid with --type NAME or --id INDEX (types in the file: A (1 particles), B (1 particles))"), "{stderr}");
    let _ = std::fs::remove_dir_all(&d);
}

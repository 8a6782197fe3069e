//! Fuzz tier for ONNX policies: a seeded generator of mutated ONNX graphs (shapes, element
//! types, names, dimensions 0 / huge / symbolic, initializers, unknown operators and
//! attributes; truncated, flipped and padded bytes), each loaded through `policy::load` and,
//! when it loads, run for a few steps. Every case must end in `Ok` or an `Error` with a
//! message: never a panic (caught with `catch_unwind`) and never longer than a generous
//! per-case hang guard (a watchdog ends the process naming the case).
//!
//! The default tier runs [`DEFAULT_CASES`] cases (a few seconds); the ignored tier
//! `fuzz_onnx_long` runs `TERRAINGEN_FUZZ_CASES` (default 5000):
//! `TERRAINGEN_FUZZ_CASES=20000 cargo test --release --test fuzz_onnx -- --ignored`.
//! `TERRAINGEN_FUZZ_SEED` changes the seed of both.

#![cfg(feature = "eval")]

#[path = "support/onnx_models.rs"]
mod onnx_models;

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use glam::Vec2;
use onnx_models::{f32_info, f32_tensor, i64_tensor, model, node};
use terraingen::eval::policy::{self, Context, PolicyErrorKind};
use terraingen::eval::{Observation, ObservationConfig, Robot, RobotConfig, World};
use terraingen::{generate, Config, Error, TileLibrary};
use tract_onnx::pb::tensor_shape_proto::dimension::Value as DimValue;
use tract_onnx::pb::{type_proto, AttributeProto, ModelProto, ValueInfoProto};

/// Cases of the default tier.
const DEFAULT_CASES: u64 = 300;

/// The hang guard of one case: far above any real load (a few ms to a second).
const CASE_DEADLINE: Duration = Duration::from_secs(120);

/// A small deterministic generator (splitmix64).
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }

    fn pick<'a, T>(&mut self, items: &'a [T]) -> &'a T {
        &items[self.below(items.len())]
    }
}

/// The models mutations start from: every shape the contract knows.
fn bases(r: &mut Rng) -> ModelProto {
    match r.below(5) {
        0 => onnx_models::constant([0.3, 0.0, 0.1, 0.0, 0.0, 0.45], None),
        1 => onnx_models::constant([0.3, 0.0, 0.1, 0.0, 0.0, 0.45], Some("batch")),
        2 => onnx_models::recurrent(),
        3 => onnx_models::student_sized(r.next(), 2, 2, 8),
        _ => model(
            vec![
                node(
                    "Flatten",
                    &["rays"],
                    &["flat"],
                    vec![onnx_models::int("axis", 1)],
                ),
                node("MatMul", &["flat", "w"], &["m"], vec![]),
                node("Reshape", &["m", "shape"], &["command"], vec![]),
            ],
            vec![f32_info("rays", &[1, 128])],
            vec![f32_info("command", &[1, 6])],
            vec![
                f32_tensor("w", &[128, 6], vec![0.01; 128 * 6]),
                i64_tensor("shape", &[2], vec![1, 6]),
            ],
        ),
    }
}

/// A dimension value worth trying.
fn odd_dim(r: &mut Rng) -> DimValue {
    match r.below(9) {
        0 => DimValue::DimValue(0),
        1 => DimValue::DimValue(-1),
        2 => DimValue::DimValue(1 << 40),
        3 => DimValue::DimValue(i64::MAX),
        4 => DimValue::DimValue(i64::MIN),
        5 => DimValue::DimParam("n".into()),
        6 => DimValue::DimParam(String::new()),
        7 => DimValue::DimValue(r.below(70) as i64),
        _ => DimValue::DimValue(1 << r.below(24)),
    }
}

/// Mutates the type and shape of a graph input or output.
fn mutate_info(r: &mut Rng, info: &mut ValueInfoProto, log: &mut Vec<String>) {
    let Some(type_proto::Value::TensorType(t)) =
        info.r#type.as_mut().and_then(|t| t.value.as_mut())
    else {
        info.r#type = None;
        log.push(format!("{}: no type", info.name));
        return;
    };
    match r.below(6) {
        0 => {
            t.elem_type = *r.pick(&[0, 2, 6, 7, 9, 10, 11, 16, 999, -3]);
            log.push(format!("{}: elem {}", info.name, t.elem_type));
        }
        1 => {
            t.shape = None;
            log.push(format!("{}: no shape", info.name));
        }
        _ => {
            let shape = t.shape.get_or_insert_with(Default::default);
            let k = r.below(shape.dim.len() + 1);
            match r.below(3) {
                0 if k < shape.dim.len() => {
                    shape.dim.remove(k);
                    log.push(format!("{}: drop dim {k}", info.name));
                }
                1 => {
                    let d = tract_onnx::pb::tensor_shape_proto::Dimension {
                        value: Some(odd_dim(r)),
                        ..Default::default()
                    };
                    log.push(format!("{}: insert dim {k} {:?}", info.name, d.value));
                    shape.dim.insert(k.min(shape.dim.len()), d);
                }
                _ if k < shape.dim.len() => {
                    shape.dim[k].value = Some(odd_dim(r));
                    log.push(format!("{}: dim {k} = {:?}", info.name, shape.dim[k].value));
                }
                _ => shape.dim.clear(),
            }
        }
    }
}

const NAMES: [&str; 9] = [
    "voxels",
    "height_scan",
    "rays",
    "proprio",
    "h_in",
    "h_out",
    "command",
    "",
    "x\u{0}y",
];

const OPS: [&str; 14] = [
    "FooBar",
    "Add",
    "MatMul",
    "Reshape",
    "Expand",
    "ConstantOfShape",
    "Tile",
    "Identity",
    "Concat",
    "Loop",
    "Gemm",
    "Squeeze",
    "Cast",
    "Range",
];

/// One structural mutation of the model.
fn mutate_graph(r: &mut Rng, m: &mut ModelProto, log: &mut Vec<String>) {
    let Some(g) = m.graph.as_mut() else { return };
    match r.below(12) {
        0 | 1 if !g.input.is_empty() => {
            let k = r.below(g.input.len());
            mutate_info(r, &mut g.input[k], log);
        }
        2 if !g.output.is_empty() => {
            let k = r.below(g.output.len());
            mutate_info(r, &mut g.output[k], log);
        }
        3 => {
            let name = r.pick(&NAMES).to_string();
            if !g.input.is_empty() && r.below(2) == 0 {
                let k = r.below(g.input.len());
                log.push(format!("rename input {} -> {name:?}", g.input[k].name));
                g.input[k].name = name;
            } else if !g.output.is_empty() {
                let k = r.below(g.output.len());
                log.push(format!("rename output {} -> {name:?}", g.output[k].name));
                g.output[k].name = name;
            }
        }
        4 if !g.initializer.is_empty() => {
            let k = r.below(g.initializer.len());
            let t = &mut g.initializer[k];
            match r.below(5) {
                0 => {
                    t.dims = vec![1 << r.below(40), 3];
                }
                1 => {
                    t.data_type = *r.pick(&[0, 1, 6, 7, 11, 999]);
                }
                2 => {
                    t.float_data.truncate(r.below(t.float_data.len() + 1));
                    t.int64_data.truncate(r.below(t.int64_data.len() + 1));
                }
                3 => {
                    t.raw_data = (0..r.below(64)).map(|_| r.next() as u8).collect();
                }
                _ => {
                    for v in &mut t.int64_data {
                        *v = *r.pick(&[0, -1, 1 << 40, i64::MAX, 7]);
                    }
                }
            }
            log.push(format!(
                "initializer {} -> {:?} type {}",
                t.name, t.dims, t.data_type
            ));
        }
        5 if !g.node.is_empty() => {
            let k = r.below(g.node.len());
            let op = r.pick(&OPS).to_string();
            log.push(format!(
                "node {} op {} -> {op}",
                g.node[k].name, g.node[k].op_type
            ));
            g.node[k].op_type = op;
        }
        6 if !g.node.is_empty() => {
            let k = r.below(g.node.len());
            let n = &mut g.node[k];
            if !n.input.is_empty() {
                let i = r.below(n.input.len());
                let name = r.pick(&NAMES).to_string();
                log.push(format!("node {} input {i} -> {name:?}", n.name));
                n.input[i] = name;
            }
        }
        7 if !g.node.is_empty() => {
            let k = r.below(g.node.len());
            let a = AttributeProto {
                name: r
                    .pick(&["axis", "perm", "kernel_shape", "zzz", "to", "hidden_size"])
                    .to_string(),
                r#type: *r.pick(&[1, 2, 7, 0, 99]),
                i: *r.pick(&[0, -1, 1 << 40, i64::MAX]),
                ints: vec![*r.pick(&[0, -5, 1 << 33]); r.below(4)],
                f: f32::NAN,
                ..AttributeProto::default()
            };
            log.push(format!("node {} attribute {:?}", g.node[k].name, a.name));
            g.node[k].attribute.push(a);
        }
        8 => {
            // a node that builds a huge tensor from a constant shape
            let dims = vec![*r.pick(&[1 << 20, 1 << 31, 1 << 40, -1, 0]); 1 + r.below(3)];
            log.push(format!("ConstantOfShape {dims:?} into the command"));
            g.initializer
                .push(i64_tensor("big_shape", &[dims.len() as i64], dims));
            g.node
                .push(node("ConstantOfShape", &["big_shape"], &["big"], vec![]));
            if let Some(n) = g
                .node
                .iter_mut()
                .find(|n| n.output.iter().any(|o| o == "command"))
            {
                n.input.push("big".into());
            }
        }
        9 if !g.node.is_empty() => {
            let k = r.below(g.node.len());
            log.push(format!("remove node {}", g.node[k].name));
            g.node.remove(k);
        }
        10 => {
            m.opset_import
                .iter_mut()
                .for_each(|o| o.version = *r.pick(&[0, 1, 7, 99, -1]));
            log.push("opset".into());
        }
        _ => {
            let k = r.below(g.node.len() + 1);
            log.push(format!("duplicate node {k}"));
            if let Some(n) = g.node.get(k).cloned() {
                g.node.push(n);
            }
        }
    }
}

/// One case: a mutated model's bytes and what was done to it.
fn case(seed: u64) -> (Vec<u8>, Vec<String>) {
    let mut r = Rng(seed);
    let mut m = bases(&mut r);
    let mut log = Vec::new();
    for _ in 0..1 + r.below(3) {
        mutate_graph(&mut r, &mut m, &mut log);
    }
    let mut bytes = onnx_models::encode(&m);
    match r.below(6) {
        0 => {
            let n = r.below(bytes.len() + 1);
            bytes.truncate(n);
            log.push(format!("truncate to {n}"));
        }
        1 => {
            for _ in 0..1 + r.below(8) {
                let k = r.below(bytes.len());
                if let Some(b) = bytes.get_mut(k) {
                    *b ^= 1 << r.below(8);
                }
            }
            log.push("flip bits".into());
        }
        2 => {
            bytes.extend((0..r.below(32)).map(|_| r.next() as u8));
            log.push("append bytes".into());
        }
        _ => {}
    }
    (bytes, log)
}

/// Runs `cases` cases from `seed`; panics listing every case that panicked.
fn run(cases: u64, seed: u64) {
    let config = Config {
        grid: (2, 2),
        ..Config::default()
    };
    let terrain = generate(&TileLibrary::default(), &config, 5).expect("terrain");
    let world = World::new(&terrain).expect("world");
    let robot = RobotConfig::default();
    let spawn = (terrain.spawn[0] + terrain.spawn[1]) * 0.5;
    let bot = Robot::spawn(&robot, &world, spawn, 0.0).expect("spawn");
    let obs_cfg = ObservationConfig::default();
    let lens = obs_cfg.lens();
    let obs = Observation {
        voxels: vec![0.0; lens.voxels],
        height_scan: vec![0.1; lens.height_scan],
        rays: vec![1.0; lens.rays],
        proprio: vec![0.0; lens.proprio],
    };
    let dir = tempfile::tempdir().unwrap();

    // the watchdog: a case running past the deadline ends the process, naming it
    let current = Arc::new(AtomicU64::new(u64::MAX));
    let started = Arc::new(std::sync::Mutex::new(Instant::now()));
    let what = Arc::new(std::sync::Mutex::new(String::new()));
    {
        let (current, started, what) = (
            Arc::clone(&current),
            Arc::clone(&started),
            Arc::clone(&what),
        );
        std::thread::spawn(move || loop {
            std::thread::sleep(Duration::from_secs(1));
            let c = current.load(Ordering::SeqCst);
            let t = *started.lock().unwrap_or_else(|p| p.into_inner());
            if c != u64::MAX && t.elapsed() > CASE_DEADLINE {
                let what = what.lock().unwrap_or_else(|p| p.into_inner()).clone();
                eprintln!("fuzz_onnx: case seed {c} ran past {CASE_DEADLINE:?}: {what}");
                std::process::exit(3);
            }
        });
    }

    let mut panics = Vec::new();
    let (mut loaded, mut ran) = (0, 0);
    for k in 0..cases {
        let case_seed = seed ^ k.wrapping_mul(0x9e37_79b9_7f4a_7c15);
        let (bytes, log) = case(case_seed);
        let path = dir.path().join(format!("case_{k}.onnx"));
        std::fs::write(&path, &bytes).unwrap();
        *what.lock().unwrap() = format!("{log:?}");
        *started.lock().unwrap() = Instant::now();
        current.store(case_seed, Ordering::SeqCst);
        let result = catch_unwind(AssertUnwindSafe(|| -> Result<(bool, bool), Error> {
            let source = policy::load(path.to_str().unwrap(), &obs_cfg)?;
            let mut p = source.instance()?;
            let mut acted = false;
            for step in 0..2 {
                let ctx = Context {
                    world: &world,
                    state: &bot.state,
                    robot: &robot,
                    goal: Vec2::new(3.0, spawn.y).extend(0.0),
                    step,
                };
                p.act(&obs, &ctx)?;
                acted = true;
            }
            Ok((true, acted))
        }));
        current.store(u64::MAX, Ordering::SeqCst);
        match result {
            Ok(Ok((l, a))) => {
                loaded += l as usize;
                ran += a as usize;
            }
            Ok(Err(e)) => {
                let text = e.to_string();
                assert!(
                    text.len() > 10,
                    "case {case_seed} {log:?}: empty message {e:?}"
                );
                if let Error::Policy { policy, .. } = &e {
                    assert!(text.contains(policy.as_str()), "{text}");
                }
            }
            Err(_) => panics.push(format!("seed {case_seed}: {log:?}")),
        }
        let _ = std::fs::remove_file(&path);
    }
    assert!(
        panics.is_empty(),
        "{} panics:\n{}",
        panics.len(),
        panics.join("\n")
    );
    // the generator must reach the runner too, not only the loader's refusals
    assert!(
        loaded > 0 && ran > 0,
        "no mutated model loaded and ran ({loaded}, {ran})"
    );
    eprintln!("fuzz_onnx: {cases} cases, {loaded} loaded, {ran} ran");
}

fn env_u64(name: &str, default: u64) -> u64 {
    std::env::var(name)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

#[test]
fn fuzz_onnx_default_tier() {
    run(DEFAULT_CASES, env_u64("TERRAINGEN_FUZZ_SEED", 0x5eed_0001));
}

#[test]
#[ignore = "long fuzz tier: TERRAINGEN_FUZZ_CASES (default 5000)"]
fn fuzz_onnx_long() {
    run(
        env_u64("TERRAINGEN_FUZZ_CASES", 5000),
        env_u64("TERRAINGEN_FUZZ_SEED", 0x5eed_0002),
    );
}

/// A fixed `h_in` shape whose element count is over the budget is refused at load as
/// `TooLarge` naming the shape, the product and the limit, before anything of its size is
/// allocated (it used to abort the process).
#[test]
fn huge_hidden_state_is_refused_before_allocation() {
    let dir = tempfile::tempdir().unwrap();
    for shape in [
        vec![1, 1 << 40],
        vec![1 << 20, 1 << 20, 1 << 30],
        vec![1, 1 << 23],
    ] {
        let mut m = onnx_models::recurrent();
        let g = m.graph.as_mut().unwrap();
        g.input[0] = f32_info("h_in", &shape);
        g.output[1] = f32_info("h_out", &shape);
        let path = onnx_models::write(dir.path(), "huge.onnx", &m);
        let e = policy::load(path.to_str().unwrap(), &ObservationConfig::default())
            .err()
            .expect("refused");
        let text = e.to_string();
        assert!(
            matches!(e, Error::TooLarge { .. })
                && text.contains("h_in")
                && text.contains(&shape[1].to_string())
                && text.contains("elements")
                && text.contains(&policy::onnx::MAX_HIDDEN_ELEMENTS.to_string()),
            "{text}"
        );
    }
}

/// Errors are typed: a caller can tell a contract fault from an undecodable file and a
/// missing built-in, and `source()` reaches tract's error where one is wrapped.
#[test]
fn policy_errors_have_kinds_a_caller_can_match() {
    let obs = ObservationConfig::default();
    let kind = |e: Error| match e {
        Error::Policy { kind, .. } => kind,
        e => panic!("not a policy error: {e}"),
    };
    let e = policy::load("builtin:nope", &obs).err().unwrap();
    assert!(matches!(kind(e), PolicyErrorKind::UnknownBuiltin));
    let dir = tempfile::tempdir().unwrap();
    let e = policy::load(dir.path().to_str().unwrap(), &obs)
        .err()
        .unwrap();
    assert!(e.to_string().contains("not a regular file"), "{e}");
    assert!(matches!(
        kind(e),
        PolicyErrorKind::NotFound { exists: true }
    ));
    let junk = dir.path().join("junk.onnx");
    std::fs::write(&junk, [0xff_u8; 40]).unwrap();
    let e = policy::load(junk.to_str().unwrap(), &obs).err().unwrap();
    assert!(std::error::Error::source(&e).is_some());
    assert!(matches!(
        kind(e),
        PolicyErrorKind::Invalid { cause: Some(_), .. }
    ));
    let mut m = onnx_models::constant([0.0; 6], None);
    m.graph.as_mut().unwrap().input[0] = f32_info("proprio", &[1, 18]);
    let path = onnx_models::write(dir.path(), "short.onnx", &m);
    let e = policy::load(path.to_str().unwrap(), &obs).err().unwrap();
    assert!(matches!(kind(e), PolicyErrorKind::Contract { .. }));
}

/// The error of loading `m` (it must not load).
fn load_refused(m: &ModelProto) -> Error {
    let dir = tempfile::tempdir().unwrap();
    let path = onnx_models::write(dir.path(), "bad.onnx", m);
    policy::load(path.to_str().unwrap(), &ObservationConfig::default())
        .err()
        .expect("refused")
}

/// `constant` with an extra node `ConstantOfShape(shape)` feeding a second `Add` into the
/// command.
fn with_constant_of_shape(shape: Vec<i64>) -> ModelProto {
    let mut m = onnx_models::constant([0.0; 6], None);
    let g = m.graph.as_mut().unwrap();
    g.initializer
        .push(i64_tensor("big_shape", &[shape.len() as i64], shape));
    let value = AttributeProto {
        name: "value".into(),
        r#type: 4, // TENSOR
        t: Some(f32_tensor("value", &[1], vec![0.0])),
        ..AttributeProto::default()
    };
    g.node.push(node(
        "ConstantOfShape",
        &["big_shape"],
        &["big"],
        vec![value],
    ));
    g.node[1].output[0] = "pre".into();
    g.node[1].name = "pre".into();
    g.node
        .push(node("Add", &["pre", "big"], &["command"], vec![]));
    m
}

/// Found by the fuzz tier: a constant `ConstantOfShape([2^31])` made tract allocate and fill
/// 8 GB while analysing the model (past the hang guard). Refused first, as `TooLarge`.
#[test]
fn constant_of_shape_with_a_huge_constant_shape_is_refused_before_tract_runs() {
    for shape in [
        vec![1i64 << 31],
        vec![1 << 20, 1 << 20],
        vec![i64::MAX, i64::MAX],
    ] {
        let e = load_refused(&with_constant_of_shape(shape.clone()));
        let text = e.to_string();
        assert!(
            matches!(e, Error::TooLarge { .. })
                && text.contains("ConstantOfShape")
                && text.contains(&shape[0].to_string())
                && text.contains(&policy::onnx::MAX_TENSOR_ELEMENTS.to_string()),
            "{text}"
        );
    }
    // a modest constant is fine
    let dir = tempfile::tempdir().unwrap();
    let path = onnx_models::write(dir.path(), "ok.onnx", &with_constant_of_shape(vec![1, 6]));
    policy::load(path.to_str().unwrap(), &ObservationConfig::default()).unwrap();
}

/// Found by the fuzz tier: a negative dimension in a constant shape tripped an assertion in
/// tract (`fact.rs`: dims >= 0), a panic. Now a load error naming the dimension.
#[test]
fn negative_constant_dimensions_are_an_error_not_a_panic() {
    let e = load_refused(&with_constant_of_shape(vec![-1]));
    let text = e.to_string();
    assert!(
        matches!(
            &e,
            Error::Policy {
                kind: PolicyErrorKind::Invalid { .. },
                ..
            }
        ) && text.contains("negative dimension -1"),
        "{text}"
    );
    let mut m = onnx_models::constant([0.0; 6], None);
    m.graph.as_mut().unwrap().initializer[0].dims = vec![19, -6];
    let text = load_refused(&m).to_string();
    assert!(text.contains("negative dimension -6"), "{text}");
}

/// Found by the fuzz tier: nodes missing an input they index (a `Flatten` whose input is
/// the empty name, a `Conv` whose bias is) panicked inside tract's shape inference
/// (`flatten.rs`, `conv.rs`: index out of bounds). Panics inside tract are now caught and
/// reported as the stage that failed.
#[test]
fn nodes_missing_inputs_are_an_error_not_a_panic() {
    let mut flat = onnx_models::student_sized(1, 2, 2, 8);
    let g = flat.graph.as_mut().unwrap();
    let k = g.node.iter().position(|n| n.op_type == "Flatten").unwrap();
    g.node[k].input[0] = String::new();
    let mut conv = onnx_models::student_sized(1, 2, 2, 8);
    conv.graph.as_mut().unwrap().node[0].input[2] = String::new();
    for m in [flat, conv] {
        let e = load_refused(&m);
        let text = e.to_string();
        assert!(
            matches!(&e, Error::Policy { .. }) && text.contains("tract"),
            "{text}"
        );
    }
}

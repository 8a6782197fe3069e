//! ONNX policies: models built in Rust (`support/onnx_models.rs`), loaded through
//! `policy::load`, checked against the I/O contract and run.

#![cfg(feature = "eval")]

#[path = "support/onnx_models.rs"]
mod onnx_models;

use std::path::Path;
use std::sync::OnceLock;
use std::time::Instant;

use glam::Vec2;
use onnx_models::{f32_info, value_info, Dim};
use terraingen::eval::episode::{run_episode, EpisodeConfig, Trial};
use terraingen::eval::policy::{self, Context, PolicySource};
use terraingen::eval::{Observation, ObservationConfig, Robot, RobotConfig, World};
use terraingen::{generate, Config, Terrain, TileLibrary};
use tract_onnx::pb::tensor_proto::DataType;
use tract_onnx::pb::ModelProto;

fn terrain() -> &'static Terrain {
    static T: OnceLock<Terrain> = OnceLock::new();
    T.get_or_init(|| {
        let config = Config {
            grid: (3, 3),
            ..Config::default()
        };
        generate(&TileLibrary::default(), &config, 7).expect("terrain")
    })
}

/// A trial from the middle of the spawn area towards the far side.
fn trial() -> Trial {
    let t = terrain();
    let start = (t.spawn[0] + t.spawn[1]) * 0.5;
    Trial {
        start,
        goal: Vec2::new(t.extent().x - 0.5, start.y),
        seed: 3,
    }
}

/// Low's command: walk speed, crouched, level.
fn low_command(robot: &RobotConfig) -> [f32; 6] {
    [robot.walk_speed, 0.0, 0.0, 0.0, 0.0, robot.low_height]
}

fn load(
    dir: &Path,
    name: &str,
    model: &ModelProto,
) -> terraingen::Result<std::sync::Arc<dyn PolicySource>> {
    let path = onnx_models::write(dir, name, model);
    policy::load(
        path.to_str().expect("utf-8 path"),
        &ObservationConfig::default(),
    )
}

/// The error message of loading `model`.
fn load_err(model: &ModelProto) -> String {
    let dir = tempfile::tempdir().unwrap();
    match load(dir.path(), "bad.onnx", model) {
        Ok(_) => panic!("the model loaded"),
        Err(e) => e.to_string(),
    }
}

/// Calls `f` with a context for step `step` (robot standing at the trial's start).
fn with_context<R>(step: usize, f: impl FnOnce(&Context) -> R) -> R {
    let robot = RobotConfig::default();
    let world = World::new(terrain()).unwrap();
    let t = trial();
    let bot = Robot::spawn(&robot, &world, t.start, 0.0).unwrap();
    let ctx = Context {
        world: &world,
        state: &bot.state,
        robot: &robot,
        goal: t.goal.extend(0.0),
        step,
    };
    f(&ctx)
}

fn observation() -> Observation {
    let lens = ObservationConfig::default().lens();
    Observation {
        voxels: vec![0.0; lens.voxels],
        height_scan: vec![0.0; lens.height_scan],
        rays: vec![0.0; lens.rays],
        proprio: vec![0.0; lens.proprio],
    }
}

#[test]
fn constant_model_returns_its_constant_and_runs_like_builtin_low() {
    let robot = RobotConfig::default();
    let command = low_command(&robot);
    let dir = tempfile::tempdir().unwrap();
    let source = load(
        dir.path(),
        "constant.onnx",
        &onnx_models::constant(command, None),
    )
    .unwrap();
    assert!(source.name().ends_with("constant.onnx"));
    let mut p = source.instance().unwrap();
    assert_eq!(
        p.needs(),
        terraingen::eval::Needs::default(),
        "proprio only"
    );
    let mut obs = observation();
    obs.proprio = (0..19).map(|i| i as f32 * 0.37 - 2.0).collect();
    let got = with_context(0, |ctx| p.act(&obs, ctx).unwrap());
    assert_eq!(got.to_array(), command);

    let world = World::new(terrain()).unwrap();
    let obs_cfg = ObservationConfig::default();
    let cfg = EpisodeConfig {
        time_limit: 4.0,
        ..EpisodeConfig::default()
    };
    let low = policy::load("builtin:low", &obs_cfg).unwrap();
    let t = trial();
    let a = run_episode(
        &world,
        &robot,
        &obs_cfg,
        &cfg,
        &t,
        &mut *source.instance().unwrap(),
    )
    .unwrap();
    let b = run_episode(
        &world,
        &robot,
        &obs_cfg,
        &cfg,
        &t,
        &mut *low.instance().unwrap(),
    )
    .unwrap();
    assert_eq!(a, b);
    assert!(a.progress > 0.0, "the robot walked: {a:?}");
}

#[test]
fn recurrent_model_carries_its_hidden_state_and_restarts_each_instance() {
    let dir = tempfile::tempdir().unwrap();
    let source = load(dir.path(), "counter.onnx", &onnx_models::recurrent()).unwrap();
    let obs = observation();
    for _ in 0..2 {
        let mut p = source.instance().unwrap();
        for k in 0..5 {
            let c = with_context(k, |ctx| p.act(&obs, ctx).unwrap());
            assert!(
                (c.vx - 0.1 * k as f32).abs() < 1e-6,
                "step {k}: vx {}",
                c.vx
            );
            assert_eq!(c.height, onnx_models::RECURRENT_HEIGHT);
        }
    }
}

#[test]
fn symbolic_batch_dimension_is_fixed_to_one() {
    let command = [0.3, 0.1, -0.2, 0.0, 0.05, 0.45];
    let dir = tempfile::tempdir().unwrap();
    let source = load(
        dir.path(),
        "batch.onnx",
        &onnx_models::constant(command, Some("batch")),
    )
    .unwrap();
    let mut p = source.instance().unwrap();
    let got = with_context(0, |ctx| p.act(&observation(), ctx).unwrap());
    assert_eq!(got.to_array(), command);
}

#[test]
fn non_finite_command_names_the_step() {
    let dir = tempfile::tempdir().unwrap();
    let model = onnx_models::constant([0.1, 0.0, f32::NAN, 0.0, 0.0, 0.5], None);
    let source = load(dir.path(), "nan.onnx", &model).unwrap();
    let mut p = source.instance().unwrap();
    let e = with_context(17, |ctx| p.act(&observation(), ctx).unwrap_err()).to_string();
    assert!(
        e.contains("step 17") && e.contains("non-finite") && e.contains("yaw rate"),
        "{e}"
    );
}

#[test]
fn files_that_are_not_onnx_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let obs = ObservationConfig::default();
    let mut s = 0x2545_f491_4f6c_dd1du64;
    let noise: Vec<u8> = (0..4096)
        .map(|_| {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s >> 24) as u8
        })
        .collect();
    let full = onnx_models::encode(&onnx_models::constant([0.0; 6], None));
    let truncated = full[..full.len() / 2].to_vec();
    for (name, bytes) in [("noise.onnx", noise), ("truncated.onnx", truncated)] {
        let path = dir.path().join(name);
        std::fs::write(&path, bytes).unwrap();
        let Err(e) = policy::load(path.to_str().unwrap(), &obs) else {
            panic!("{name} loaded");
        };
        let e = e.to_string();
        assert!(
            e.contains(name) && e.contains("not a valid ONNX model"),
            "{e}"
        );
    }
}

#[test]
fn unknown_input_is_named_with_the_accepted_names() {
    let mut m = onnx_models::constant([0.0; 6], None);
    let g = m.graph.as_mut().unwrap();
    g.input[0].name = "obs".into();
    g.node[0].input[0] = "obs".into();
    let e = load_err(&m);
    assert!(e.contains("`obs`"), "{e}");
    for name in ["voxels", "height_scan", "rays", "proprio", "h_in"] {
        assert!(e.contains(name), "{e}");
    }
}

#[test]
fn wrong_shape_gives_found_and_expected() {
    let mut m = onnx_models::constant([0.0; 6], None);
    m.graph.as_mut().unwrap().input[0] = f32_info("proprio", &[1, 18]);
    let e = load_err(&m);
    assert!(
        e.contains("proprio") && e.contains("[1, 18]") && e.contains("[1, 19]"),
        "{e}"
    );

    let mut m = onnx_models::student(1);
    m.graph.as_mut().unwrap().input[0] = f32_info("voxels", &[1, 32, 32, 32]);
    let e = load_err(&m);
    assert!(
        e.contains("[1, 32, 32, 32]") && e.contains("[1, 1, 32, 32, 32]"),
        "{e}"
    );
}

#[test]
fn missing_command_output_is_refused() {
    let mut m = onnx_models::constant([0.0; 6], None);
    let g = m.graph.as_mut().unwrap();
    g.output[0].name = "cmd".into();
    g.node[1].output[0] = "cmd".into();
    let e = load_err(&m);
    assert!(
        e.contains("no output named `command`") && e.contains("[cmd]"),
        "{e}"
    );
}

#[test]
fn hidden_state_input_and_output_must_pair() {
    let mut m = onnx_models::constant([0.0; 6], None);
    m.graph
        .as_mut()
        .unwrap()
        .input
        .push(f32_info("h_in", &[1, 64]));
    let e = load_err(&m);
    assert!(
        e.contains("`h_in` input but no `h_out` output") && e.contains("[1, 64]"),
        "{e}"
    );

    let mut m = onnx_models::recurrent();
    m.graph.as_mut().unwrap().output[1] = f32_info("h_out", &[1, 6]);
    let e = load_err(&m);
    assert!(
        e.contains("h_out") && e.contains("[1, 6]") && e.contains("[2, 3]"),
        "{e}"
    );

    // declared right but computed wrong: h_out = h_in flattened
    let mut m = onnx_models::recurrent();
    let g = m.graph.as_mut().unwrap();
    g.node[0].output[0] = "h_plus".into();
    g.node.push(onnx_models::node(
        "Reshape",
        &["h_plus", "flat_shape"],
        &["h_out"],
        vec![],
    ));
    g.output[1] = value_info("h_out", DataType::Float, &[]);
    g.output[1].r#type = None;
    let e = load_err(&m);
    assert!(
        e.contains("h_out") && e.contains("[1, 6]") && e.contains("[2, 3]"),
        "{e}"
    );
}

#[test]
fn f64_input_is_refused() {
    let mut m = onnx_models::constant([0.0; 6], None);
    m.graph.as_mut().unwrap().input[0] =
        value_info("proprio", DataType::Double, &[Dim::N(1), Dim::N(19)]);
    let e = load_err(&m);
    assert!(
        e.contains("proprio") && e.contains("DOUBLE") && e.contains("f32"),
        "{e}"
    );
}

#[test]
fn unsupported_operator_is_reported() {
    let mut m = onnx_models::constant([0.0; 6], None);
    m.graph.as_mut().unwrap().node[0].op_type = "NoSuchOp".into();
    let e = load_err(&m);
    assert!(e.contains("tract cannot"), "{e}");
}

#[test]
fn student_conv3d_gru_runs_and_carries_hidden_state() {
    let dir = tempfile::tempdir().unwrap();
    let source = load(dir.path(), "student.onnx", &onnx_models::student(42)).unwrap();
    let mut obs = observation();
    let mut s = 12345u32;
    for v in &mut obs.voxels {
        s = s.wrapping_mul(1664525).wrapping_add(1013904223);
        *v = f32::from(u8::from(s >> 28 == 0));
    }
    obs.proprio = (0..19).map(|i| (i as f32 * 0.7).sin()).collect();

    let mut p = source.instance().unwrap();
    let n = p.needs();
    assert!(n.voxels && !n.height_scan && !n.rays, "{n:?}");
    let first: Vec<[f32; 6]> = (0..3)
        .map(|k| with_context(k, |ctx| p.act(&obs, ctx).unwrap().to_array()))
        .collect();
    assert_ne!(first[0], first[1], "the hidden state changes the command");
    assert!(first.iter().flatten().all(|x| x.is_finite()));
    let mut fresh = source.instance().unwrap();
    let again = with_context(0, |ctx| fresh.act(&obs, ctx).unwrap().to_array());
    assert_eq!(again, first[0], "a fresh instance starts from zeros");

    let steps = 300;
    let per_step = with_context(3, |ctx| {
        for _ in 0..20 {
            p.act(&obs, ctx).unwrap();
        }
        let t = Instant::now();
        for _ in 0..steps {
            p.act(&obs, ctx).unwrap();
        }
        t.elapsed().as_secs_f64() / steps as f64
    });
    println!("student conv3d + GRU: {:.3} ms per step", per_step * 1e3);
}

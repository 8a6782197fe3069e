//! ONNX models built in Rust (tract's protobuf types, encoded with prost) for the ONNX policy
//! tests and benches: a constant policy, a counting recurrent policy, and a conv3d + GRU
//! student shaped like `examples/export_policy.py`'s.
//!
//! Tests include it with `#[path = "support/onnx_models.rs"] mod onnx_models;`, benches with
//! `#[path = "../tests/support/onnx_models.rs"]`.

#![allow(dead_code)]

use std::path::{Path, PathBuf};

use prost::Message;
use tract_onnx::pb::tensor_proto::DataType;
use tract_onnx::pb::tensor_shape_proto::{dimension, Dimension};
use tract_onnx::pb::type_proto;
use tract_onnx::pb::{
    attribute_proto::AttributeType, AttributeProto, GraphProto, ModelProto, NodeProto,
    OperatorSetIdProto, TensorProto, TensorShapeProto, TypeProto, ValueInfoProto,
};

/// A dimension of a graph input or output: fixed, or symbolic (named).
#[derive(Debug, Clone, Copy)]
pub enum Dim {
    /// A fixed size.
    N(i64),
    /// A named symbolic size, as PyTorch's `dynamic_axes` writes it.
    Sym(&'static str),
}

/// Fixed dimensions.
pub fn dims(shape: &[i64]) -> Vec<Dim> {
    shape.iter().map(|&n| Dim::N(n)).collect()
}

/// A graph input or output of element type `elem` and shape `shape`.
pub fn value_info(name: &str, elem: DataType, shape: &[Dim]) -> ValueInfoProto {
    let dim = shape
        .iter()
        .map(|d| Dimension {
            denotation: String::new(),
            value: Some(match d {
                Dim::N(n) => dimension::Value::DimValue(*n),
                Dim::Sym(s) => dimension::Value::DimParam(s.to_string()),
            }),
        })
        .collect();
    ValueInfoProto {
        name: name.into(),
        r#type: Some(TypeProto {
            denotation: String::new(),
            value: Some(type_proto::Value::TensorType(type_proto::Tensor {
                elem_type: elem as i32,
                shape: Some(TensorShapeProto { dim }),
            })),
        }),
        doc_string: String::new(),
    }
}

/// An f32 graph input or output with fixed dimensions.
pub fn f32_info(name: &str, shape: &[i64]) -> ValueInfoProto {
    value_info(name, DataType::Float, &dims(shape))
}

/// An f32 initializer.
pub fn f32_tensor(name: &str, shape: &[i64], data: Vec<f32>) -> TensorProto {
    assert_eq!(shape.iter().product::<i64>() as usize, data.len(), "{name}");
    TensorProto {
        name: name.into(),
        dims: shape.to_vec(),
        data_type: DataType::Float as i32,
        float_data: data,
        ..TensorProto::default()
    }
}

/// An i64 initializer (axes, shapes).
pub fn i64_tensor(name: &str, shape: &[i64], data: Vec<i64>) -> TensorProto {
    TensorProto {
        name: name.into(),
        dims: shape.to_vec(),
        data_type: DataType::Int64 as i32,
        int64_data: data,
        ..TensorProto::default()
    }
}

/// An integer-list attribute.
pub fn ints(name: &str, v: &[i64]) -> AttributeProto {
    AttributeProto {
        name: name.into(),
        r#type: AttributeType::Ints as i32,
        ints: v.to_vec(),
        ..AttributeProto::default()
    }
}

/// An integer attribute.
pub fn int(name: &str, v: i64) -> AttributeProto {
    AttributeProto {
        name: name.into(),
        r#type: AttributeType::Int as i32,
        i: v,
        ..AttributeProto::default()
    }
}

/// A node named after its first output.
pub fn node(
    op: &str,
    inputs: &[&str],
    outputs: &[&str],
    attribute: Vec<AttributeProto>,
) -> NodeProto {
    NodeProto {
        input: inputs.iter().map(|s| s.to_string()).collect(),
        output: outputs.iter().map(|s| s.to_string()).collect(),
        name: outputs[0].to_string(),
        op_type: op.into(),
        attribute,
        ..NodeProto::default()
    }
}

/// A model of opset 17 (what `examples/export_policy.py` exports) around one graph.
pub fn model(
    node: Vec<NodeProto>,
    input: Vec<ValueInfoProto>,
    output: Vec<ValueInfoProto>,
    initializer: Vec<TensorProto>,
) -> ModelProto {
    ModelProto {
        ir_version: 8,
        opset_import: vec![OperatorSetIdProto {
            domain: String::new(),
            version: 17,
        }],
        producer_name: "terraingen tests".into(),
        graph: Some(GraphProto {
            node,
            name: "policy".into(),
            initializer,
            input,
            output,
            ..GraphProto::default()
        }),
        ..ModelProto::default()
    }
}

/// The model's protobuf bytes.
pub fn encode(model: &ModelProto) -> Vec<u8> {
    model.encode_to_vec()
}

/// Writes `model` to `dir/name` and returns the path.
pub fn write(dir: &Path, name: &str, model: &ModelProto) -> PathBuf {
    let path = dir.join(name);
    std::fs::write(&path, encode(model)).expect("write model");
    path
}

/// A policy that outputs `command` whatever its `proprio` input:
/// `command = proprio · 0₁₉ₓ₆ + c`, exactly `c` for finite inputs. With `batch`, the batch
/// dimensions of `proprio` and `command` are that symbol instead of 1.
pub fn constant(command: [f32; 6], batch: Option<&'static str>) -> ModelProto {
    let b = batch.map_or(Dim::N(1), Dim::Sym);
    model(
        vec![
            node("MatMul", &["proprio", "zeros"], &["zero_cmd"], vec![]),
            node("Add", &["zero_cmd", "c"], &["command"], vec![]),
        ],
        vec![value_info("proprio", DataType::Float, &[b, Dim::N(19)])],
        vec![value_info("command", DataType::Float, &[b, Dim::N(6)])],
        vec![
            f32_tensor("zeros", &[19, 6], vec![0.0; 19 * 6]),
            f32_tensor("c", &[1, 6], command.to_vec()),
        ],
    )
}

/// Body height of [`recurrent`]'s command.
pub const RECURRENT_HEIGHT: f32 = 0.5;

/// A counting recurrent policy with `h_in`/`h_out` shaped `[2, 3]`: `h_out = h_in + 1`, and
/// the command is `(0.1 · h_in[0, 0], 0, 0, 0, 0, RECURRENT_HEIGHT)`, so step k sends
/// vx = 0.1 · k.
pub fn recurrent() -> ModelProto {
    let mut w = vec![0.0; 36];
    w[0] = 0.1;
    model(
        vec![
            node("Add", &["h_in", "one"], &["h_out"], vec![]),
            node("Reshape", &["h_in", "flat_shape"], &["h_flat"], vec![]),
            node("MatMul", &["h_flat", "w"], &["h_cmd"], vec![]),
            node("Add", &["h_cmd", "b"], &["command"], vec![]),
        ],
        vec![f32_info("h_in", &[2, 3])],
        vec![f32_info("command", &[1, 6]), f32_info("h_out", &[2, 3])],
        vec![
            f32_tensor("one", &[1], vec![1.0]),
            i64_tensor("flat_shape", &[2], vec![1, 6]),
            f32_tensor("w", &[6, 6], w),
            f32_tensor(
                "b",
                &[1, 6],
                vec![0.0, 0.0, 0.0, 0.0, 0.0, RECURRENT_HEIGHT],
            ),
        ],
    )
}

/// Deterministic weights uniform in ±`scale` (a 64-bit LCG; no rand dependency needed).
fn weights(seed: u64, n: usize, scale: f32) -> Vec<f32> {
    let mut s = seed
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    (0..n)
        .map(|_| {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            let u = (s >> 40) as f32 / (1u64 << 24) as f32;
            (2.0 * u - 1.0) * scale
        })
        .collect()
}

/// Hidden size of [`student`]'s GRU.
pub const STUDENT_HIDDEN: i64 = 64;

/// A student-like policy as PyTorch exports it (`examples/export_policy.py`): `voxels`
/// `[1, 1, 32, 32, 32]` → Conv3d(1→8, k 4, s 4) → ReLU → Conv3d(8→16, k 2, s 2) → ReLU →
/// Flatten (1024) → Concat with `proprio` `[1, 19]` → GRU (hidden 64, `h_in`/`h_out`
/// `[1, 64]`, `linear_before_reset` as torch) → Gemm → `command` `[1, 6]`. Weights are
/// deterministic pseudo-random from `seed`.
pub fn student(seed: u64) -> ModelProto {
    student_sized(seed, 8, 16, STUDENT_HIDDEN)
}

/// [`student`] with `c1` and `c2` channels in its two convolutions and a GRU of `h` units
/// (`h_in`/`h_out` `[1, h]`), for timing larger encoders.
pub fn student_sized(seed: u64, c1: i64, c2: i64, h: i64) -> ModelProto {
    let features = c2 * 4 * 4 * 4 + 19;
    let fan = |n: i64| 1.0 / (n as f32).sqrt();
    let w = |k: u64, shape: &[i64], scale: f32| {
        weights(seed ^ k, shape.iter().product::<i64>() as usize, scale)
    };
    model(
        vec![
            node(
                "Conv",
                &["voxels", "conv1_w", "conv1_b"],
                &["conv1"],
                vec![
                    ints("kernel_shape", &[4, 4, 4]),
                    ints("strides", &[4, 4, 4]),
                ],
            ),
            node("Relu", &["conv1"], &["relu1"], vec![]),
            node(
                "Conv",
                &["relu1", "conv2_w", "conv2_b"],
                &["conv2"],
                vec![
                    ints("kernel_shape", &[2, 2, 2]),
                    ints("strides", &[2, 2, 2]),
                ],
            ),
            node("Relu", &["conv2"], &["relu2"], vec![]),
            node("Flatten", &["relu2"], &["flat"], vec![int("axis", 1)]),
            node(
                "Concat",
                &["flat", "proprio"],
                &["features"],
                vec![int("axis", 1)],
            ),
            node("Unsqueeze", &["features", "axis0"], &["gru_x"], vec![]),
            node("Unsqueeze", &["h_in", "axis0"], &["gru_h0"], vec![]),
            node(
                "GRU",
                &["gru_x", "gru_w", "gru_r", "gru_b", "", "gru_h0"],
                &["gru_y", "gru_h"],
                vec![int("hidden_size", h), int("linear_before_reset", 1)],
            ),
            node("Squeeze", &["gru_h", "axis0"], &["h_out"], vec![]),
            node(
                "Gemm",
                &["h_out", "head_w", "head_b"],
                &["command"],
                vec![int("transB", 1)],
            ),
        ],
        vec![
            f32_info("voxels", &[1, 1, 32, 32, 32]),
            f32_info("proprio", &[1, 19]),
            f32_info("h_in", &[1, h]),
        ],
        vec![f32_info("command", &[1, 6]), f32_info("h_out", &[1, h])],
        vec![
            f32_tensor(
                "conv1_w",
                &[c1, 1, 4, 4, 4],
                w(1, &[c1, 1, 4, 4, 4], fan(64)),
            ),
            f32_tensor("conv1_b", &[c1], w(2, &[c1], 0.1)),
            f32_tensor(
                "conv2_w",
                &[c2, c1, 2, 2, 2],
                w(3, &[c2, c1, 2, 2, 2], fan(8 * c1)),
            ),
            f32_tensor("conv2_b", &[c2], w(4, &[c2], 0.1)),
            i64_tensor("axis0", &[1], vec![0]),
            f32_tensor(
                "gru_w",
                &[1, 3 * h, features],
                w(5, &[1, 3 * h, features], fan(features)),
            ),
            f32_tensor("gru_r", &[1, 3 * h, h], w(6, &[1, 3 * h, h], fan(h))),
            f32_tensor("gru_b", &[1, 6 * h], w(7, &[1, 6 * h], fan(h))),
            f32_tensor("head_w", &[6, h], w(8, &[6, h], fan(h))),
            f32_tensor("head_b", &[6], w(9, &[6], 0.1)),
        ],
    )
}

/// [`student_sized`] whose head sends `command` (its weights scaled to nothing, its bias the
/// command): the encoder and the GRU cost what they cost, and the robot drives as a constant
/// command makes it. A stand-in for a trained student's cost in the full table, which an
/// untrained one would overstate by never reaching a goal.
pub fn student_sending(seed: u64, c1: i64, c2: i64, h: i64, command: [f32; 6]) -> ModelProto {
    let mut m = student_sized(seed, c1, c2, h);
    let graph = m.graph.as_mut().expect("a graph");
    for t in &mut graph.initializer {
        match t.name.as_str() {
            "head_w" => t.float_data.iter_mut().for_each(|w| *w *= 1e-9),
            "head_b" => t.float_data = command.to_vec(),
            _ => {}
        }
    }
    m
}

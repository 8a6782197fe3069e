//! ONNX policies through tract: a model file checked against the I/O contract at load,
//! optimized once, and run once per policy step.
//!
//! **Inputs**, by name, any subset of (sizes follow the [`ObservationConfig`] given to
//! [`OnnxPolicy::load`], defaults shown):
//!
//! | name          | type | shape                         | content                                     |
//! |---------------|------|-------------------------------|---------------------------------------------|
//! | `voxels`      | f32  | `[1, 1, nx, ny, nz]` (32³)    | occupancy; axes batch, channel, x forward, y left, z up (PyTorch `Conv3d` NCDHW with D = x) |
//! | `height_scan` | f32  | `[1, 208]`                    | the height scan around the feet             |
//! | `rays`        | f32  | `[1, 128]`                    | the ray-scan distances                      |
//! | `proprio`     | f32  | `[1, 19]`                     | the proprioceptive vector                   |
//! | `h_in`        | f32  | any fixed shape               | recurrent hidden state (zeros at the start of each episode) |
//!
//! The batch dimension (the first; for `h_in` any dimension) may be symbolic, as PyTorch's
//! `dynamic_axes` writes it: it is fixed to 1.
//!
//! **Outputs**: `command` f32 `[1, 6]` = (vx m/s, vy m/s, yaw rate rad/s, roll rad, pitch rad,
//! body height m), required; `h_out` f32 with exactly `h_in`'s shape, required if and only if
//! `h_in` is an input: the `h_out` of step k is the `h_in` of step k + 1. Other outputs are not
//! computed.
//!
//! Everything is checked at load ([`Error::Policy`] says what is wrong and what would be
//! accepted, its [`PolicyErrorKind`] which kind of fault it is; a hidden state over
//! [`MAX_HIDDEN_ELEMENTS`] or a file over [`MAX_MODEL_BYTES`] is [`Error::TooLarge`]); the observations a policy reads ([`Needs`]) follow from its inputs. The optimized
//! plan is shared by all episodes; each [`PolicySource::instance`] has its own tract state and
//! hidden state. A non-finite command value is an error naming the step.

use std::collections::HashSet;
use std::path::Path;
use std::sync::Arc;

use tract_onnx::pb;
use tract_onnx::pb::tensor_shape_proto::dimension::Value as DimValue;
use tract_onnx::prelude::*;

use super::{Context, Policy, PolicyAt, PolicyErrorKind, PolicySource, TractStage};
use crate::eval::observe::{Needs, Observation, ObservationConfig};
use crate::eval::robot::Command;
use crate::{Error, Result};

/// Most bytes an ONNX policy file may have (checked before reading it).
pub const MAX_MODEL_BYTES: u64 = 1 << 31;

/// Most elements of a tensor whose size the model's constants fix (initializers, and the
/// outputs of `ConstantOfShape`, `Expand`, `Tile` with a constant shape): 2^26 (256 MiB of
/// f32), checked before tract reads the model.
pub const MAX_TENSOR_ELEMENTS: u64 = 1 << 26;

/// Most elements the hidden state `h_in` may have (the product of its dimensions): each
/// episode holds it and its `h_out`, and every step copies it.
pub const MAX_HIDDEN_ELEMENTS: usize = 1 << 22;

/// The input names the contract accepts, for error messages.
pub const INPUT_NAMES: &str = "voxels, height_scan, rays, proprio, h_in";

/// The name of the command output.
const COMMAND: &str = "command";
/// The names of the hidden-state input and output.
const H_IN: &str = "h_in";
const H_OUT: &str = "h_out";
/// What the six command values are, in order.
const COMMAND_FIELDS: [&str; 6] = ["vx", "vy", "yaw rate", "roll", "pitch", "body height"];

/// What a model input carries.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Slot {
    Voxels,
    HeightScan,
    Rays,
    Proprio,
    Hidden,
}

impl Slot {
    fn from_name(name: &str) -> Option<Slot> {
        match name {
            "voxels" => Some(Slot::Voxels),
            "height_scan" => Some(Slot::HeightScan),
            "rays" => Some(Slot::Rays),
            "proprio" => Some(Slot::Proprio),
            H_IN => Some(Slot::Hidden),
            _ => None,
        }
    }

    fn name(self) -> &'static str {
        match self {
            Slot::Voxels => "voxels",
            Slot::HeightScan => "height_scan",
            Slot::Rays => "rays",
            Slot::Proprio => "proprio",
            Slot::Hidden => H_IN,
        }
    }

    /// The observation this input is fed from (`None` for the hidden state).
    fn data(self, obs: &Observation) -> Option<&[f32]> {
        match self {
            Slot::Voxels => Some(&obs.voxels),
            Slot::HeightScan => Some(&obs.height_scan),
            Slot::Rays => Some(&obs.rays),
            Slot::Proprio => Some(&obs.proprio),
            Slot::Hidden => None,
        }
    }
}

/// One model input: what feeds it and its (concrete) shape.
#[derive(Debug, Clone)]
struct Input {
    slot: Slot,
    shape: Vec<usize>,
}

/// A dimension as the ONNX file declares it.
#[derive(Debug, Clone, PartialEq)]
enum Dim {
    Fixed(i64),
    Symbolic(String),
}

impl std::fmt::Display for Dim {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Dim::Fixed(n) => write!(f, "{n}"),
            Dim::Symbolic(s) if s.is_empty() => f.write_str("?"),
            Dim::Symbolic(s) => f.write_str(s),
        }
    }
}

/// What is shared by every episode of one file.
struct Shared {
    name: String,
    plan: Arc<TypedSimplePlan>,
    inputs: Vec<Input>,
    /// Zeros of `h_in`'s shape, when the model is recurrent.
    h0: Option<TValue>,
    needs: Needs,
}

/// An ONNX policy file checked against the I/O contract (see the [module docs](self)),
/// loaded and optimized once.
pub struct OnnxPolicy {
    shared: Arc<Shared>,
}

impl std::fmt::Debug for OnnxPolicy {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("OnnxPolicy")
            .field("name", &self.shared.name)
            .field("inputs", &self.shared.inputs)
            .field("needs", &self.shared.needs)
            .finish_non_exhaustive()
    }
}

/// tract's reason, briefly: the first line of the error chain, at most 300 characters.
fn brief(e: &impl std::fmt::Display) -> String {
    let text = format!("{e:#}");
    let line = text.lines().next().unwrap_or("").trim();
    if line.chars().count() > 300 {
        let cut: String = line.chars().take(300).collect();
        format!("{cut}…")
    } else {
        line.to_string()
    }
}

fn shape_text<T: std::fmt::Display>(dims: &[T]) -> String {
    let parts: Vec<String> = dims.iter().map(|d| d.to_string()).collect();
    format!("[{}]", parts.join(", "))
}

/// The ONNX name of an element type number.
fn elem_name(elem: i32) -> String {
    match pb::tensor_proto::DataType::try_from(elem) {
        Ok(pb::tensor_proto::DataType::Double) => "DOUBLE (f64)".into(),
        Ok(pb::tensor_proto::DataType::Float16) => "FLOAT16 (f16)".into(),
        Ok(t) => t.as_str_name().to_string(),
        Err(_) => format!("unknown element type {elem}"),
    }
}

/// Checks that a declared element type (if any) is FLOAT.
fn check_f32(what: &str, elem: Option<i32>) -> std::result::Result<(), String> {
    match elem {
        Some(e) if e != pb::tensor_proto::DataType::Float as i32 => Err(format!(
            "{what} has element type {}; expected FLOAT (f32)",
            elem_name(e)
        )),
        _ => Ok(()),
    }
}

/// The element type and (if declared) the dimensions of a graph input or output.
fn declared(info: &pb::ValueInfoProto) -> (Option<i32>, Option<Vec<Dim>>) {
    let Some(pb::type_proto::Value::TensorType(t)) =
        info.r#type.as_ref().and_then(|t| t.value.as_ref())
    else {
        return (None, None);
    };
    let elem = (t.elem_type != 0).then_some(t.elem_type);
    let dims = t.shape.as_ref().map(|s| {
        s.dim
            .iter()
            .map(|d| match &d.value {
                Some(DimValue::DimValue(n)) => Dim::Fixed(*n),
                Some(DimValue::DimParam(p)) => Dim::Symbolic(p.clone()),
                None => Dim::Symbolic(String::new()),
            })
            .collect()
    });
    (elem, dims)
}

impl OnnxPolicy {
    /// Loads and checks `path` for observations shaped by `obs`, and optimizes it; the name
    /// it is reported under is `path` as given.
    pub fn load(path: &Path, obs: &ObservationConfig) -> Result<OnnxPolicy> {
        let name = path.display().to_string();
        let fail = |kind: PolicyErrorKind| kind.of(name.clone());
        let contract = |message: String| fail(PolicyErrorKind::Contract { message });
        let bytes = read_model(path, &name)?;
        let onnx = tract_onnx::onnx().with_ignore_value_info(true);
        let proto =
            guarded_decode(|| onnx.proto_model_for_read(&mut bytes.as_slice())).map_err(|e| {
                fail(PolicyErrorKind::Invalid {
                    message: format!(
                        "the file does not decode as an ONNX ModelProto ({}); expected a model \
                         file as written by torch.onnx.export",
                        brief(&e)
                    ),
                    cause: Some(e.into()),
                })
            })?;
        let graph = proto.graph.as_ref().ok_or_else(|| {
            fail(PolicyErrorKind::Invalid {
                message: "it has no graph; expected a model file as written by torch.onnx.export"
                    .into(),
                cause: None,
            })
        })?;
        check_constant_sizes(graph, &name).map_err(|e| match e {
            SizeFault::Invalid(message) => fail(PolicyErrorKind::Invalid {
                message,
                cause: None,
            }),
            SizeFault::TooLarge(e) => e,
        })?;
        let inputs = check_inputs(graph, obs).map_err(&contract)?;
        let hidden = inputs
            .iter()
            .find(|i| i.slot == Slot::Hidden)
            .map(|i| i.shape.clone());
        if let Some(shape) = &hidden {
            check_hidden_budget(shape, &name)?;
        }
        check_outputs(graph, hidden.as_deref()).map_err(|e| match e {
            OutputFault::Contract(message) => contract(message),
            OutputFault::Corrupt(message) => fail(PolicyErrorKind::Invalid {
                message,
                cause: None,
            }),
        })?;

        let dir = path.parent().and_then(|d| d.to_str());
        let parsed = guarded(TractStage::Read, || onnx.parse(&proto, dir)).map_err(&fail)?;
        if !parsed.unresolved_inputs.is_empty() {
            return Err(fail(PolicyErrorKind::Invalid {
                message: format!(
                    "the model reads values that no node, input or initializer defines: {} \
                     (a corrupt or incomplete model)",
                    parsed.unresolved_inputs.join(", ")
                ),
                cause: None,
            }));
        }
        let mut model = parsed.model;
        let names = input_names(&model).map_err(|e| fail(unsupported(TractStage::SetUp, e)))?;
        for (ix, input_name) in names.iter().enumerate() {
            let input = find_input(&inputs, input_name).map_err(&contract)?;
            let fact = f32::fact(input.shape.as_slice()).into();
            guarded(TractStage::SetUp, || model.set_input_fact(ix, fact)).map_err(&fail)?;
        }
        let outputs: &[&str] = if hidden.is_some() {
            &[COMMAND, H_OUT]
        } else {
            &[COMMAND]
        };
        guarded(TractStage::SetUp, || model.select_outputs_by_name(outputs)).map_err(&fail)?;
        let typed = guarded(TractStage::Analyse, || model.into_typed()).map_err(&fail)?;
        check_output_fact(&typed, 0, COMMAND, &[1, 6]).map_err(&contract)?;
        if let Some(shape) = &hidden {
            check_output_fact(&typed, 1, H_OUT, shape).map_err(&contract)?;
        }
        let optimized = guarded(TractStage::Optimize, || typed.into_optimized()).map_err(&fail)?;
        let plan =
            guarded(TractStage::MakeRunnable, || optimized.into_runnable()).map_err(&fail)?;

        // the plan's inputs, in its order (the optimizer keeps the source nodes)
        let names =
            input_names(plan.model()).map_err(|e| fail(unsupported(TractStage::SetUp, e)))?;
        let inputs = names
            .iter()
            .map(|n| find_input(&inputs, n).cloned())
            .collect::<std::result::Result<Vec<Input>, String>>()
            .map_err(&contract)?;
        let needs = Needs {
            voxels: inputs.iter().any(|i| i.slot == Slot::Voxels),
            height_scan: inputs.iter().any(|i| i.slot == Slot::HeightScan),
            rays: inputs.iter().any(|i| i.slot == Slot::Rays),
        };
        let h0 = match &hidden {
            Some(shape) => Some(
                Tensor::zero::<f32>(shape)
                    .map_err(|e| fail(unsupported(TractStage::SetUp, e)))?
                    .into(),
            ),
            None => None,
        };
        Ok(OnnxPolicy {
            shared: Arc::new(Shared {
                name,
                plan,
                inputs,
                h0,
                needs,
            }),
        })
    }

    /// Which observations the model reads (from its inputs).
    pub fn needs(&self) -> Needs {
        self.shared.needs
    }
}

/// The names of `model`'s inputs, in order.
fn input_names<F, O>(model: &Graph<F, O>) -> TractResult<Vec<String>>
where
    F: Fact + Clone + 'static,
    O: std::fmt::Debug + std::fmt::Display + AsRef<dyn Op> + AsMut<dyn Op> + Clone + 'static,
{
    Ok(model
        .input_outlets()?
        .iter()
        .map(|o| model.node(o.node).name.clone())
        .collect())
}

fn find_input<'a>(inputs: &'a [Input], name: &str) -> std::result::Result<&'a Input, String> {
    inputs
        .iter()
        .find(|i| i.slot.name() == name)
        .ok_or_else(|| format!("tract reports an input `{name}` the file does not declare"))
}

/// Checks the graph's inputs (those without an initializer) against the contract.
fn check_inputs(
    graph: &pb::GraphProto,
    obs: &ObservationConfig,
) -> std::result::Result<Vec<Input>, String> {
    let initialized: HashSet<&str> = graph.initializer.iter().map(|t| t.name.as_str()).collect();
    let lens = obs.lens();
    let [nx, ny, nz] = obs.voxels.dims;
    let mut inputs = Vec::new();
    for info in graph
        .input
        .iter()
        .filter(|i| !initialized.contains(i.name.as_str()))
    {
        let name = info.name.as_str();
        let slot = Slot::from_name(name).ok_or_else(|| {
            format!("unknown input `{name}`; the accepted input names are {INPUT_NAMES}")
        })?;
        if inputs.iter().any(|i: &Input| i.slot == slot) {
            return Err(format!("input `{name}` is declared twice"));
        }
        let (elem, dims) = declared(info);
        check_f32(&format!("input `{name}`"), elem)?;
        let (expected, what) = match slot {
            Slot::Voxels => (
                vec![1, 1, nx, ny, nz],
                format!(
                    "axes batch, channel, x forward, y left, z up of the {nx}×{ny}×{nz} voxel grid"
                ),
            ),
            Slot::HeightScan => (
                vec![1, lens.height_scan],
                "axes batch, height-scan values".into(),
            ),
            Slot::Rays => (vec![1, lens.rays], "axes batch, ray distances".into()),
            Slot::Proprio => (
                vec![1, lens.proprio],
                "axes batch, proprioceptive terms".into(),
            ),
            Slot::Hidden => {
                inputs.push(Input {
                    slot,
                    shape: hidden_shape(dims)?,
                });
                continue;
            }
        };
        if let Some(dims) = dims {
            check_dims(&format!("input `{name}`"), &dims, &expected, &what, true)?;
        }
        inputs.push(Input {
            slot,
            shape: expected,
        });
    }
    Ok(inputs)
}

/// Checks declared dimensions against the contract's `expected` shape. With `batch_only`,
/// only the batch dimension (the first) may be symbolic; otherwise any dimension expected to
/// be 1 may (`h_out`, whose symbolic dimensions mirror `h_in`'s).
fn check_dims(
    what: &str,
    dims: &[Dim],
    expected: &[usize],
    axes: &str,
    batch_only: bool,
) -> std::result::Result<(), String> {
    let fits = dims.len() == expected.len()
        && dims
            .iter()
            .zip(expected)
            .enumerate()
            .all(|(axis, (d, &e))| match d {
                Dim::Fixed(n) => usize::try_from(*n) == Ok(e),
                Dim::Symbolic(_) if batch_only => axis == 0,
                Dim::Symbolic(_) => e == 1,
            });
    if fits {
        return Ok(());
    }
    let note = if batch_only {
        "; only the batch dimension may be symbolic"
    } else {
        ""
    };
    Err(format!(
        "{what} has shape {}; expected {} ({axes}{note})",
        shape_text(dims),
        shape_text(expected)
    ))
}

/// [`PolicyErrorKind::Unsupported`] for tract's error `e` at `stage`.
fn unsupported(stage: TractStage, e: TractError) -> PolicyErrorKind {
    PolicyErrorKind::Unsupported {
        stage,
        detail: brief(&e),
        cause: e.into(),
    }
}

/// The text of a caught panic's payload.
fn panic_text(payload: &(dyn std::any::Any + Send)) -> String {
    payload
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| payload.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "(no message)".into())
}

/// Runs one call into tract at `stage`, turning its error, or a panic inside tract (it
/// asserts on some malformed models instead of returning an error), into
/// [`PolicyErrorKind::Unsupported`]. The panic's message is also printed by the panic hook.
fn guarded<T>(
    stage: TractStage,
    f: impl FnOnce() -> TractResult<T>,
) -> std::result::Result<T, PolicyErrorKind> {
    match std::panic::catch_unwind(std::panic::AssertUnwindSafe(f)) {
        Ok(Ok(v)) => Ok(v),
        Ok(Err(e)) => Err(unsupported(stage, e)),
        Err(payload) => {
            let text = format!("tract panicked: {}", panic_text(payload.as_ref()));
            Err(PolicyErrorKind::Unsupported {
                stage,
                detail: text.clone(),
                cause: text.into(),
            })
        }
    }
}

/// Decodes the protobuf like [`guarded`], a panic becoming an error.
fn guarded_decode<T>(f: impl FnOnce() -> TractResult<T>) -> TractResult<T> {
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(f)).unwrap_or_else(|payload| {
        Err(TractError::msg(format!(
            "decoder panicked: {}",
            panic_text(payload.as_ref())
        )))
    })
}

/// Why the model's constant sizes are refused.
enum SizeFault {
    /// A shape holds a negative dimension, or a tensor's data does not fit its dims.
    Invalid(String),
    /// A tensor would be over [`MAX_TENSOR_ELEMENTS`].
    TooLarge(Error),
}

/// The integers of a constant int64 tensor (from `int64_data` or little-endian `raw_data`).
fn int64_values(t: &pb::TensorProto) -> Option<Vec<i64>> {
    if t.data_type != pb::tensor_proto::DataType::Int64 as i32 {
        return None;
    }
    if !t.int64_data.is_empty() {
        return Some(t.int64_data.clone());
    }
    Some(
        t.raw_data
            .chunks_exact(8)
            .map(|c| i64::from_le_bytes([c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7]]))
            .collect(),
    )
}

/// Checks, before tract sees the model, the sizes its constants fix: every initializer's and
/// `Constant`'s dims, and the shapes given as constants to `ConstantOfShape`, `Expand` and
/// `Tile` (tract computes constant parts of a graph while analysing it, so a constant
/// `ConstantOfShape([2^31])` would allocate 8 GB there). Each must be non-negative with at
/// most [`MAX_TENSOR_ELEMENTS`] elements.
fn check_constant_sizes(graph: &pb::GraphProto, name: &str) -> std::result::Result<(), SizeFault> {
    let mut constants: Vec<(&str, &pb::TensorProto)> = graph
        .initializer
        .iter()
        .map(|t| (t.name.as_str(), t))
        .collect();
    for n in graph.node.iter().filter(|n| n.op_type == "Constant") {
        if let (Some(out), Some(t)) = (
            n.output.first(),
            n.attribute.iter().find_map(|a| a.t.as_ref()),
        ) {
            constants.push((out.as_str(), t));
        }
    }
    let volume = |what: String, dims: &[i64]| -> std::result::Result<(), SizeFault> {
        if let Some(d) = dims.iter().find(|d| **d < 0) {
            return Err(SizeFault::Invalid(format!(
                "{what} has a negative dimension {d} in {}; dimensions are at least 0",
                shape_text(dims)
            )));
        }
        let n = dims.iter().try_fold(1u64, |n, &d| n.checked_mul(d as u64));
        match n {
            Some(n) if n <= MAX_TENSOR_ELEMENTS => Ok(()),
            _ => Err(SizeFault::TooLarge(Error::TooLarge {
                what: format!("{what} of policy {name}"),
                value: format!("shape {}", shape_text(dims)),
                needed: n.map_or_else(
                    || "more than 2^64 elements".into(),
                    |n| format!("{n} elements"),
                ),
                limit: format!("{MAX_TENSOR_ELEMENTS} elements"),
            })),
        }
    };
    for (cname, t) in &constants {
        volume(format!("constant `{cname}`"), &t.dims)?;
    }
    for n in &graph.node {
        let shape_input = match n.op_type.as_str() {
            "ConstantOfShape" => n.input.first(),
            "Expand" | "Tile" => n.input.get(1),
            _ => None,
        };
        let Some(input) = shape_input else { continue };
        let values = constants
            .iter()
            .find(|(c, _)| c == input)
            .and_then(|(_, t)| int64_values(t));
        if let Some(dims) = values {
            // a negative entry means "keep" to Expand and is refused by tract elsewhere; only
            // ConstantOfShape reads the values as dimensions outright
            if n.op_type == "ConstantOfShape" || dims.iter().all(|d| *d >= 0) {
                volume(format!("the {} `{}` output", n.op_type, n.name), &dims)?;
            }
        }
    }
    Ok(())
}

/// Reads the model file: a regular file of at most [`MAX_MODEL_BYTES`] (a FIFO or device would
/// block or never end).
fn read_model(path: &Path, name: &str) -> Result<Vec<u8>> {
    let fail = |e: std::io::Error| PolicyErrorKind::Read(e).of(name);
    let meta = std::fs::metadata(path).map_err(fail)?;
    if !meta.is_file() {
        return Err(PolicyErrorKind::NotFound { exists: true }.of(name));
    }
    if meta.len() > MAX_MODEL_BYTES {
        return Err(Error::TooLarge {
            what: format!("policy file {name}"),
            value: format!("{} bytes", meta.len()),
            needed: format!("{} bytes in memory", meta.len()),
            limit: format!("{MAX_MODEL_BYTES} bytes"),
        });
    }
    use std::io::Read;
    let mut bytes = Vec::with_capacity(meta.len() as usize);
    std::fs::File::open(path)
        .and_then(|f| f.take(MAX_MODEL_BYTES + 1).read_to_end(&mut bytes))
        .map_err(fail)?;
    Ok(bytes)
}

/// Refuses a hidden state of more than [`MAX_HIDDEN_ELEMENTS`] elements, before anything of
/// its size is allocated.
fn check_hidden_budget(shape: &[usize], name: &str) -> Result<()> {
    let elements = shape.iter().try_fold(1usize, |n, &d| n.checked_mul(d));
    match elements {
        Some(n) if n <= MAX_HIDDEN_ELEMENTS => Ok(()),
        _ => Err(Error::TooLarge {
            what: format!("input `{H_IN}` of policy {name}"),
            value: format!("shape {}", shape_text(shape)),
            needed: elements.map_or_else(
                || format!("more than {} elements", usize::MAX),
                |n| format!("{n} elements"),
            ),
            limit: format!("{MAX_HIDDEN_ELEMENTS} elements"),
        }),
    }
}

/// The concrete shape of `h_in`: fixed dimensions as declared, symbolic ones 1.
fn hidden_shape(dims: Option<Vec<Dim>>) -> std::result::Result<Vec<usize>, String> {
    let dims = dims.ok_or_else(|| {
        format!("input `{H_IN}` declares no shape; expected a fixed shape such as [1, 64]")
    })?;
    dims.iter()
        .map(|d| match d {
            Dim::Fixed(n) if *n >= 1 => usize::try_from(*n).map_err(|e| e.to_string()),
            Dim::Fixed(_) => Err(format!(
                "input `{H_IN}` has shape {}; expected dimensions of at least 1",
                shape_text(&dims)
            )),
            Dim::Symbolic(_) => Ok(1),
        })
        .collect()
}

/// Why the declared outputs are refused.
enum OutputFault {
    /// They do not fit the contract.
    Contract(String),
    /// An output is computed by nothing (a corrupt or incomplete model).
    Corrupt(String),
}

/// Checks the declared outputs: `command` present, `h_out` present iff `h_in` is, their
/// declared types and shapes, and that every output is computed by something.
fn check_outputs(
    graph: &pb::GraphProto,
    hidden: Option<&[usize]>,
) -> std::result::Result<(), OutputFault> {
    let defined: HashSet<&str> = graph
        .node
        .iter()
        .flat_map(|n| n.output.iter())
        .chain(graph.input.iter().map(|i| &i.name))
        .chain(graph.initializer.iter().map(|t| &t.name))
        .map(|s| s.as_str())
        .collect();
    if let Some(o) = graph
        .output
        .iter()
        .find(|o| !defined.contains(o.name.as_str()))
    {
        return Err(OutputFault::Corrupt(format!(
            "output `{}` is computed by no node (a corrupt or incomplete model)",
            o.name
        )));
    }
    check_output_contract(graph, hidden).map_err(OutputFault::Contract)
}

/// Checks that `command` is declared, `h_out` iff `h_in`, with their declared types and shapes.
fn check_output_contract(
    graph: &pb::GraphProto,
    hidden: Option<&[usize]>,
) -> std::result::Result<(), String> {
    let names: Vec<&str> = graph.output.iter().map(|o| o.name.as_str()).collect();
    let find = |n: &str| graph.output.iter().find(|o| o.name == n);
    let command = find(COMMAND).ok_or_else(|| {
        format!(
            "no output named `{COMMAND}` (the model's outputs are {}); expected `{COMMAND}` f32 \
             [1, 6] = (vx, vy, yaw rate, roll, pitch, body height), and `{H_OUT}` if there is an \
             `{H_IN}` input",
            shape_text(&names)
        )
    })?;
    check_declared_output(command, &[1, 6], "axes batch, the six command values")?;
    match (hidden, find(H_OUT)) {
        (Some(shape), Some(h_out)) => check_declared_output(h_out, shape, "the shape of `h_in`"),
        (Some(shape), None) => Err(format!(
            "the model has an `{H_IN}` input but no `{H_OUT}` output; a recurrent model must \
             output the next hidden state as `{H_OUT}` with `{H_IN}`'s shape {}",
            shape_text(shape)
        )),
        (None, Some(_)) => Err(format!(
            "the model has an `{H_OUT}` output but no `{H_IN}` input; a recurrent model takes \
             its hidden state as `{H_IN}` and returns the next one as `{H_OUT}` (same shape)"
        )),
        (None, None) => Ok(()),
    }
}

/// Checks an output's declared element type and shape, where the file declares them.
fn check_declared_output(
    info: &pb::ValueInfoProto,
    expected: &[usize],
    axes: &str,
) -> std::result::Result<(), String> {
    let (elem, dims) = declared(info);
    check_f32(&format!("output `{}`", info.name), elem)?;
    match dims {
        Some(dims) => check_dims(
            &format!("output `{}`", info.name),
            &dims,
            expected,
            axes,
            info.name != H_OUT,
        ),
        None => Ok(()),
    }
}

/// Checks the type and shape tract computed for output `ix` with the contract's inputs.
fn check_output_fact(
    model: &TypedModel,
    ix: usize,
    name: &str,
    expected: &[usize],
) -> std::result::Result<(), String> {
    let fact = model.output_fact(ix).map_err(|e| brief(&e))?;
    let shape = fact.shape.as_concrete();
    if fact.datum_type == f32::datum_type() && shape == Some(expected) {
        return Ok(());
    }
    Err(format!(
        "output `{name}` comes out as {} of shape {} for the contract's input shapes; \
         expected f32 {}",
        format!("{:?}", fact.datum_type).to_lowercase(),
        shape_text(fact.shape.iter().collect::<Vec<_>>().as_slice()),
        shape_text(expected)
    ))
}

impl PolicySource for OnnxPolicy {
    fn name(&self) -> &str {
        &self.shared.name
    }

    fn instance(&self) -> Result<Box<dyn Policy>> {
        let state = guarded(TractStage::StartSession, || self.shared.plan.spawn())
            .map_err(|kind| kind.of(self.shared.name.clone()))?;
        Ok(Box::new(OnnxInstance {
            shared: Arc::clone(&self.shared),
            state,
            hidden: self.shared.h0.clone(),
        }))
    }
}

/// One episode of an ONNX policy: its tract state and the hidden state carried between steps.
struct OnnxInstance {
    shared: Arc<Shared>,
    state: TypedSimpleState,
    hidden: Option<TValue>,
}

impl OnnxInstance {
    /// The error of `kind` at policy step `step`.
    fn fail(&self, step: usize, kind: PolicyErrorKind) -> Error {
        Error::Policy {
            policy: self.shared.name.clone(),
            at: Box::new(PolicyAt {
                step: Some(step),
                ..PolicyAt::default()
            }),
            kind,
        }
    }

    /// A contract failure at step `step`.
    fn contract(&self, step: usize, message: String) -> Error {
        self.fail(step, PolicyErrorKind::Contract { message })
    }
}

impl Policy for OnnxInstance {
    fn needs(&self) -> Needs {
        self.shared.needs
    }

    fn act(&mut self, obs: &Observation, ctx: &Context) -> Result<Command> {
        let step = ctx.step;
        let mut values = TVec::with_capacity(self.shared.inputs.len());
        for input in &self.shared.inputs {
            let value = match input.slot.data(obs) {
                Some(data) => {
                    let n: usize = input.shape.iter().product();
                    if data.len() != n {
                        return Err(self.contract(
                            step,
                            format!(
                                "the {} observation has {} values; the model's input takes {} \
                                 (shape {})",
                                input.slot.name(),
                                data.len(),
                                n,
                                shape_text(&input.shape)
                            ),
                        ));
                    }
                    // one copy, straight into tract's aligned buffer
                    Tensor::from_shape(&input.shape, data)
                        .map_err(|e| self.contract(step, brief(&e)))?
                        .into()
                }
                None => match &self.hidden {
                    Some(h) => h.clone(),
                    None => {
                        return Err(self.contract(step, format!("no hidden state for `{H_IN}`")))
                    }
                },
            };
            values.push(value);
        }
        let state = &mut self.state;
        let mut outputs =
            guarded(TractStage::Run, || state.run(values)).map_err(|kind| self.fail(step, kind))?;
        let command: [f32; 6] = outputs
            .first()
            .and_then(|t| {
                t.try_as_plain_ram()
                    .ok()?
                    .as_slice::<f32>()
                    .ok()?
                    .try_into()
                    .ok()
            })
            .ok_or_else(|| {
                self.contract(step, format!("output `{COMMAND}` is not six f32 values"))
            })?;
        if let Some(index) = command.iter().position(|x| !x.is_finite()) {
            return Err(self.fail(
                step,
                PolicyErrorKind::NonFinite {
                    index,
                    field: COMMAND_FIELDS[index],
                    value: command[index],
                },
            ));
        }
        if self.hidden.is_some() {
            // h_out of this step is h_in of the next
            self.hidden = outputs.pop();
        }
        Ok(Command::from_array(command))
    }
}

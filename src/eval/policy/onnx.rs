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
//! accepted); the observations a policy reads ([`Needs`]) follow from its inputs. The optimized
//! plan is shared by all episodes; each [`PolicySource::instance`] has its own tract state and
//! hidden state. A non-finite command value is an error naming the step.

use std::collections::HashSet;
use std::path::Path;
use std::sync::Arc;

use tract_onnx::pb;
use tract_onnx::pb::tensor_shape_proto::dimension::Value as DimValue;
use tract_onnx::prelude::*;

use super::{Context, Policy, PolicySource};
use crate::eval::observe::{Needs, Observation, ObservationConfig};
use crate::eval::robot::Command;
use crate::{Error, Result};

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
        let fail = |message: String| Error::Policy {
            policy: name.clone(),
            message,
        };
        let bytes = std::fs::read(path).map_err(|e| fail(format!("cannot read the file: {e}")))?;
        let onnx = tract_onnx::onnx().with_ignore_value_info(true);
        let proto = onnx
            .proto_model_for_read(&mut bytes.as_slice())
            .map_err(|e| {
                fail(format!(
                    "not a valid ONNX model: the file does not decode as an ONNX ModelProto ({}); \
                 expected a model file as written by torch.onnx.export",
                    brief(&e)
                ))
            })?;
        let graph = proto.graph.as_ref().ok_or_else(|| {
            fail(
                "not a valid ONNX model: it has no graph; expected a model file as written by \
                  torch.onnx.export"
                    .into(),
            )
        })?;
        let inputs = check_inputs(graph, obs).map_err(&fail)?;
        let hidden = inputs
            .iter()
            .find(|i| i.slot == Slot::Hidden)
            .map(|i| i.shape.clone());
        check_outputs(graph, hidden.as_deref()).map_err(&fail)?;

        let dir = path.parent().and_then(|d| d.to_str());
        let parsed = onnx
            .parse(&proto, dir)
            .map_err(|e| fail(format!("tract cannot read the model: {}", brief(&e))))?;
        if !parsed.unresolved_inputs.is_empty() {
            return Err(fail(format!(
                "the model reads values that no node, input or initializer defines: {} \
                 (a corrupt or incomplete model)",
                parsed.unresolved_inputs.join(", ")
            )));
        }
        let mut model = parsed.model;
        let tract_err =
            |e: TractError| fail(format!("tract cannot set up the model: {}", brief(&e)));
        let names = input_names(&model).map_err(tract_err)?;
        for (ix, input_name) in names.iter().enumerate() {
            let input = find_input(&inputs, input_name).map_err(&fail)?;
            model
                .set_input_fact(ix, f32::fact(input.shape.as_slice()).into())
                .map_err(tract_err)?;
        }
        let outputs: &[&str] = if hidden.is_some() {
            &[COMMAND, H_OUT]
        } else {
            &[COMMAND]
        };
        model.select_outputs_by_name(outputs).map_err(tract_err)?;
        let typed = model.into_typed().map_err(|e| {
            fail(format!(
                "tract cannot analyse the model with the contract's input shapes: {}",
                brief(&e)
            ))
        })?;
        check_output_fact(&typed, 0, COMMAND, &[1, 6]).map_err(&fail)?;
        if let Some(shape) = &hidden {
            check_output_fact(&typed, 1, H_OUT, shape).map_err(&fail)?;
        }
        let optimized = typed
            .into_optimized()
            .map_err(|e| fail(format!("tract cannot optimize the model: {}", brief(&e))))?;
        let plan = optimized.into_runnable().map_err(|e| {
            fail(format!(
                "tract cannot make the model runnable: {}",
                brief(&e)
            ))
        })?;

        // the plan's inputs, in its order (the optimizer keeps the source nodes)
        let names = input_names(plan.model()).map_err(tract_err)?;
        let inputs = names
            .iter()
            .map(|n| find_input(&inputs, n).cloned())
            .collect::<std::result::Result<Vec<Input>, String>>()
            .map_err(&fail)?;
        let needs = Needs {
            voxels: inputs.iter().any(|i| i.slot == Slot::Voxels),
            height_scan: inputs.iter().any(|i| i.slot == Slot::HeightScan),
            rays: inputs.iter().any(|i| i.slot == Slot::Rays),
        };
        let h0 = match &hidden {
            Some(shape) => Some(Tensor::zero::<f32>(shape).map_err(tract_err)?.into()),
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

/// Checks the declared outputs: `command` present, `h_out` present iff `h_in` is, their
/// declared types and shapes, and that every output is computed by something.
fn check_outputs(
    graph: &pb::GraphProto,
    hidden: Option<&[usize]>,
) -> std::result::Result<(), String> {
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
        return Err(format!(
            "output `{}` is computed by no node (a corrupt or incomplete model)",
            o.name
        ));
    }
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
        let state = self.shared.plan.spawn().map_err(|e| Error::Policy {
            policy: self.shared.name.clone(),
            message: format!("tract cannot start a session: {}", brief(&e)),
        })?;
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
    fn fail(&self, step: usize, message: String) -> Error {
        Error::Policy {
            policy: self.shared.name.clone(),
            message: format!("step {step}: {message}"),
        }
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
                        return Err(self.fail(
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
                        .map_err(|e| self.fail(step, brief(&e)))?
                        .into()
                }
                None => match &self.hidden {
                    Some(h) => h.clone(),
                    None => return Err(self.fail(step, format!("no hidden state for `{H_IN}`"))),
                },
            };
            values.push(value);
        }
        let mut outputs = self.state.run(values).map_err(|e| {
            self.fail(
                step,
                format!("tract failed to run the model: {}", brief(&e)),
            )
        })?;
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
            .ok_or_else(|| self.fail(step, format!("output `{COMMAND}` is not six f32 values")))?;
        if let Some(i) = command.iter().position(|x| !x.is_finite()) {
            return Err(self.fail(
                step,
                format!(
                    "output `{COMMAND}` has a non-finite value {} at index {i} ({}); expected six \
                     finite numbers",
                    command[i], COMMAND_FIELDS[i]
                ),
            ));
        }
        if self.hidden.is_some() {
            // h_out of this step is h_in of the next
            self.hidden = outputs.pop();
        }
        Ok(Command::from_array(command))
    }
}

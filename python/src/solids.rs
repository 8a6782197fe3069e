//! `Terrain.solids()`: the crate's solids as collider primitives for simulators (the contract
//! of /work/coord/SOLIDS.md, documented on `Terrain.solids`): boxes as one numpy structured
//! array, prisms as closed convex meshes, rough-ground blocks as heightfields. The numbers are
//! those the MJCF exporter writes (box centres and half extents computed as it does, prism
//! meshes welded and cleaned as it does), so a simulator built from them is the MJCF file's.

use glam::Vec3;
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use terraingen::export::merge::{BoxMerge, Written};
use terraingen::export::mjcf::prism_mesh;
use terraingen::{Heightfield, Shape, Tag, Terrain};

use crate::terrain::{faces, points, rows};

/// The tag names, in the order of their numbers in `boxes["tag"]`.
pub const TAGS: [&str; 2] = ["ground", "overhang"];

fn tag_number(tag: Tag) -> u8 {
    match tag {
        Tag::Ground => 0,
        Tag::Overhang => 1,
    }
}

/// The dtype of `boxes`.
fn box_dtype<'py>(np: &Bound<'py, PyModule>) -> PyResult<Bound<'py, PyAny>> {
    let py = np.py();
    let fields = PyList::new(
        py,
        [
            ("index", "<i4", None),
            ("tag", "u1", None),
            ("center", "<f4", Some((3,))),
            ("half_extents", "<f4", Some((3,))),
            ("quat", "<f4", Some((4,))),
        ]
        .map(|(name, ty, shape)| -> PyResult<Bound<'py, PyAny>> {
            Ok(match shape {
                Some(s) => (name, ty, s).into_pyobject(py)?.into_any(),
                None => (name, ty).into_pyobject(py)?.into_any(),
            })
        })
        .into_iter()
        .collect::<PyResult<Vec<_>>>()?,
    )?;
    np.getattr("dtype")?.call1((fields,))
}

/// The columns of the boxes, gathered in one pass.
#[derive(Default)]
struct Boxes {
    index: Vec<i32>,
    tag: Vec<u8>,
    center: Vec<f32>,
    half: Vec<f32>,
    quat: Vec<f32>,
}

/// One `"heightfields"` entry.
fn heightfield<'py>(
    py: Python<'py>,
    k: usize,
    tag: &str,
    h: &Heightfield,
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("index", k)?;
    d.set_item("tag", tag)?;
    d.set_item("min", PyArray1::from_slice(py, &h.min().to_array()))?;
    d.set_item("max", PyArray1::from_slice(py, &h.max().to_array()))?;
    d.set_item("bottom", h.bottom())?;
    let heights = Array2::from_shape_vec((h.ny() + 1, h.nx() + 1), h.heights().to_vec())
        .map_err(|e| PyValueError::new_err(e.to_string()))?;
    d.set_item("heights", heights.into_pyarray(py))?;
    d.set_item("flipped", h.flipped())?;
    Ok(d)
}

/// See `Terrain.solids` (python/src/terrain.rs) for the layout.
pub fn solids<'py>(
    py: Python<'py>,
    terrain: &Terrain,
    merged: bool,
) -> PyResult<Bound<'py, PyDict>> {
    let np = py.import("numpy")?;
    let merge = merged.then(|| BoxMerge::new(terrain.solids()));
    let mut boxes = Boxes::default();
    let convex = PyList::empty(py);
    let heightfields = PyList::empty(py);
    for (k, solid) in terrain.solids().iter().enumerate() {
        let index = i32::try_from(k).map_err(|e| PyValueError::new_err(e.to_string()))?;
        let tag = TAGS[tag_number(solid.tag) as usize];
        let written = merge.as_ref().map_or(Written::Solid, |m| m.at(k));
        match &solid.shape {
            _ if matches!(written, Written::Nothing) => continue, // covered earlier
            Shape::Prism { .. } if matches!(written, Written::Field(_)) => {
                if let Written::Field(h) = written {
                    heightfields.append(heightfield(py, k, tag, h)?)?;
                }
            }
            Shape::AxisBox { min, max } => {
                let corners: Vec<(Vec3, Vec3)> = match written {
                    Written::Boxes(merged) => merged.iter().map(|b| (b.min, b.max)).collect(),
                    _ => vec![(*min, *max)],
                };
                for (min, max) in corners {
                    boxes.index.push(index);
                    boxes.tag.push(tag_number(solid.tag));
                    // as the MJCF exporter computes them: in f64, rounded once to f32
                    let (a, b) = (min.as_dvec3(), max.as_dvec3());
                    boxes.center.extend(((a + b) * 0.5).as_vec3().to_array());
                    boxes.half.extend(((b - a) * 0.5).as_vec3().to_array());
                    boxes.quat.extend([1.0, 0.0, 0.0, 0.0]);
                }
            }
            Shape::Cuboid {
                center,
                half_extents,
                rotation,
            } => {
                boxes.index.push(index);
                boxes.tag.push(tag_number(solid.tag));
                boxes.center.extend(center.to_array());
                boxes.half.extend(half_extents.to_array());
                boxes
                    .quat
                    .extend([rotation.w, rotation.x, rotation.y, rotation.z]);
            }
            Shape::Prism { .. } => {
                // the mesh the MJCF file holds: welded, without faces too thin for MuJoCo
                let (vertices, triangles) = prism_mesh(solid);
                let d = PyDict::new(py);
                d.set_item("index", k)?;
                d.set_item("tag", tag)?;
                d.set_item("vertices", points(py, &vertices)?)?;
                d.set_item("faces", faces(py, &triangles)?)?;
                convex.append(d)?;
            }
            Shape::Heightfield(h) => heightfields.append(heightfield(py, k, tag, h)?)?,
        }
    }
    let n = boxes.index.len();
    let array = np.getattr("zeros")?.call1((n, box_dtype(&np)?))?;
    array.set_item("index", PyArray1::from_vec(py, boxes.index))?;
    array.set_item("tag", PyArray1::from_vec(py, boxes.tag))?;
    array.set_item("center", rows(py, boxes.center, 3)?)?;
    array.set_item("half_extents", rows(py, boxes.half, 3)?)?;
    array.set_item("quat", rows(py, boxes.quat, 4)?)?;
    let out = PyDict::new(py);
    out.set_item("boxes", array)?;
    out.set_item("convex", convex)?;
    out.set_item("heightfields", heightfields)?;
    Ok(out)
}

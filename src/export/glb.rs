//! Binary glTF 2.0 (GLB): meshes `ground` and `overhangs` under a root node `terrain`.
//!
//! Vertex data stay in metres with Z up, as everywhere in the crate; glTF is +Y up by
//! specification, so the root node `terrain` carries a rotation of −90° about X (quaternion
//! `[−√½, 0, 0, √½]`, x y z w), which maps world +Z to glTF +Y and +Y to −Z. Its children,
//! nodes `ground` and `overhangs`, reference one mesh each, with a single triangle primitive
//! (mode 4): a float VEC3 `POSITION` accessor with `min`/`max` and a `u32` index accessor.
//! A mesh with no triangles is left out along with its node (glTF accessors cannot be
//! empty). No normals are written: viewers compute flat ones.
//!
//! Layout: the 12-byte header (`glTF`, version 2, total length), a JSON chunk padded with
//! spaces to 4 bytes, then a BIN chunk holding per mesh its positions followed by its indices
//! (every view 4-byte aligned). JSON keys are sorted, so the same terrain always gives the
//! same bytes.

use std::io::Write;

use serde_json::{json, Value};

use crate::mesh::{TerrainMesh, TriMesh};

/// The root node's rotation (x, y, z, w): −90° about X, turning Z-up data into glTF's Y up.
pub const Z_UP_TO_Y_UP: [f64; 4] = [
    -std::f64::consts::FRAC_1_SQRT_2,
    0.0,
    0.0,
    std::f64::consts::FRAC_1_SQRT_2,
];

const GLB_MAGIC: u32 = 0x4654_6c67; // "glTF"
const CHUNK_JSON: u32 = 0x4e4f_534a; // "JSON"
const CHUNK_BIN: u32 = 0x004e_4942; // "BIN\0"
const FLOAT: u32 = 5126;
const UNSIGNED_INT: u32 = 5125;
const ARRAY_BUFFER: u32 = 34962;
const ELEMENT_ARRAY_BUFFER: u32 = 34963;
const TRIANGLES: u32 = 4;

/// Writes `mesh` as a binary glTF 2.0 file to `w`.
///
/// Fails with [`std::io::ErrorKind::InvalidInput`] if a vertex coordinate is not finite (it
/// would make `min`/`max` invalid) or the file would exceed the format's 4 GiB limit.
pub fn write_glb(w: &mut dyn Write, mesh: &TerrainMesh) -> std::io::Result<()> {
    let invalid = |msg: String| std::io::Error::new(std::io::ErrorKind::InvalidInput, msg);
    super::check_finite(mesh)?;
    let mut bin: Vec<u8> = Vec::with_capacity(
        mesh.objects()
            .iter()
            .map(|(_, m)| 12 * (m.vertices.len() + m.triangles.len()))
            .sum(),
    );
    let (mut meshes, mut nodes, mut views, mut accessors) = (vec![], vec![], vec![], vec![]);
    let mut children = vec![];
    for (name, m) in mesh.objects() {
        if m.triangles.is_empty() {
            continue;
        }
        let (min, max) = bounds(m);
        let position = accessors.len();
        views.push(view(&bin, 12 * m.vertices.len(), ARRAY_BUFFER));
        for v in &m.vertices {
            for x in v.to_array() {
                bin.extend_from_slice(&x.to_le_bytes());
            }
        }
        accessors.push(json!({
            "bufferView": views.len() - 1,
            "componentType": FLOAT,
            "count": m.vertices.len(),
            "type": "VEC3",
            "min": min,
            "max": max,
        }));
        views.push(view(&bin, 12 * m.triangles.len(), ELEMENT_ARRAY_BUFFER));
        for t in &m.triangles {
            for i in t {
                bin.extend_from_slice(&i.to_le_bytes());
            }
        }
        accessors.push(json!({
            "bufferView": views.len() - 1,
            "componentType": UNSIGNED_INT,
            "count": 3 * m.triangles.len(),
            "type": "SCALAR",
        }));
        meshes.push(json!({
            "name": name,
            "primitives": [{
                "attributes": { "POSITION": position },
                "indices": position + 1,
                "mode": TRIANGLES,
            }],
        }));
        children.push(nodes.len() + 1);
        nodes.push(json!({ "name": name, "mesh": meshes.len() - 1 }));
    }
    let mut root = json!({ "name": "terrain", "rotation": Z_UP_TO_Y_UP });
    if !children.is_empty() {
        root["children"] = json!(children);
    }
    nodes.insert(0, root);
    let mut doc = json!({
        "asset": {
            "version": "2.0",
            "generator": concat!("terraingen ", env!("CARGO_PKG_VERSION")),
            "extras": { "units": "metres", "data_up_axis": "+Z, rotated to +Y by node terrain" },
        },
        "scene": 0,
        "scenes": [{ "name": "terrain", "nodes": [0] }],
        "nodes": nodes,
    });
    if !bin.is_empty() {
        doc["meshes"] = Value::Array(meshes);
        doc["accessors"] = Value::Array(accessors);
        doc["bufferViews"] = Value::Array(views);
        doc["buffers"] = json!([{ "byteLength": bin.len() }]);
    }
    let mut json = serde_json::to_vec(&doc).map_err(std::io::Error::other)?;
    pad(&mut json, b' ');
    pad(&mut bin, 0);
    let bin_chunk = if bin.is_empty() { 0 } else { 8 + bin.len() };
    let total = u32::try_from(12 + 8 + json.len() + bin_chunk)
        .map_err(|_| invalid("the mesh is too large for GLB (over 4 GiB)".into()))?;
    let mut out = Vec::with_capacity(total as usize);
    for word in [GLB_MAGIC, 2, total, json.len() as u32, CHUNK_JSON] {
        out.extend_from_slice(&word.to_le_bytes());
    }
    out.extend_from_slice(&json);
    if !bin.is_empty() {
        out.extend_from_slice(&(bin.len() as u32).to_le_bytes());
        out.extend_from_slice(&CHUNK_BIN.to_le_bytes());
        out.extend_from_slice(&bin);
    }
    w.write_all(&out)
}

/// A buffer view of `len` bytes starting at the current end of `bin` (always 4-aligned: every
/// element is 4 bytes).
fn view(bin: &[u8], len: usize, target: u32) -> Value {
    json!({ "buffer": 0, "byteOffset": bin.len(), "byteLength": len, "target": target })
}

/// Per-axis minimum and maximum of the vertices (checked finite before).
fn bounds(m: &TriMesh) -> ([f32; 3], [f32; 3]) {
    let mut min = glam::Vec3::INFINITY;
    let mut max = glam::Vec3::NEG_INFINITY;
    for v in &m.vertices {
        min = min.min(*v);
        max = max.max(*v);
    }
    (min.to_array(), max.to_array())
}

/// Pads `bytes` with `fill` to a multiple of 4.
fn pad(bytes: &mut Vec<u8>, fill: u8) {
    bytes.resize(bytes.len().next_multiple_of(4), fill);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::export::test_support::{small_mesh, written};
    use glam::{Quat, Vec3};

    struct Glb {
        json: Value,
        bin: Vec<u8>,
    }

    /// Splits and checks the container: header, chunk types, lengths and alignment.
    fn parse(bytes: &[u8]) -> Glb {
        let word = |o: usize| u32::from_le_bytes(bytes[o..o + 4].try_into().unwrap());
        assert_eq!(&bytes[..4], b"glTF");
        assert_eq!(word(4), 2, "version");
        assert_eq!(word(8) as usize, bytes.len(), "total length");
        let json_len = word(12) as usize;
        assert_eq!(&bytes[16..20], b"JSON");
        assert_eq!(json_len % 4, 0, "JSON chunk not padded");
        let json_bytes = &bytes[20..20 + json_len];
        let text = std::str::from_utf8(json_bytes).unwrap();
        let padding = json_len - text.trim_end_matches(' ').len();
        assert!(padding < 4, "{padding} bytes of JSON padding");
        let json: Value = serde_json::from_str(text).unwrap();
        let rest = 20 + json_len;
        let bin = if rest == bytes.len() {
            Vec::new()
        } else {
            let bin_len = word(rest) as usize;
            assert_eq!(&bytes[rest + 4..rest + 8], b"BIN\0");
            assert_eq!(bin_len % 4, 0, "BIN chunk not padded");
            assert_eq!(rest + 8 + bin_len, bytes.len(), "trailing bytes");
            bytes[rest + 8..].to_vec()
        };
        Glb { json, bin }
    }

    fn write(mesh: &TerrainMesh) -> Vec<u8> {
        written(write_glb, mesh)
    }

    /// The bytes an accessor covers, checked against its buffer view.
    fn accessor_bytes<'a>(glb: &'a Glb, index: &Value, elem: usize) -> (&'a Value, &'a [u8]) {
        let acc = &glb.json["accessors"][index.as_u64().unwrap() as usize];
        let view = &glb.json["bufferViews"][acc["bufferView"].as_u64().unwrap() as usize];
        assert_eq!(view["buffer"], 0);
        let offset = view["byteOffset"].as_u64().unwrap() as usize;
        let len = view["byteLength"].as_u64().unwrap() as usize;
        assert_eq!(offset % 4, 0, "view not aligned");
        assert_eq!(len, acc["count"].as_u64().unwrap() as usize * elem);
        assert!(acc.get("byteOffset").is_none());
        (acc, &glb.bin[offset..offset + len])
    }

    /// Reads mesh `name` back from the file: its vertices and triangles.
    fn read_mesh(glb: &Glb, name: &str) -> Option<TriMesh> {
        let meshes = glb.json["meshes"].as_array()?;
        let mesh = meshes.iter().find(|m| m["name"] == name)?;
        let prims = mesh["primitives"].as_array().unwrap();
        assert_eq!(prims.len(), 1);
        assert_eq!(prims[0]["mode"], 4);
        let (pos, pbytes) = accessor_bytes(glb, &prims[0]["attributes"]["POSITION"], 12);
        assert_eq!(pos["componentType"], 5126);
        assert_eq!(pos["type"], "VEC3");
        assert_eq!(
            glb.json["bufferViews"][pos["bufferView"].as_u64().unwrap() as usize]["target"],
            34962
        );
        let (idx, ibytes) = accessor_bytes(glb, &prims[0]["indices"], 4);
        assert_eq!(idx["componentType"], 5125);
        assert_eq!(idx["type"], "SCALAR");
        assert_eq!(
            glb.json["bufferViews"][idx["bufferView"].as_u64().unwrap() as usize]["target"],
            34963
        );
        let floats: Vec<f32> = pbytes
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes(c.try_into().unwrap()))
            .collect();
        let vertices: Vec<Vec3> = floats.chunks_exact(3).map(Vec3::from_slice).collect();
        // min/max are the exact per-axis extremes of the data
        for axis in 0..3 {
            let col = vertices.iter().map(|v| v[axis]);
            let lo = col.clone().fold(f32::INFINITY, f32::min);
            let hi = col.fold(f32::NEG_INFINITY, f32::max);
            assert_eq!(pos["min"][axis].as_f64().unwrap() as f32, lo);
            assert_eq!(pos["max"][axis].as_f64().unwrap() as f32, hi);
        }
        let indices: Vec<u32> = ibytes
            .chunks_exact(4)
            .map(|c| u32::from_le_bytes(c.try_into().unwrap()))
            .collect();
        assert!(indices.iter().all(|&i| (i as usize) < vertices.len()));
        let triangles = indices
            .chunks_exact(3)
            .map(|t| [t[0], t[1], t[2]])
            .collect();
        Some(TriMesh {
            vertices,
            triangles,
        })
    }

    fn root_rotation(json: &Value) -> Quat {
        let r: Vec<f32> = json["nodes"][0]["rotation"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap() as f32)
            .collect();
        Quat::from_xyzw(r[0], r[1], r[2], r[3])
    }

    #[test]
    fn glb_round_trips_both_meshes_bit_for_bit_under_a_z_to_y_up_root() {
        let mesh = small_mesh();
        assert!(!mesh.ground.triangles.is_empty() && !mesh.overhangs.triangles.is_empty());
        let glb = parse(&write(&mesh));
        let json = &glb.json;
        assert_eq!(json["asset"]["version"], "2.0");
        assert!(json["asset"]["generator"]
            .as_str()
            .unwrap()
            .starts_with("terraingen "));
        assert_eq!(
            json["buffers"][0]["byteLength"].as_u64().unwrap() as usize,
            glb.bin.len()
        );
        for (name, m) in mesh.objects() {
            let back = read_mesh(&glb, name).unwrap();
            assert_eq!(back.triangles, m.triangles, "{name}");
            assert_eq!(back.vertices.len(), m.vertices.len());
            for (a, b) in back.vertices.iter().zip(&m.vertices) {
                assert!(a.is_finite());
                assert_eq!(
                    a.to_array().map(f32::to_bits),
                    b.to_array().map(f32::to_bits)
                );
            }
        }
        // scene 0 -> root "terrain" -> children "ground", "overhangs" referencing the meshes
        assert_eq!(json["scene"], 0);
        assert_eq!(json["scenes"][0]["nodes"], json!([0]));
        let nodes = json["nodes"].as_array().unwrap();
        assert_eq!(nodes[0]["name"], "terrain");
        assert!(nodes[0].get("mesh").is_none());
        let children: Vec<&Value> = nodes[0]["children"]
            .as_array()
            .unwrap()
            .iter()
            .map(|c| &nodes[c.as_u64().unwrap() as usize])
            .collect();
        assert_eq!(children.len(), 2);
        for (child, name) in children.iter().zip(["ground", "overhangs"]) {
            assert_eq!(child["name"], name);
            assert_eq!(
                json["meshes"][child["mesh"].as_u64().unwrap() as usize]["name"],
                name
            );
            assert!(child.get("rotation").is_none() && child.get("matrix").is_none());
        }
        let q = root_rotation(json);
        assert!((q.length() - 1.0).abs() < 1e-6);
        assert!((q * Vec3::Z - Vec3::Y).length() < 1e-6, "+Z must become +Y");
        assert!((q * Vec3::Y + Vec3::Z).length() < 1e-6, "+Y must become -Z");
        assert!((q * Vec3::X - Vec3::X).length() < 1e-6);
        // the terrain's highest point (max z) becomes its highest glTF y
        let top = mesh
            .ground
            .vertices
            .iter()
            .map(|v| (q * *v).y)
            .fold(f32::MIN, f32::max);
        let zmax = mesh
            .ground
            .vertices
            .iter()
            .map(|v| v.z)
            .fold(f32::MIN, f32::max);
        assert!((top - zmax).abs() < 1e-5);
    }

    #[test]
    fn glb_leaves_out_an_empty_mesh_and_its_node() {
        let mesh = small_mesh();
        let ground_only = TerrainMesh {
            ground: mesh.ground.clone(),
            overhangs: TriMesh::default(),
        };
        let glb = parse(&write(&ground_only));
        assert!(read_mesh(&glb, "overhangs").is_none());
        assert_eq!(read_mesh(&glb, "ground").unwrap(), mesh.ground);
        assert_eq!(glb.json["meshes"].as_array().unwrap().len(), 1);
        assert_eq!(glb.json["accessors"].as_array().unwrap().len(), 2);
        let nodes = glb.json["nodes"].as_array().unwrap();
        assert_eq!(nodes.len(), 2);
        assert_eq!(nodes[0]["children"], json!([1]));
        assert_eq!(nodes[1]["name"], "ground");
        assert!(glb.json["accessors"]
            .as_array()
            .unwrap()
            .iter()
            .all(|a| a["count"].as_u64().unwrap() >= 1));

        // nothing at all: a valid file with only the root node and no buffers or BIN chunk
        let glb = parse(&write(&TerrainMesh::default()));
        assert!(glb.bin.is_empty());
        for key in ["meshes", "accessors", "bufferViews", "buffers"] {
            assert!(glb.json.get(key).is_none(), "{key}");
        }
        assert_eq!(glb.json["nodes"].as_array().unwrap().len(), 1);
        assert!(glb.json["nodes"][0].get("children").is_none());
    }

    #[test]
    fn glb_is_deterministic_and_rejects_non_finite_vertices() {
        let mut mesh = small_mesh();
        assert_eq!(write(&mesh), write(&mesh));
        mesh.overhangs.vertices[0].y = f32::NAN;
        let e = write_glb(&mut Vec::new(), &mesh).unwrap_err();
        assert_eq!(e.kind(), std::io::ErrorKind::InvalidInput);
        assert!(e.to_string().contains("overhangs"), "{e}");
    }

    #[test]
    fn glb_padding_is_spaces_in_json_and_zeros_in_bin() {
        let mut json = b"{}".to_vec();
        pad(&mut json, b' ');
        assert_eq!(json, b"{}  ");
        let mut bin = vec![1u8; 5];
        pad(&mut bin, 0);
        assert_eq!(bin, [1, 1, 1, 1, 1, 0, 0, 0]);
        let mut aligned = vec![7u8; 8];
        pad(&mut aligned, 0);
        assert_eq!(aligned.len(), 8);
    }
}

//! MuJoCo MJCF: one self-contained model of static geoms, all data inline.
//!
//! MuJoCo collides every mesh as its convex hull, so a terrain is never written as one mesh:
//! each solid becomes its own geom in `<worldbody>` (static world geoms, which collide with
//! everything but each other), of default class `ground` or `overhang`, which set `group` 0 or
//! 1 and a colour; friction, `solref` and the like for every ground or overhang geom are set in
//! one place by editing (or, after `MjSpec` attachment, overriding) those classes.
//!
//! MuJoCo's XML reading grows faster than linearly with the number of elements, and named
//! elements cost more, so by default geoms are unnamed and the ground's axis-aligned boxes are
//! merged across tiles into larger boxes of the same volume ([`super::merge`]; on a 80 × 40-tile
//! terrain 11 711 boxes become about a fifth as many, see the README's "Formats"). With
//! `names` ([`super::artifact::ExportOptions::mjcf_names`], `--mjcf-names`) every solid `k`
//! is its own geom named `ground_k` or `overhang_k`. Assets (`prism_k`, `hfield_k`) are always
//! named, since their geoms refer to them.
//!
//! - [`Shape::AxisBox`] → a box geom, `pos` its centre, `size` its half extents. Both default
//!   classes set `type="box"`, so box geoms carry no `type` (one attribute fewer for MuJoCo
//!   to read on each of thousands of geoms) and every other geom names its own.
//! - [`Shape::Cuboid`] → a box geom with `quat` in MuJoCo's order, **w x y z**.
//! - [`Shape::Prism`] → a `<mesh>` asset `prism_k` with inline `vertex` (world coordinates, so
//!   the geom needs no `pos`: MuJoCo centres the mesh and composes the offset back into the
//!   geom frame) and `face`. Prisms are convex, so MuJoCo's hull is exact. Coincident vertices
//!   are welded and no face thinner than [`MIN_FACE_HEIGHT`] or smaller than
//!   [`MIN_FACE_AREA`] is written (MuJoCo documents a compile error for faces below
//!   1e-14 m²; a dropped sliver changes the hull by at most its thickness). Meshes carry `inertia="shell"`, which never
//!   fails on thin solids; static geoms need no inertia anyway. By default (without `names`)
//!   a ramp, a prism over an axis-aligned rectangle with a planar top, and a ramp corner, two
//!   triangular prisms splitting a rectangle, are written as one heightfield cell each
//!   instead ([`super::merge`]): the same surface, without the convex hull MuJoCo computes
//!   for every mesh when it compiles (on an 80 × 40-tile terrain its 107 ramps took about a
//!   tenth of the compile time), and without the internal face of a corner.
//! - [`Shape::Heightfield`] → an `<hfield>` asset `hfield_k` with `nrow = ny + 1`,
//!   `ncol = nx + 1`, the solid's vertex heights above its lowest one, `h − zmin` (computed in
//!   `f64`), as `elevation`, and `size = "rx ry (zmax − zmin) (zmin − bottom)"`; its geom stands
//!   at the rectangle's centre at height `zmin`. MuJoCo normalises elevation to
//!   `e / (zmax − zmin)` and scales it by `size[2]`, so its surface is `zmin + (h − zmin)` = `h`
//!   at every vertex, and its base box reaches down to `bottom`. Heightfields whose asset text
//!   (grid, size and elevation) is the same share one asset, named after the first of them: the
//!   instances of one rough tile type do (on a 80 × 40-tile terrain 884 heightfields need 90
//!   assets), which keeps the file and MuJoCo's parsing small. A flat heightfield (all heights equal) normalises to zeros, and
//!   gets `size[2] =` [`FLAT_HFIELD_ELEVATION`] because MuJoCo requires a positive size. In XML
//!   the first elevation row is the **+y** edge (MuJoCo stores the rows bottom to top, reversed
//!   from XML).
//! - Cell triangulation: MuJoCo always splits an hfield cell along its (c, r)–(c+1, r+1)
//!   diagonal, which is our split when `flipped` is false. A `flipped` heightfield is written
//!   transposed and its geom turned 90° about z (`quat="1 0 0 1"`, which MuJoCo normalises):
//!   local +x is world +y and local +y is world −x, so MuJoCo's fixed diagonal lands on our
//!   (i+1, j)–(i, j+1) diagonal and the surface matches ours exactly, not just at vertices.
//!   XML row `k` is then world column `i = k`, and each row runs over `j = 0..=ny`.
//!
//! MuJoCo collides a geom with an hfield through at most 50 contacts (its `mjMAXCONPAIR`), so
//! feet much smaller than a cell are fine. Checked against MuJoCo 4.0.1 with
//! `tests/consumers/check_mujoco.py` (spheres dropped on boxes, ramps, heightfields and
//! overhang tops) and by ray casts: MuJoCo's surfaces match ours to within 1e-6 m.
//!
//! No `<compiler>`, `<option>` or `<size>` element is written: through `<include>` it would
//! change the including model. Units are metres, Z up, the terrain's own origin (minimum x, y
//! corner of the tile grid at height 0). Numbers are printed in Rust's shortest round-trip form
//! of `f32`, so the same terrain always gives the same bytes.

use std::fmt::Write as _;
use std::io::Write;

use glam::{DVec3, Vec3};

use super::merge::{BoxMerge, Written};
use crate::mesh::solid_mesh;
use crate::solid::{Shape, Solid, Tag};
use crate::terrain::Terrain;

/// Faces with a smaller area, square metres, are never written (MuJoCo's own limit is 1e-14).
pub const MIN_FACE_AREA: f64 = 1e-10;

/// Faces whose smallest height (twice the area over the longest edge), metres, is below this are
/// never written: `f32` rounding could turn them degenerate inside MuJoCo.
pub const MIN_FACE_HEIGHT: f64 = 1e-5;

/// Prisms enclosing less than this, cubic metres, are refused as degenerate.
pub const MIN_PRISM_VOLUME: f64 = 1e-12;

/// `size[2]` (metres) of the hfield of a flat heightfield, whose normalised elevation is all
/// zeros; any positive value gives the same surface.
pub const FLAT_HFIELD_ELEVATION: f32 = 1e-3;

/// Writes `terrain` as an MJCF model named `model` to `w`: by default (`names` false) with
/// unnamed geoms, the ground's axis-aligned boxes merged ([`BoxMerge`]), each merged box
/// written where its first source solid would be, and each ramp corner (two triangular prisms
/// sharing a vertical diagonal face, which MuJoCo's rays fall through) and each ramp (a prism
/// over a rectangle with a planar top, whose mesh MuJoCo would take the hull of) as one
/// heightfield cell `hfield_K` with the same surface; with `names`, one geom per solid, named by its index
/// (`ground_K`, `overhang_K`).
///
/// Fails with [`std::io::ErrorKind::InvalidData`] if a solid cannot be represented (a prism
/// without volume, a heightfield whose bottom is not below its lowest vertex), and with
/// `InvalidInput` naming the solid if one of its numbers is not finite.
pub fn write_mjcf(
    w: &mut dyn Write,
    terrain: &Terrain,
    model: &str,
    names: bool,
) -> std::io::Result<()> {
    let solids = terrain.solids();
    for (k, solid) in solids.iter().enumerate() {
        check_solid_finite(k, class_of(solid), solid)?;
    }
    let merge = (!names).then(|| BoxMerge::new(solids));
    let mut out = String::with_capacity(256 + 160 * solids.len());
    header(&mut out, model, names).map_err(fmt_error)?;
    let mut bodies = String::with_capacity(96 * solids.len());
    let mut hfields = Hfields::default();
    out.push_str("  <asset>\n");
    for (k, solid) in solids.iter().enumerate() {
        let name = names.then_some(k);
        match merge.as_ref().map_or(Written::Solid, |m| m.at(k)) {
            Written::Solid => solid_xml(&mut out, &mut bodies, &mut hfields, k, name, solid)?,
            Written::Boxes(boxes) => {
                for b in boxes {
                    box_xml(&mut bodies, b.tag, b.min, b.max).map_err(fmt_error)?;
                }
            }
            Written::Field(f) => {
                let cell = Solid {
                    tag: solid.tag,
                    shape: Shape::Heightfield(f.clone()),
                };
                solid_xml(&mut out, &mut bodies, &mut hfields, k, name, &cell)?
            }
            Written::Nothing => {}
        }
    }
    out.push_str("  </asset>\n  <worldbody>\n");
    out.push_str(&bodies);
    out.push_str("  </worldbody>\n</mujoco>\n");
    w.write_all(out.as_bytes())
}

fn class_of(solid: &Solid) -> &'static str {
    class_name(solid.tag)
}

/// The default class of a tag's geoms.
fn class_name(tag: Tag) -> &'static str {
    match tag {
        Tag::Ground => "ground",
        Tag::Overhang => "overhang",
    }
}

/// An unnamed axis-aligned box geom.
fn box_xml(bodies: &mut String, tag: Tag, min: Vec3, max: Vec3) -> std::fmt::Result {
    let (c, h) = centre_half(min, max);
    let class = class_name(tag);
    writeln!(
        bodies,
        "    <geom class=\"{class}\" pos=\"{} {} {}\" size=\"{} {} {}\"/>",
        c.x, c.y, c.z, h.x, h.y, h.z
    )
}

fn fmt_error(_: std::fmt::Error) -> std::io::Error {
    std::io::Error::other("formatting into a string failed")
}

fn invalid(k: usize, what: &str) -> std::io::Error {
    std::io::Error::new(
        std::io::ErrorKind::InvalidData,
        format!("solid {k} cannot be written as MJCF: {what}"),
    )
}

fn header(out: &mut String, model: &str, names: bool) -> std::fmt::Result {
    let geoms = if names {
        "Every solid is one static world geom,\n  \
         named ground_K or overhang_K by solid index K"
    } else {
        "The solids are static world geoms\n  \
         (ground boxes of equal height merged), unnamed"
    };
    writeln!(
        out,
        "<!--\n  Terrain generated by terraingen {version}. Units: metres. Z up; the origin is the\n  \
         minimum x, y corner of the tile grid at height 0. {geoms}, of default class \"ground\" or\n  \
         \"overhang\" (set friction etc. there). Everything is inline: no other files.\n\n  \
         Use it from a robot model in one of two ways:\n  \
         - include: inside the robot's <mujoco> element, <include file=\"this_file.xml\"/>;\n  \
         - MjSpec (Python): robot = mujoco.MjSpec.from_file(\"robot.xml\")\n      \
         terrain = mujoco.MjSpec.from_file(\"this_file.xml\")\n      \
         robot.attach(terrain, frame=robot.worldbody.add_frame(), prefix=\"terrain/\")\n      \
         model = robot.compile()\n-->",
        version = env!("CARGO_PKG_VERSION")
    )?;
    writeln!(out, "<mujoco model=\"{}\">", xml_escape(model))?;
    out.push_str(
        "  <default>\n    \
         <default class=\"ground\">\n      <geom group=\"0\" type=\"box\" rgba=\"0.62 0.6 0.55 1\"/>\n    </default>\n    \
         <default class=\"overhang\">\n      <geom group=\"1\" type=\"box\" rgba=\"0.85 0.45 0.2 1\"/>\n    </default>\n  \
         </default>\n",
    );
    Ok(())
}

/// The hfield assets written so far, keyed by the bits of the numbers of their text after the
/// name (grid, size and elevation; shortest round-trip `f32` text is one-to-one with the bits,
/// `-0` included, so equal keys are equal texts), with the solid index `K` of the name
/// `hfield_K`. Only new assets are formatted. A map lookup only: nothing is ever written in
/// the map's order.
#[derive(Default)]
struct Hfields {
    written: std::collections::HashMap<Vec<u32>, usize>,
    key: Vec<u32>,
    elevation: Vec<f32>,
}

/// Appends solid `k`'s asset (if it needs one and no identical one is written) to `assets` and
/// its geom to `bodies`, named `{class}_{k}` if `name` is `Some(k)`.
fn solid_xml(
    assets: &mut String,
    bodies: &mut String,
    hfields: &mut Hfields,
    k: usize,
    name: Option<usize>,
    solid: &Solid,
) -> std::io::Result<()> {
    let class = class_of(solid);
    let geom = |b: &mut String| match name {
        Some(k) => write!(b, "    <geom name=\"{class}_{k}\" class=\"{class}\""),
        None => write!(b, "    <geom class=\"{class}\""),
    };
    match &solid.shape {
        Shape::AxisBox { min, max } => {
            let (c, h) = centre_half(*min, *max);
            geom(bodies).map_err(fmt_error)?;
            writeln!(
                bodies,
                " pos=\"{} {} {}\" size=\"{} {} {}\"/>",
                c.x, c.y, c.z, h.x, h.y, h.z
            )
            .map_err(fmt_error)?;
        }
        Shape::Cuboid {
            center,
            half_extents: h,
            rotation: q,
        } => {
            geom(bodies).map_err(fmt_error)?;
            writeln!(
                bodies,
                " pos=\"{} {} {}\" size=\"{} {} {}\" quat=\"{} {} {} {}\"/>",
                center.x, center.y, center.z, h.x, h.y, h.z, q.w, q.x, q.y, q.z
            )
            .map_err(fmt_error)?;
        }
        Shape::Prism { .. } => {
            let (vertices, faces) = prism_mesh(solid);
            let volume: f64 = faces
                .iter()
                .map(|f| {
                    let [a, b, c] = f.map(|i| vertices[i as usize].as_dvec3());
                    a.dot(b.cross(c)) / 6.0
                })
                .sum();
            if faces.len() < 4 || volume < MIN_PRISM_VOLUME {
                return Err(invalid(k, "the prism has no volume"));
            }
            write!(
                assets,
                "    <mesh name=\"prism_{k}\" inertia=\"shell\" vertex=\""
            )
            .map_err(fmt_error)?;
            for (n, v) in vertices.iter().enumerate() {
                let sep = if n == 0 { "" } else { "  " };
                write!(assets, "{sep}{} {} {}", v.x, v.y, v.z).map_err(fmt_error)?;
            }
            assets.push_str("\" face=\"");
            for (n, f) in faces.iter().enumerate() {
                let sep = if n == 0 { "" } else { "  " };
                write!(assets, "{sep}{} {} {}", f[0], f[1], f[2]).map_err(fmt_error)?;
            }
            assets.push_str("\"/>\n");
            geom(bodies).map_err(fmt_error)?;
            writeln!(bodies, " type=\"mesh\" mesh=\"prism_{k}\"/>").map_err(fmt_error)?;
        }
        Shape::Heightfield(hf) => {
            // the heightfield's invariant: a well-formed grid of finite heights above the
            // bottom
            let (min, max, nx, ny, bottom) = (hf.min(), hf.max(), hf.nx(), hf.ny(), hf.bottom());
            let (lo, hi) = (hf.lowest(), hf.highest());
            let (c, h) = centre_half(min.extend(bottom), max.extend(lo));
            let elevation = if hi > lo {
                (hi as f64 - lo as f64) as f32
            } else {
                FLAT_HFIELD_ELEVATION
            };
            let base = (lo as f64 - bottom as f64) as f32;
            // flipped: local x is world y, local y is world −x (see the module docs)
            let (nrow, ncol, rx, ry) = if hf.flipped() {
                (nx + 1, ny + 1, h.y, h.x)
            } else {
                (ny + 1, nx + 1, h.x, h.y)
            };
            let es = &mut hfields.elevation;
            es.clear();
            for r in 0..nrow {
                for col in 0..ncol {
                    // XML row 0 is local +y: world j = ny (unflipped) or world i = 0 (flipped)
                    let (i, j) = if hf.flipped() {
                        (r, col)
                    } else {
                        (col, ny - r)
                    };
                    es.push((hf.height(i, j) as f64 - lo as f64) as f32);
                }
            }
            let key = &mut hfields.key;
            key.clear();
            key.extend([nrow as u32, ncol as u32]);
            key.extend([rx, ry, elevation, base].map(f32::to_bits));
            key.extend(es.iter().map(|e| e.to_bits()));
            let asset = match hfields.written.get(key.as_slice()) {
                Some(&first) => first,
                None => {
                    write!(
                        assets,
                        "    <hfield name=\"hfield_{k}\" nrow=\"{nrow}\" ncol=\"{ncol}\" \
                         size=\"{rx} {ry} {elevation} {base}\" elevation=\""
                    )
                    .map_err(fmt_error)?;
                    for (n, e) in es.iter().enumerate() {
                        let sep = match (n / ncol, n % ncol) {
                            (0, 0) => "",
                            (_, 0) => "  ",
                            _ => " ",
                        };
                        write!(assets, "{sep}{e}").map_err(fmt_error)?;
                    }
                    assets.push_str("\"/>\n");
                    hfields.written.insert(key.clone(), k);
                    k
                }
            };
            geom(bodies).map_err(fmt_error)?;
            write!(
                bodies,
                " type=\"hfield\" hfield=\"hfield_{asset}\" pos=\"{} {} {}\"",
                c.x, c.y, lo
            )
            .map_err(fmt_error)?;
            bodies.push_str(if hf.flipped() {
                " quat=\"1 0 0 1\"/>\n"
            } else {
                "/>\n"
            });
        }
    }
    Ok(())
}

/// Fails with `InvalidInput` naming the solid (index and geom name) and the first of its
/// numbers that is NaN or infinite.
fn check_solid_finite(k: usize, class: &str, solid: &Solid) -> std::io::Result<()> {
    const XYZ: [&str; 3] = ["x", "y", "z"];
    const QUAT: [&str; 4] = ["x", "y", "z", "w"];
    let object = format!("solid {k} ({class}_{k})");
    match &solid.shape {
        Shape::AxisBox { min, max } => {
            super::ensure_finite(&object, [min.to_array(), max.to_array()].concat(), |i| {
                format!("{} {}", ["min", "max"][i / 3], XYZ[i % 3])
            })
        }
        Shape::Cuboid {
            center,
            half_extents,
            rotation,
        } => super::ensure_finite(
            &object,
            [
                &center.to_array()[..],
                &half_extents.to_array(),
                &rotation.to_array(),
            ]
            .concat(),
            |i| match i {
                0..=2 => format!("centre {}", XYZ[i]),
                3..=5 => format!("half extent {}", XYZ[i - 3]),
                _ => format!("rotation {}", QUAT[(i - 6).min(3)]),
            },
        ),
        Shape::Prism {
            footprint,
            top,
            bottom,
        } => {
            let n = 2 * footprint.len();
            let values = std::iter::once(*bottom)
                .chain(footprint.iter().flat_map(|p| p.to_array()))
                .chain(top.iter().copied());
            super::ensure_finite(&object, values, |i| match i {
                0 => "bottom".into(),
                i if i <= n => format!("footprint vertex {} {}", (i - 1) / 2, XYZ[(i - 1) % 2]),
                i => format!("top height {}", i - 1 - n),
            })
        }
        // finite by the heightfield's invariant
        Shape::Heightfield(_) => Ok(()),
    }
}

/// Centre and half extents of the box `[min, max]`, computed in `f64` and rounded once.
fn centre_half(min: Vec3, max: Vec3) -> (Vec3, Vec3) {
    let (a, b) = (min.as_dvec3(), max.as_dvec3());
    (((a + b) * 0.5).as_vec3(), ((b - a) * 0.5).as_vec3())
}

/// The mesh of a prism as written: coincident vertices welded, faces too small or too thin for
/// MuJoCo dropped, unused vertices removed. Faces stay counter-clockwise seen from outside.
pub fn prism_mesh(solid: &Solid) -> (Vec<Vec3>, Vec<[u32; 3]>) {
    let m = solid_mesh(solid);
    // weld exactly equal positions (a prism has a handful of vertices)
    let mut welded: Vec<Vec3> = Vec::with_capacity(m.vertices.len());
    let remap: Vec<u32> = m
        .vertices
        .iter()
        .map(|v| match welded.iter().position(|u| u == v) {
            Some(p) => p as u32,
            None => {
                welded.push(*v);
                (welded.len() - 1) as u32
            }
        })
        .collect();
    let mut used = vec![u32::MAX; welded.len()];
    let mut vertices = Vec::with_capacity(welded.len());
    let mut faces = Vec::with_capacity(m.triangles.len());
    for t in &m.triangles {
        let t = t.map(|i| remap[i as usize]);
        if !face_ok(t.map(|i| welded[i as usize].as_dvec3())) {
            continue;
        }
        faces.push(t.map(|i| {
            let slot = &mut used[i as usize];
            if *slot == u32::MAX {
                *slot = vertices.len() as u32;
                vertices.push(welded[i as usize]);
            }
            *slot
        }));
    }
    (vertices, faces)
}

/// Whether a triangle is big and thick enough to write.
fn face_ok([a, b, c]: [DVec3; 3]) -> bool {
    let area = 0.5 * (b - a).cross(c - a).length();
    let longest = (b - a).length().max((c - b).length()).max((a - c).length());
    area >= MIN_FACE_AREA && 2.0 * area >= MIN_FACE_HEIGHT * longest
}

/// Escapes `s` for an XML attribute value in double quotes. Characters XML 1.0 does not allow
/// at all (most control characters) become U+FFFD.
pub(crate) fn xml_escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for ch in s.chars() {
        match ch {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            '\t' => out.push_str("&#9;"),
            '\n' => out.push_str("&#10;"),
            '\r' => out.push_str("&#13;"),
            c if (c as u32) < 0x20 || c == '\u{FFFE}' || c == '\u{FFFF}' => out.push('\u{FFFD}'),
            c => out.push(c),
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::export::test_support::terrain;
    use crate::export::test_xml::{parse, Element};
    use crate::solid::Heightfield;
    use glam::{Quat, Vec2};

    fn nums(s: &str) -> Vec<f64> {
        s.split_whitespace()
            .map(|t| t.parse::<f32>().unwrap() as f64)
            .collect()
    }

    fn v3(s: &str) -> DVec3 {
        let n = nums(s);
        assert_eq!(n.len(), 3, "{s}");
        DVec3::new(n[0], n[1], n[2])
    }

    fn mjcf(t: &Terrain) -> String {
        let mut out = Vec::new();
        write_mjcf(&mut out, t, "test", true).unwrap();
        String::from_utf8(out).unwrap()
    }

    /// A terrain holding one solid of each kind (two heightfields, one flipped), for exact
    /// checks that do not depend on what the generator happens to place.
    fn handmade() -> Terrain {
        let t = terrain(2, 1);
        let hf = |flipped: bool, x0: f32| {
            Shape::Heightfield(
                Heightfield::new(
                    Vec2::new(x0, 0.5),
                    Vec2::new(x0 + 1.5, 1.5),
                    3,
                    2,
                    (0..12).map(|k| 0.1 * (k * k % 7) as f32 + 0.05).collect(),
                    -0.5,
                    flipped,
                )
                .unwrap(),
            )
        };
        let solids = vec![
            Solid::ground(Shape::AxisBox {
                min: Vec3::new(0.1, 0.2, -0.5),
                max: Vec3::new(1.3, 0.7, 0.35),
            }),
            Solid {
                tag: Tag::Overhang,
                shape: Shape::Cuboid {
                    center: Vec3::new(1.0, 2.0, 1.5),
                    half_extents: Vec3::new(0.8, 0.3, 0.05),
                    rotation: Quat::from_rotation_z(0.4) * Quat::from_rotation_x(0.2),
                },
            },
            // a wedge: the top meets the bottom along one edge (degenerate side faces)
            Solid::ground(Shape::Prism {
                footprint: vec![
                    Vec2::new(2.0, 0.0),
                    Vec2::new(3.0, 0.0),
                    Vec2::new(3.0, 1.0),
                    Vec2::new(2.0, 1.0),
                ],
                top: vec![-0.5, 0.4, 0.4, -0.5],
                bottom: -0.5,
            }),
            Solid::ground(hf(false, 0.0)),
            Solid::ground(hf(true, 2.0)),
            Solid::ground(Shape::Heightfield(
                Heightfield::new(
                    Vec2::new(3.0, 3.0),
                    Vec2::new(4.0, 4.0),
                    2,
                    2,
                    vec![0.2; 9],
                    -0.5,
                    false,
                )
                .unwrap(),
            )),
        ];
        // an overhang-tagged solid without a record: the exporter must not need one
        Terrain::new(t.seed, t.grid.clone(), solids, t.spawn, t.bottom)
    }

    /// A geom's type: its own, or its class's default (`box` for both classes).
    fn kind(geom: &Element) -> &str {
        geom.attr("type").unwrap_or("box")
    }

    fn geoms(doc: &Element) -> Vec<&Element> {
        doc.child("worldbody").unwrap().all("geom").collect()
    }

    fn asset<'a>(doc: &'a Element, kind: &str, name: &str) -> &'a Element {
        doc.child("asset")
            .unwrap()
            .all(kind)
            .find(|e| e.attr("name") == Some(name))
            .unwrap_or_else(|| panic!("no {kind} {name}"))
    }

    /// Rotates `v` by a MuJoCo `quat` attribute (w x y z), normalising it first as MuJoCo does.
    fn mujoco_rotate(quat: &str, v: DVec3) -> DVec3 {
        let q = nums(quat);
        assert_eq!(q.len(), 4);
        let n = (q.iter().map(|c| c * c).sum::<f64>()).sqrt();
        let (w, u) = (q[0] / n, DVec3::new(q[1], q[2], q[3]) / n);
        // v' = v + 2w (u × v) + 2 u × (u × v)
        v + 2.0 * w * u.cross(v) + 2.0 * u.cross(u.cross(v))
    }

    /// MuJoCo's hfield surface height at vertex (c, r) of its stored grid (r = 0 is local −y),
    /// from the XML: normalise the elevation as MuJoCo's compiler does, scale by size[2], add
    /// the geom's z; also returns the vertex's world x, y.
    fn hfield_vertices(doc: &Element, geom: &Element) -> Vec<(DVec3, usize, usize)> {
        let hf = asset(doc, "hfield", geom.attr("hfield").unwrap());
        let (nrow, ncol): (usize, usize) = (
            hf.attr("nrow").unwrap().parse().unwrap(),
            hf.attr("ncol").unwrap().parse().unwrap(),
        );
        let size = nums(hf.attr("size").unwrap());
        let elev = nums(hf.attr("elevation").unwrap());
        assert_eq!(elev.len(), nrow * ncol);
        let lo = elev.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = elev.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let pos = v3(geom.attr("pos").unwrap());
        let quat = geom.attr("quat").unwrap_or("1 0 0 0");
        let mut out = Vec::new();
        for xml_row in 0..nrow {
            let r = nrow - 1 - xml_row; // MuJoCo reverses the XML row order
            for c in 0..ncol {
                let e = elev[xml_row * ncol + c];
                let norm = if hi > lo { (e - lo) / (hi - lo) } else { 0.0 };
                let local = DVec3::new(
                    -size[0] + 2.0 * size[0] * c as f64 / (ncol - 1) as f64,
                    -size[1] + 2.0 * size[1] * r as f64 / (nrow - 1) as f64,
                    norm * size[2],
                );
                out.push((pos + mujoco_rotate(quat, local), c, r));
            }
        }
        out
    }

    #[test]
    fn one_geom_per_solid_named_and_classed_by_tag() {
        let t = terrain(6, 5);
        assert!(t.solids().iter().any(|s| s.tag == Tag::Overhang));
        let doc = parse(&mjcf(&t)).unwrap();
        assert_eq!(doc.name, "mujoco");
        assert_eq!(doc.attr("model"), Some("test"));
        let g = geoms(&doc);
        assert_eq!(g.len(), t.solids().len());
        for (k, (geom, solid)) in g.iter().zip(t.solids()).enumerate() {
            let class = match solid.tag {
                Tag::Ground => "ground",
                Tag::Overhang => "overhang",
            };
            assert_eq!(geom.attr("name"), Some(format!("{class}_{k}").as_str()));
            assert_eq!(geom.attr("class"), Some(class));
            let ty = match solid.shape {
                Shape::AxisBox { .. } | Shape::Cuboid { .. } => "box",
                Shape::Prism { .. } => "mesh",
                Shape::Heightfield(_) => "hfield",
            };
            assert_eq!(kind(geom), ty, "solid {k}");
        }
        // the classes exist and differ in group
        let classes: Vec<_> = doc.child("default").unwrap().all("default").collect();
        let group = |c: &str| {
            classes
                .iter()
                .find(|d| d.attr("class") == Some(c))
                .and_then(|d| d.child("geom"))
                .and_then(|g| g.attr("group"))
                .map(str::to_string)
        };
        assert!(group("ground").is_some() && group("overhang").is_some());
        assert_ne!(group("ground"), group("overhang"));
        // both classes make their geoms boxes unless a geom says otherwise
        for c in ["ground", "overhang"] {
            let geom = classes
                .iter()
                .find(|d| d.attr("class") == Some(c))
                .and_then(|d| d.child("geom"));
            assert_eq!(geom.and_then(|g| g.attr("type")), Some("box"), "{c}");
        }
    }

    #[test]
    fn boxes_reproduce_their_corners() {
        let t = terrain(6, 5);
        let doc = parse(&mjcf(&t)).unwrap();
        let mut checked = 0;
        for (geom, solid) in geoms(&doc).into_iter().zip(t.solids()) {
            if let Shape::AxisBox { min, max } = solid.shape {
                let (p, s) = (
                    v3(geom.attr("pos").unwrap()),
                    v3(geom.attr("size").unwrap()),
                );
                assert!(geom.attr("quat").is_none());
                for (got, want) in [(p - s, min), (p + s, max)] {
                    let err = (got - want.as_dvec3()).abs().max_element();
                    // one f32 rounding of the centre and one of the half extent
                    assert!(
                        err <= 2.0 * f32::EPSILON as f64 * (1.0 + want.abs().max_element() as f64),
                        "{got} vs {want}"
                    );
                }
                checked += 1;
            }
        }
        assert!(checked > 10);
    }

    #[test]
    fn cuboid_quaternion_is_written_w_first() {
        let t = handmade();
        let doc = parse(&mjcf(&t)).unwrap();
        let geom = geoms(&doc)[1];
        assert_eq!(geom.attr("name"), Some("overhang_1"));
        let Shape::Cuboid {
            center,
            half_extents,
            rotation,
        } = t.solids()[1].shape
        else {
            panic!()
        };
        let quat = geom.attr("quat").unwrap();
        let q = nums(quat);
        assert!((q[0] - rotation.w as f64).abs() < 1e-7, "w first: {quat}");
        // the box's corner as MuJoCo places it equals the solid's corner
        let p = v3(geom.attr("pos").unwrap());
        let s = v3(geom.attr("size").unwrap());
        assert!((s - half_extents.as_dvec3()).length() < 1e-7);
        for e in [DVec3::X, DVec3::Y, DVec3::Z, DVec3::new(1.0, -1.0, 1.0)] {
            let got = p + mujoco_rotate(quat, e * s);
            let want = center + rotation * (e.as_vec3() * half_extents);
            assert!((got - want.as_dvec3()).length() < 1e-5, "{got} vs {want}");
        }
        // and reading it x-first would not
        let xfirst = format!("{} {} {} {}", q[1], q[2], q[3], q[0]);
        let wrong = p + mujoco_rotate(&xfirst, DVec3::X * s);
        assert!((wrong - (center + rotation * Vec3::X * half_extents).as_dvec3()).length() > 0.1);
    }

    #[test]
    fn prism_meshes_are_the_solids_vertices_without_small_faces() {
        let mut t = terrain(14, 11);
        t.solids_mut().extend_from_slice(handmade().solids());
        let doc = parse(&mjcf(&t)).unwrap();
        let mut checked = 0;
        for (k, (geom, solid)) in geoms(&doc).into_iter().zip(t.solids()).enumerate() {
            let Shape::Prism {
                footprint,
                top,
                bottom,
            } = &solid.shape
            else {
                continue;
            };
            let mesh = asset(&doc, "mesh", geom.attr("mesh").unwrap());
            assert_eq!(mesh.attr("name"), Some(format!("prism_{k}").as_str()));
            let v: Vec<DVec3> = nums(mesh.attr("vertex").unwrap())
                .chunks(3)
                .map(|c| DVec3::new(c[0], c[1], c[2]))
                .collect();
            let corners: Vec<DVec3> = footprint
                .iter()
                .zip(top)
                .flat_map(|(p, z)| [p.extend(*bottom), p.extend(*z)])
                .map(|p| p.as_dvec3())
                .collect();
            // every written vertex is exactly a corner, and every corner is written
            for p in &v {
                assert!(corners.contains(p), "prism {k}: {p} is not a corner");
            }
            for c in &corners {
                assert!(v.contains(c), "prism {k}: corner {c} missing");
            }
            let f: Vec<usize> = nums(mesh.attr("face").unwrap())
                .iter()
                .map(|&i| i as usize)
                .collect();
            assert_eq!(f.len() % 3, 0);
            let mut volume = 0.0;
            for t in f.chunks(3) {
                let [a, b, c] = [v[t[0]], v[t[1]], v[t[2]]];
                let area = 0.5 * (b - a).cross(c - a).length();
                assert!(area >= 1e-14, "prism {k}: face area {area}");
                volume += a.dot(b.cross(c)) / 6.0;
            }
            // closed and outward: the faces enclose the prism's volume
            let want = solid.shape.volume() as f64;
            assert!(
                (volume - want).abs() < 1e-4 * want.max(1.0),
                "prism {k}: {volume} vs {want}"
            );
            checked += 1;
        }
        assert!(checked > 5, "only {checked} prisms");
    }

    #[test]
    fn hfield_elevation_reproduces_the_vertex_heights() {
        let mut t = terrain(8, 11);
        t.solids_mut().extend_from_slice(handmade().solids());
        let doc = parse(&mjcf(&t)).unwrap();
        let (mut plain, mut flipped, mut flat) = (0, 0, 0);
        for (k, (geom, solid)) in geoms(&doc).into_iter().zip(t.solids()).enumerate() {
            let Shape::Heightfield(field) = &solid.shape else {
                continue;
            };
            let (min, max, nx, ny) = (&field.min(), &field.max(), &field.nx(), &field.ny());
            let (heights, bottom, flip) = (field.heights(), &field.bottom(), &field.flipped());
            // its asset is its own or the identical one of an earlier heightfield
            let hf = asset(&doc, "hfield", geom.attr("hfield").unwrap());
            let first: usize = hf.attr("name").unwrap()["hfield_".len()..].parse().unwrap();
            assert!(
                first <= k,
                "hfield {k} refers to a later solid's asset {first}"
            );
            let size = nums(hf.attr("size").unwrap());
            assert!(size.iter().all(|&s| s > 0.0), "hfield {k}: size {size:?}");
            let pos = v3(geom.attr("pos").unwrap());
            // the base reaches the solid's bottom
            assert!((pos.z - size[3] - *bottom as f64).abs() < 1e-5);
            let verts = hfield_vertices(&doc, geom);
            assert_eq!(verts.len(), (nx + 1) * (ny + 1));
            for (p, _, _) in &verts {
                // find our vertex at this x, y
                let i = ((p.x - min.x as f64) / (max.x - min.x) as f64 * *nx as f64).round();
                let j = ((p.y - min.y as f64) / (max.y - min.y) as f64 * *ny as f64).round();
                let (i, j) = (i as usize, j as usize);
                let ours = field.point(i, j);
                assert!((p.x - ours.x as f64).abs() < 1e-5 && (p.y - ours.y as f64).abs() < 1e-5);
                let h = heights[j * (nx + 1) + i] as f64;
                assert!(
                    (p.z - h).abs() < 1e-5 * (1.0 + h.abs()),
                    "hfield {k} ({i},{j}): {} vs {h}",
                    p.z
                );
            }
            if heights.iter().all(|h| *h == heights[0]) {
                flat += 1;
            } else if *flip {
                flipped += 1;
            } else {
                plain += 1;
            }
        }
        assert!(
            plain > 0 && flipped > 0 && flat > 0,
            "{plain} {flipped} {flat}"
        );
    }

    #[test]
    fn identical_heightfields_share_one_asset_and_every_asset_is_used() {
        let t = terrain(16, 4);
        for names in [false, true] {
            let mut out = Vec::new();
            write_mjcf(&mut out, &t, "test", names).unwrap();
            let doc = parse(std::str::from_utf8(&out).unwrap()).unwrap();
            let assets: Vec<&Element> = doc.child("asset").unwrap().all("hfield").collect();
            // no two assets with the same name or the same content
            let mut texts = std::collections::BTreeSet::new();
            let mut names_seen = std::collections::BTreeSet::new();
            for a in &assets {
                assert!(names_seen.insert(a.attr("name").unwrap().to_string()));
                let text = ["nrow", "ncol", "size", "elevation"].map(|n| a.attr(n).unwrap());
                assert!(
                    texts.insert(text.map(str::to_string)),
                    "two assets {text:?}"
                );
            }
            let used: std::collections::BTreeSet<&str> = geoms(&doc)
                .iter()
                .filter_map(|g| g.attr("hfield"))
                .collect();
            assert_eq!(used.len(), assets.len(), "an asset no geom uses");
            let fields = geoms(&doc)
                .iter()
                .filter(|g| g.attr("hfield").is_some())
                .count();
            let rough = t
                .solids()
                .iter()
                .filter(|s| matches!(s.shape, Shape::Heightfield(_)))
                .count();
            assert!(rough > 20, "{rough} heightfields: not a test of sharing");
            assert!(
                assets.len() * 2 < fields,
                "{} assets for {fields} heightfield geoms",
                assets.len()
            );
        }
    }

    #[test]
    fn hfield_diagonals_match_ours() {
        // MuJoCo splits local cell (c, r) along (c, r)–(c+1, r+1): map that edge to world and
        // check it is the diagonal our solid uses
        let t = handmade();
        let doc = parse(&mjcf(&t)).unwrap();
        for k in [3, 4] {
            let geom = geoms(&doc)[k];
            let Shape::Heightfield(hf) = &t.solids()[k].shape else {
                panic!()
            };
            let (min, max, nx, ny, flipped) = (hf.min(), hf.max(), hf.nx(), hf.ny(), hf.flipped());
            let verts = hfield_vertices(&doc, geom);
            let at = |c: usize, r: usize| verts.iter().find(|v| v.1 == c && v.2 == r).unwrap().0;
            let (a, b) = (at(0, 0), at(1, 1));
            let ij = |p: DVec3| {
                (
                    ((p.x - min.x as f64) / (max.x - min.x) as f64 * nx as f64).round() as i64,
                    ((p.y - min.y as f64) / (max.y - min.y) as f64 * ny as f64).round() as i64,
                )
            };
            let (a, b) = (ij(a), ij(b));
            let d = (b.0 - a.0, b.1 - a.1);
            let ours = if flipped {
                [(-1, 1), (1, -1)]
            } else {
                [(1, 1), (-1, -1)]
            };
            assert!(
                ours.contains(&d),
                "hfield {k}: MuJoCo diagonal {d:?}, flipped {flipped}"
            );
        }
    }

    #[test]
    fn output_is_deterministic_and_escaped() {
        let t = terrain(5, 9);
        assert_eq!(mjcf(&t), mjcf(&t));
        let mut out = Vec::new();
        write_mjcf(&mut out, &t, "a\"b<c>&'d\u{1}", false).unwrap();
        let doc = parse(std::str::from_utf8(&out).unwrap()).unwrap();
        assert_eq!(doc.attr("model"), Some("a\"b<c>&'d\u{FFFD}"));
    }

    #[test]
    fn by_default_geoms_are_unnamed_and_ground_boxes_merged() {
        for seed in 0..3 {
            let t = terrain(8, seed);
            let mut out = Vec::new();
            write_mjcf(&mut out, &t, "test", false).unwrap();
            let merged = String::from_utf8(out).unwrap();
            let named = mjcf(&t);
            let doc = parse(&merged).unwrap();
            let all = geoms(&doc);
            assert!(all.iter().all(|g| g.attr("name").is_none()));
            let merge = BoxMerge::new(t.solids());
            let axis = t
                .solids()
                .iter()
                .filter(|s| matches!(s.shape, Shape::AxisBox { .. }))
                .count();
            assert!(
                merge.boxes().len() < axis,
                "{} of {axis}",
                merge.boxes().len()
            );
            let fields: Vec<usize> = (0..t.solids().len())
                .filter(|&k| matches!(merge.at(k), Written::Field(_)))
                .collect();
            // a corner's second prism is written as nothing, a ramp's prism is its cell
            let corners: Vec<usize> = fields
                .iter()
                .copied()
                .filter(|&k| merge.field_pairs_next(k))
                .collect();
            assert!(fields.len() > corners.len(), "no ramp in {fields:?}");
            assert_eq!(
                all.len(),
                t.solids().len() - axis + merge.boxes().len() - corners.len()
            );
            assert_eq!(all.len(), merge.geom_count());
            // the merged boxes, as written
            let boxes: Vec<_> = all
                .iter()
                .filter(|g| kind(g) == "box" && g.attr("quat").is_none())
                .collect();
            assert_eq!(boxes.len(), merge.boxes().len());
            for (g, b) in boxes.iter().zip(merge.boxes()) {
                let (c, h) = centre_half(b.min, b.max);
                assert_eq!(v3(g.attr("pos").unwrap()), c.as_dvec3());
                assert_eq!(v3(g.attr("size").unwrap()), h.as_dvec3());
                assert_eq!(g.attr("class"), Some(class_name(b.tag)));
            }
            // every other geom and every asset is the named file's, without the name (but
            // for ramps and ramp corners: one or two prism meshes there, one hfield cell here)
            let corner_names: Vec<String> = fields
                .iter()
                .flat_map(|k| {
                    [
                        format!("\"prism_{k}\""),
                        format!("\"prism_{}\"", k + 1),
                        format!("\"hfield_{k}\""),
                    ]
                })
                .collect();
            let unnamed = |line: &str| {
                let mut l = line.to_string();
                if let Some(at) = l.find(" name=\"ground_").or(l.find(" name=\"overhang_")) {
                    let end = l[at + 7..].find('"').unwrap() + at + 8;
                    l.replace_range(at..end, "");
                }
                l
            };
            let geoms_of = |x: &str| -> Vec<String> {
                x.lines()
                    .filter(|l| {
                        l.contains("<geom") || l.contains("<mesh ") || l.contains("<hfield ")
                    })
                    .filter(|l| !l.contains("<geom") || l.contains("type=") || l.contains("quat="))
                    .filter(|l| !corner_names.iter().any(|n| l.contains(n.as_str())))
                    .map(unnamed)
                    .collect()
            };
            assert_eq!(geoms_of(&named), geoms_of(&merged));
        }
    }

    #[test]
    fn terrains_parse_as_xml() {
        for seed in 0..3 {
            let t = terrain(6, seed);
            let doc = parse(&mjcf(&t)).unwrap();
            assert!(doc.child("asset").is_some() && doc.child("worldbody").is_some());
        }
        assert!(parse("<a><b></a></b>").is_err());
        assert!(parse("<a><b/>").is_err());
        assert!(parse("<a x=\"1\"/><a/>").is_err());
    }

    #[test]
    fn degenerate_solids_are_refused() {
        let mut t = handmade();
        t.solids_mut().push(Solid::ground(Shape::Prism {
            footprint: vec![Vec2::ZERO, Vec2::X, Vec2::Y],
            top: vec![0.0; 3],
            bottom: 0.0,
        }));
        let e = write_mjcf(&mut Vec::new(), &t, "x", false).unwrap_err();
        assert_eq!(e.kind(), std::io::ErrorKind::InvalidData);
        assert!(e.to_string().contains("solid 6"), "{e}");
    }

    #[test]
    fn non_finite_numbers_are_refused_naming_the_solid_and_the_number() {
        let base = handmade();
        type Spoil = fn(&mut Shape);
        let cases: [(usize, Spoil, &str); 3] = [
            (
                0,
                |s| {
                    if let Shape::AxisBox { min, .. } = s {
                        min.z = f32::NEG_INFINITY;
                    }
                },
                "min z is -inf",
            ),
            (
                1,
                |s| {
                    if let Shape::Cuboid { rotation, .. } = s {
                        rotation.w = f32::NAN;
                    }
                },
                "rotation w is NaN",
            ),
            (
                2,
                |s| {
                    if let Shape::Prism { top, .. } = s {
                        top[1] = f32::INFINITY;
                    }
                },
                "top height 1 is inf",
            ),
            // a heightfield cannot hold a non-finite number (its constructor refuses them,
            // see solid::heightfield's tests)
        ];
        for (k, spoil, text) in cases {
            let mut t = base.clone();
            spoil(&mut t.solids_mut()[k].shape);
            let mut out = Vec::new();
            let e = write_mjcf(&mut out, &t, "x", false).unwrap_err();
            assert_eq!(e.kind(), std::io::ErrorKind::InvalidInput);
            let e = e.to_string();
            assert!(
                e.contains(&format!("solid {k} (")) && e.contains(text),
                "{e}"
            );
            assert!(out.is_empty());
        }
    }
}

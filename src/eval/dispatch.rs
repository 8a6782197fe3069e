//! The query dispatcher of the robot's world: parry's default dispatcher, with an exact
//! pre-test in front of its GJK shape casts and intersection tests.
//!
//! parry casts a shape against a heightfield triangle by triangle, over the cells the cast's
//! swept box covers in plan, with a GJK cast per triangle. Over rough ground almost all of
//! those triangles lie wholly below the robot's boxes, and their GJK casts find nothing. This
//! dispatcher runs parry's own heightfield cast with itself as the dispatcher of the triangle
//! casts, and answers "no hit" at once for a triangle whose bounding box is farther than the
//! target distance (plus [`SLACK`]) from the box swept by the cast shape: no point of the
//! triangle comes within the target distance of the moving shape, so the GJK cast would find
//! nothing either. The same pre-test (bounding boxes in the collider's frame and, for convex
//! hulls such as ramps, the hull's face planes) answers the shape casts and intersection
//! tests against cuboids and hulls whose shapes are provably farther apart than that; what
//! passes it goes to [`DefaultQueryDispatcher`], as does every other query. The triangles and
//! colliders are visited in parry's and rapier's order and the ones tested are tested by
//! parry, so every answer (hit, time, normal, witness points, intersecting or not) is the
//! default dispatcher's, bit for bit.

use rapier3d::parry::bounding_volume::{Aabb, BoundingVolume};
use rapier3d::parry::math::{Pose, Real, Vector};
use rapier3d::parry::query::details::cast_shapes_heightfield_shape;
use rapier3d::parry::query::{
    ClosestPoints, Contact, DefaultQueryDispatcher, NonlinearRigidMotion, QueryDispatcher,
    ShapeCastHit, ShapeCastOptions, ShapeDistance, ShapeIntersection, Unsupported,
};
use rapier3d::parry::shape::{ConvexPolyhedron, Shape, ShapeType};

/// Metres added to the target distance (to 0 for intersection tests) in the pre-test: far
/// beyond the rounding of parry's GJK queries and of the bounding boxes (about 1e-6 of the
/// coordinates, 1e-4 m at 120 m), so nothing a query could report is skipped.
pub const SLACK: Real = 1e-3;

/// The robot's query dispatcher (module docs).
#[derive(Debug, Clone, Copy, Default)]
pub struct Dispatcher;

/// Whether no point of `g1` can come within `reach` of `g2` (at `pos12` in `g1`'s frame)
/// moving by `motion`: the two are apart along one of the axes tested, `g1`'s frame axes (the
/// bounding boxes) and, for a convex hull, its face normals. `false` when unsure: `g1` of
/// another kind, or a swept box that is not finite.
fn apart(g1: &dyn Shape, pos12: &Pose, motion: Vector, g2: &dyn Shape, reach: Real) -> bool {
    if !matches!(
        g1.shape_type(),
        ShapeType::Triangle | ShapeType::Cuboid | ShapeType::ConvexPolyhedron
    ) {
        return false;
    }
    let start = g2.compute_aabb(pos12);
    let moved = Aabb::new(start.mins + motion, start.maxs + motion);
    let swept = start.merged(&moved).loosened(reach);
    if !(swept.mins.is_finite() && swept.maxs.is_finite()) {
        return false;
    }
    if !g1.compute_local_aabb().intersects(&swept) {
        return true;
    }
    let (Some(hull), Some(support)) = (g1.as_convex_polyhedron(), g2.as_support_map()) else {
        return false;
    };
    hull_faces(hull).any(|(n, p)| {
        // g1 lies in n · x <= d; g2's lowest point along n over the motion beyond d + reach
        let d = n.dot(p);
        let low = support.support_point(pos12, -n).dot(n) + n.dot(motion).min(0.0);
        low > d + reach
    })
}

/// Each face of `hull` as its outward normal and one of its vertices (local frame).
pub(super) fn hull_faces(hull: &ConvexPolyhedron) -> impl Iterator<Item = (Vector, Vector)> + '_ {
    let (points, adj) = (hull.points(), hull.vertices_adj_to_face());
    hull.faces().iter().map(move |f| {
        (
            f.normal,
            points[adj[f.first_vertex_or_edge as usize] as usize],
        )
    })
}

impl QueryDispatcher for Dispatcher {
    fn intersection_test(
        &self,
        pos12: &Pose,
        g1: &dyn Shape,
        g2: &dyn Shape,
    ) -> Result<ShapeIntersection, Unsupported> {
        // rapier's pipeline passes the query shape first: a hull collider comes second
        let hull2 = g2.as_convex_polyhedron().is_some();
        if apart(g1, pos12, Vector::ZERO, g2, SLACK)
            || (hull2 && apart(g2, &pos12.inverse(), Vector::ZERO, g1, SLACK))
        {
            return Ok(ShapeIntersection::new(false));
        }
        DefaultQueryDispatcher.intersection_test(pos12, g1, g2)
    }

    fn distance(
        &self,
        pos12: &Pose,
        g1: &dyn Shape,
        g2: &dyn Shape,
    ) -> Result<ShapeDistance, Unsupported> {
        DefaultQueryDispatcher.distance(pos12, g1, g2)
    }

    fn contact(
        &self,
        pos12: &Pose,
        g1: &dyn Shape,
        g2: &dyn Shape,
        prediction: Real,
    ) -> Result<Option<Contact>, Unsupported> {
        DefaultQueryDispatcher.contact(pos12, g1, g2, prediction)
    }

    fn closest_points(
        &self,
        pos12: &Pose,
        g1: &dyn Shape,
        g2: &dyn Shape,
        max_dist: Real,
    ) -> Result<ClosestPoints, Unsupported> {
        DefaultQueryDispatcher.closest_points(pos12, g1, g2, max_dist)
    }

    fn cast_shapes(
        &self,
        pos12: &Pose,
        vel12: Vector,
        g1: &dyn Shape,
        g2: &dyn Shape,
        options: ShapeCastOptions,
    ) -> Result<Option<ShapeCastHit>, Unsupported> {
        if let Some(field) = g1.as_heightfield() {
            // parry's heightfield cast, its triangles dispatched back here
            return cast_shapes_heightfield_shape(self, pos12, vel12, field, g2, options);
        }
        let reach = options.target_distance.max(0.0) + SLACK;
        if apart(g1, pos12, vel12 * options.max_time_of_impact, g2, reach) {
            return Ok(None);
        }
        DefaultQueryDispatcher.cast_shapes(pos12, vel12, g1, g2, options)
    }

    fn cast_shapes_nonlinear(
        &self,
        motion1: &NonlinearRigidMotion,
        g1: &dyn Shape,
        motion2: &NonlinearRigidMotion,
        g2: &dyn Shape,
        start_time: Real,
        end_time: Real,
        stop_at_penetration: bool,
    ) -> Result<Option<ShapeCastHit>, Unsupported> {
        DefaultQueryDispatcher.cast_shapes_nonlinear(
            motion1,
            g1,
            motion2,
            g2,
            start_time,
            end_time,
            stop_at_penetration,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::eval::world::World;
    use crate::{generate, Config, TileLibrary};
    use glam::{Quat, Vec3};
    use rand::{Rng, SeedableRng};
    use rapier3d::parry::shape::Cuboid;
    use rapier3d::prelude::QueryFilter;

    /// On training terrains (heightfields, ramps, boxes, overhangs) and on one reaching 120 m
    /// from the origin, rapier's shape casts and
    /// intersection queries of robot-sized boxes (any attitude, motions of every length and
    /// none, target distances from 0 to 5 cm) answer the same through [`Dispatcher`] as
    /// through parry's default dispatcher: the same collider, time, normals and witness
    /// points to the bit, and the same colliders intersected, in order; and the pre-test
    /// skips most of the GJK casts (else the test would prove nothing).
    #[test]
    fn the_pretest_changes_no_answer() {
        let library = TileLibrary::default();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let (mut hits, mut misses, mut intersecting) = (0, 0, 0);
        // five training terrains, and one of 60 × 30 tiles whose solids reach 120 m from the
        // origin (where f32 coordinates are coarsest)
        for (seed, grid) in [
            (1, (6, 4)),
            (2, (6, 4)),
            (3, (6, 4)),
            (4, (6, 4)),
            (5, (6, 4)),
        ]
        .into_iter()
        .chain([(6, (60, 30))])
        {
            let config = Config {
                grid,
                overhangs: Some(crate::overhangs::OverhangConfig::default()),
                ..Config::default()
            };
            let terrain = generate(&library, &config, seed).unwrap();
            let world = World::new(&terrain).unwrap();
            // the last 12 × 8 m of the terrain (all of a training terrain)
            let ext = terrain.extent();
            let (x0, y0) = ((ext.x - 12.0).max(0.0), (ext.y - 8.0).max(0.0));
            for _ in 0..400 {
                let half = Vec3::new(
                    rng.random_range(0.05..0.4),
                    rng.random_range(0.05..0.2),
                    rng.random_range(0.02..0.15),
                );
                let at = Vec3::new(
                    rng.random_range(x0..ext.x),
                    rng.random_range(y0..ext.y),
                    rng.random_range(-0.2..1.2),
                );
                let tilt = if rng.random_bool(0.5) { 0.4 } else { 0.0 };
                let q = Quat::from_euler(
                    glam::EulerRot::ZYX,
                    rng.random_range(-3.2..3.2),
                    rng.random_range(-tilt..=tilt),
                    rng.random_range(-tilt..=tilt),
                );
                let pose = Pose::from_parts(at, q);
                let motion = match rng.random_range(0..4) {
                    0 => Vec3::ZERO,
                    1 => Vec3::Z * rng.random_range(-0.6..0.6),
                    _ => Vec3::new(
                        rng.random_range(-0.3..0.3),
                        rng.random_range(-0.3..0.3),
                        rng.random_range(-0.05..0.05),
                    ),
                };
                let options = ShapeCastOptions {
                    max_time_of_impact: 1.0,
                    target_distance: rng.random_range(0.0..0.05),
                    stop_at_penetration: rng.random_bool(0.5),
                    compute_impact_geometry_on_penetration: true,
                };
                let shape = Cuboid::new(half);
                let ours = world.queries(QueryFilter::new());
                let theirs = world.reference_queries(QueryFilter::new());
                let a = ours.cast_shape(&pose, motion, &shape, options);
                let b = theirs.cast_shape(&pose, motion, &shape, options);
                let bits = |r: Option<(_, ShapeCastHit)>| {
                    r.map(|(h, c)| {
                        let v = |v: Vec3| v.to_array().map(f32::to_bits);
                        let t = c.time_of_impact.to_bits();
                        (
                            h,
                            t,
                            v(c.normal1),
                            v(c.normal2),
                            v(c.witness1),
                            v(c.witness2),
                            c.status,
                        )
                    })
                };
                match &a {
                    Some(_) => hits += 1,
                    None => misses += 1,
                }
                assert_eq!(bits(a), bits(b), "cast at {at} by {motion}, half {half}");
                let a: Vec<_> = ours.intersect_shape(pose, &shape).map(|(h, _)| h).collect();
                let b: Vec<_> = theirs
                    .intersect_shape(pose, &shape)
                    .map(|(h, _)| h)
                    .collect();
                intersecting += a.len();
                assert_eq!(a, b, "intersection at {at}, half {half}");
            }
        }
        assert!(
            hits > 300 && misses > 300 && intersecting > 300,
            "{hits} {misses} {intersecting}"
        );
    }
}

//! The robot's world: a terrain's solids as rapier colliders, plus the exact vertical-line
//! index the observations read.
//!
//! Every solid becomes native rapier geometry, never a triangle soup: axis boxes and rotated
//! boxes become cuboids, prisms (ramps, wedges) convex hulls, and heightfield blocks a rapier
//! heightfield over a cuboid base, with the same cell diagonals as the solid. Ground colliders
//! are in [`GROUND`], overhangs in [`OVERHANG`]; each collider's `user_data` is the index of its
//! solid in [`Terrain::solids`]. The world holds no rigid bodies: the robot is moved by shape
//! casts against it (see [`robot`](super::robot)).

use glam::{Quat, Vec3};
use rapier3d::parry::shape::{HeightField, HeightFieldCellStatus, SharedShape};
use rapier3d::parry::utils::Array2;
use rapier3d::prelude::{
    BroadPhaseBvh, ColliderBuilder, ColliderHandle, ColliderSet, Group, IntegrationParameters,
    InteractionGroups, InteractionTestMode, NarrowPhase, Pose, QueryFilter, QueryPipeline, Ray,
    RigidBodySet,
};

use crate::maps::SolidIndex;
use crate::solid::{Shape, Tag};
use crate::{Error, Result, Terrain};

/// Collision group of ground colliders.
pub const GROUND: Group = Group::GROUP_1;
/// Collision group of overhang colliders.
pub const OVERHANG: Group = Group::GROUP_2;

/// A terrain as a rapier collider set, ready for scene queries. Shared read-only by every
/// episode on the same course (it is `Sync`).
pub struct World<'t> {
    terrain: &'t Terrain,
    index: SolidIndex<'t>,
    bodies: RigidBodySet,
    colliders: ColliderSet,
    broad_phase: BroadPhaseBvh,
    narrow_phase: NarrowPhase,
}

impl std::fmt::Debug for World<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("World")
            .field("solids", &self.terrain.solids().len())
            .field("colliders", &self.colliders.len())
            .finish()
    }
}

impl<'t> World<'t> {
    /// Builds the colliders of every solid of `terrain`.
    pub fn new(terrain: &'t Terrain) -> Result<World<'t>> {
        let mut colliders = ColliderSet::new();
        for (k, solid) in terrain.solids().iter().enumerate() {
            let groups = match solid.tag {
                Tag::Ground => GROUND,
                Tag::Overhang => OVERHANG,
            };
            let groups = InteractionGroups::new(groups, Group::ALL, InteractionTestMode::And);
            for builder in collider_builders(&solid.shape, k)? {
                colliders.insert(builder.collision_groups(groups).user_data(k as u128));
            }
        }
        let mut broad_phase = BroadPhaseBvh::new();
        let params = IntegrationParameters::default();
        for (handle, c) in colliders.iter() {
            broad_phase.set_aabb(&params, handle, c.compute_aabb());
        }
        Ok(World {
            terrain,
            index: SolidIndex::new(terrain),
            bodies: RigidBodySet::new(),
            colliders,
            broad_phase,
            narrow_phase: NarrowPhase::new(),
        })
    }

    /// The terrain this world was built from.
    pub fn terrain(&self) -> &'t Terrain {
        self.terrain
    }

    /// Exact vertical-line queries on the solids (the observations' source of truth).
    pub fn index(&self) -> &SolidIndex<'t> {
        &self.index
    }

    /// The rapier colliders.
    pub fn colliders(&self) -> &ColliderSet {
        &self.colliders
    }

    /// A rapier query pipeline over the colliders that pass `filter`.
    pub fn queries<'a>(&'a self, filter: QueryFilter<'a>) -> QueryPipeline<'a> {
        self.broad_phase.as_query_pipeline(
            self.narrow_phase.query_dispatcher(),
            &self.bodies,
            &self.colliders,
            filter,
        )
    }

    /// Whether a collider is ground or overhang.
    pub fn tag(&self, handle: ColliderHandle) -> Tag {
        self.colliders
            .get(handle)
            .and_then(|c| self.terrain.solids().get(c.user_data as usize))
            .map_or(Tag::Ground, |s| s.tag)
    }

    /// Height of the first ground surface straight below `p` within `max` metres, by a rapier
    /// ray cast against the ground colliders; `None` if there is none (off the terrain, or a
    /// drop deeper than `max`).
    pub fn ground_below(&self, p: Vec3, max: f32) -> Option<f32> {
        let q = self.queries(QueryFilter::new().groups(only(GROUND)));
        let ray = Ray::new(p, Vec3::NEG_Z);
        q.cast_ray(&ray, max, true).map(|(_, t)| p.z - t)
    }

    /// Distance along the unit vector `dir` from `origin` to the first solid (ground or
    /// overhang) within `max` metres.
    pub fn ray(&self, origin: Vec3, dir: Vec3, max: f32) -> Option<f32> {
        let q = self.queries(QueryFilter::new());
        q.cast_ray(&Ray::new(origin, dir), max, true)
            .map(|(_, t)| t)
    }
}

/// Interaction groups that select only colliders of group `g` in queries.
pub fn only(g: Group) -> InteractionGroups {
    InteractionGroups::new(Group::ALL, g, InteractionTestMode::And)
}

fn collider_builders(shape: &Shape, k: usize) -> Result<Vec<ColliderBuilder>> {
    let bad = |what: &str| Error::Config {
        field: format!("solids[{k}]"),
        value: what.to_string(),
        expected: "a solid rapier can represent".into(),
    };
    Ok(match shape {
        Shape::AxisBox { min, max } => {
            let half = (*max - *min) * 0.5;
            vec![ColliderBuilder::cuboid(half.x, half.y, half.z).translation((*min + *max) * 0.5)]
        }
        Shape::Cuboid {
            center,
            half_extents: h,
            rotation,
        } => {
            vec![ColliderBuilder::cuboid(h.x, h.y, h.z)
                .position(Pose::from_parts(*center, *rotation))]
        }
        Shape::Prism {
            footprint,
            top,
            bottom,
        } => {
            let points: Vec<Vec3> = footprint
                .iter()
                .zip(top)
                .flat_map(|(p, &t)| [p.extend(*bottom), p.extend(t)])
                .collect();
            vec![ColliderBuilder::convex_hull(&points).ok_or_else(|| bad("a flat prism"))?]
        }
        Shape::Heightfield(h) => {
            let (nx, ny, min, max) = (h.nx(), h.ny(), h.min(), h.max());
            // parry's heightfield is Y-up with rows along local z and columns along local x;
            // rotating it +90° about X takes local y to world z and local z to world −y, so
            // row r holds our grid row j = ny − r. Our unflipped diagonal (i,j)–(i+1,j+1) is
            // then parry's default diagonal, and the flipped one parry's zigzag.
            let array = Array2::from_fn(ny + 1, nx + 1, |r, c| h.height(c, ny - r));
            let size = max - min;
            let mut field = HeightField::new(array, Vec3::new(size.x, 1.0, size.y));
            if h.flipped() {
                for s in field.cells_statuses_mut().data_mut() {
                    *s = HeightFieldCellStatus::ZIGZAG_SUBDIVISION;
                }
            }
            let centre = (min + max) * 0.5;
            let pose = Pose::from_parts(
                centre.extend(0.0),
                Quat::from_rotation_x(std::f32::consts::FRAC_PI_2),
            );
            // the block under the surface, down to the bottom (below the lowest height by the
            // heightfield's invariant)
            let half = (h.lowest() - h.bottom()) * 0.5;
            vec![
                ColliderBuilder::new(SharedShape::new(field)).position(pose),
                ColliderBuilder::cuboid(size.x * 0.5, size.y * 0.5, half)
                    .translation(centre.extend(h.bottom() + half)),
            ]
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{generate, Config, TileLibrary};
    use rand::{Rng, SeedableRng};

    /// Ray casts straight down through the rapier world land on the same surface as the exact
    /// vertical-line query on the solids, for every kind of ground solid.
    #[test]
    fn ray_casts_agree_with_the_solids() {
        let library = TileLibrary::default();
        let config = Config {
            grid: (8, 8),
            ..Config::default()
        };
        let terrain = generate(&library, &config, 11).unwrap();
        let world = World::new(&terrain).unwrap();
        let kinds: std::collections::HashSet<_> = terrain
            .solids()
            .iter()
            .map(|s| std::mem::discriminant(&s.shape))
            .collect();
        assert_eq!(
            kinds.len(),
            4,
            "the test terrain should hold every kind of solid"
        );
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let ext = terrain.extent();
        let mut checked = 0;
        for _ in 0..4000 {
            let p = glam::Vec2::new(rng.random_range(0.0..ext.x), rng.random_range(0.0..ext.y));
            let Some(floor) = world.index().floor(p) else {
                continue;
            };
            // start just above the ground, below any overhang
            let ceiling = world.index().ceiling(p, floor);
            let start = floor + 0.05_f32.min((ceiling - floor) * 0.5);
            let hit = world.ground_below(p.extend(start), 10.0);
            let z = hit.expect("the ray should hit the ground");
            assert!(
                (z - floor).abs() < 2e-4,
                "at {p}: rapier {z}, solids {floor}"
            );
            checked += 1;
        }
        assert!(checked > 3000);
    }
}

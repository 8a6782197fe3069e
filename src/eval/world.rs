//! The robot's world: a terrain's solids as rapier colliders, plus the exact vertical-line
//! index the observations read.
//!
//! Every solid becomes native rapier geometry, never a triangle soup: axis boxes and rotated
//! boxes become cuboids, prisms (ramps, wedges) convex hulls, and heightfield blocks a rapier
//! heightfield over a cuboid base, with the same cell diagonals as the solid. Ground colliders
//! are in [`GROUND`], overhangs in [`OVERHANG`]; each collider's `user_data` is the index of its
//! solid in [`Terrain::solids`]. The world holds no rigid bodies: the robot is moved by shape
//! casts against it (see [`robot`](super::robot)). Its query pipelines ([`World::queries`])
//! dispatch through [`Dispatcher`], parry's default dispatcher behind an exact pre-test that
//! skips the GJK casts and intersection tests of shapes provably apart (same answers, bit for
//! bit).
//!
//! Ray casts for the observations ([`World::ray`]) go through a [`RayScene`] built with the
//! world: a bounding-volume hierarchy of the colliders' AABBs (parry's binned SAH build) whose
//! leaves are tested directly, convex hulls (ramps, wedges) by clipping the ray against their
//! face planes instead of parry's GJK ray cast, every other shape by parry's own ray cast of
//! the collider (as rapier's query pipeline does). [`World::ray_rapier`] keeps the rapier query
//! pipeline's cast as the reference it is tested against.

use glam::{Quat, Vec3};
use rapier3d::parry::partitioning::{Bvh, BvhBuildStrategy};
use rapier3d::parry::query::{DefaultQueryDispatcher, QueryDispatcher};
use rapier3d::parry::shape::{HeightField, HeightFieldCellStatus, SharedShape};
use rapier3d::parry::utils::Array2;
use rapier3d::prelude::{
    BroadPhaseBvh, ColliderBuilder, ColliderHandle, ColliderSet, Group, IntegrationParameters,
    InteractionGroups, InteractionTestMode, Pose, QueryFilter, QueryPipeline, Ray, RigidBodySet,
};

use super::dispatch::{hull_faces, Dispatcher};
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
    scene: RayScene,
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
        let scene = RayScene::new(&colliders);
        Ok(World {
            terrain,
            scene,
            index: SolidIndex::new(terrain),
            bodies: RigidBodySet::new(),
            colliders,
            broad_phase,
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

    /// A rapier query pipeline over the colliders that pass `filter`, with the world's
    /// [`Dispatcher`] (the answers of parry's default dispatcher, with fewer GJK casts and
    /// intersection tests).
    pub fn queries<'a>(&'a self, filter: QueryFilter<'a>) -> QueryPipeline<'a> {
        self.queries_with(&Dispatcher, filter)
    }

    /// [`World::queries`] with parry's own [`DefaultQueryDispatcher`]: the reference the
    /// robot's queries are tested against, and what an independent check of the robot (such as
    /// the penetration test of `tests/robot.rs`) should ask.
    pub fn reference_queries<'a>(&'a self, filter: QueryFilter<'a>) -> QueryPipeline<'a> {
        self.queries_with(&DefaultQueryDispatcher, filter)
    }

    /// A rapier query pipeline over the colliders that pass `filter`, with `dispatcher`.
    fn queries_with<'a>(
        &'a self,
        dispatcher: &'a dyn QueryDispatcher,
        filter: QueryFilter<'a>,
    ) -> QueryPipeline<'a> {
        self.broad_phase
            .as_query_pipeline(dispatcher, &self.bodies, &self.colliders, filter)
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
    /// overhang) within `max` metres (below `max`); a start inside a solid gives 0. The same
    /// first hit as [`World::ray_rapier`], through the world's [`RayScene`].
    pub fn ray(&self, origin: Vec3, dir: Vec3, max: f32) -> Option<f32> {
        self.scene.cast(&Ray::new(origin, dir), max)
    }

    /// [`World::ray`] by rapier's query pipeline over every collider (the reference the
    /// ray scene is tested against).
    pub fn ray_rapier(&self, origin: Vec3, dir: Vec3, max: f32) -> Option<f32> {
        let q = self.queries(QueryFilter::new());
        q.cast_ray(&Ray::new(origin, dir), max, true)
            .map(|(_, t)| t)
    }
}

/// How a ray is tested against one collider of a [`RayScene`].
#[derive(Debug, Clone)]
enum Target {
    /// A convex hull as the half-spaces `n · x <= d` of its faces, world frame
    /// (`planes[start..end]`).
    Planes { start: usize, end: usize },
    /// Parry's ray cast of the collider's shape at its pose.
    Shape(SharedShape, Pose),
}

/// The colliders of a world arranged for ray casts (module docs): a BVH over their AABBs,
/// each leaf tested exactly.
#[derive(Debug, Clone)]
pub struct RayScene {
    bvh: Bvh,
    targets: Vec<Target>,
    planes: Vec<(Vec3, f32)>,
}

impl RayScene {
    /// The scene of every collider of `colliders` (in their iteration order).
    pub fn new(colliders: &ColliderSet) -> RayScene {
        let mut targets = Vec::with_capacity(colliders.len());
        let mut planes = Vec::new();
        let mut aabbs = Vec::with_capacity(colliders.len());
        for (_, c) in colliders.iter() {
            aabbs.push(c.compute_aabb());
            let hull = c.shape().as_convex_polyhedron();
            targets.push(match hull {
                Some(hull) => {
                    let start = planes.len();
                    for (normal, vertex) in hull_faces(hull) {
                        let n = c.position().rotation * normal;
                        let p = c.position() * vertex;
                        planes.push((n, n.dot(p)));
                    }
                    Target::Planes {
                        start,
                        end: planes.len(),
                    }
                }
                None => Target::Shape(c.shared_shape().clone(), *c.position()),
            });
        }
        RayScene {
            bvh: Bvh::from_leaves(BvhBuildStrategy::Binned, &aabbs),
            targets,
            planes,
        }
    }

    /// The first hit of `ray` (unit direction) below `max`, solid (0 from inside a solid).
    pub fn cast(&self, ray: &Ray, max: f32) -> Option<f32> {
        let hit = self.bvh.cast_ray(ray, max, |leaf, best| {
            match self.targets.get(leaf as usize)? {
                Target::Planes { start, end } => clip(&self.planes[*start..*end], ray, best),
                Target::Shape(shape, pose) => shape.cast_ray(pose, ray, best, true),
            }
        });
        hit.map(|(_, t)| t).filter(|&t| t < max)
    }
}

/// The entry time of `ray` into the convex solid `n · x <= d` for every `(n, d)` of
/// `planes`, if within `max`: 0 when the origin is inside.
fn clip(planes: &[(Vec3, f32)], ray: &Ray, max: f32) -> Option<f32> {
    let (mut enter, mut exit) = (0.0f32, max);
    for &(n, d) in planes {
        let dist = d - n.dot(ray.origin);
        let denom = n.dot(ray.dir);
        if denom == 0.0 {
            if dist < 0.0 {
                return None;
            }
        } else {
            let t = dist / denom;
            if denom < 0.0 {
                enter = enter.max(t);
            } else {
                exit = exit.min(t);
            }
        }
        if enter > exit {
            return None;
        }
    }
    Some(enter)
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

    /// Counts of one comparison of [`World::ray`] with [`World::ray_rapier`].
    #[derive(Default, Debug)]
    struct Agreement {
        rays: usize,
        hits: usize,
        inside: usize,
        /// Hits where rapier's GJK cast of a convex hull is off the exact one by over 1e-5 m.
        gjk_off: usize,
        worst_rapier: f32,
    }

    /// The first hit by brute force over every collider, without the BVH: convex hulls by
    /// clipping in f64 (exact up to the planes' f32 rounding), other shapes by parry.
    fn exact_ray(world: &World, o: Vec3, d: Vec3, max: f32) -> Option<f32> {
        let ray = Ray::new(o, d);
        let (o, d) = (o.as_dvec3(), d.as_dvec3());
        let mut best: Option<f32> = None;
        for (c, t) in world
            .colliders
            .iter()
            .map(|(_, c)| c)
            .zip(&world.scene.targets)
        {
            let t = match t {
                Target::Planes { start, end } => {
                    let (mut enter, mut exit) = (0.0f64, max as f64);
                    for &(n, k) in &world.scene.planes[*start..*end] {
                        let n = n.as_dvec3();
                        let (dist, denom) = (k as f64 - n.dot(o), n.dot(d));
                        if denom == 0.0 {
                            if dist < 0.0 {
                                exit = -1.0;
                            }
                        } else if denom < 0.0 {
                            enter = enter.max(dist / denom);
                        } else {
                            exit = exit.min(dist / denom);
                        }
                    }
                    (enter <= exit).then_some(enter as f32)
                }
                Target::Shape(..) => c.shape().cast_ray(c.position(), &ray, max, true),
            };
            if let Some(t) = t.filter(|&t| t < max) {
                best = Some(best.map_or(t, |b| b.min(t)));
            }
        }
        best
    }

    /// Casts `n` random rays (origins anywhere in the solids' bounding box, widened by 0.5 m,
    /// so some start inside solids; random unit directions; reach up to 3 m) through both
    /// paths and checks they report the same first hit within 1e-5 m.
    fn compare(terrain: &Terrain, seed: u64, n: usize) -> Agreement {
        let world = World::new(terrain).unwrap();
        let b = terrain.bounds();
        let (lo, hi) = (b.min - 0.5, b.max + 0.5);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let mut a = Agreement::default();
        for _ in 0..n {
            let o = Vec3::new(
                rng.random_range(lo.x..hi.x),
                rng.random_range(lo.y..hi.y),
                rng.random_range(lo.z..hi.z),
            );
            let d = loop {
                let v = Vec3::new(
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                );
                if v.length_squared() > 0.01 && v.length_squared() <= 1.0 {
                    break v.normalize();
                }
            };
            let max = rng.random_range(0.2..3.0);
            let (fast, reference) = (world.ray(o, d, max), world.ray_rapier(o, d, max));
            match (fast, reference) {
                (None, None) => {}
                (Some(f), Some(r)) => {
                    let exact = exact_ray(&world, o, d, max).expect("the exact cast hits too");
                    assert!(
                        (f - exact).abs() <= 1e-5 && (f - r).abs() <= 1e-3,
                        "ray from {o} along {d} (max {max}): scene {f}, rapier {r}, exact {exact}"
                    );
                    if (f - r).abs() > 1e-5 {
                        a.gjk_off += 1;
                    }
                    a.worst_rapier = a.worst_rapier.max((f - r).abs());
                    a.hits += 1;
                    a.inside += usize::from(r == 0.0);
                    assert_eq!(r == 0.0, f == 0.0, "from {o} along {d}: {f} vs {r}");
                }
                _ => panic!(
                    "ray from {o} along {d} (max {max}): scene {fast:?}, rapier {reference:?}"
                ),
            }
            a.rays += 1;
        }
        a
    }

    /// The ray scene reports rapier's first hit (within 1e-5 m, 0 from inside a solid) for
    /// random rays on random WFC terrains with overhangs and on a course of every kind, flat
    /// and rough.
    #[test]
    fn ray_scene_agrees_with_rapier() {
        let library = TileLibrary::default();
        let mut total = Agreement::default();
        let mut add = |a: Agreement| {
            assert!(a.hits > a.rays / 10, "too few hits: {a:?}");
            total.rays += a.rays;
            total.hits += a.hits;
            total.inside += a.inside;
            total.gjk_off += a.gjk_off;
            total.worst_rapier = total.worst_rapier.max(a.worst_rapier);
        };
        for seed in 0..4 {
            let config = Config {
                grid: (6, 5),
                overhangs: Some(crate::overhangs::OverhangConfig::default()),
                ..Config::default()
            };
            let terrain = generate(&library, &config, seed).unwrap();
            assert!(terrain.solids_tagged(Tag::Overhang).count() > 0);
            add(compare(&terrain, seed, 4000));
        }
        let params = crate::courses::CourseParams::default();
        let builder = crate::courses::CourseBuilder::new(&library, &params).unwrap();
        for (k, kind) in crate::courses::CourseKind::ALL.into_iter().enumerate() {
            for background in [
                crate::courses::Background::Flat,
                crate::courses::Background::Rough,
            ] {
                let specs = crate::courses::specs(&params, &[kind], background, 3);
                let spec = specs.last().expect("a spec of every kind");
                let course = builder.build(spec).unwrap();
                add(compare(&course.terrain, k as u64, 1500));
            }
        }
        assert!(
            total.inside > 500,
            "too few starts inside solids: {total:?}"
        );
        eprintln!("{total:?}");
    }
}

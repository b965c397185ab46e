//! `[[obstacles]]` resolved: each shape with the keys it takes, in metres, with its sphere
//! envelope (automatic or explicit), and refused if it overlaps the robot's fixed base.

use super::DEFAULT_TOLERANCE;
use super::checks::{Check, MAX_ENVELOPE_COUNT};
use super::raw::{ObstacleSpec, ScaleSpec, ShapeName};
use crate::envelope::{self, SeriesOptions, Sphere};
use crate::error::Result;
use crate::math::{Iso3, Vec3};
use crate::mesh::TriMeshData;
use crate::robot::RobotModel;
use crate::scene::{Obstacle, ObstacleShape, link_shape_to_parry, shape_distance};
use std::path::Path;
use std::sync::Arc;

pub(super) fn resolve_obstacle(
    ck: &Check,
    key: &str,
    index: usize,
    spec: &ObstacleSpec,
    base_dir: &Path,
) -> Result<Obstacle> {
    let k = |f: &str| format!("{key}.{f}");
    let name = spec
        .name
        .clone()
        .unwrap_or_else(|| format!("obstacle{index}"));
    if name.trim().is_empty() {
        return Err(ck.err(&k("name"), "must not be empty"));
    }
    let what = match spec.shape {
        ShapeName::Ball => "for shape = \"ball\"",
        ShapeName::Cuboid => "for shape = \"cuboid\"",
        ShapeName::Cylinder => "for shape = \"cylinder\"",
        ShapeName::Mesh => "for shape = \"mesh\"",
    };
    let env = spec.envelope.clone().unwrap_or_default();
    let margin = match env.margin {
        Some(m) => ck.non_negative(&k("envelope.margin"), m)? * ck.scale,
        None => 0.0,
    };
    let series = matches!(spec.shape, ShapeName::Cuboid | ShapeName::Cylinder);
    if !series {
        ck.forbid(
            &k("envelope.count"),
            env.count.is_some(),
            "(a sphere series is for cuboids and cylinders)",
        )?;
        ck.forbid(
            &k("envelope.overlap"),
            env.overlap.is_some(),
            "(a sphere series is for cuboids and cylinders)",
        )?;
    }
    let count = match env.count {
        Some(0) => return Err(ck.err(&k("envelope.count"), "must be >= 1")),
        Some(c) if c > MAX_ENVELOPE_COUNT => {
            return Err(ck.err(
                &k("envelope.count"),
                format!("must be at most {MAX_ENVELOPE_COUNT}, got {c}"),
            ));
        }
        c => c,
    };
    let overlap = match env.overlap {
        Some(o) => ck.non_negative(&k("envelope.overlap"), o)?,
        None => 0.0,
    };
    let series = SeriesOptions { count, overlap };
    // the keys each shape takes; any other is refused
    let allowed: &[&str] = match spec.shape {
        ShapeName::Ball => &["center", "radius"],
        ShapeName::Cuboid => &["center", "size", "rpy"],
        ShapeName::Cylinder => &["center", "radius", "length", "rpy"],
        ShapeName::Mesh => &["file", "scale", "file_units", "position", "rpy"],
    };
    for (f, present) in [
        ("center", spec.center.is_some()),
        ("radius", spec.radius.is_some()),
        ("size", spec.size.is_some()),
        ("length", spec.length.is_some()),
        ("rpy", spec.rpy.is_some()),
        ("file", spec.file.is_some()),
        ("scale", spec.scale.is_some()),
        ("file_units", spec.file_units.is_some()),
        ("position", spec.position.is_some()),
    ] {
        if !allowed.contains(&f) {
            ck.forbid(&k(f), present, what)?;
        }
    }
    // the centre, and a required positive length (file units, scaled to metres)
    let center = |what: &str| {
        ck.point(
            &k("center"),
            ck.require(&k("center"), spec.center.as_ref(), what)?,
        )
    };
    let length = |f: &str, value: Option<&f64>, what: &str| -> Result<f64> {
        Ok(ck.positive(&k(f), *ck.require(&k(f), value, what)?)? * ck.scale)
    };
    let (shape, auto) = match spec.shape {
        ShapeName::Ball => {
            let center = center("ball centre")?;
            let radius = length("radius", spec.radius.as_ref(), "ball radius")?;
            (
                ObstacleShape::Ball { center, radius },
                envelope::ball(center, radius),
            )
        }
        ShapeName::Cuboid => {
            let center = center("cuboid centre")?;
            let size = ck.array::<3>(
                &k("size"),
                ck.require(&k("size"), spec.size.as_ref(), "cuboid size x, y, z")?,
                "size x, y, z",
            )?;
            for (i, s) in size.iter().enumerate() {
                ck.positive(&format!("{}[{i}]", k("size")), *s)?;
            }
            let half = Vec3::from(size) * (0.5 * ck.scale);
            let pose = Iso3::from_parts(
                nalgebra::Translation3::from(center),
                ck.rpy(&k("rpy"), spec.rpy.as_ref())?,
            );
            let spheres = envelope::cuboid_series(&pose, &half, &series);
            (
                ObstacleShape::Cuboid {
                    pose,
                    half_extents: half,
                },
                spheres,
            )
        }
        ShapeName::Cylinder => {
            let center = center("cylinder centre")?;
            let radius = length("radius", spec.radius.as_ref(), "cylinder radius")?;
            let length = length("length", spec.length.as_ref(), "cylinder length")?;
            let pose = Iso3::from_parts(
                nalgebra::Translation3::from(center),
                ck.rpy(&k("rpy"), spec.rpy.as_ref())?,
            );
            let spheres = envelope::cylinder_series(&pose, radius, length, &series);
            (
                ObstacleShape::Cylinder {
                    pose,
                    radius,
                    length,
                },
                spheres,
            )
        }
        ShapeName::Mesh => {
            let rel = ck.require(&k("file"), spec.file.as_ref(), "mesh file, OBJ or STL")?;
            let file = base_dir.join(rel);
            let mut mesh =
                TriMeshData::load(&file).map_err(|e| ck.err(&k("file"), e.to_string()))?;
            mesh.check_closed(&file)
                .map_err(|e| ck.err(&k("file"), e.to_string()))?;
            mesh.orient_outward();
            let unit = spec.file_units.unwrap_or_default().scale();
            let scale = match &spec.scale {
                None => Vec3::repeat(1.0),
                Some(ScaleSpec::Uniform(s)) => Vec3::repeat(ck.positive(&k("scale"), *s)?),
                Some(ScaleSpec::PerAxis(v)) => {
                    let a = ck.array::<3>(&k("scale"), v, "sx, sy, sz")?;
                    for (i, s) in a.iter().enumerate() {
                        ck.positive(&format!("{}[{i}]", k("scale")), *s)?;
                    }
                    Vec3::from(a)
                }
            } * unit;
            let position = match &spec.position {
                Some(p) => ck.point(&k("position"), p)?,
                None => Vec3::zeros(),
            };
            let pose = Iso3::from_parts(
                nalgebra::Translation3::from(position),
                ck.rpy(&k("rpy"), spec.rpy.as_ref())?,
            );
            let world = mesh.transformed(&scale, &pose);
            let spheres = envelope::points_envelope(&world.vertices);
            (
                ObstacleShape::mesh(Arc::new(world), file, pose)
                    .map_err(|e| ck.err(&k("file"), e))?,
                spheres,
            )
        }
    };
    let tolerance = match env.tolerance {
        Some(t) => ck.positive(&k("envelope.tolerance"), t)? * ck.scale,
        None => DEFAULT_TOLERANCE,
    };
    if env.spheres.is_none() {
        // (the spheres model's covering, built below)
        crate::scene::obstacle_covering_within_budget(&shape, tolerance).map_err(|e| {
            let at = if env.tolerance.is_some() {
                k("envelope.tolerance")
            } else {
                key.to_string()
            };
            ck.err(
                &at,
                format!(
                    "{e} (envelope.tolerance, default {} mm)",
                    DEFAULT_TOLERANCE * 1e3
                ),
            )
        })?;
    }
    let envelope = match &env.spheres {
        Some(list) => {
            if env.count.is_some()
                || env.overlap.is_some()
                || env.margin.is_some()
                || env.tolerance.is_some()
            {
                return Err(ck.err(
                    &k("envelope"),
                    "explicit spheres cannot be combined with count, overlap, margin or tolerance",
                ));
            }
            if list.is_empty() {
                return Err(ck.err(&k("envelope.spheres"), "must hold at least one sphere"));
            }
            let mut out = Vec::with_capacity(list.len());
            for (j, s) in list.iter().enumerate() {
                let sk = format!("{key}.envelope.spheres[{j}]");
                out.push(Sphere {
                    center: ck.point(&format!("{sk}.center"), &s.center)?,
                    radius: ck.positive(&format!("{sk}.radius"), s.radius)? * ck.scale,
                });
            }
            out
        }
        None => auto
            .into_iter()
            .map(|s| Sphere {
                center: s.center,
                radius: s.radius + margin,
            })
            .collect(),
    };
    // explicit spheres are both models' envelope; otherwise the spheres model covers the shape
    let mut o = match env.spheres {
        Some(_) => Obstacle {
            name,
            shape,
            cover: envelope.clone(),
            envelope,
            exact: false,
        },
        None => Obstacle::new(name, shape, envelope, tolerance, margin),
    };
    o.exact = env.exact;
    Ok(o)
}

/// An obstacle that overlaps the robot's fixed base makes every plan meaningless: refuse it.
pub(super) fn check_clear_of_base(
    ck: &Check,
    key: &str,
    o: &Obstacle,
    robot: &RobotModel,
) -> Result<()> {
    let (shape, x_w) = o.shape.to_parry().map_err(|e| ck.err(key, e))?;
    for link in robot.links.iter().filter(|l| l.num_ancestor_joints == 0) {
        let mut x_wl = Iso3::identity();
        let mut cur = Some(link);
        while let Some(l) = cur {
            x_wl = l.x_pj * x_wl;
            cur = l.parent.map(|p| &robot.links[p]);
        }
        for c in &link.collision {
            let (s, x_ls) = link_shape_to_parry(&c.kind, &c.x_ls);
            if shape_distance(&shape, &x_w, &s, &(x_wl * x_ls)) <= 0.0 {
                return Err(ck.err(
                    key,
                    format!(
                        "{:?} overlaps the robot base ({} of {})",
                        o.name, c.name, link.name
                    ),
                ));
            }
        }
    }
    Ok(())
}

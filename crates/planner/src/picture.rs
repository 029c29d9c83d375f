//! A picture of a plan, rendered with the shared ray tracer: obstacles, the
//! arm at the start (grey), along the transit (blue, lighter), at the grasp
//! (orange), and the grasp point (red), seen from the front and above.

use kinematics::Robot;
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use render::{Geometry, Light, Material, Part, RenderOptions, Rgb, Scene, SceneObject, Table};

use crate::world::CollisionWorld;
use crate::PlanError;

fn capsule_parts(a: &Point3<f64>, b: &Point3<f64>, radius: f64, material: &Material) -> Vec<Part> {
    let mut parts = vec![
        Part::new(Geometry::Ball { radius }, material.clone())
            .at(Isometry3::translation(a.x, a.y, a.z)),
        Part::new(Geometry::Ball { radius }, material.clone())
            .at(Isometry3::translation(b.x, b.y, b.z)),
    ];
    let axis = b - a;
    let len = axis.norm();
    if len > 1e-6 {
        let rot = UnitQuaternion::rotation_between(&Vector3::z(), &axis).unwrap_or_else(|| {
            UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI)
        });
        let mid = a + axis / 2.0;
        parts.push(
            Part::new(
                Geometry::Cylinder {
                    half_height: len / 2.0,
                    radius,
                },
                material.clone(),
            )
            .at(Isometry3::from_parts(Translation3::from(mid.coords), rot)),
        );
    }
    parts
}

fn arm_parts(
    robot: &Robot,
    q: &[f64],
    opening: f64,
    material: &Material,
) -> Result<Vec<Part>, PlanError> {
    let mut parts = Vec::new();
    for c in robot.link_capsules(q)? {
        parts.extend(capsule_parts(&c.a, &c.b, c.radius, material));
    }
    let tool = robot.tool_pose(q)?;
    for b in robot.hand_boxes(opening) {
        parts.push(
            Part::new(
                Geometry::Cuboid {
                    half_extents: b.half_extents,
                },
                material.clone(),
            )
            .at(tool * b.pose),
        );
    }
    Ok(parts)
}

/// Renders the arm at `configurations` (first = start, last = grasp) in
/// `world`, with the grasp point marked.
pub fn render_plan(
    robot: &Robot,
    world: &CollisionWorld,
    configurations: &[Vec<f64>],
    opening: f64,
    grasp_point: &Point3<f64>,
    width: u32,
    height: u32,
) -> Result<image::RgbImage, PlanError> {
    let mut objects = Vec::new();
    let obstacle_material = Material::matte(Rgb::new(0.55, 0.5, 0.42));
    let mut parts = Vec::new();
    for o in world.obstacles() {
        if o.name == "table" {
            continue; // drawn as the renderer's table
        }
        if let Some(c) = o.shape.as_cuboid() {
            let h = c.half_extents;
            parts.push(
                Part::new(
                    Geometry::Cuboid {
                        half_extents: Vector3::new(h.x as f64, h.y as f64, h.z as f64),
                    },
                    obstacle_material.clone(),
                )
                .at(o.pose),
            );
        }
    }
    if !parts.is_empty() {
        objects.push(SceneObject {
            id: 2,
            pose: Isometry3::identity(),
            parts,
        });
    }
    let n = configurations.len();
    for (i, q) in configurations.iter().enumerate() {
        let colour = if i == 0 {
            Rgb::new(0.6, 0.6, 0.6)
        } else if i + 1 == n {
            Rgb::new(0.95, 0.55, 0.15)
        } else {
            let f = i as f32 / n as f32;
            Rgb::new(0.3 + 0.4 * f, 0.45 + 0.35 * f, 0.9)
        };
        objects.push(SceneObject {
            id: 10 + i as u32,
            pose: Isometry3::identity(),
            parts: arm_parts(robot, q, opening, &Material::matte(colour))?,
        });
    }
    objects.push(SceneObject {
        id: 9,
        pose: Isometry3::translation(grasp_point.x, grasp_point.y, grasp_point.z),
        parts: vec![Part::new(
            Geometry::Ball { radius: 0.012 },
            Material::matte(Rgb::new(0.9, 0.1, 0.1)),
        )],
    });
    let t = &robot.config().table;
    let scene = Scene {
        objects,
        table: Some(Table {
            id: 1,
            height: t.top_z,
            centre: t.centre_xy,
            half_size: [t.size_xy[0] / 2.0, t.size_xy[1] / 2.0],
            material: Material::matte(Rgb::new(0.8, 0.78, 0.72)),
        }),
        lights: vec![Light::Point {
            position: Point3::new(0.5, -1.0, 2.0),
            colour: Rgb::new(1.0, 1.0, 1.0),
            intensity: 5.0,
        }],
        ambient: Rgb::new(0.35, 0.35, 0.35),
        ..Scene::default()
    };
    let centre = Point3::new(t.centre_xy[0] * 0.7, t.centre_xy[1], t.top_z + 0.3);
    let eye = centre + Vector3::new(0.6, -1.6, 0.9);
    let camera = camera::PinholeCamera::look_at(
        camera::Intrinsics::from_fov(width, height, 55f64.to_radians()),
        eye,
        centre,
        Vector3::z(),
    )
    .map_err(|e| PlanError::BadInput(format!("picture camera: {e}")))?;
    let rendered = render::render(&scene, &camera, &RenderOptions::default())
        .map_err(|e| PlanError::BadInput(format!("rendering the plan: {e}")))?;
    Ok(rendered.rgb)
}

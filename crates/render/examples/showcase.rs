//! Renders a small showcase scene (glass ball, mirror box, textured mesh
//! cube, cylinder; point and area light) to show what the tracer does.
//!
//! `cargo run --release -p render --example showcase -- /tmp/showcase.png`

use camera::{Intrinsics, PinholeCamera};
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use render::{
    render, Geometry, Light, Mapping, Material, Part, RenderOptions, Rgb, Scene, SceneObject,
    Table, Texture,
};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let out = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "/tmp/showcase.png".into());
    let wood = Texture::Wood {
        light: Rgb::from_srgb8(196, 150, 100),
        dark: Rgb::from_srgb8(120, 80, 45),
        scale: 18.0,
        seed: 5,
    };
    let scene = Scene {
        objects: vec![
            SceneObject {
                id: 2,
                pose: Isometry3::translation(0.05, 0.02, 0.06),
                parts: vec![Part::new(
                    Geometry::Ball { radius: 0.06 },
                    Material::glass(0.92, 1.5, Rgb::new(1.0, 0.3, 1.0)),
                )],
            },
            SceneObject {
                id: 3,
                pose: Isometry3::from_parts(
                    Translation3::new(-0.12, 0.08, 0.04),
                    UnitQuaternion::from_euler_angles(0.0, 0.0, 0.5),
                ),
                parts: vec![Part::new(
                    Geometry::Cuboid {
                        half_extents: Vector3::new(0.05, 0.03, 0.04),
                    },
                    Material::metal(Rgb::grey(0.7), 0.75),
                )],
            },
            SceneObject {
                id: 4,
                pose: Isometry3::translation(0.12, 0.14, 0.04),
                parts: vec![Part::new(
                    Geometry::Cylinder {
                        half_height: 0.04,
                        radius: 0.025,
                    },
                    Material::glossy(Rgb::new(0.1, 0.5, 0.15), 0.4, 40.0, 0.05),
                )],
            },
        ],
        table: Some(Table {
            id: 1,
            height: 0.0,
            centre: [0.0, 0.0],
            half_size: [0.6, 0.4],
            material: Material::glossy(Rgb::WHITE, 0.1, 20.0, 0.0).with_texture(wood, Mapping::Uv),
        }),
        lights: vec![
            Light::Rect {
                centre: Point3::new(-0.2, -0.1, 0.8),
                half_u: Vector3::new(0.15, 0.0, 0.0),
                half_v: Vector3::new(0.0, -0.1, 0.0),
                colour: Rgb::new(1.0, 0.95, 0.9),
                intensity: 0.5,
            },
            Light::Point {
                position: Point3::new(0.4, -0.3, 0.6),
                colour: Rgb::new(0.9, 0.9, 1.0),
                intensity: 0.2,
            },
        ],
        ambient: Rgb::grey(0.12),
        background: Default::default(),
    };
    let cam = PinholeCamera::look_at(
        Intrinsics::from_fov(320, 240, 60f64.to_radians()),
        Point3::new(0.35, -0.3, 0.35),
        Point3::new(0.0, 0.05, 0.03),
        Vector3::z(),
    )?;
    let opts = RenderOptions {
        area_light_samples: 3,
        ..Default::default()
    };
    let r = render(&scene, &cam, &opts)?;
    r.rgb.save(&out)?;
    println!(
        "{out}: {:?}, {} rays ({:.2} Mrays/s)",
        r.stats.elapsed,
        r.stats.total_rays(),
        r.stats.total_rays() as f64 / r.stats.elapsed.as_secs_f64() / 1e6
    );
    Ok(())
}

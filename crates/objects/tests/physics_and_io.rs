//! Mass properties against analytic values, stable poses, cached convex
//! decompositions, and OBJ/STL/sidecar loading with named errors.

use nalgebra::{Matrix3, Point3, Vector3};
use objects::meshgen;
use objects::physics::{
    convex_decomposition_cached, mass_properties, stable_poses, CacheStatus, DecompositionParams,
    PhysicsError,
};
use objects::{load_model, LoadError};
use parry3d::shape::Shape;
use render::Mesh;

fn close(a: f64, b: f64, rel: f64) -> bool {
    (a - b).abs() <= rel * b.abs().max(1e-12)
}

#[test]
fn box_mass_properties_match_the_analytic_values() {
    let (a, b, c) = (0.1, 0.2, 0.3);
    let offset = Vector3::new(0.5, -0.25, 0.1);
    let mesh = meshgen::rounded_box(Vector3::new(a / 2.0, b / 2.0, c / 2.0), 0.0, 0)
        .transform(|p| p + offset)
        .build();
    let mp = mass_properties(&mesh, 1000.0).unwrap();
    let m = 1000.0 * a * b * c;
    assert!(close(mp.mass, m, 1e-12) && close(mp.volume, a * b * c, 1e-12));
    assert!((mp.centre_of_mass.coords - offset).norm() < 1e-12);
    let expected = Matrix3::from_diagonal(&Vector3::new(
        m * (b * b + c * c) / 12.0,
        m * (a * a + c * c) / 12.0,
        m * (a * a + b * b) / 12.0,
    ));
    assert!((mp.inertia - expected).norm() < 1e-12, "{}", mp.inertia);

    // Inside out gives the same answer; no volume and bad densities are errors.
    let flipped = Mesh::new(
        mesh.positions().to_vec(),
        mesh.triangles()
            .iter()
            .map(|t| [t[0], t[2], t[1]])
            .collect(),
    )
    .unwrap();
    let mf = mass_properties(&flipped, 1000.0).unwrap();
    assert!(close(mf.mass, m, 1e-12) && (mf.inertia - expected).norm() < 1e-12);
    let open = Mesh::new(mesh.positions().to_vec(), mesh.triangles()[..2].to_vec()).unwrap();
    let e = mass_properties(&open, 1000.0).unwrap_err();
    assert!(
        matches!(e, PhysicsError::NotClosed { open_edges: 4 }),
        "{e}"
    );
    let e = mass_properties(&mesh, -1.0).unwrap_err();
    assert!(e.to_string().contains("density -1"), "{e}");
}

#[test]
fn cylinder_mass_properties_match_the_analytic_values() {
    let (r, h) = (0.04, 0.12);
    let mesh = meshgen::cylinder(r, 0.0, h, 512).build();
    let mp = mass_properties(&mesh, 2700.0).unwrap();
    let m = 2700.0 * std::f64::consts::PI * r * r * h;
    // A 512-gon's area is 1 - 2.5e-5 of the circle's.
    assert!(close(mp.mass, m, 1e-4), "{} vs {m}", mp.mass);
    assert!((mp.centre_of_mass - Point3::new(0.0, 0.0, h / 2.0)).norm() < 1e-9);
    let ixx = m * (3.0 * r * r + h * h) / 12.0;
    let izz = m * r * r / 2.0;
    assert!(close(mp.inertia[(0, 0)], ixx, 2e-4) && close(mp.inertia[(1, 1)], ixx, 2e-4));
    assert!(close(mp.inertia[(2, 2)], izz, 2e-4));
    assert!(mp.inertia[(0, 1)].abs() < 1e-9 * izz && mp.inertia[(0, 2)].abs() < 1e-9 * izz);
    // Agrees with parry's own computation on the same mesh.
    let parry = mesh.trimesh().mass_properties(2700.0);
    assert!(close(parry.mass() as f64, mp.mass, 1e-4));
}

#[test]
fn a_box_has_six_stable_poses_the_largest_face_most_likely() {
    let mesh = meshgen::rounded_box(Vector3::new(0.05, 0.1, 0.15), 0.0, 0).build();
    let com = mass_properties(&mesh, 1000.0).unwrap().centre_of_mass;
    let poses = stable_poses(&mesh, &com, 10);
    assert_eq!(poses.len(), 6);
    assert!((poses.iter().map(|p| p.weight).sum::<f64>() - 1.0).abs() < 1e-9);
    // The heaviest pose lies on a 0.2 x 0.3 face: its x axis points down or up.
    let down = poses[0].rotation * Vector3::x();
    assert!(down.z.abs() > 0.999, "{down}");
    assert!(poses[0].weight > poses[5].weight * 1.5);
}

#[test]
fn convex_decompositions_are_cached_on_disk() {
    // An L: two boxes side by side at a right angle, one mesh.
    let mut b = meshgen::rounded_box(Vector3::new(0.1, 0.02, 0.02), 0.0, 0);
    b.append(
        &meshgen::rounded_box(Vector3::new(0.02, 0.1, 0.02), 0.0, 0)
            .transform(|p| p + Vector3::new(-0.08, 0.08, 0.0)),
    );
    let mesh = b.build();
    let dir = tempfile::tempdir().unwrap();
    let params = DecompositionParams {
        resolution: 20,
        ..Default::default()
    };
    let (first, status) = convex_decomposition_cached(&mesh, &params, dir.path()).unwrap();
    assert_eq!(status, CacheStatus::Miss);
    assert!(first.pieces.len() >= 2, "{} pieces", first.pieces.len());
    assert!(first.shape().is_some());
    let (second, status) = convex_decomposition_cached(&mesh, &params, dir.path()).unwrap();
    assert_eq!(status, CacheStatus::Hit);
    assert_eq!(first, second);
    // A corrupt entry is recomputed and replaced.
    let entry = std::fs::read_dir(dir.path())
        .unwrap()
        .next()
        .unwrap()
        .unwrap()
        .path();
    std::fs::write(&entry, b"{not json").unwrap();
    let (third, status) = convex_decomposition_cached(&mesh, &params, dir.path()).unwrap();
    assert_eq!((status, &third), (CacheStatus::Miss, &first));
    // Other parameters are another key.
    let other = DecompositionParams {
        resolution: 16,
        ..params
    };
    assert_eq!(
        convex_decomposition_cached(&mesh, &other, dir.path())
            .unwrap()
            .1,
        CacheStatus::Miss
    );
    let bad = DecompositionParams {
        resolution: 1,
        ..params
    };
    let e = convex_decomposition_cached(&mesh, &bad, dir.path()).unwrap_err();
    assert!(e.to_string().contains("resolution is 1"), "{e}");
}

const CUBE_OBJ: &str = "\
# a 2-unit cube in millimetres, quads, with texture coordinates
o cube
v -1 -1 -1
v 1 -1 -1
v 1 1 -1
v -1 1 -1
v -1 -1 1
v 1 -1 1
v 1 1 1
v -1 1 1
vt 0 0
vt 1 0
vt 1 1
vt 0 1
f 1/1 4/4 3/3 2/2
f 5/1 6/2 7/3 8/4
f 1/1 2/2 6/3 5/4
f 2/1 3/2 7/3 6/4
f 3/1 4/2 8/3 7/4
f -8/1 -4/2 -1/3 -5/4
";

#[test]
fn obj_files_load_with_their_sidecar() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("cube.obj");
    std::fs::write(&path, CUBE_OBJ).unwrap();
    // No sidecar: metres, density 1000.
    let m = load_model(&path).unwrap();
    assert_eq!(m.name, "cube");
    assert_eq!(m.parts[0].mesh.triangles().len(), 12);
    assert!(m.parts[0].mesh.uvs().is_some());
    let mp = m.mass_properties().unwrap();
    assert!(close(mp.volume, 8.0, 1e-12) && close(mp.mass, 8000.0, 1e-12));
    assert_eq!(m.resting.len(), 6);

    std::fs::write(
        dir.path().join("cube.json"),
        r#"{ "name": "die", "scale": 0.001, "mass": 0.05, "colour": [1, 0, 0],
             "grasps": [ { "point": [0, 0, 1], "radius": 1, "closing": [1, 0, 0] },
                         { "segment": [[0, 0, -1], [0, 0, 1]], "round_about": [0, 0, 1] } ] }"#,
    )
    .unwrap();
    let m = load_model(&path).unwrap();
    assert_eq!(m.name, "die");
    let (lo, hi) = m.bounds();
    assert!(((hi - lo) - Vector3::repeat(0.002)).norm() < 1e-12);
    assert!(close(m.mass_properties().unwrap().mass, 0.05, 1e-12));
    assert_eq!(m.grasps.len(), 2);
    assert!((m.grasps[0].a - Point3::new(0.0, 0.0, 0.001)).norm() < 1e-15);
    assert!(close(m.grasps[0].radius, 0.001, 1e-12));
    assert!(m.grasps[1].round_about.is_some());
}

#[test]
fn stl_files_load_in_ascii_and_binary() {
    let dir = tempfile::tempdir().unwrap();
    let mesh = meshgen::rounded_box(Vector3::new(0.01, 0.02, 0.03), 0.0, 0).build();
    let tris: Vec<[Point3<f64>; 3]> = mesh
        .triangles()
        .iter()
        .map(|t| t.map(|i| mesh.positions()[i as usize]))
        .collect();
    let mut ascii = String::from("solid box\n");
    for t in &tris {
        ascii.push_str(" facet normal 0 0 0\n  outer loop\n");
        for p in t {
            ascii.push_str(&format!("   vertex {} {} {}\n", p.x, p.y, p.z));
        }
        ascii.push_str("  endloop\n endfacet\n");
    }
    ascii.push_str("endsolid box\n");
    let mut binary = vec![0u8; 80];
    binary.extend((tris.len() as u32).to_le_bytes());
    for t in &tris {
        binary.extend([0u8; 12]);
        for p in t {
            for c in p.iter() {
                binary.extend((*c as f32).to_le_bytes());
            }
        }
        binary.extend([0u8; 2]);
    }
    for (name, bytes) in [("a.stl", ascii.into_bytes()), ("b.STL", binary)] {
        let path = dir.path().join(name);
        std::fs::write(&path, bytes).unwrap();
        let m = load_model(&path).unwrap();
        // STL repeats vertices per facet; they are welded back to 8 corners.
        assert_eq!(m.parts[0].mesh.positions().len(), 8, "{name}");
        let v = m.mass_properties().unwrap().volume;
        assert!(close(v, 0.02 * 0.04 * 0.06, 1e-6), "{name}: {v}");
    }
}

#[test]
fn bad_files_and_sidecars_are_named_errors() {
    let dir = tempfile::tempdir().unwrap();
    let p = |n: &str| dir.path().join(n);
    let err = |path: &std::path::Path| load_model(path).unwrap_err().to_string();

    let e = err(&p("missing.obj"));
    assert!(
        e.contains("missing.obj") && e.contains("No such file"),
        "{e}"
    );

    std::fs::write(p("mesh.ply"), "ply").unwrap();
    assert!(matches!(
        load_model(&p("mesh.ply")),
        Err(LoadError::UnsupportedFormat { .. })
    ));

    std::fs::write(p("bad.obj"), "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 4\n").unwrap();
    let e = err(&p("bad.obj"));
    assert!(
        e.contains("bad.obj:4") && e.contains("index 4 is out of range"),
        "{e}"
    );

    std::fs::write(p("nan.obj"), "v 0 0 x\n").unwrap();
    let e = err(&p("nan.obj"));
    assert!(
        e.contains("nan.obj:1") && e.contains("\"x\" is not a finite number"),
        "{e}"
    );

    std::fs::write(p("empty.obj"), "v 0 0 0\n").unwrap();
    assert!(err(&p("empty.obj")).contains("no faces"));

    std::fs::write(
        p("short.stl"),
        "solid x\n vertex 0 0 0\n vertex 1 0 0\nendsolid\n",
    )
    .unwrap();
    assert!(err(&p("short.stl")).contains("three per facet"));

    std::fs::write(p("cube.obj"), CUBE_OBJ).unwrap();
    for (sidecar, expected) in [
        (r#"{ "scael": 2 }"#, "unknown field `scael`"),
        (r#"{ "density": 10, "mass": 1 }"#, "both density and mass"),
        (r#"{ "scale": 0 }"#, "scale is 0"),
        (r#"{ "colour": [2, 0, 0] }"#, "colour is [2.0, 0.0, 0.0]"),
        (
            r#"{ "grasps": [ {} ] }"#,
            "grasps[0]: has neither point nor segment",
        ),
        (
            r#"{ "grasps": [ { "point": [0,0,0], "approach": [0,1,0], "closing": [0,2,0] } ] }"#,
            "grasps[0]: closing is parallel to approach",
        ),
        (r#"{ "scale": "#, "EOF"),
    ] {
        std::fs::write(p("cube.json"), sidecar).unwrap();
        let e = err(&p("cube.obj"));
        assert!(
            e.contains("cube.json") && e.contains(expected),
            "{sidecar}: {e}"
        );
    }
}

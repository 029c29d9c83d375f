//! User meshes: Wavefront OBJ and STL (ASCII or binary), with an optional
//! JSON sidecar `NAME.json` next to `NAME.obj` / `NAME.stl`.
//!
//! Sidecar fields (all optional; unknown fields are an error, to catch typos):
//!
//! ```json
//! {
//!   "name": "my mug",
//!   "scale": 0.001,
//!   "density": 1100,
//!   "mass": 0.35,
//!   "colour": [0.8, 0.1, 0.1],
//!   "grasps": [
//!     { "point": [40, 0, 50], "radius": 5, "approach": [-1, 0, 0], "closing": [0, 1, 0] },
//!     { "segment": [[0, 0, 10], [0, 0, 30]], "radius": 4, "round_about": [0, 0, 1] }
//!   ]
//! }
//! ```
//!
//! `scale` converts file units to metres (0.001 for millimetres) and applies
//! to grasp coordinates and radii too. Give `density` (kg/m³, default 1000)
//! or `mass` (kg), not both. `colour` is sRGB in [0, 1]. Grasp directions
//! default to approach -z, closing +y.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use nalgebra::{Point3, Unit, Vector3};
use render::{Material, Mesh, MeshError, Rgb};
use serde::Deserialize;

use crate::{physics, GraspLabel, ModelPart, ObjectModel};

#[derive(Debug, thiserror::Error)]
pub enum LoadError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: unsupported mesh format, expected a .obj or .stl file")]
    UnsupportedFormat { path: PathBuf },
    #[error("{path}:{line}: {message}")]
    Parse {
        path: PathBuf,
        line: usize,
        message: String,
    },
    #[error("{path}: {message}")]
    Format { path: PathBuf, message: String },
    #[error("{path}: {source}")]
    Mesh { path: PathBuf, source: MeshError },
    #[error("{path}: {message}")]
    Sidecar { path: PathBuf, message: String },
}

/// The sidecar's contents. See the module docs.
#[derive(Debug, Clone, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Sidecar {
    pub name: Option<String>,
    pub scale: Option<f64>,
    pub density: Option<f64>,
    pub mass: Option<f64>,
    pub colour: Option<[f32; 3]>,
    #[serde(default)]
    pub grasps: Vec<SidecarGrasp>,
}

/// One grasp label in a sidecar, in file units.
#[derive(Debug, Clone, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SidecarGrasp {
    pub point: Option<[f64; 3]>,
    pub segment: Option<[[f64; 3]; 2]>,
    #[serde(default)]
    pub radius: f64,
    pub approach: Option<[f64; 3]>,
    pub closing: Option<[f64; 3]>,
    pub round_about: Option<[f64; 3]>,
}

/// Raw triangles from a file, in file units.
struct RawMesh {
    positions: Vec<Point3<f64>>,
    triangles: Vec<[u32; 3]>,
    uvs: Option<Vec<[f64; 2]>>,
}

/// Loads `path` (.obj or .stl, case-insensitive) and its sidecar
/// `path.with_extension("json")` if present. The model's frame is the
/// file's (scaled); its resting poses come from the convex hull and the
/// centre of mass.
pub fn load_model(path: &Path) -> Result<ObjectModel, LoadError> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(|e| e.to_ascii_lowercase());
    let bytes = std::fs::read(path).map_err(|source| LoadError::Io {
        path: path.into(),
        source,
    })?;
    let raw = match ext.as_deref() {
        Some("obj") => parse_obj(path, &bytes)?,
        Some("stl") => parse_stl(path, &bytes)?,
        _ => return Err(LoadError::UnsupportedFormat { path: path.into() }),
    };
    let sidecar_path = path.with_extension("json");
    let sidecar = match std::fs::read(&sidecar_path) {
        Ok(b) => serde_json::from_slice::<Sidecar>(&b).map_err(|e| LoadError::Sidecar {
            path: sidecar_path.clone(),
            message: e.to_string(),
        })?,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Sidecar::default(),
        Err(source) => {
            return Err(LoadError::Io {
                path: sidecar_path,
                source,
            })
        }
    };
    build_model(path, &sidecar_path, raw, &sidecar)
}

fn build_model(
    path: &Path,
    sidecar_path: &Path,
    raw: RawMesh,
    sidecar: &Sidecar,
) -> Result<ObjectModel, LoadError> {
    let side_err = |message: String| LoadError::Sidecar {
        path: sidecar_path.into(),
        message,
    };
    let scale = sidecar.scale.unwrap_or(1.0);
    if !(scale.is_finite() && scale > 0.0) {
        return Err(side_err(format!(
            "scale is {scale}, expected a finite number > 0"
        )));
    }
    let density = match (sidecar.density, sidecar.mass) {
        (Some(_), Some(_)) => {
            return Err(side_err(
                "both density and mass are given, expected at most one".into(),
            ))
        }
        (Some(d), None) => d,
        _ => 1000.0,
    };
    if !(density.is_finite() && density > 0.0) {
        return Err(side_err(format!(
            "density is {density} kg/m³, expected a finite number > 0"
        )));
    }
    if let Some(m) = sidecar.mass {
        if !(m.is_finite() && m > 0.0) {
            return Err(side_err(format!(
                "mass is {m} kg, expected a finite number > 0"
            )));
        }
    }
    let colour = match sidecar.colour {
        Some(c) if c.iter().all(|v| v.is_finite() && (0.0..=1.0).contains(v)) => {
            let b = c.map(|v| (v * 255.0).round() as u8);
            Rgb::from_srgb8(b[0], b[1], b[2])
        }
        Some(c) => {
            return Err(side_err(format!(
                "colour is {c:?}, expected three numbers in [0, 1]"
            )))
        }
        None => Rgb::grey(0.6),
    };
    let positions = raw.positions.iter().map(|p| p * scale).collect();
    let mesh = match raw.uvs {
        Some(uvs) => Mesh::with_uvs(positions, raw.triangles, uvs),
        None => Mesh::new(positions, raw.triangles),
    }
    .map_err(|source| LoadError::Mesh {
        path: path.into(),
        source,
    })?;
    let (lo, hi) = mesh.bounds();
    if (hi - lo).max() > 3.0 {
        tracing::warn!(
            path = %path.display(),
            size = (hi - lo).max(),
            "mesh is over 3 m across: if the file is in millimetres, set \"scale\": 0.001 in its sidecar"
        );
    }
    let grasps = sidecar
        .grasps
        .iter()
        .enumerate()
        .map(|(i, g)| {
            grasp_from_sidecar(g, scale).map_err(|m| side_err(format!("grasps[{i}]: {m}")))
        })
        .collect::<Result<Vec<_>, _>>()?;
    // The centre of mass decides which hull faces are stable; an open mesh
    // has none, so fall back to the bounds' centre for the poses.
    let com = match physics::mass_properties(&mesh, density) {
        Ok(mp) => mp.centre_of_mass,
        Err(e) => {
            tracing::warn!(path = %path.display(), error = %e, "no mass properties, resting poses from the bounds");
            nalgebra::center(&lo, &hi)
        }
    };
    let resting = physics::stable_poses(&mesh, &com, 8);
    let name = sidecar.name.clone().unwrap_or_else(|| {
        path.file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "mesh".into())
    });
    Ok(ObjectModel {
        name: name.clone(),
        class: None,
        parts: vec![ModelPart {
            name,
            mesh: Arc::new(mesh),
            material: Material::glossy(colour, 0.3, 30.0, 0.0),
            density,
        }],
        grasps,
        resting,
        mass: sidecar.mass,
    })
}

fn grasp_from_sidecar(g: &SidecarGrasp, scale: f64) -> Result<GraspLabel, String> {
    let finite = |v: &[f64; 3]| v.iter().all(|c| c.is_finite());
    let (a, b) = match (g.point, g.segment) {
        (Some(p), None) if finite(&p) => (p, p),
        (None, Some([a, b])) if finite(&a) && finite(&b) => (a, b),
        (Some(_), Some(_)) => return Err("has both point and segment, expected one".into()),
        (None, None) => return Err("has neither point nor segment".into()),
        _ => return Err("coordinates must be finite numbers".into()),
    };
    if !(g.radius.is_finite() && g.radius >= 0.0) {
        return Err(format!(
            "radius is {}, expected a finite number >= 0",
            g.radius
        ));
    }
    let dir = |name: &str, v: Option<[f64; 3]>, default: Vector3<f64>| {
        let v = v.map_or(default, Vector3::from);
        if !v.iter().all(|c| c.is_finite()) {
            return Err(format!("{name} must be finite"));
        }
        Unit::try_new(v, 1e-12).ok_or_else(|| format!("{name} is the zero vector"))
    };
    let approach = dir("approach", g.approach, -Vector3::z())?;
    let closing = dir("closing", g.closing, Vector3::y())?;
    if approach.cross(&closing).norm() < 1e-3 {
        return Err("closing is parallel to approach, expected perpendicular axes".into());
    }
    let round_about = match g.round_about {
        Some(v) => Some(dir("round_about", Some(v), Vector3::z())?),
        None => None,
    };
    let p = |c: [f64; 3]| Point3::from(Vector3::from(c) * scale);
    Ok(GraspLabel {
        a: p(a),
        b: p(b),
        radius: g.radius * scale,
        approach,
        closing,
        round_about,
    })
}

fn parse_err(path: &Path, line: usize, message: impl Into<String>) -> LoadError {
    LoadError::Parse {
        path: path.into(),
        line,
        message: message.into(),
    }
}

/// An OBJ face corner: position index and optional texture index.
type Corner = (usize, Option<usize>);

fn parse_obj(path: &Path, bytes: &[u8]) -> Result<RawMesh, LoadError> {
    let text = std::str::from_utf8(bytes).map_err(|e| LoadError::Format {
        path: path.into(),
        message: format!("not UTF-8 text ({e}), expected a Wavefront OBJ file"),
    })?;
    let mut v: Vec<Point3<f64>> = Vec::new();
    let mut vt: Vec<[f64; 2]> = Vec::new();
    // Faces as (position index, uv index) corners, resolved later.
    let mut faces: Vec<Vec<Corner>> = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let n = i + 1;
        let line = line.split('#').next().unwrap_or("").trim();
        let mut it = line.split_whitespace();
        let Some(tag) = it.next() else { continue };
        let nums = |it: std::str::SplitWhitespace<'_>,
                    want: usize,
                    what: &str|
         -> Result<Vec<f64>, LoadError> {
            let vals: Vec<&str> = it.collect();
            if vals.len() < want {
                return Err(parse_err(
                    path,
                    n,
                    format!("{what} has {} numbers, expected {want}", vals.len()),
                ));
            }
            vals.iter()
                .take(want)
                .map(|s| {
                    s.parse::<f64>()
                        .ok()
                        .filter(|x| x.is_finite())
                        .ok_or_else(|| {
                            parse_err(path, n, format!("{what}: {s:?} is not a finite number"))
                        })
                })
                .collect()
        };
        match tag {
            "v" => {
                let c = nums(it, 3, "vertex")?;
                v.push(Point3::new(c[0], c[1], c[2]));
            }
            "vt" => {
                let c = nums(it, 2, "texture coordinate")?;
                vt.push([c[0], c[1]]);
            }
            "f" => {
                let mut corners = Vec::new();
                for tok in it {
                    let mut parts = tok.split('/');
                    let resolve = |s: Option<&str>,
                                   count: usize,
                                   what: &str|
                     -> Result<Option<usize>, LoadError> {
                        match s {
                            None | Some("") => Ok(None),
                            Some(s) => {
                                let k: i64 = s.parse().map_err(|_| {
                                    parse_err(
                                        path,
                                        n,
                                        format!("face {what} index {s:?} is not an integer"),
                                    )
                                })?;
                                // OBJ indices are 1-based; negative ones count back from the end.
                                let idx = if k > 0 {
                                    k - 1
                                } else if k < 0 {
                                    count as i64 + k
                                } else {
                                    -1
                                };
                                if idx < 0 || idx as usize >= count {
                                    return Err(parse_err(
                                        path,
                                        n,
                                        format!("face {what} index {k} is out of range (1..={count} defined so far)"),
                                    ));
                                }
                                Ok(Some(idx as usize))
                            }
                        }
                    };
                    let pi = resolve(parts.next(), v.len(), "vertex")?.ok_or_else(|| {
                        parse_err(path, n, format!("face corner {tok:?} has no vertex index"))
                    })?;
                    let ti = resolve(parts.next(), vt.len(), "texture")?;
                    corners.push((pi, ti));
                }
                if corners.len() < 3 {
                    return Err(parse_err(
                        path,
                        n,
                        format!("face has {} corners, expected at least 3", corners.len()),
                    ));
                }
                faces.push(corners);
            }
            // Groups, objects, smoothing, materials and normals do not
            // change the geometry; normals are recomputed.
            "vn" | "o" | "g" | "s" | "usemtl" | "mtllib" | "l" | "vp" => {}
            other => {
                tracing::debug!(path = %path.display(), line = n, tag = other, "ignored OBJ statement")
            }
        }
    }
    if faces.is_empty() {
        return Err(LoadError::Format {
            path: path.into(),
            message: format!(
                "no faces ({} vertices), expected at least one 'f' line",
                v.len()
            ),
        });
    }
    let with_uvs = faces.iter().all(|c| c.iter().all(|(_, t)| t.is_some()));
    let mut positions = Vec::new();
    let mut uvs = Vec::new();
    let mut map: HashMap<(usize, Option<usize>), u32> = HashMap::new();
    let mut triangles = Vec::new();
    for corners in &faces {
        let ids: Vec<u32> = corners
            .iter()
            .map(|&(p, t)| {
                let key = (p, if with_uvs { t } else { None });
                *map.entry(key).or_insert_with(|| {
                    positions.push(v[p]);
                    if let (true, Some(t)) = (with_uvs, t) {
                        uvs.push(vt[t]);
                    }
                    (positions.len() - 1) as u32
                })
            })
            .collect();
        // Fan triangulation (faces are convex in practice).
        for k in 1..ids.len() - 1 {
            triangles.push([ids[0], ids[k], ids[k + 1]]);
        }
    }
    Ok(RawMesh {
        positions,
        triangles,
        uvs: with_uvs.then_some(uvs),
    })
}

fn parse_stl(path: &Path, bytes: &[u8]) -> Result<RawMesh, LoadError> {
    let fmt = |message: String| LoadError::Format {
        path: path.into(),
        message,
    };
    // Binary STL: 80-byte header, u32 count, 50 bytes per triangle. Some
    // binary files start with "solid" too, so the size decides first.
    let binary_count = (bytes.len() >= 84)
        .then(|| u32::from_le_bytes([bytes[80], bytes[81], bytes[82], bytes[83]]) as usize)
        .filter(|&n| 84 + 50 * n == bytes.len());
    let mut corners: Vec<Point3<f64>> = Vec::new();
    if let Some(n) = binary_count {
        for t in 0..n {
            let base = 84 + 50 * t + 12;
            for k in 0..3 {
                let f = |j: usize| {
                    let o = base + 12 * k + 4 * j;
                    f32::from_le_bytes([bytes[o], bytes[o + 1], bytes[o + 2], bytes[o + 3]]) as f64
                };
                let p = Point3::new(f(0), f(1), f(2));
                if !p.iter().all(|c| c.is_finite()) {
                    return Err(fmt(format!("triangle {t} has a non-finite vertex")));
                }
                corners.push(p);
            }
        }
    } else {
        let text = std::str::from_utf8(bytes).map_err(|_| {
            fmt(format!(
                "{} bytes: neither a binary STL (84 + 50 x triangles bytes) nor ASCII text",
                bytes.len()
            ))
        })?;
        if !text.trim_start().starts_with("solid") {
            return Err(fmt("ASCII STL must start with 'solid'".into()));
        }
        for (i, line) in text.lines().enumerate() {
            let mut it = line.split_whitespace();
            if it.next() != Some("vertex") {
                continue;
            }
            let c: Vec<f64> = it
                .map(|s| s.parse::<f64>().ok().filter(|x| x.is_finite()))
                .collect::<Option<Vec<_>>>()
                .filter(|c| c.len() == 3)
                .ok_or_else(|| parse_err(path, i + 1, "vertex needs three finite numbers"))?;
            corners.push(Point3::new(c[0], c[1], c[2]));
        }
        if !corners.len().is_multiple_of(3) {
            return Err(fmt(format!(
                "{} vertices, expected three per facet",
                corners.len()
            )));
        }
    }
    if corners.is_empty() {
        return Err(fmt("no triangles, expected at least one facet".into()));
    }
    // STL repeats every vertex per facet: weld exact duplicates.
    let mut map: HashMap<[u64; 3], u32> = HashMap::new();
    let mut positions = Vec::new();
    let ids: Vec<u32> = corners
        .iter()
        .map(|p| {
            *map.entry([p.x.to_bits(), p.y.to_bits(), p.z.to_bits()])
                .or_insert_with(|| {
                    positions.push(*p);
                    (positions.len() - 1) as u32
                })
        })
        .collect();
    let triangles = ids.chunks(3).map(|c| [c[0], c[1], c[2]]).collect();
    Ok(RawMesh {
        positions,
        triangles,
        uvs: None,
    })
}

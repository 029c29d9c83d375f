//! What the simulator needs from a model: mass, centre of mass and inertia
//! from the closed mesh and a density; a convex decomposition (parry's
//! VHACD, cached on disk because it is slow); stable resting poses.

use std::io::Write;
use std::path::{Path, PathBuf};

use nalgebra::{Matrix3, Point3, UnitQuaternion, Vector3};
use parry3d::shape::SharedShape;
use parry3d::transformation::vhacd::{VHACDParameters, VHACD};
use render::{convert, Mesh};
use serde::{Deserialize, Serialize};

use crate::RestingPose;

#[derive(Debug, thiserror::Error)]
pub enum PhysicsError {
    #[error("density {0} kg/m³, expected a finite value > 0")]
    BadDensity(f64),
    #[error("mesh encloses no volume ({volume:e} m³): it is flat or degenerate, expected a closed surface")]
    NoVolume { volume: f64 },
    #[error("mesh is not closed: {open_edges} edges have no matching opposite edge, expected a watertight surface")]
    NotClosed { open_edges: usize },
    #[error("part {part}: {source}")]
    Part {
        part: String,
        source: Box<PhysicsError>,
    },
    #[error("convex decomposition: neither VHACD nor a convex hull of the whole mesh worked ({message})")]
    Hull { message: String },
    #[error("convex decomposition cache {path}: {message}")]
    Cache { path: PathBuf, message: String },
    #[error("mesh: {0}")]
    Mesh(#[from] render::MeshError),
    #[error("decomposition parameter {what} is {value}, expected {expected}")]
    BadParameter {
        what: &'static str,
        value: f64,
        expected: &'static str,
    },
}

/// Rigid-body mass properties in the object frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MassProperties {
    /// kg.
    pub mass: f64,
    /// m³.
    pub volume: f64,
    pub centre_of_mass: Point3<f64>,
    /// Inertia tensor about the centre of mass, object axes, kg m².
    pub inertia: Matrix3<f64>,
}

impl MassProperties {
    pub fn zero() -> Self {
        Self {
            mass: 0.0,
            volume: 0.0,
            centre_of_mass: Point3::origin(),
            inertia: Matrix3::zeros(),
        }
    }

    /// Inertia about `p` (parallel axis theorem).
    pub fn inertia_about(&self, p: &Point3<f64>) -> Matrix3<f64> {
        let d = self.centre_of_mass - p;
        self.inertia + (Matrix3::identity() * d.norm_squared() - d * d.transpose()) * self.mass
    }

    /// Two bodies rigidly joined.
    pub fn combined(&self, o: &MassProperties) -> MassProperties {
        let mass = self.mass + o.mass;
        if mass <= 0.0 {
            return MassProperties {
                volume: self.volume + o.volume,
                ..Self::zero()
            };
        }
        let com = Point3::from(
            (self.centre_of_mass.coords * self.mass + o.centre_of_mass.coords * o.mass) / mass,
        );
        MassProperties {
            mass,
            volume: self.volume + o.volume,
            centre_of_mass: com,
            inertia: self.inertia_about(&com) + o.inertia_about(&com),
        }
    }

    /// The same shape with its density scaled to weigh `mass`.
    pub fn scaled_to_mass(&self, mass: f64) -> MassProperties {
        let k = if self.mass > 0.0 {
            mass / self.mass
        } else {
            0.0
        };
        MassProperties {
            mass,
            inertia: self.inertia * k,
            ..*self
        }
    }

    /// Principal moments (ascending) and axes (columns).
    pub fn principal(&self) -> (Vector3<f64>, Matrix3<f64>) {
        let eig = self.inertia.symmetric_eigen();
        let mut order = [0usize, 1, 2];
        order.sort_by(|&a, &b| eig.eigenvalues[a].total_cmp(&eig.eigenvalues[b]));
        let moments = Vector3::from_fn(|i, _| eig.eigenvalues[order[i]]);
        let axes = Matrix3::from_columns(&order.map(|i| eig.eigenvectors.column(i).into_owned()));
        (moments, axes)
    }
}

/// Mass properties of the solid bounded by a closed mesh of uniform
/// `density` (kg/m³), by summing signed tetrahedra from a reference point.
/// A mesh wound inside out gives the same answer as the right way round.
pub fn mass_properties(mesh: &Mesh, density: f64) -> Result<MassProperties, PhysicsError> {
    if !(density.is_finite() && density > 0.0) {
        return Err(PhysicsError::BadDensity(density));
    }
    let open_edges = count_open_edges(mesh);
    if open_edges > 0 {
        return Err(PhysicsError::NotClosed { open_edges });
    }
    // Work relative to the bounds' centre to keep round-off small.
    let (lo, hi) = mesh.bounds();
    let r = nalgebra::center(&lo, &hi).coords;
    let pos = mesh.positions();
    let mut vol = 0.0;
    let mut first = Vector3::zeros();
    let mut second = Matrix3::zeros();
    for t in mesh.triangles() {
        let [a, b, c] = t.map(|i| pos[i as usize].coords - r);
        let det = a.dot(&b.cross(&c));
        vol += det / 6.0;
        first += (a + b + c) * (det / 24.0);
        let s = a + b + c;
        second += (a * a.transpose() + b * b.transpose() + c * c.transpose() + s * s.transpose())
            * (det / 120.0);
    }
    let scale = (hi - lo).norm().max(1e-12);
    // Written to also catch a NaN volume.
    if vol.abs().partial_cmp(&(1e-12 * scale.powi(3))) != Some(std::cmp::Ordering::Greater) {
        return Err(PhysicsError::NoVolume { volume: vol });
    }
    if vol < 0.0 {
        vol = -vol;
        first = -first;
        second = -second;
    }
    let com_rel = first / vol;
    let mass = vol * density;
    // Inertia about the reference point, then shifted to the centre of mass.
    let second = second * density;
    let about_ref = Matrix3::identity() * second.trace() - second;
    let shift =
        (Matrix3::identity() * com_rel.norm_squared() - com_rel * com_rel.transpose()) * mass;
    Ok(MassProperties {
        mass,
        volume: vol,
        centre_of_mass: Point3::from(com_rel + r),
        inertia: about_ref - shift,
    })
}

/// Directed edges without an opposite twin, with vertices welded by
/// position (to 1e-8 of the mesh size) so that UV seams and the per-facet
/// vertices of STL files do not count as holes. Zero for a closed,
/// consistently wound surface.
pub fn count_open_edges(mesh: &Mesh) -> usize {
    let (lo, hi) = mesh.bounds();
    let q = 1e-8 * (hi - lo).norm().max(1e-9);
    let key = |i: u32| {
        mesh.positions()[i as usize]
            .coords
            .map(|c| (c / q).round() as i64)
    };
    let mut balance: std::collections::HashMap<(Vector3<i64>, Vector3<i64>), i32> =
        std::collections::HashMap::new();
    for t in mesh.triangles() {
        let k = t.map(key);
        if k[0] == k[1] || k[1] == k[2] || k[0] == k[2] {
            continue;
        }
        for e in 0..3 {
            let (a, b) = (k[e], k[(e + 1) % 3]);
            // +1 for a->b, -1 for b->a, under one canonical key.
            let (key, s) = if (a.x, a.y, a.z) < (b.x, b.y, b.z) {
                ((a, b), 1)
            } else {
                ((b, a), -1)
            };
            *balance.entry(key).or_default() += s;
        }
    }
    balance.values().map(|v| v.unsigned_abs() as usize).sum()
}

/// VHACD settings (a serialisable subset of parry's `VHACDParameters`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DecompositionParams {
    /// Voxels along the longest side.
    pub resolution: u32,
    /// Largest concavity (fraction of the bounding-box diagonal) a part may keep.
    pub concavity: f64,
    pub max_convex_hulls: u32,
}

impl Default for DecompositionParams {
    fn default() -> Self {
        Self {
            resolution: 64,
            concavity: 0.01,
            max_convex_hulls: 24,
        }
    }
}

impl DecompositionParams {
    fn validate(&self) -> Result<(), PhysicsError> {
        let bad = |what, value: f64, expected| {
            Err(PhysicsError::BadParameter {
                what,
                value,
                expected,
            })
        };
        if !(4..=512).contains(&self.resolution) {
            return bad("resolution", self.resolution as f64, "4..=512 voxels");
        }
        if !(self.concavity.is_finite() && self.concavity > 0.0 && self.concavity <= 1.0) {
            return bad("concavity", self.concavity, "a value in (0, 1]");
        }
        if self.max_convex_hulls == 0 {
            return bad("max_convex_hulls", 0.0, "at least 1");
        }
        Ok(())
    }

    fn vhacd(&self) -> VHACDParameters {
        VHACDParameters {
            resolution: self.resolution,
            concavity: self.concavity as f32,
            max_convex_hulls: self.max_convex_hulls,
            ..VHACDParameters::default()
        }
    }
}

/// One convex piece: its hull's vertices and triangles.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ConvexPiece {
    pub points: Vec<[f32; 3]>,
    pub triangles: Vec<[u32; 3]>,
}

/// A convex decomposition of a mesh, in the mesh's frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ConvexDecomposition {
    pub pieces: Vec<ConvexPiece>,
}

impl ConvexDecomposition {
    /// A parry compound of convex polyhedra (`None` if no piece is valid).
    pub fn shape(&self) -> Option<SharedShape> {
        let parts: Vec<_> = self
            .pieces
            .iter()
            .filter_map(|p| {
                let pts = p
                    .points
                    .iter()
                    .map(|q| parry3d::math::Vector::new(q[0], q[1], q[2]))
                    .collect();
                SharedShape::convex_mesh(pts, &p.triangles)
                    .map(|s| (parry3d::math::Pose::IDENTITY, s))
            })
            .collect();
        (!parts.is_empty()).then(|| SharedShape::compound(parts))
    }
}

/// Runs VHACD (slow: seconds for detailed meshes).
pub fn convex_decomposition(
    mesh: &Mesh,
    params: &DecompositionParams,
) -> Result<ConvexDecomposition, PhysicsError> {
    params.validate()?;
    let pts: Vec<_> = mesh.positions().iter().map(convert::point).collect();
    let piece = |(p, t): (Vec<parry3d::math::Vector>, Vec<[u32; 3]>)| ConvexPiece {
        points: p.iter().map(|v| [v.x, v.y, v.z]).collect(),
        triangles: t,
    };
    // parry's VHACD unwraps its hull builder, which fails on some
    // degenerate voxel sets: a mug at `stair demo --seed 210` took the demo
    // and the simulator down. The failure is caught and the decomposition
    // tried again at slightly finer voxels (the same input gives the same
    // retries, so the result stays deterministic); failing those, the
    // mesh's convex hull stands in for the whole object.
    for extra in VHACD_RETRY_RESOLUTIONS {
        let mut p = *params;
        p.resolution = (params.resolution + extra).min(512);
        let attempt = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            VHACD::decompose(&p.vhacd(), &pts, mesh.triangles(), true)
                .compute_exact_convex_hulls(&pts, mesh.triangles())
        }));
        match attempt {
            Ok(hulls) => {
                if extra > 0 {
                    tracing::warn!(
                        resolution = p.resolution,
                        "convex decomposition: VHACD succeeded at a finer resolution"
                    );
                }
                let pieces = hulls
                    .into_iter()
                    .filter(|(p, t)| p.len() >= 4 && !t.is_empty())
                    .map(piece)
                    .collect();
                return Ok(ConvexDecomposition { pieces });
            }
            Err(_) => tracing::warn!(
                resolution = p.resolution,
                "convex decomposition: parry's VHACD failed (the panic above); trying again"
            ),
        }
    }
    let hull = parry3d::transformation::try_convex_hull(&pts).map_err(|e| PhysicsError::Hull {
        message: format!("{e:?}"),
    })?;
    tracing::warn!(
        "convex decomposition: VHACD failed at every resolution tried; the object collides as its convex hull"
    );
    Ok(ConvexDecomposition {
        pieces: vec![piece(hull)],
    })
}

/// Extra voxels per side for the retries of a failed VHACD (0: as asked).
const VHACD_RETRY_RESOLUTIONS: [u32; 3] = [0, 3, 7];

/// Bumped when the decomposition or the cache format changes.
const CACHE_VERSION: u64 = 1;

/// FNV-1a 64: stable across Rust versions and platforms, unlike std's hasher.
struct Fnv(u64);

impl Fnv {
    fn new() -> Self {
        Self(0xcbf2_9ce4_8422_2325)
    }
    fn bytes(&mut self, b: &[u8]) {
        for &x in b {
            self.0 ^= x as u64;
            self.0 = self.0.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    fn u64(&mut self, v: u64) {
        self.bytes(&v.to_le_bytes());
    }
}

/// The cache key: a hash of the mesh (positions and triangles, exact bits)
/// and the parameters.
pub fn cache_key(mesh: &Mesh, params: &DecompositionParams) -> String {
    let mut h = Fnv::new();
    h.u64(CACHE_VERSION);
    h.u64(mesh.positions().len() as u64);
    for p in mesh.positions() {
        for c in p.iter() {
            h.u64(c.to_bits());
        }
    }
    h.u64(mesh.triangles().len() as u64);
    for t in mesh.triangles() {
        for &i in t {
            h.bytes(&i.to_le_bytes());
        }
    }
    h.u64(params.resolution as u64);
    h.u64(params.concavity.to_bits());
    h.u64(params.max_convex_hulls as u64);
    format!("{:016x}", h.0)
}

/// `$STAIR_CACHE_DIR/vhacd`, else `$XDG_CACHE_HOME/stair/vhacd`, else
/// `~/.cache/stair/vhacd`, else a directory under the system temp dir.
pub fn default_cache_dir() -> PathBuf {
    if let Some(d) = std::env::var_os("STAIR_CACHE_DIR") {
        return PathBuf::from(d).join("vhacd");
    }
    if let Some(d) = std::env::var_os("XDG_CACHE_HOME") {
        return PathBuf::from(d).join("stair/vhacd");
    }
    if let Some(d) = std::env::var_os("HOME") {
        return PathBuf::from(d).join(".cache/stair/vhacd");
    }
    std::env::temp_dir().join("stair-cache/vhacd")
}

/// Whether a decomposition came from the cache.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CacheStatus {
    Hit,
    Miss,
}

/// [`convex_decomposition`] through an on-disk cache in `dir` (created if
/// needed): `dir/KEY.json`. A corrupt entry is recomputed and overwritten;
/// entries are written to a temporary file and renamed, so a crash never
/// leaves a half-written entry under the final name.
pub fn convex_decomposition_cached(
    mesh: &Mesh,
    params: &DecompositionParams,
    dir: &Path,
) -> Result<(ConvexDecomposition, CacheStatus), PhysicsError> {
    params.validate()?;
    let key = cache_key(mesh, params);
    let path = dir.join(format!("{key}.json"));
    let cache_err = |path: &Path, e: &dyn std::fmt::Display| PhysicsError::Cache {
        path: path.to_path_buf(),
        message: e.to_string(),
    };
    match std::fs::read(&path) {
        Ok(bytes) => match serde_json::from_slice::<ConvexDecomposition>(&bytes) {
            Ok(d) => return Ok((d, CacheStatus::Hit)),
            Err(e) => {
                tracing::warn!(path = %path.display(), error = %e, "corrupt VHACD cache entry, recomputing")
            }
        },
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
        Err(e) => return Err(cache_err(&path, &e)),
    }
    let d = convex_decomposition(mesh, params)?;
    std::fs::create_dir_all(dir).map_err(|e| cache_err(dir, &e))?;
    let json = serde_json::to_vec(&d).map_err(|e| cache_err(&path, &e))?;
    let tmp = dir.join(format!(".{key}.{}.tmp", std::process::id()));
    let write = || -> std::io::Result<()> {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(&json)?;
        f.sync_all()?;
        std::fs::rename(&tmp, &path)
    };
    write().map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        cache_err(&path, &e)
    })?;
    Ok((d, CacheStatus::Miss))
}

/// Resting poses from the convex hull: a hull face is a stable base when the
/// centre of mass projects strictly inside it. Each pose's weight is the
/// solid angle its face subtends at the centre of mass (the chance that a
/// random drop lands on it), renormalised over stable faces. The rotation
/// turns the face's outward normal to -z. At most `max_poses`, heaviest first.
pub fn stable_poses(mesh: &Mesh, com: &Point3<f64>, max_poses: usize) -> Vec<RestingPose> {
    let pts: Vec<_> = mesh.positions().iter().map(convert::point).collect();
    let Ok((hv, ht)) = parry3d::transformation::try_convex_hull(&pts) else {
        return vec![RestingPose::upright()];
    };
    let hv: Vec<Vector3<f64>> = hv.into_iter().map(convert::to_vector).collect();
    let (lo, hi) = mesh.bounds();
    let size = (hi - lo).norm().max(1e-9);
    // Group coplanar hull triangles into faces.
    struct Face {
        normal: Vector3<f64>,
        offset: f64,
        tris: Vec<[usize; 3]>,
        solid_angle: f64,
    }
    let mut faces: Vec<Face> = Vec::new();
    for t in &ht {
        let [a, b, c] = t.map(|i| hv[i as usize]);
        let Some(n) = (b - a).cross(&(c - a)).try_normalize(1e-18) else {
            continue;
        };
        let offset = n.dot(&a);
        let tri = t.map(|i| i as usize);
        let omega = solid_angle(a - com.coords, b - com.coords, c - com.coords);
        match faces
            .iter_mut()
            .find(|f| f.normal.dot(&n) > 0.9998 && (f.offset - offset).abs() < 1e-3 * size)
        {
            Some(f) => {
                f.tris.push(tri);
                f.solid_angle += omega;
            }
            None => faces.push(Face {
                normal: n,
                offset,
                tris: vec![tri],
                solid_angle: omega,
            }),
        }
    }
    let mut poses: Vec<RestingPose> = faces
        .iter()
        .filter(|f| {
            let p = com.coords - f.normal * (f.normal.dot(&com.coords) - f.offset);
            // Strictly inside, by a margin of 1% of the object size, so a
            // pose balanced on an edge does not count as stable.
            inside_face(&hv, &f.tris, &p, &f.normal, 0.01 * size)
        })
        .map(|f| RestingPose {
            rotation: UnitQuaternion::rotation_between(&f.normal, &-Vector3::z()).unwrap_or_else(
                || UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI),
            ),
            weight: f.solid_angle,
        })
        .collect();
    poses.sort_by(|a, b| b.weight.total_cmp(&a.weight));
    poses.truncate(max_poses.max(1));
    let total: f64 = poses.iter().map(|p| p.weight).sum();
    if poses.is_empty() || total <= 0.0 {
        return vec![RestingPose::upright()];
    }
    for p in &mut poses {
        p.weight /= total;
    }
    poses
}

/// Solid angle of triangle (a, b, c) seen from the origin (Van Oosterom &
/// Strackee).
fn solid_angle(a: Vector3<f64>, b: Vector3<f64>, c: Vector3<f64>) -> f64 {
    let (la, lb, lc) = (a.norm(), b.norm(), c.norm());
    let num = a.dot(&b.cross(&c));
    let den = la * lb * lc + a.dot(&b) * lc + a.dot(&c) * lb + b.dot(&c) * la;
    (2.0 * num.atan2(den)).abs()
}

/// Whether `p` (on the face plane) lies inside the union of the face's
/// triangles, at least `margin` from the face's boundary edges.
fn inside_face(
    v: &[Vector3<f64>],
    tris: &[[usize; 3]],
    p: &Vector3<f64>,
    n: &Vector3<f64>,
    margin: f64,
) -> bool {
    let inside_any = tris.iter().any(|t| {
        (0..3).all(|k| {
            let (a, b) = (v[t[k]], v[t[(k + 1) % 3]]);
            (b - a).cross(&(p - a)).dot(n) >= 0.0
        })
    });
    if !inside_any {
        return false;
    }
    // Boundary edges appear in exactly one triangle of the face.
    let mut edges: Vec<(usize, usize)> = Vec::new();
    for t in tris {
        for k in 0..3 {
            let (a, b) = (t[k], t[(k + 1) % 3]);
            if let Some(i) = edges.iter().position(|&(x, y)| x == b && y == a) {
                edges.swap_remove(i);
            } else {
                edges.push((a, b));
            }
        }
    }
    edges.iter().all(|&(a, b)| {
        let (a, b) = (v[a], v[b]);
        let d = b - a;
        let t = ((p - a).dot(&d) / d.norm_squared().max(1e-30)).clamp(0.0, 1.0);
        (a + d * t - p).norm() >= margin
    })
}

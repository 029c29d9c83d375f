//! Procedural mesh builders: surfaces of revolution, swept tubes, rounded
//! boxes, prisms and ellipsoids. All produce closed meshes with outward
//! winding and texture coordinates, in metres.

use std::f64::consts::TAU;

use nalgebra::{Point3, Unit, UnitQuaternion, Vector3};
use render::Mesh;

/// Accumulates vertices, UVs and triangles.
#[derive(Debug, Default, Clone)]
pub struct MeshBuilder {
    pub positions: Vec<Point3<f64>>,
    pub uvs: Vec<[f64; 2]>,
    pub triangles: Vec<[u32; 3]>,
}

impl MeshBuilder {
    pub fn vertex(&mut self, p: Point3<f64>, uv: [f64; 2]) -> u32 {
        self.positions.push(p);
        self.uvs.push(uv);
        (self.positions.len() - 1) as u32
    }

    /// Adds a triangle unless it is degenerate (two equal corners).
    pub fn triangle(&mut self, a: u32, b: u32, c: u32) {
        let (pa, pb, pc) = (
            self.positions[a as usize],
            self.positions[b as usize],
            self.positions[c as usize],
        );
        if (pb - pa).cross(&(pc - pa)).norm_squared() > 0.0 {
            self.triangles.push([a, b, c]);
        }
    }

    pub fn append(&mut self, other: &MeshBuilder) {
        let base = self.positions.len() as u32;
        self.positions.extend_from_slice(&other.positions);
        self.uvs.extend_from_slice(&other.uvs);
        self.triangles
            .extend(other.triangles.iter().map(|t| t.map(|i| i + base)));
    }

    pub fn transform(mut self, f: impl Fn(Point3<f64>) -> Point3<f64>) -> Self {
        for p in &mut self.positions {
            *p = f(*p);
        }
        self
    }

    /// The finished mesh. The builders below only make finite, non-empty,
    /// in-range meshes from finite parameters, which is all `Mesh` checks.
    pub fn build(self) -> Mesh {
        Mesh::with_uvs(self.positions, self.triangles, self.uvs)
            .expect("procedural meshes are valid by construction")
    }
}

/// Surface of revolution about z of a profile of (radius, z) points.
/// The profile runs counter-clockwise in the (r, z) half plane (outward
/// normal on its right: e.g. bottom centre, outer rim, top, inner wall...).
/// If `closed_loop`, the last point connects back to the first (a torus-like
/// ring); otherwise the profile should start and end on the axis (r = 0).
pub fn lathe(profile: &[[f64; 2]], segments: usize, closed_loop: bool) -> MeshBuilder {
    let mut m = MeshBuilder::default();
    let n = profile.len();
    if n < 2 || segments < 3 {
        return m;
    }
    let mut pts: Vec<[f64; 2]> = profile.to_vec();
    if closed_loop {
        pts.push(profile[0]);
    }
    let mut arc = vec![0.0];
    for w in pts.windows(2) {
        let d = ((w[1][0] - w[0][0]).powi(2) + (w[1][1] - w[0][1]).powi(2)).sqrt();
        arc.push(arc.last().copied().unwrap_or(0.0) + d);
    }
    let total = arc.last().copied().unwrap_or(1.0).max(1e-12);
    let rows = pts.len();
    for (i, p) in pts.iter().enumerate() {
        for j in 0..=segments {
            let phi = TAU * j as f64 / segments as f64;
            m.vertex(
                Point3::new(p[0] * phi.cos(), p[0] * phi.sin(), p[1]),
                [j as f64 / segments as f64, arc[i] / total],
            );
        }
    }
    let idx = |i: usize, j: usize| (i * (segments + 1) + j) as u32;
    for i in 0..rows - 1 {
        for j in 0..segments {
            let (a, b, c, d) = (idx(i, j), idx(i, j + 1), idx(i + 1, j + 1), idx(i + 1, j));
            m.triangle(a, c, d);
            m.triangle(a, b, c);
        }
    }
    m
}

/// Frames (tangent, normal, binormal) along a polyline by parallel transport.
fn transport_frames(path: &[Point3<f64>]) -> Vec<(Vector3<f64>, Vector3<f64>, Vector3<f64>)> {
    let n = path.len();
    let tangent = |i: usize| {
        let (a, b) = if i == 0 {
            (path[0], path[1])
        } else if i == n - 1 {
            (path[n - 2], path[n - 1])
        } else {
            (path[i - 1], path[i + 1])
        };
        (b - a).try_normalize(1e-12).unwrap_or(Vector3::z())
    };
    let t0 = tangent(0);
    let helper = if t0.x.abs() < 0.9 {
        Vector3::x()
    } else {
        Vector3::y()
    };
    let mut normal = t0.cross(&helper).normalize();
    let mut frames = Vec::with_capacity(n);
    let mut prev_t = t0;
    for i in 0..n {
        let t = tangent(i);
        if let Some(rot) = UnitQuaternion::rotation_between(&prev_t, &t) {
            normal = rot * normal;
        }
        // Re-orthogonalise against drift.
        normal = (normal - t * normal.dot(&t))
            .try_normalize(1e-12)
            .unwrap_or(normal);
        frames.push((t, normal, t.cross(&normal)));
        prev_t = t;
    }
    frames
}

/// A tube of circular cross-section swept along `path`, radius `radius(s)`
/// for s in [0, 1] along the path, closed by flat caps at both ends.
pub fn tube(path: &[Point3<f64>], radius: impl Fn(f64) -> f64, segments: usize) -> MeshBuilder {
    let mut m = MeshBuilder::default();
    let n = path.len();
    if n < 2 || segments < 3 {
        return m;
    }
    let frames = transport_frames(path);
    let ring = |m: &mut MeshBuilder, i: usize| {
        let s = i as f64 / (n - 1) as f64;
        let r = radius(s);
        let (_, nrm, bin) = frames[i];
        for j in 0..=segments {
            let phi = TAU * j as f64 / segments as f64;
            m.vertex(
                path[i] + (nrm * phi.cos() + bin * phi.sin()) * r,
                [j as f64 / segments as f64, s],
            );
        }
    };
    for i in 0..n {
        ring(&mut m, i);
    }
    let idx = |i: usize, j: usize| (i * (segments + 1) + j) as u32;
    for i in 0..n - 1 {
        for j in 0..segments {
            let (a, b, c, d) = (idx(i, j), idx(i, j + 1), idx(i + 1, j + 1), idx(i + 1, j));
            // (normal, binormal, tangent) is right-handed: this winding faces out.
            m.triangle(a, b, c);
            m.triangle(a, c, d);
        }
    }
    // Caps: fans around the end centres.
    for (end, sign) in [(0usize, -1.0), (n - 1, 1.0)] {
        let centre = m.vertex(path[end], [0.5, 0.5]);
        let first = m.positions.len() as u32;
        let r = radius(end as f64 / (n - 1) as f64);
        let (_, nrm, bin) = frames[end];
        for j in 0..segments {
            let phi = TAU * j as f64 / segments as f64;
            m.vertex(
                path[end] + (nrm * phi.cos() + bin * phi.sin()) * r,
                [0.5 + 0.5 * phi.cos(), 0.5 + 0.5 * phi.sin()],
            );
        }
        for j in 0..segments as u32 {
            let (a, b) = (first + j, first + (j + 1) % segments as u32);
            if sign > 0.0 {
                m.triangle(centre, a, b);
            } else {
                m.triangle(centre, b, a);
            }
        }
    }
    m
}

/// Breakpoints along one axis of a rounded box: the flat middle, and
/// `steps` subdivisions of each rounded end.
fn breakpoints(h: f64, r: f64, steps: usize) -> Vec<f64> {
    let mut v = Vec::new();
    if r <= 0.0 || steps == 0 {
        return vec![-h, h];
    }
    for k in 0..=steps {
        v.push(-h + r * k as f64 / steps as f64);
    }
    for k in 0..=steps {
        v.push(h - r + r * k as f64 / steps as f64);
    }
    v.dedup_by(|a, b| (*a - *b).abs() < 1e-12);
    v
}

/// A box with half extents `half` whose edges and corners are rounded with
/// radius `radius` (0 = sharp). Each face carries UVs over [0, 1]^2: on the
/// ±z faces u follows +x and v follows +y (seen from outside the +z face,
/// text in a texture reads upright with +y up).
pub fn rounded_box(half: Vector3<f64>, radius: f64, steps: usize) -> MeshBuilder {
    let r = radius.clamp(0.0, half.min());
    let inner = half - Vector3::repeat(r);
    let mut m = MeshBuilder::default();
    // (normal axis, sign, u axis, v axis) with u x v = outward normal.
    let faces: [(usize, f64, usize, usize); 6] = [
        (2, 1.0, 0, 1),
        (2, -1.0, 1, 0),
        (0, 1.0, 1, 2),
        (0, -1.0, 2, 1),
        (1, 1.0, 2, 0),
        (1, -1.0, 0, 2),
    ];
    for (axis, sign, ua, va) in faces {
        let us = breakpoints(half[ua], r, steps);
        let vs = breakpoints(half[va], r, steps);
        let base = m.positions.len() as u32;
        for &v in &vs {
            for &u in &us {
                let mut q = Vector3::zeros();
                q[axis] = sign * half[axis];
                q[ua] = u;
                q[va] = v;
                let c = Vector3::new(
                    q.x.clamp(-inner.x, inner.x),
                    q.y.clamp(-inner.y, inner.y),
                    q.z.clamp(-inner.z, inner.z),
                );
                let p = match (q - c).try_normalize(1e-12) {
                    Some(d) if r > 0.0 => c + d * r,
                    _ => q,
                };
                // For the -z face the u axis is y: keep its texture unmirrored
                // seen from below by flipping u.
                let mut uv = [
                    (u + half[ua]) / (2.0 * half[ua]),
                    (v + half[va]) / (2.0 * half[va]),
                ];
                if axis == 2 && sign < 0.0 {
                    uv = [1.0 - uv[1], uv[0]];
                }
                m.vertex(Point3::from(p), uv);
            }
        }
        let nu = us.len() as u32;
        for j in 0..vs.len() as u32 - 1 {
            for i in 0..nu - 1 {
                let a = base + j * nu + i;
                let (b, c, d) = (a + 1, a + 1 + nu, a + nu);
                m.triangle(a, b, c);
                m.triangle(a, c, d);
            }
        }
    }
    m
}

/// A prism: the convex counter-clockwise polygon `poly` (x, y) extruded from
/// z0 to z1 (> z0). UVs: caps use (x, y) in metres, sides (arc length, z).
pub fn prism(poly: &[[f64; 2]], z0: f64, z1: f64) -> MeshBuilder {
    let mut m = MeshBuilder::default();
    let n = poly.len();
    if n < 3 || z1 <= z0 {
        return m;
    }
    for (z, up) in [(z0, false), (z1, true)] {
        let c = poly
            .iter()
            .fold([0.0, 0.0], |acc, p| [acc[0] + p[0], acc[1] + p[1]]);
        let centre = m.vertex(
            Point3::new(c[0] / n as f64, c[1] / n as f64, z),
            [c[0] / n as f64, c[1] / n as f64],
        );
        let first = m.positions.len() as u32;
        for p in poly {
            m.vertex(Point3::new(p[0], p[1], z), *p);
        }
        for i in 0..n as u32 {
            let (a, b) = (first + i, first + (i + 1) % n as u32);
            if up {
                m.triangle(centre, a, b);
            } else {
                m.triangle(centre, b, a);
            }
        }
    }
    let mut s = 0.0;
    for i in 0..n {
        let (p, q) = (poly[i], poly[(i + 1) % n]);
        let len = ((q[0] - p[0]).powi(2) + (q[1] - p[1]).powi(2)).sqrt();
        let a = m.vertex(Point3::new(p[0], p[1], z0), [s, z0]);
        let b = m.vertex(Point3::new(q[0], q[1], z0), [s + len, z0]);
        let c = m.vertex(Point3::new(q[0], q[1], z1), [s + len, z1]);
        let d = m.vertex(Point3::new(p[0], p[1], z1), [s, z1]);
        m.triangle(a, b, c);
        m.triangle(a, c, d);
        s += len;
    }
    m
}

/// A regular polygon of `n` corners with circumradius `r`, counter-clockwise,
/// the first corner at angle `phase`.
pub fn regular_polygon(n: usize, r: f64, phase: f64) -> Vec<[f64; 2]> {
    (0..n)
        .map(|i| {
            let a = phase + TAU * i as f64 / n as f64;
            [r * a.cos(), r * a.sin()]
        })
        .collect()
}

/// An ellipsoid with semi-axes `radii`, centred on the origin.
pub fn ellipsoid(radii: Vector3<f64>, segments: usize, rings: usize) -> MeshBuilder {
    let rings = rings.max(2);
    let profile: Vec<[f64; 2]> = (0..=rings)
        .map(|i| {
            let th = std::f64::consts::PI * i as f64 / rings as f64;
            [th.sin(), -th.cos()]
        })
        .collect();
    lathe(&profile, segments, false)
        .transform(|p| Point3::new(p.x * radii.x, p.y * radii.y, p.z * radii.z))
}

/// A cylinder along z from z0 to z1 with flat ends.
pub fn cylinder(radius: f64, z0: f64, z1: f64, segments: usize) -> MeshBuilder {
    lathe(
        &[[0.0, z0], [radius, z0], [radius, z1], [0.0, z1]],
        segments,
        false,
    )
}

/// Points on a circular arc in the plane spanned by `u` and `v` around
/// `centre`, from angle a0 to a1 (radians), `n` + 1 points.
pub fn arc(
    centre: Point3<f64>,
    u: Vector3<f64>,
    v: Vector3<f64>,
    radius: f64,
    a0: f64,
    a1: f64,
    n: usize,
) -> Vec<Point3<f64>> {
    (0..=n)
        .map(|i| {
            let a = a0 + (a1 - a0) * i as f64 / n.max(1) as f64;
            centre + (u * a.cos() + v * a.sin()) * radius
        })
        .collect()
}

/// Rotates a builder's vertices about `axis` by `angle` then translates.
pub fn moved(
    m: MeshBuilder,
    axis: Unit<Vector3<f64>>,
    angle: f64,
    offset: Vector3<f64>,
) -> MeshBuilder {
    let q = UnitQuaternion::from_axis_angle(&axis, angle);
    m.transform(|p| q * p + offset)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Signed volume by the divergence theorem: positive for outward winding.
    fn volume(m: &MeshBuilder) -> f64 {
        m.triangles
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|i| m.positions[i as usize].coords);
                a.dot(&b.cross(&c)) / 6.0
            })
            .sum()
    }

    #[test]
    fn builders_are_closed_outward_and_have_the_right_volume() {
        let pi = std::f64::consts::PI;
        let c = cylinder(0.1, 0.0, 0.2, 256);
        assert!((volume(&c) - pi * 0.01 * 0.2).abs() < 2e-4 * pi * 0.002);
        let b = rounded_box(Vector3::new(0.1, 0.2, 0.3), 0.0, 0);
        assert!((volume(&b) - 0.048).abs() < 1e-12);
        let rb = rounded_box(Vector3::new(0.1, 0.1, 0.1), 0.1, 24);
        assert!(
            (volume(&rb) - 4.0 / 3.0 * pi * 1e-3).abs() < 2e-5,
            "{}",
            volume(&rb)
        );
        let e = ellipsoid(Vector3::new(0.1, 0.2, 0.3), 128, 64);
        assert!((volume(&e) - 4.0 / 3.0 * pi * 0.006).abs() < 1e-4);
        let hex = prism(&regular_polygon(6, 0.01, 0.0), 0.0, 0.1);
        let area = 1.5 * 3f64.sqrt() * 1e-4;
        assert!((volume(&hex) - area * 0.1).abs() < 1e-12);
        let path = arc(
            Point3::origin(),
            Vector3::x(),
            Vector3::y(),
            0.1,
            0.0,
            pi,
            64,
        );
        let t = tube(&path, |_| 0.01, 64);
        // Half a torus: pi^2 r^2 R.
        let expected = pi * pi * 1e-4 * 0.1;
        assert!(
            (volume(&t) - expected).abs() < 0.01 * expected,
            "{}",
            volume(&t)
        );
        let ring = lathe(
            &[[0.05, 0.0], [0.06, 0.0], [0.06, 0.02], [0.05, 0.02]],
            128,
            true,
        );
        let expected = pi * (0.06f64.powi(2) - 0.05f64.powi(2)) * 0.02;
        assert!((volume(&ring) - expected).abs() < 1e-3 * expected);
        for m in [c, b, rb, e, hex, t, ring] {
            assert_eq!(crate::physics::count_open_edges(&m.build()), 0);
        }
    }
}

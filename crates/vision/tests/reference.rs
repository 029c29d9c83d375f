//! The whole 459 / 918 layout against a slow, per-patch reference written
//! straight from the definitions in the `vision::features` module doc:
//! naive block means, naive 2-D correlation on whole planes, energies summed
//! pixel by pixel with explicit overlap weights, neighbours by explicit
//! mirroring. No summed-area table, no separable pass, no shared buffers.

mod common;

use common::{close, mirror, naive_correlate, random_depth, random_gray, random_rgb};
use vision::{
    rgb_to_ycbcr, DepthRef, FeatureConfig, FeatureExtractor, ImageRef, Kernel, Laws, NbAngle,
};

/// The 17 slots as the doc table lists them: (image plane, depth plane,
/// kernel); planes 0/1/2 are Y/Cb/Cr and D/V/(1/D).
fn slots() -> Vec<(usize, usize, Kernel)> {
    let mut v = Vec::new();
    for a in [Laws::L3, Laws::E3, Laws::S3] {
        for b in [Laws::L3, Laws::E3, Laws::S3] {
            v.push((
                0,
                0,
                Kernel::Laws {
                    vertical: a,
                    horizontal: b,
                },
            ));
        }
    }
    let l3l3 = Kernel::Laws {
        vertical: Laws::L3,
        horizontal: Laws::L3,
    };
    v.push((1, 1, l3l3));
    v.push((2, 2, l3l3));
    for a in NbAngle::ALL {
        v.push((0, 0, Kernel::Nb(a)));
    }
    v
}

struct Scaled {
    w: usize,
    h: usize,
    /// Responses per slot.
    resp: Vec<Vec<f64>>,
    /// Per slot: 1 where the response counts (depth: full valid support).
    ok: Vec<Vec<f64>>,
}

/// Block means of a plane, block `f x f` anchored top-left.
fn reduce(p: &[f64], w: usize, h: usize, f: usize, weight: Option<&[f64]>) -> Vec<f64> {
    let (sw, sh) = (w.div_ceil(f), h.div_ceil(f));
    let mut out = vec![0.0; sw * sh];
    for i in 0..sh {
        for j in 0..sw {
            let (mut sum, mut n) = (0.0, 0.0);
            for y in i * f..((i + 1) * f).min(h) {
                for x in j * f..((j + 1) * f).min(w) {
                    let wt = weight.map_or(1.0, |wv| wv[y * w + x]);
                    sum += wt * p[y * w + x];
                    n += wt;
                }
            }
            out[i * sw + j] = if n > 0.0 { sum / n } else { 0.0 };
        }
    }
    out
}

fn support_ok(valid: &[bool], w: usize, h: usize, r: i64) -> Vec<f64> {
    let mut out = vec![0.0; w * h];
    for y in 0..h {
        for x in 0..w {
            let mut all = true;
            for dy in -r..=r {
                for dx in -r..=r {
                    all &= valid[mirror(y as i64 + dy, h) * w + mirror(x as i64 + dx, w)];
                }
            }
            out[y * w + x] = all as u8 as f64;
        }
    }
    out
}

/// Responses of one group at one scale.
fn group_scale(
    planes: &[Vec<f64>; 3],
    valid: Option<&[f64]>,
    w: usize,
    h: usize,
    f: usize,
) -> Scaled {
    let (sw, sh) = (w.div_ceil(f), h.div_ceil(f));
    let (resp, ok) = match valid {
        None => {
            let p: Vec<Vec<f64>> = planes.iter().map(|p| reduce(p, w, h, f, None)).collect();
            slots()
                .into_iter()
                .map(|(pi, _, k)| {
                    (
                        naive_correlate(&p[pi], sw, sh, &k.mask()),
                        vec![1.0; sw * sh],
                    )
                })
                .unzip()
        }
        Some(v0) => {
            // Depth: mean of valid samples; validity fraction; 1 / mean.
            let d = reduce(&planes[0], w, h, f, Some(v0));
            let v = reduce(v0, w, h, f, None);
            let valid: Vec<bool> = v.iter().map(|&x| x > 0.0).collect();
            let inv: Vec<f64> = d
                .iter()
                .zip(&valid)
                .map(|(&d, &ok)| if ok { 1.0 / d } else { 0.0 })
                .collect();
            let p = [d, v, inv];
            slots()
                .into_iter()
                .map(|(_, pi, k)| {
                    let r = naive_correlate(&p[pi], sw, sh, &k.mask());
                    let ok = if pi == 1 {
                        vec![1.0; sw * sh]
                    } else {
                        support_ok(&valid, sw, sh, k.radius() as i64)
                    };
                    (r, ok)
                })
                .unzip()
        }
    };
    Scaled {
        w: sw,
        h: sh,
        resp,
        ok,
    }
}

struct Geometry {
    w: usize,
    h: usize,
    pw: usize,
    ph: usize,
    rows: usize,
    cols: usize,
}

/// `E_s` of the doc, summed pixel by pixel.
fn energy(
    g: &Geometry,
    sc: &Scaled,
    f: usize,
    slot: usize,
    r: usize,
    c: usize,
    masked: bool,
) -> f64 {
    let k = (f as i64 - 1) / 2;
    let lo = |i: usize, p: usize| (((i as i64 - k) * p as i64).max(0)) as f64 / f as f64;
    let hi = |i: usize, p: usize, n: usize| {
        (((i as i64 + k + 1) * p as i64).min(n as i64)) as f64 / f as f64
    };
    let (x0, x1) = (lo(c, g.pw), hi(c, g.pw, g.w));
    let (y0, y1) = (lo(r, g.ph), hi(r, g.ph, g.h));
    let overlap = |a: f64, b: f64, q: usize| (b.min(q as f64 + 1.0) - a.max(q as f64)).max(0.0);
    let (mut num, mut den) = (0.0, 0.0);
    for qy in 0..sc.h {
        for qx in 0..sc.w {
            let wt = overlap(x0, x1, qx) * overlap(y0, y1, qy);
            if wt == 0.0 {
                continue;
            }
            let i = qy * sc.w + qx;
            let (resp, ok) = (sc.resp[slot][i], sc.ok[slot][i]);
            num += wt * ok * resp * resp;
            den += wt * ok;
        }
    }
    let area = (x1 - x0) * (y1 - y0);
    let nominal = (g.pw * g.ph) as f64;
    if !masked {
        num * nominal / area
    } else if den > 0.0 && den >= 0.1 * area {
        num * nominal / den
    } else {
        0.0
    }
}

fn reference(
    rgb: &[u8],
    depth: Option<&[f32]>,
    w: usize,
    h: usize,
    pw: usize,
    ph: usize,
) -> Vec<f64> {
    let g = Geometry {
        w,
        h,
        pw,
        ph,
        rows: h / ph,
        cols: w / pw,
    };
    let mut planes: [Vec<f64>; 3] = Default::default();
    for px in rgb.chunks_exact(3) {
        let ycc = rgb_to_ycbcr(px[0], px[1], px[2]);
        for (p, v) in planes.iter_mut().zip(ycc) {
            p.push(v as f64);
        }
    }
    let mut groups = vec![(planes, None)];
    if let Some(d) = depth {
        let ok: Vec<bool> = d.iter().map(|&z| z.is_finite() && z > 0.0).collect();
        let dz: Vec<f64> = d
            .iter()
            .zip(&ok)
            .map(|(&z, &o)| if o { z as f64 } else { 0.0 })
            .collect();
        let v: Vec<f64> = ok.iter().map(|&o| o as u8 as f64).collect();
        groups.push(([dz, v.clone(), vec![0.0; w * h]], Some(v)));
    }
    let dim = 459 * groups.len();
    let mut out = vec![0.0; g.rows * g.cols * dim];
    for (gi, (planes, valid)) in groups.iter().enumerate() {
        let scales: Vec<Scaled> = [1, 3, 9]
            .iter()
            .map(|&f| group_scale(planes, valid.as_deref(), w, h, f))
            .collect();
        let masked = |slot: usize| valid.is_some() && slot != 9;
        for r in 0..g.rows {
            for c in 0..g.cols {
                let row = &mut out[(r * g.cols + c) * dim + gi * 459..][..459];
                for (s, &f) in [1usize, 3, 9].iter().enumerate() {
                    for slot in 0..17 {
                        row[s * 17 + slot] = energy(&g, &scales[s], f, slot, r, c, masked(slot));
                    }
                }
                let mut n = 0;
                for dr in -2i64..=2 {
                    for dc in -2i64..=2 {
                        if (dr, dc) == (0, 0) {
                            continue;
                        }
                        let nr = mirror(r as i64 + dr, g.rows);
                        let nc = mirror(c as i64 + dc, g.cols);
                        for slot in 0..17 {
                            row[51 + n * 17 + slot] =
                                energy(&g, &scales[0], 1, slot, nr, nc, masked(slot));
                        }
                        n += 1;
                    }
                }
            }
        }
    }
    out
}

fn compare(fast: &[f64], slow: &[f64], dim: usize, what: &str) {
    assert_eq!(fast.len(), slow.len(), "{what}: matrix size");
    // Per column, an absolute floor relative to the column's scale covers
    // f32 filtering and table-difference rounding on near-zero energies.
    let rows = slow.len() / dim;
    for col in 0..dim {
        let scale = (0..rows).fold(0.0f64, |m, r| m.max(slow[r * dim + col].abs()));
        for r in 0..rows {
            let (a, b) = (fast[r * dim + col], slow[r * dim + col]);
            assert!(
                close(a, b, 2e-5, 1e-7 * scale),
                "{what}: patch {r} column {col}: fast {a} vs reference {b}"
            );
        }
    }
}

fn check(w: usize, h: usize, pw: u32, ph: u32, seed: u64, gray: bool, with_depth: bool) {
    // Grey input goes in as gray8; the reference sees its RGB expansion.
    let grey = random_gray(w, h, seed);
    let rgb: Vec<u8> = if gray {
        grey.iter().flat_map(|&g| [g, g, g]).collect()
    } else {
        random_rgb(w, h, seed)
    };
    let depth = with_depth.then(|| random_depth(w, h, seed + 1000));
    let mut ex = FeatureExtractor::new(FeatureConfig {
        patch_width: pw,
        patch_height: ph,
    })
    .unwrap();
    let (w32, h32) = (w as u32, h as u32);
    let img = if gray {
        ImageRef::gray8(w32, h32, &grey)
    } else {
        ImageRef::rgb8(w32, h32, &rgb)
    };
    let fast = match &depth {
        None => ex.extract(img).unwrap(),
        Some(d) => ex
            .extract_with_depth(img, DepthRef::new(w32, h32, d))
            .unwrap(),
    };
    let slow = reference(&rgb, depth.as_deref(), w, h, pw as usize, ph as usize);
    let dim = fast.dim();
    assert_eq!(dim, if with_depth { 918 } else { 459 });
    assert_eq!(fast.len(), (h / ph as usize) * (w / pw as usize));
    let what = format!("{w}x{h} patch {pw}x{ph} gray={gray} depth={with_depth}");
    compare(fast.data(), &slow, dim, &what);
    if with_depth {
        // The inputs must exercise both sides of the missing-depth rule.
        let zero = (0..fast.len())
            .filter(|&p| fast.row(p).unwrap()[459 + 11] == 0.0)
            .count();
        assert!(
            zero > 0 && zero < fast.len(),
            "{what}: {zero} patches without depth"
        );
    }
}

#[test]
fn image_features_match_reference_60x45() {
    check(60, 45, 9, 9, 1, false, false);
}

#[test]
fn image_features_match_reference_rectangular_patches_with_leftover() {
    // 61 = 12*5 + 1 and 47 = 15*3 + 2: strips outside the grid, partial
    // reduction blocks at both scales.
    check(61, 47, 5, 3, 2, false, false);
}

#[test]
fn gray_input_matches_reference() {
    check(60, 45, 9, 9, 3, true, false);
}

#[test]
fn depth_features_match_reference_60x45() {
    check(60, 45, 9, 9, 4, false, true);
}

#[test]
fn depth_features_match_reference_rectangular_with_leftover() {
    check(61, 47, 6, 4, 5, false, true);
}

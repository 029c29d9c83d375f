//! Colour values, determinism, symmetries and invariances that must hold,
//! depth handling, errors, and the layout contract.

mod common;

use common::{close, random_depth, random_gray, random_rgb, rng};
use rand::Rng;
use vision::layout::{CHANNEL_DIM, NEIGHBOUR_OFFSETS};
use vision::{
    extract_features, rgb_to_ycbcr, Channel, DepthRef, FeatureConfig, FeatureDesc,
    FeatureExtractor, FeatureLayout, ImageRef, LayoutError, Part, PatchFeatures, VisionError,
    FILTERS,
};

fn cfg(p: u32) -> FeatureConfig {
    FeatureConfig {
        patch_width: p,
        patch_height: p,
    }
}

fn gray_features(g: &[u8], w: u32, h: u32, p: u32) -> PatchFeatures {
    extract_features(cfg(p), ImageRef::gray8(w, h, g), None).unwrap()
}

/// Slots whose mask sums to zero (all but the three L3L3 local averages).
fn zero_sum(f: usize) -> bool {
    FILTERS[f].kernel.mask().iter().flatten().sum::<f32>() == 0.0
}

// ---- colour ----

#[test]
fn bt601_of_pure_colours() {
    // (rgb, unrounded BT.601 studio swing, MATLAB rgb2ycbcr uint8 output)
    let cases = [
        ([255, 0, 0], [81.481, 90.203, 240.0], [81, 90, 240]),
        ([0, 255, 0], [144.553, 53.797, 34.214], [145, 54, 34]),
        ([0, 0, 255], [40.966, 240.0, 109.786], [41, 240, 110]),
        ([255, 255, 255], [235.0, 128.0, 128.0], [235, 128, 128]),
        ([0, 0, 0], [16.0, 128.0, 128.0], [16, 128, 128]),
    ];
    for (rgb, exact, matlab) in cases {
        let got = rgb_to_ycbcr(rgb[0], rgb[1], rgb[2]);
        for k in 0..3 {
            assert!((got[k] - exact[k]).abs() < 1e-3, "{rgb:?}[{k}]: {got:?}");
            assert_eq!(got[k].round() as u8, matlab[k], "{rgb:?}[{k}] rounded");
        }
    }
    // Grey levels map linearly onto 16..235 with zero chroma.
    let g = rgb_to_ycbcr(128, 128, 128);
    assert!((g[0] - (16.0 + 219.0 * 128.0 / 255.0)).abs() < 1e-3);
    assert!((g[1] - 128.0).abs() < 1e-3 && (g[2] - 128.0).abs() < 1e-3);
}

#[test]
fn gray8_equals_its_rgb_expansion() {
    let (w, h) = (60, 45);
    let g = random_gray(w, h, 7);
    let rgb: Vec<u8> = g.iter().flat_map(|&v| [v, v, v]).collect();
    let a = gray_features(&g, w as u32, h as u32, 9);
    let b = extract_features(cfg(9), ImageRef::rgb8(w as u32, h as u32, &rgb), None).unwrap();
    assert_eq!(a, b);
}

#[test]
fn image_crate_buffers_are_accepted() {
    let img = image::RgbImage::from_fn(50, 50, |x, y| image::Rgb([x as u8, y as u8, 7]));
    let gray = image::GrayImage::from_fn(50, 50, |x, _| image::Luma([x as u8 * 3]));
    let mut ex = FeatureExtractor::new(cfg(10)).unwrap();
    assert_eq!(ex.extract(&img).unwrap().len(), 25);
    assert_eq!(ex.extract(&gray).unwrap().dim(), 459);
}

// ---- determinism ----

#[test]
fn extraction_is_deterministic_and_independent_of_buffer_reuse() {
    let (w, h) = (70, 52);
    let rgb = random_rgb(w, h, 11);
    let depth = random_depth(w, h, 12);
    let img = ImageRef::rgb8(w as u32, h as u32, &rgb);
    let d = DepthRef::new(w as u32, h as u32, &depth);
    let mut ex = FeatureExtractor::new(cfg(7)).unwrap();
    let first = ex.extract_with_depth(img, d).unwrap();
    // Dirty the buffers with a bigger image, then repeat.
    let other = random_rgb(120, 90, 13);
    ex.extract(ImageRef::rgb8(120, 90, &other)).unwrap();
    let again = ex.extract_with_depth(img, d).unwrap();
    let fresh = extract_features(cfg(7), img, Some(d)).unwrap();
    let bits = |f: &PatchFeatures| f.data().iter().map(|v| v.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&first), bits(&again));
    assert_eq!(bits(&first), bits(&fresh));
    assert!(first.data().iter().all(|v| v.is_finite() && *v >= 0.0));
}

// ---- invariances ----

#[test]
fn constant_image_has_zero_edge_energies_and_known_averages() {
    let (w, h, p) = (60u32, 45u32, 9u32);
    let rgb: Vec<u8> = (0..w * h).flat_map(|_| [100u8, 150, 200]).collect();
    let f = extract_features(cfg(p), ImageRef::rgb8(w, h, &rgb), None).unwrap();
    let ycc = rgb_to_ycbcr(100, 150, 200);
    // L3L3 sums to 16; energy = (16 v)^2 over pw * ph pixels.
    let avg = |v: f32| (16.0 * v as f64).powi(2) * (p * p) as f64;
    let expect = [(0, avg(ycc[0])), (9, avg(ycc[1])), (10, avg(ycc[2]))];
    for i in 0..f.len() {
        let row = f.row(i).unwrap();
        for (c, &v) in row.iter().enumerate() {
            let slot = c < 51 && zero_sum(c % 17) || c >= 51 && zero_sum((c - 51) % 17);
            let filter = if c < 51 { c % 17 } else { (c - 51) % 17 };
            if slot {
                assert!(v.abs() < 1e-9 * avg(ycc[0]), "patch {i} col {c}: {v}");
            } else {
                let e = expect.iter().find(|e| e.0 == filter).unwrap().1;
                assert!(close(v, e, 1e-6, 0.0), "patch {i} col {c}: {v} vs {e}");
            }
        }
    }
}

#[test]
fn brightness_offset_leaves_zero_sum_energies_unchanged() {
    let (w, h) = (60usize, 45usize);
    let mut r = rng(21);
    let g: Vec<u8> = (0..w * h).map(|_| r.gen_range(20..200)).collect();
    let g2: Vec<u8> = g.iter().map(|v| v + 40).collect();
    let a = gray_features(&g, w as u32, h as u32, 9);
    let b = gray_features(&g2, w as u32, h as u32, 9);
    let mut changed = 0;
    for (c, (x, y)) in a.data().iter().zip(b.data()).enumerate() {
        let col = c % 459;
        let filter = if col < 51 { col % 17 } else { (col - 51) % 17 };
        if zero_sum(filter) {
            assert!(close(*x, *y, 1e-4, 1e-3), "col {col}: {x} vs {y}");
        } else if filter == 0 && x != y {
            changed += 1;
        }
    }
    assert!(changed > 0, "the local average does see the offset");
}

/// Transposing the image maps patch (r, c) to (c, r), Laws' AB to BA,
/// NB0 <-> NB90, NB30 <-> NB60, NB120 <-> NB150 (from NB60 = -NB30^T,
/// NB90 = -NB0^T, NB150 = NB120^T), and neighbour (dr, dc) to (dc, dr).
#[test]
fn transposed_image_permutes_filters_and_neighbours() {
    let (w, h, p) = (72usize, 54usize, 9u32); // multiples of 9: blocks align
    let g = random_gray(w, h, 31);
    let mut gt = vec![0u8; w * h];
    for y in 0..h {
        for x in 0..w {
            gt[x * h + y] = g[y * w + x];
        }
    }
    let a = gray_features(&g, w as u32, h as u32, p);
    let b = gray_features(&gt, h as u32, w as u32, p);
    let perm: [usize; 17] = [0, 3, 6, 1, 4, 7, 2, 5, 8, 9, 10, 14, 13, 12, 11, 16, 15];
    let layout = a.layout();
    for r in 0..a.grid().rows {
        for c in 0..a.grid().cols {
            let ra = a.patch(r, c).unwrap();
            let rb = b.patch(c, r).unwrap();
            for (i, &va) in ra.iter().enumerate() {
                let d = layout.describe(i).unwrap();
                let part = match d.part {
                    Part::Neighbour { dr, dc } => Part::Neighbour { dr: dc, dc: dr },
                    s => s,
                };
                let j = layout
                    .index_of(FeatureDesc {
                        filter: perm[d.filter],
                        part,
                        ..d
                    })
                    .unwrap();
                assert!(
                    close(va, rb[j], 1e-5, 1e-3),
                    "({r},{c}) {d}: {va} vs {}",
                    rb[j]
                );
            }
        }
    }
}

/// Mirroring left-right maps column c to cols-1-c, keeps the Laws' energies
/// (E3 only changes sign), maps each NB mask to the one equal to its mirror
/// image up to sign, and neighbour (dr, dc) to (dr, -dc).
#[test]
fn mirrored_image_permutes_nb_and_neighbours() {
    let (w, h, p) = (90usize, 45usize, 9u32);
    let g = random_gray(w, h, 41);
    let gm: Vec<u8> = g
        .chunks_exact(w)
        .flat_map(|row| row.iter().rev().copied())
        .collect();
    let a = gray_features(&g, w as u32, h as u32, p);
    let b = gray_features(&gm, w as u32, h as u32, p);
    // The slot whose mask is +- the mirror image of slot f's.
    let perm: Vec<usize> = (0..17)
        .map(|f| {
            let m = FILTERS[f].kernel.mask();
            let mirrored = m.map(|mut row| {
                row.reverse();
                row
            });
            (0..17)
                .find(|&g| {
                    FILTERS[g].image_plane == FILTERS[f].image_plane && {
                        let k = FILTERS[g].kernel.mask();
                        k == mirrored || k == mirrored.map(|r| r.map(|v| -v))
                    }
                })
                .expect("mirror-image mask in the bank")
        })
        .collect();
    assert_eq!(perm[11..], [11, 16, 15, 14, 13, 12]);
    let layout = a.layout();
    let cols = a.grid().cols;
    for r in 0..a.grid().rows {
        for c in 0..cols {
            let ra = a.patch(r, c).unwrap();
            let rb = b.patch(r, cols - 1 - c).unwrap();
            for (i, &va) in ra.iter().enumerate() {
                let d = layout.describe(i).unwrap();
                let part = match d.part {
                    Part::Neighbour { dr, dc } => Part::Neighbour { dr, dc: -dc },
                    s => s,
                };
                let j = layout
                    .index_of(FeatureDesc {
                        filter: perm[d.filter],
                        part,
                        ..d
                    })
                    .unwrap();
                assert!(
                    close(va, rb[j], 1e-5, 1e-3),
                    "({r},{c}) {d}: {va} vs {}",
                    rb[j]
                );
            }
        }
    }
}

// ---- depth ----

#[test]
fn depth_group_leaves_image_features_untouched() {
    let (w, h) = (60u32, 45u32);
    let rgb = random_rgb(60, 45, 51);
    let depth = random_depth(60, 45, 52);
    let img = ImageRef::rgb8(w, h, &rgb);
    let a = extract_features(cfg(9), img, None).unwrap();
    let b = extract_features(cfg(9), img, Some(DepthRef::new(w, h, &depth))).unwrap();
    assert_eq!(b.dim(), 918);
    for i in 0..a.len() {
        assert_eq!(a.row(i).unwrap(), &b.row(i).unwrap()[..459]);
    }
}

/// Constant depth with holes: energies are normalised by the valid area, so
/// every patch with enough depth reads the hole-free values, and a patch
/// deep inside a hole reads no depth at all.
#[test]
fn missing_depth_is_normalised_away_or_zero() {
    let (w, h, p) = (90usize, 90usize, 9u32);
    let z = 1.5f32;
    let mut r = rng(61);
    let mut depth: Vec<f32> = (0..w * h)
        .map(|_| if r.gen_bool(0.3) { f32::NAN } else { z })
        .collect();
    // A hole over patches (4..7, 4..7) plus a 2-pixel margin.
    for y in 34..65 {
        for x in 34..65 {
            depth[y * w + x] = f32::NAN;
        }
    }
    let g = random_gray(w, h, 62);
    let f = extract_features(
        cfg(p),
        ImageRef::gray8(w as u32, h as u32, &g),
        Some(DepthRef::new(w as u32, h as u32, &depth)),
    )
    .unwrap();
    let n = (p * p) as f64;
    let d_avg = (16.0 * z as f64).powi(2) * n;
    let inv_avg = (16.0 / z as f64).powi(2) * n;
    let (mut full, mut empty) = (0, 0);
    for i in 0..f.len() {
        let row = &f.row(i).unwrap()[CHANNEL_DIM..];
        for s in 0..3 {
            let e = &row[s * 17..(s + 1) * 17];
            if e[0] == 0.0 {
                // No depth evidence: every masked slot is 0.
                assert!(
                    e.iter().enumerate().all(|(f, v)| f == 9 || *v == 0.0),
                    "{i} s{s}"
                );
                empty += 1;
                continue;
            }
            full += 1;
            assert!(
                close(e[0], d_avg, 1e-5, 0.0),
                "patch {i} scale {s}: {}",
                e[0]
            );
            assert!(
                close(e[10], inv_avg, 1e-5, 0.0),
                "patch {i} scale {s}: {}",
                e[10]
            );
            for f in (1..9).chain(11..17) {
                assert!(
                    e[f].abs() < 1e-6 * d_avg,
                    "patch {i} scale {s} slot {f}: {}",
                    e[f]
                );
            }
        }
    }
    assert!(full > 0 && empty > 0, "{full} with depth, {empty} without");
    // Inside the hole, even the validity average is 0 at the base scale.
    let inside = f.patch(5, 5).unwrap();
    assert_eq!(inside[CHANNEL_DIM + 9], 0.0);
    assert!(f.patch(0, 0).unwrap()[CHANNEL_DIM + 9] > 0.0);
}

// ---- errors ----

#[test]
fn errors_name_the_input_and_the_expectation() {
    let msg = |e: VisionError| e.to_string();
    let mut ex = FeatureExtractor::new(cfg(10)).unwrap();
    let e = ex.extract(ImageRef::rgb8(0, 10, &[])).unwrap_err();
    assert!(matches!(e, VisionError::ZeroSize { .. }));
    assert!(msg(e).contains("image has size 0x10"));

    let e = ex.extract(ImageRef::rgb8(60, 45, &[0; 10])).unwrap_err();
    assert!(msg(e).contains("image buffer has 10 elements, expected 8100"));

    let e = ex
        .extract(ImageRef::gray8(49, 60, &[0; 49 * 60]))
        .unwrap_err();
    assert!(matches!(e, VisionError::ImageTooSmall { .. }));
    assert!(msg(e).contains("image is 49x60 pixels, too small for 10x10 patches"));

    let rgb = random_rgb(60, 50, 1);
    let img = ImageRef::rgb8(60, 50, &rgb);
    let d = vec![1.0f32; 59 * 50];
    let e = ex
        .extract_with_depth(img, DepthRef::new(59, 50, &d))
        .unwrap_err();
    assert!(msg(e).contains("depth image is 59x50 pixels, expected the colour image's size 60x50"));

    let e = ex
        .extract_with_depth(img, DepthRef::new(60, 50, &d))
        .unwrap_err();
    assert!(msg(e).contains("depth image buffer has 2950 elements, expected 3000"));

    for bad in [f32::NAN, 0.0, -2.0, f32::INFINITY] {
        let d = vec![bad; 60 * 50];
        let e = ex
            .extract_with_depth(img, DepthRef::new(60, 50, &d))
            .unwrap_err();
        assert!(matches!(e, VisionError::NoValidDepth { .. }), "{bad}");
        assert!(msg(e).contains("has no valid sample"));
    }

    let e = FeatureExtractor::new(cfg(0)).err().unwrap();
    assert!(msg(e).contains("patch size is 0x0 pixels, expected both dimensions > 0"));
    assert!(FeatureExtractor::new(cfg(11))
        .unwrap()
        .extract(img)
        .is_err());
}

// ---- layout ----

#[test]
fn layout_dims_and_descriptions() {
    let l = FeatureLayout::new(10, 10, false);
    let ld = FeatureLayout::new(10, 10, true);
    assert_eq!((l.dim(), ld.dim()), (459, 918));
    for i in 0..918 {
        let d = ld.describe(i).unwrap();
        assert_eq!(ld.index_of(d), Some(i));
        if i < 459 {
            assert_eq!(l.describe(i), Some(d));
        }
    }
    assert_eq!(l.describe(459), None);
    assert_eq!(ld.describe(918), None);
    let show = |i| ld.describe(i).unwrap().to_string();
    assert_eq!(show(0), "image/Y*L3L3/scale 1/1");
    assert_eq!(show(17 + 11), "image/Y*NB0/scale 1/3");
    assert_eq!(show(34 + 10), "image/Cr*L3L3/scale 1/9");
    assert_eq!(show(51), "image/Y*L3L3/neighbour(-2,-2)");
    assert_eq!(show(51 + 12 * 17 + 12), "image/Y*NB30/neighbour(+0,+1)");
    assert_eq!(show(458), "image/Y*NB150/neighbour(+2,+2)");
    assert_eq!(show(459 + 9), "depth/V*L3L3/scale 1/1");
    assert_eq!(show(459 + 10), "depth/1/D*L3L3/scale 1/1");
    assert_eq!(NEIGHBOUR_OFFSETS[11], (0, -1));
    let depth_col = FeatureDesc {
        channel: Channel::Depth,
        filter: 0,
        part: Part::Scale(0),
    };
    assert_eq!(l.index_of(depth_col), None);
    assert_eq!(ld.index_of(depth_col), Some(459));
}

#[test]
fn layout_id_and_hash_are_stable() {
    // Changing these strings means model files from before no longer load:
    // bump LAYOUT_VERSION with any change to the feature definition.
    let l = FeatureLayout::new(10, 10, false);
    assert_eq!(
        l.id(),
        "stair.vision.patch-features/v1;ycbcr=bt601-studio;\
         filters=Y:laws3x3*9,Cb:L3L3,Cr:L3L3,Y:nb5x5*6(0..150);energy=sum-sq;pad=symmetric;\
         scales=1,1/3,1/9(box-mean,centred-superpatch);window=5x5(mirrored);\
         patch=10x10;depth=none;dim=459"
    );
    assert_eq!(l.hash(), HASH_10X10);
    assert_ne!(l.hash(), FeatureLayout::new(10, 10, true).hash());
    assert_ne!(l.hash(), FeatureLayout::new(10, 9, false).hash());
}

// 64-bit FNV-1a of the id above (cross-checked with an independent implementation).
const HASH_10X10: &str = "b851b5e86305b2fe";

#[test]
fn layout_serde_roundtrip_and_refusals() {
    let l = FeatureLayout::new(8, 6, true);
    let json = serde_json::to_string(&l).unwrap();
    let back: FeatureLayout = serde_json::from_str(&json).unwrap();
    assert_eq!(back, l);

    // Parameters edited without the id: refused.
    let edited = json.replace("\"patch_width\":8", "\"patch_width\":9");
    assert_ne!(edited, json);
    let e = serde_json::from_str::<FeatureLayout>(&edited).unwrap_err();
    assert!(e.to_string().contains("inconsistent: its id"), "{e}");

    // Another version: refused with the reason.
    let v2 = json.replace("\"version\":1", "\"version\":2");
    let e = serde_json::from_str::<FeatureLayout>(&v2).unwrap_err();
    assert!(
        e.to_string().contains("layout version 2 is not supported"),
        "{e}"
    );

    // A model trained on another layout.
    let e = l
        .check_matches(&FeatureLayout::new(8, 6, false))
        .unwrap_err();
    assert!(matches!(e, LayoutError::Mismatch { .. }));
    assert!(e.to_string().contains("patch=8x6;depth=none"), "{e}");
    assert!(l.check_matches(&back).is_ok());
}

//! What the features are computed from: the stereo depth group (918 per
//! patch, Sec. 3.3) and grey images (Sec. 6.3's dishwasher model).

use detector::{patch_features, Inputs};
use synth::{generate, training_classes, Parameters};
use vision::{FeatureExtractor, DEPTH_DIM, IMAGE_DIM};

fn extractor() -> FeatureExtractor {
    FeatureExtractor::new(detector::DEFAULT_PATCH).unwrap()
}

fn tiny_set(dir: &std::path::Path, count: usize, seed: u64) -> synth::Manifest {
    let params = Parameters {
        count,
        seed,
        width: 96,
        height: 72,
        classes: training_classes(),
        scene: None,
        robot: None,
    };
    generate(dir, &params, |_| {}).unwrap()
}

/// The training rows of `manifest` as `inputs` asks, and Eq. 2 fitted on
/// them with `cfg`.
fn fit(
    dir: &std::path::Path,
    manifest: &synth::Manifest,
    inputs: Inputs,
    cfg: &learn::TrainConfig,
) -> (detector::TrainingRows, learn::ModelSet) {
    let rows = detector::training_rows(
        dir,
        &manifest.images,
        detector::DEFAULT_PATCH,
        inputs,
        3,
        0,
        |_| {},
    )
    .unwrap();
    let x = learn::Features::new(&rows.features, rows.labels.len(), rows.dims).unwrap();
    let data = learn::TrainingData {
        features: x,
        labels: &rows.labels,
        angles: Some(&rows.angles),
        classes: None,
    };
    let ex = extractor();
    let layout = inputs.model_layout(&ex);
    let models = learn::train(&data, layout, &manifest.hash, cfg).unwrap();
    (rows, models)
}

fn textured_image(w: u32, h: u32) -> image::RgbImage {
    image::RgbImage::from_fn(w, h, |x, y| {
        let v = ((x * 37 + y * 91) % 251) as u8;
        image::Rgb([v, v.wrapping_mul(3), 255 - v])
    })
}

#[test]
fn without_a_measurement_the_depth_group_is_zero_and_the_image_group_unchanged() {
    let img = textured_image(60, 50);
    let mut ex = extractor();
    let (grid, plain) = patch_features(&mut ex, &img, None, Inputs::default()).unwrap();
    assert_eq!(plain.len(), grid.len() * IMAGE_DIM);
    let with_depth = Inputs {
        depth: true,
        grayscale: false,
    };
    let holes = vec![f32::NAN; 60 * 50];
    for depth in [None, Some(holes.as_slice())] {
        let (g, f) = patch_features(&mut ex, &img, depth, with_depth).unwrap();
        assert_eq!(g, grid);
        assert_eq!(f.len(), grid.len() * DEPTH_DIM);
        for (row, image_row) in f.chunks(DEPTH_DIM).zip(plain.chunks(IMAGE_DIM)) {
            assert_eq!(&row[..IMAGE_DIM], image_row);
            assert!(row[IMAGE_DIM..].iter().all(|&v| v == 0.0));
        }
    }
}

/// The zeros stand for "no depth evidence", as the extractor describes a
/// patch far from every valid sample of a real measurement.
#[test]
fn zeros_are_what_a_patch_far_from_any_valid_depth_gets() {
    let (w, h) = (180, 150);
    let img = textured_image(w, h);
    // Valid (and varied) depth only in the top-left 20 x 20 pixels.
    let depth: Vec<f32> = (0..w * h)
        .map(|i| {
            let (x, y) = (i % w, i / w);
            if x < 20 && y < 20 {
                0.5 + 0.01 * ((x * 7 + y * 3) % 11) as f32
            } else {
                f32::NAN
            }
        })
        .collect();
    let inputs = Inputs {
        depth: true,
        grayscale: false,
    };
    let (grid, f) = patch_features(&mut extractor(), &img, Some(&depth), inputs).unwrap();
    let depth_group = |r: u32, c: u32| {
        let i = grid.index(r, c);
        &f[i * DEPTH_DIM + IMAGE_DIM..(i + 1) * DEPTH_DIM]
    };
    assert!(
        depth_group(0, 0).iter().any(|&v| v != 0.0),
        "the corner has depth evidence"
    );
    let far = depth_group(grid.rows - 1, grid.cols - 1);
    assert!(far.iter().all(|&v| v == 0.0), "{far:?}");
}

#[test]
fn a_grey_image_keeps_its_luma_and_loses_its_colour() {
    let img = textured_image(60, 50);
    let gray = detector::to_gray(&img);
    for (c, g) in img.pixels().zip(gray.pixels()) {
        let [r, gr, b] = c.0.map(f64::from);
        let y = 0.299 * r + 0.587 * gr + 0.114 * b;
        assert!((f64::from(g.0[0]) - y).abs() <= 0.5 + 1e-9);
        assert!(g.0[0] == g.0[1] && g.0[1] == g.0[2]);
    }
    let grey = Inputs {
        depth: false,
        grayscale: true,
    };
    let mut ex = extractor();
    let (_, from_colour) = patch_features(&mut ex, &img, None, grey).unwrap();
    let (_, from_grey) = patch_features(&mut ex, &gray, None, Inputs::default()).unwrap();
    assert_eq!(from_colour, from_grey);
    let (_, coloured) = patch_features(&mut ex, &img, None, Inputs::default()).unwrap();
    assert_ne!(from_colour, coloured);
}

/// A model fitted with the depth group reads the stereo images of its
/// dataset when scored and the depth it is given when detecting; a set
/// whose stereo image is missing is an error naming the file.
#[test]
fn a_depth_model_reads_the_stereo_images_and_says_which_one_is_missing() {
    let dir = tempfile::tempdir().unwrap();
    let mut manifest = tiny_set(dir.path(), 6, 5);
    // Stand-in stereo measurements: the exact depth with holes on every
    // third row, as `sim::dataset` writes a stereo camera's.
    for r in &mut manifest.images {
        let (w, h, mut d) = detector::read_depth_png(&dir.path().join(&r.depth)).unwrap();
        for (i, z) in d.iter_mut().enumerate() {
            if (i / w as usize).is_multiple_of(3) {
                *z = f32::NAN;
            }
        }
        let name = r.depth.replace(".depth.png", ".stereo.png");
        render::DepthImage::from_metres(w, h, d)
            .unwrap()
            .save_png_mm(&dir.path().join(&name))
            .unwrap();
        r.stereo_depth = Some(name);
    }
    let inputs = Inputs {
        depth: true,
        grayscale: false,
    };
    let (rows, models) = fit(dir.path(), &manifest, inputs, &Default::default());
    assert_eq!(rows.dims, DEPTH_DIM);
    assert!(
        rows.features
            .chunks(DEPTH_DIM)
            .any(|r| r[IMAGE_DIM..].iter().any(|&v| v != 0.0)),
        "the stereo images were read"
    );
    let ex = extractor();
    assert_eq!(Inputs::of(&models), inputs);

    // The file round trip: `load_models` takes either layout.
    let path = dir.path().join("model.json");
    models.save(&path).unwrap();
    let back = detector::load_models(&path, &ex).unwrap();
    assert_eq!(back, models);
    let err = learn::ModelSet::load(&path, &detector::model_layout(&ex)).unwrap_err();
    assert!(err.to_string().contains("layout.id"), "{err}");

    let scores = detector::score(
        dir.path(),
        &manifest.images,
        detector::DEFAULT_PATCH,
        &models,
        false,
    )
    .unwrap();
    let m = detector::metrics(&scores.probability, &scores.labels, None).unwrap();
    assert!(m.roc_auc > 0.8, "{m:?}");

    let r = &manifest.images[0];
    let img = image::open(dir.path().join(&r.image)).unwrap().to_rgb8();
    let (_, _, depth) =
        detector::read_depth_png(&dir.path().join(r.stereo_depth.as_ref().unwrap())).unwrap();
    let mut ex = extractor();
    let seen =
        detector::detect_with_depth(&mut ex, &models, None, &img, Some(&depth), 0.1).unwrap();
    let blind = detector::detect(&mut ex, &models, None, &img, 0.1).unwrap();
    assert_ne!(seen.map, blind.map, "the depth changes the map");
    // Scoring read that same stereo image: Eq. 2 on its features is the
    // first image's scores.
    let (grid, f) = patch_features(&mut ex, &img, Some(&depth), inputs).unwrap();
    let x = learn::Features::new(&f, grid.len(), DEPTH_DIM).unwrap();
    let eq2 = models
        .general
        .predict_map(x, grid.rows as usize, grid.cols as usize)
        .unwrap();
    assert_eq!(eq2, scores.probability[..grid.len()]);

    let gone = dir.path().join(r.stereo_depth.as_ref().unwrap());
    std::fs::remove_file(&gone).unwrap();
    let err = detector::score(
        dir.path(),
        &manifest.images,
        detector::DEFAULT_PATCH,
        &models,
        false,
    )
    .unwrap_err();
    assert!(
        err.to_string().contains(&gone.display().to_string()),
        "{err}"
    );
}

/// A model trained on grey images (Sec. 6.3) says so in its file, and the
/// detector makes its images grey for it; a colour model's file has no
/// such key, so the models written before it read and write the same.
#[test]
fn a_grey_model_sees_a_colour_image_as_its_grey_version() {
    let dir = tempfile::tempdir().unwrap();
    let manifest = tiny_set(dir.path(), 4, 8);
    let grey = Inputs {
        depth: false,
        grayscale: true,
    };
    let mut cfg = learn::TrainConfig::default();
    cfg.params.grayscale = true;
    let (_, models) = fit(dir.path(), &manifest, grey, &cfg);
    let mut ex = extractor();
    assert_eq!(Inputs::of(&models), grey);
    let path = dir.path().join("grey.json");
    models.save(&path).unwrap();
    assert!(std::fs::read_to_string(&path)
        .unwrap()
        .contains("\"grayscale\": true"));
    assert_eq!(detector::load_models(&path, &ex).unwrap(), models);
    let mut colour = models.clone();
    colour.training.grayscale = false;
    colour.save(&path).unwrap();
    assert!(!std::fs::read_to_string(&path)
        .unwrap()
        .contains("grayscale"));

    let img = image::open(dir.path().join(&manifest.images[0].image))
        .unwrap()
        .to_rgb8();
    let seen = detector::detect(&mut ex, &models, None, &img, 0.1).unwrap();
    let of_grey = detector::detect(&mut ex, &colour, None, &detector::to_gray(&img), 0.1).unwrap();
    let of_colour = detector::detect(&mut ex, &colour, None, &img, 0.1).unwrap();
    assert_eq!(seen.map, of_grey.map);
    assert_ne!(seen.map, of_colour.map);
}

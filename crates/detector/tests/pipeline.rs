//! Labels from synthetic datasets, and the train/score loop on a tiny one.

use synth::{generate, training_classes, Label, Parameters};

fn label(ends: [[f64; 2]; 2], visible: bool) -> Label {
    Label {
        u: (ends[0][0] + ends[1][0]) / 2.0,
        v: (ends[0][1] + ends[1][1]) / 2.0,
        ends,
        depth: 0.5,
        visible,
        angle: 0.25,
        angle_reliable: true,
        base: [0.0; 3],
    }
}

#[test]
fn a_visible_segment_marks_the_patches_it_crosses_and_an_occluded_one_none() {
    let grid = vision::PatchGrid::new(100, 60, 10, 10).unwrap();
    let mut record: synth::ImageRecord = serde_json::from_value(serde_json::json!({
        "index": 0, "seed": 0, "class": "pencil", "width": 100, "height": 60,
        "image": "", "depth": "", "ids": "", "camera": null, "labels": []
    }))
    .unwrap();
    record.labels = vec![
        label([[12.0, 15.0], [38.0, 15.0]], true),
        label([[70.0, 45.0], [70.0, 45.0]], false),
    ];
    let (pos, angle) = detector::patch_labels(&record, &grid);
    let positive: Vec<usize> = (0..pos.len()).filter(|&i| pos[i]).collect();
    assert_eq!(
        positive,
        vec![grid.index(1, 1), grid.index(1, 2), grid.index(1, 3)]
    );
    assert!(positive.iter().all(|&i| angle[i] == 0.25));
    assert!(angle.iter().enumerate().all(|(i, a)| pos[i] || a.is_nan()));
}

#[test]
fn a_model_trained_on_a_tiny_dataset_scores_every_patch() {
    let dir = tempfile::tempdir().unwrap();
    let params = Parameters {
        count: 8,
        seed: 3,
        width: 96,
        height: 72,
        classes: training_classes(),
        scene: None,
        robot: None,
    };
    let manifest = generate(dir.path(), &params, |_| {}).unwrap();
    let rows = detector::training_rows(
        dir.path(),
        &manifest.images,
        detector::DEFAULT_PATCH,
        detector::Inputs::default(),
        3,
        0,
        |_| {},
    )
    .unwrap();
    assert!(rows.labels.iter().any(|&l| l) && rows.labels.iter().any(|&l| !l));
    assert_eq!(rows.features.len(), rows.labels.len() * rows.dims);
    assert_eq!(rows.dims, 459);
    let x = learn::Features::new(&rows.features, rows.labels.len(), rows.dims).unwrap();
    let data = learn::TrainingData {
        features: x,
        labels: &rows.labels,
        angles: Some(&rows.angles),
        classes: None,
    };
    let ex = vision::FeatureExtractor::new(detector::DEFAULT_PATCH).unwrap();
    let models = learn::train(
        &data,
        detector::model_layout(&ex),
        &manifest.hash,
        &Default::default(),
    )
    .unwrap();
    let scores = detector::score(
        dir.path(),
        &manifest.images,
        detector::DEFAULT_PATCH,
        &models,
        false,
    )
    .unwrap();
    assert_eq!(
        scores.probability.len(),
        8 * 9 * 7,
        "every patch of every image"
    );
    let m = detector::metrics(&scores.probability, &scores.labels, None).unwrap();
    // On its own training images the model separates the classes well.
    assert!(m.roc_auc > 0.8, "{m:?}");

    // Detection on one image: a map over the grid, candidates best first.
    let img = image::open(dir.path().join(&manifest.images[0].image))
        .unwrap()
        .to_rgb8();
    let mut ex = vision::FeatureExtractor::new(detector::DEFAULT_PATCH).unwrap();
    let d = detector::detect(&mut ex, &models, None, &img, 0.1).unwrap();
    assert_eq!(d.map.len(), 9 * 7);
    assert!(d
        .candidates
        .windows(2)
        .all(|w| w[0].probability >= w[1].probability));
    assert!(d
        .candidates
        .iter()
        .all(|c| c.probability > 0.1 && c.u < 96.0 && c.v < 72.0));
    let heat = detector::heat_map(&img, &d, 3);
    assert_eq!(heat.dimensions(), img.dimensions());

    // The context stage, fitted on Eq. 2's maps of the same images, reads
    // each image's whole map: scoring and detection go through it.
    let maps = detector::context_images(
        dir.path(),
        &manifest.images,
        detector::DEFAULT_PATCH,
        &models,
        false,
        |_| {},
    )
    .unwrap();
    assert_eq!(maps.len(), 8, "one map per image, in image order");
    for (m, record) in maps.iter().zip(&manifest.images) {
        assert_eq!(m.class, record.class);
        assert_eq!((m.general.rows, m.general.cols), (7, 9));
        assert_eq!(m.general.probability.len(), 63);
        assert!(m.class_model.is_none(), "the model has no class models");
    }
    let first_stage: Vec<f64> = maps
        .iter()
        .flat_map(|m| m.general.probability.clone())
        .collect();
    assert_eq!(first_stage, scores.probability, "the maps are Eq. 2's");
    let images: Vec<learn::ContextImage> = maps.into_iter().map(|m| m.general).collect();
    let params = learn::ContextParams {
        radius: 2,
        ..Default::default()
    };
    let mut staged = models.clone();
    staged.general.context = Some(learn::fit_context(&images, &params, 0, 1).unwrap());
    let rescored = detector::score(
        dir.path(),
        &manifest.images,
        detector::DEFAULT_PATCH,
        &staged,
        false,
    )
    .unwrap();
    assert_eq!(rescored.probability.len(), scores.probability.len());
    assert_ne!(rescored.probability, scores.probability);
    let m2 = detector::metrics(&rescored.probability, &rescored.labels, None).unwrap();
    assert!(m2.roc_auc > 0.8, "{m2:?}");
    let d2 = detector::detect(&mut ex, &staged, None, &img, 0.1).unwrap();
    assert_ne!(d2.map, d.map);
}

/// `stair train --data A --data B`: the sets read as one, each image found
/// from the working directory and numbered after the previous set's; one
/// set alone keeps its hash, so a model trained on it is as before.
#[test]
fn several_datasets_read_as_one() {
    let (a, b) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    let params = |count, seed| Parameters {
        count,
        seed,
        width: 96,
        height: 72,
        classes: training_classes(),
        scene: None,
        robot: None,
    };
    let ma = generate(a.path(), &params(3, 1), |_| {}).unwrap();
    let mb = generate(b.path(), &params(2, 2), |_| {}).unwrap();
    let dirs = [a.path().to_path_buf(), b.path().to_path_buf()];
    let one = detector::read_datasets(&dirs[..1]).unwrap();
    assert_eq!(one.hash, ma.hash);
    let both = detector::read_datasets(&dirs).unwrap();
    assert_eq!(both.hash, format!("{}+{}", ma.hash, mb.hash));
    let indices: Vec<usize> = both.images.iter().map(|r| r.index).collect();
    assert_eq!(indices, vec![0, 1, 2, 3, 4]);
    for (r, original) in both.images.iter().zip(ma.images.iter().chain(&mb.images)) {
        assert!(std::path::Path::new(&r.image).is_file(), "{}", r.image);
        assert!(r.image.ends_with(&original.image));
        assert_eq!(r.labels, original.labels);
    }
    // Features read from the merged records are the sets' own.
    let rows = detector::training_rows(
        std::path::Path::new(""),
        &both.images[3..],
        detector::DEFAULT_PATCH,
        detector::Inputs::default(),
        3,
        0,
        |_| {},
    )
    .unwrap();
    assert!(!rows.labels.is_empty());
    let err = detector::read_datasets(&[]).unwrap_err();
    assert!(err.to_string().contains("no dataset directory"), "{err}");
    let missing = [a.path().join("nothing-here")];
    assert!(detector::read_datasets(&missing).is_err());
}

//! Model sets: training with class filters, selection by class, model files
//! (round trip, validation errors, atomic save) and determinism.

mod common;

use std::path::Path;

use common::{class_set, ClassSet};
use learn::{
    smooth_probability_map, train, FeatureLayout, Features, GridSigma, LearnError, ModelChoice,
    ModelFileErrorKind, ModelSet, TrainConfig, TrainingData, TrainingParams,
};
use serde_json::Value;

fn layout(d: usize) -> FeatureLayout {
    FeatureLayout::new("test-layout-v1", d)
}

fn data(s: &ClassSet) -> TrainingData<'_> {
    TrainingData {
        features: Features::new(&s.x, s.labels.len(), s.d).unwrap(),
        labels: &s.labels,
        angles: Some(&s.angles),
        classes: Some(&s.classes),
    }
}

fn config(seed: u64, per_class: bool, filter: Option<&[&str]>) -> TrainConfig {
    TrainConfig {
        params: TrainingParams {
            seed,
            per_class,
            class_filter: filter.map(|f| f.iter().map(|s| s.to_string()).collect()),
            negatives_per_positive: Some(1.5),
            ..TrainingParams::default()
        },
        sigma_patches: 1.5,
        threads: 2,
    }
}

fn trained(per_class: bool) -> (ClassSet, ModelSet) {
    let s = class_set(600, 5, 1);
    let m = train(
        &data(&s),
        layout(5),
        "sha256:abc",
        &config(3, per_class, None),
    )
    .unwrap();
    (s, m)
}

#[test]
fn file_round_trip_gives_bit_identical_predictions() {
    let (s, m) = trained(true);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("model.json");
    m.save(&path).unwrap();
    let back = ModelSet::load(&path, &layout(5)).unwrap();
    assert_eq!(back, m);
    assert_eq!(back.manifest_hash, "sha256:abc");
    assert_eq!(back.sigma_patches, 1.5);
    assert_eq!(back.training.seed, 3);
    let f = Features::new(&s.x, s.labels.len(), s.d).unwrap();
    for class in [None, Some("mug"), Some("book"), Some("pencil")] {
        let a = m.select(class).model.predict_proba(f).unwrap();
        let b = back.select(class).model.predict_proba(f).unwrap();
        assert!(a.iter().zip(&b).all(|(x, y)| x.to_bits() == y.to_bits()));
        let a = m.select(class).model.predict_angles(f).unwrap();
        let b = back.select(class).model.predict_angles(f).unwrap();
        assert!(a.iter().zip(&b).all(|(x, y)| x.to_bits() == y.to_bits()));
    }
    // Saving what was loaded reproduces the file byte for byte.
    let again = dir.path().join("again.json");
    back.save(&again).unwrap();
    assert_eq!(
        std::fs::read(&path).unwrap(),
        std::fs::read(&again).unwrap()
    );
}

#[test]
fn same_seed_and_data_give_identical_files_different_seed_does_not() {
    let s = class_set(600, 5, 1);
    let json = |seed: u64, threads: usize| {
        let mut cfg = config(seed, true, None);
        cfg.threads = threads;
        let m = train(&data(&s), layout(5), "h", &cfg).unwrap();
        m.to_json_string(Path::new("mem")).unwrap()
    };
    let a = json(3, 1);
    assert_eq!(a, json(3, 1));
    assert_eq!(a, json(3, 2));
    assert_ne!(a, json(4, 2), "the seed drives negative sampling");
}

/// Loads `doc` (after `edit`) and returns the error kind.
fn load_edited(m: &ModelSet, edit: impl FnOnce(&mut Value), expected: &FeatureLayout) -> String {
    let mut doc: Value = serde_json::from_str(&m.to_json_string(Path::new("x")).unwrap()).unwrap();
    edit(&mut doc);
    let text = serde_json::to_string_pretty(&doc).unwrap();
    let err =
        ModelSet::from_json_str(&text, Path::new("/models/grasp.json"), expected).unwrap_err();
    let msg = err.to_string();
    assert!(msg.starts_with("model file /models/grasp.json: "), "{msg}");
    msg
}

/// A caller that computes two layouts (image features, or with the depth
/// group) loads a model of either, and one of neither names both.
#[test]
fn a_model_of_any_accepted_layout_loads_and_one_of_none_names_them_all() {
    let (_, m) = trained(true);
    let text = m.to_json_string(Path::new("x")).unwrap();
    let other = FeatureLayout::new("with-depth", 10);
    let path = Path::new("/models/grasp.json");
    for accepted in [[layout(5), other.clone()], [other.clone(), layout(5)]] {
        let back = ModelSet::from_json_str_any(&text, path, &accepted).unwrap();
        assert_eq!(back, m);
    }
    let err = ModelSet::from_json_str_any(&text, path, &[other, FeatureLayout::new("b", 5)])
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("found \"test-layout-v1\", expected \"with-depth\" or \"b\""),
        "{err}"
    );
    let err = ModelSet::from_json_str_any(&text, path, &[FeatureLayout::new("test-layout-v1", 6)])
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("key `layout.dims`: found 5, expected 6"),
        "{err}"
    );
}

#[test]
fn version_layout_nan_and_length_errors_name_file_key_and_expectation() {
    let (_, m) = trained(true);
    let l = layout(5);

    let msg = load_edited(&m, |d| d["format_version"] = 3.into(), &l);
    assert!(
        msg.contains("key `format_version`: found 3, expected 1 to 2"),
        "{msg}"
    );
    let msg = load_edited(
        &m,
        |d| {
            d.as_object_mut().unwrap().remove("format_version");
        },
        &l,
    );
    assert!(msg.contains("key `format_version`: missing"), "{msg}");

    let msg = load_edited(&m, |_| {}, &FeatureLayout::new("saxena-918-depth", 5));
    assert!(
        msg.contains("key `layout.id`: found \"test-layout-v1\", expected \"saxena-918-depth\""),
        "{msg}"
    );
    let msg = load_edited(&m, |_| {}, &layout(459));
    assert!(
        msg.contains("key `layout.dims`: found 5, expected 459"),
        "{msg}"
    );

    // JSON has no NaN: a NaN written by some other tool shows up as null.
    let msg = load_edited(
        &m,
        |d| d["general"]["logistic"]["weights"][3] = Value::Null,
        &l,
    );
    assert!(msg.contains("key `general.logistic.weights[3]`"), "{msg}");
    assert!(msg.contains("null"), "{msg}");

    let msg = load_edited(
        &m,
        |d| {
            d["general"]["standardization"]["mean"]
                .as_array_mut()
                .unwrap()
                .pop();
        },
        &l,
    );
    assert!(
        msg.contains("key `general.standardization.mean`: found 4 entries, expected 5 entries"),
        "{msg}"
    );

    let msg = load_edited(
        &m,
        |d| {
            d["per_class"]["mug"]["orientation"]["weights_sin"]
                .as_array_mut()
                .unwrap()
                .push(1.0.into());
        },
        &l,
    );
    assert!(
        msg.contains("key `per_class.mug.orientation.weights_sin`: found 6 entries"),
        "{msg}"
    );

    let msg = load_edited(
        &m,
        |d| d["general"]["standardization"]["std"][1] = (-1.0).into(),
        &l,
    );
    assert!(
        msg.contains("key `general.standardization.std[1]`"),
        "{msg}"
    );

    let msg = load_edited(&m, |d| d["general"]["logistic"]["weightz"] = 1.into(), &l);
    assert!(msg.contains("weightz"), "{msg}");

    let err = ModelSet::from_json_str("{ not json", Path::new("f.json"), &l).unwrap_err();
    assert!(matches!(err.kind, ModelFileErrorKind::Json(_)));
    let err = ModelSet::load("/nonexistent/dir/model.json", &l).unwrap_err();
    assert!(matches!(err.kind, ModelFileErrorKind::Read(_)));
    assert!(err.to_string().contains("/nonexistent/dir/model.json"));
}

#[test]
fn save_is_atomic_and_refuses_invalid_models() {
    let (_, m) = trained(false);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("model.json");
    m.save(&path).unwrap();
    let before = std::fs::read(&path).unwrap();

    // A NaN weight would be written as null and never load back: refused,
    // and the existing file is untouched.
    let mut bad = m.clone();
    bad.general.logistic.weights[2] = f64::NAN;
    let err = bad.save(&path).unwrap_err();
    assert!(
        err.to_string()
            .contains("key `general.logistic.weights[2]`: found NaN, expected a finite number"),
        "{err}"
    );
    assert_eq!(std::fs::read(&path).unwrap(), before);

    // Overwriting with a valid model replaces it; no temporary file is left.
    let mut other = m.clone();
    other.manifest_hash = "other".into();
    other.save(&path).unwrap();
    assert_eq!(
        ModelSet::load(&path, &layout(5)).unwrap().manifest_hash,
        "other"
    );
    let names: Vec<String> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(names, vec!["model.json".to_string()]);

    // A directory that does not exist: a write error naming the file.
    let err = m.save(dir.path().join("missing/model.json")).unwrap_err();
    assert!(matches!(err.kind, ModelFileErrorKind::Write(_)));
    assert!(err.to_string().contains("missing/model.json"));
}

#[test]
fn class_specific_selection_falls_back_to_general() {
    let (s, m) = trained(true);
    assert_eq!(
        m.per_class.keys().collect::<Vec<_>>(),
        vec!["book", "mug", "pencil"]
    );
    assert_eq!(m.general.classes, vec!["book", "mug", "pencil"]);
    assert_eq!(m.per_class["mug"].classes, vec!["mug"]);
    assert_eq!(m.select(None).choice, ModelChoice::General);
    assert_eq!(
        m.select(Some("mug")).choice,
        ModelChoice::Class("mug".into())
    );
    let sel = m.select(Some("stapler"));
    assert_eq!(
        sel.choice,
        ModelChoice::Fallback {
            requested: "stapler".into()
        }
    );
    assert!(std::ptr::eq(sel.model, &m.general));
    assert!(std::ptr::eq(
        m.select(Some("mug")).model,
        &m.per_class["mug"]
    ));

    // Each class model is better on its own class than the general one (the
    // classes use different features, Sec. 6.4's point).
    let n = s.labels.len();
    for (c, name) in common::CLASSES.iter().enumerate() {
        let rows: Vec<usize> = (0..n).filter(|&i| s.classes[i] == *name).collect();
        let x: Vec<f64> = rows
            .iter()
            .flat_map(|&r| s.x[r * s.d..(r + 1) * s.d].to_vec())
            .collect();
        let y: Vec<bool> = rows.iter().map(|&r| s.labels[r]).collect();
        let f = Features::new(&x, rows.len(), s.d).unwrap();
        let spec = learn::roc_auc(&m.per_class[*name].predict_proba(f).unwrap(), &y).unwrap();
        let gen = learn::roc_auc(&m.general.predict_proba(f).unwrap(), &y).unwrap();
        assert!(
            spec > gen,
            "class {c} {name}: specific AUC {spec} vs general {gen}"
        );
    }
}

#[test]
fn class_filter_restricts_training_and_errors_are_clear() {
    let s = class_set(400, 5, 2);
    let m = train(
        &data(&s),
        layout(5),
        "h",
        &config(1, true, Some(&["mug", "pencil"])),
    )
    .unwrap();
    assert_eq!(m.general.classes, vec!["mug", "pencil"]);
    assert_eq!(
        m.per_class.keys().collect::<Vec<_>>(),
        vec!["mug", "pencil"]
    );
    assert_eq!(
        m.training.class_filter,
        Some(vec!["mug".to_string(), "pencil".to_string()])
    );

    let err = train(
        &data(&s),
        layout(5),
        "h",
        &config(1, false, Some(&["spoon"])),
    )
    .unwrap_err();
    assert!(
        matches!(err, LearnError::UnknownClass { ref class, .. } if class == "spoon"),
        "{err}"
    );

    let mut no_classes = data(&s);
    no_classes.classes = None;
    let err = train(
        &no_classes,
        layout(5),
        "h",
        &config(1, false, Some(&["mug"])),
    )
    .unwrap_err();
    assert!(matches!(err, LearnError::NoClassLabels));
    // Without classes and without a filter the general model trains.
    let m = train(&no_classes, layout(5), "h", &config(1, false, None)).unwrap();
    assert!(m.general.classes.is_empty() && m.per_class.is_empty());

    // A class with no positives: the error says which model.
    let mut labels = s.labels.clone();
    for (i, l) in labels.iter_mut().enumerate() {
        if s.classes[i] == "book" {
            *l = false;
        }
    }
    let mut d = data(&s);
    d.labels = &labels;
    let err = train(&d, layout(5), "h", &config(1, true, None)).unwrap_err();
    let msg = err.to_string();
    assert!(
        msg.contains("class \"book\"") && msg.contains("all 400 samples are negative"),
        "{msg}"
    );

    // Wrong layout dims and NaN features.
    assert!(matches!(
        train(&data(&s), layout(6), "h", &config(1, false, None)),
        Err(LearnError::Dims {
            expected: 6,
            got: 5
        })
    ));
    let mut x = s.x.clone();
    x[123 * 5 + 4] = f64::NAN;
    let mut d = data(&s);
    d.features = Features::new(&x, s.labels.len(), 5).unwrap();
    let err = train(&d, layout(5), "h", &config(1, false, None)).unwrap_err();
    assert!(
        matches!(
            err,
            LearnError::NonFiniteFeature {
                row: 123,
                col: 4,
                ..
            }
        ),
        "{err}"
    );
}

#[test]
fn probability_map_is_prediction_smoothed_with_the_model_sigma() {
    let (s, m) = trained(true);
    let (rows, cols) = (10, 12);
    let f = Features::new(&s.x[..rows * cols * s.d], rows * cols, s.d).unwrap();
    let (map, choice) = m.probability_map(Some("mug"), f, rows, cols).unwrap();
    assert_eq!(choice, ModelChoice::Class("mug".into()));
    let raw = m.per_class["mug"].predict_proba(f).unwrap();
    let expect = smooth_probability_map(&raw, rows, cols, GridSigma::isotropic(1.5)).unwrap();
    assert_eq!(map, expect);
    assert!(m.probability_map(None, f, rows, cols + 1).is_err());
}

#[test]
fn log_compressed_models_predict_through_the_compression_and_round_trip() {
    let s = class_set(600, 5, 1);
    let mut cfg = config(3, false, None);
    let plain = train(&data(&s), layout(5), "h", &cfg).unwrap();
    assert!(plain.general.standardization.log_scale.is_none());
    cfg.params.log_features = true;
    let m = train(&data(&s), layout(5), "h", &cfg).unwrap();
    let scale = m.general.standardization.log_scale.clone().unwrap();
    assert_eq!(scale.len(), 5);
    // Scales are the stated fraction of each dimension's mean magnitude.
    for (j, &sj) in scale.iter().enumerate() {
        let mean_abs = (0..s.labels.len())
            .map(|i| s.x[i * 5 + j].abs())
            .sum::<f64>()
            / s.labels.len() as f64;
        assert!(
            sj > 0.0 && sj < mean_abs,
            "dimension {j}: {sj} vs {mean_abs}"
        );
    }
    // z goes through c(x) = sign(x) ln(1 + |x|/s) before standardising.
    let st = &m.general.standardization;
    for x in [-3.0f64, -0.01, 0.0, 0.2, 7.5] {
        let c = (x.abs() / scale[1]).ln_1p().copysign(x);
        let want = (c - st.mean[1]) / st.std[1];
        assert!((st.z(1, x) - want).abs() < 1e-12, "x = {x}");
    }
    let f = Features::new(&s.x, s.labels.len(), s.d).unwrap();
    let a = m.general.predict_proba(f).unwrap();
    let b = plain.general.predict_proba(f).unwrap();
    assert!(a.iter().zip(&b).any(|(x, y)| (x - y).abs() > 1e-6));
    assert!(m.general.logistic.raw_coefficients(st).is_none());
    // Round trip, bit for bit.
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("log.json");
    m.save(&path).unwrap();
    let back = ModelSet::load(&path, &layout(5)).unwrap();
    assert_eq!(back, m);
    assert!(back.training.log_features);
    let c = back.general.predict_proba(f).unwrap();
    assert!(a.iter().zip(&c).all(|(x, y)| x.to_bits() == y.to_bits()));
    // A bad scale is named.
    let msg = load_edited(
        &m,
        |d| d["general"]["standardization"]["log_scale"][2] = 0.0.into(),
        &layout(5),
    );
    assert!(
        msg.contains("key `general.standardization.log_scale[2]`: found 0, expected a value > 0"),
        "{msg}"
    );
    let msg = load_edited(
        &m,
        |d| {
            d["general"]["standardization"]["log_scale"]
                .as_array_mut()
                .unwrap()
                .pop();
        },
        &layout(5),
    );
    assert!(
        msg.contains("key `general.standardization.log_scale`: found 4 entries, expected 5"),
        "{msg}"
    );
}

#[test]
fn fitting_more_negatives_per_positive_keeps_the_probabilities_balanced_prior() {
    // Rare positives from a known model: 1:1 and 1:4 samples of the same
    // data must give nearly the same intercept once the sampling ratio is
    // corrected; uncorrected, 1:4 would sit ln 4 = 1.39 lower.
    let (x, y) = common::logistic_data(40_000, &[1.5, -1.0], -3.0, &[0.0, 1.0], &[1.0, 2.0], 9);
    let fit = |ratio: f64| {
        let cfg = TrainConfig {
            params: TrainingParams {
                negatives_per_positive: Some(ratio),
                ..TrainingParams::default()
            },
            sigma_patches: 1.0,
            threads: 1,
        };
        let d = TrainingData {
            features: Features::new(&x, y.len(), 2).unwrap(),
            labels: &y,
            angles: None,
            classes: None,
        };
        train(&d, layout(2), "h", &cfg).unwrap().general
    };
    let (one, four) = (fit(1.0), fit(4.0));
    assert_eq!(four.logistic.fit.negatives, 4 * four.logistic.fit.positives);
    // On the raw features (each fit standardises on its own rows).
    let (b1, w1) = one.logistic.raw_coefficients(&one.standardization).unwrap();
    let (b4, w4) = four
        .logistic
        .raw_coefficients(&four.standardization)
        .unwrap();
    let shift = b4 - b1;
    assert!(shift.abs() < 0.25, "intercepts differ by {shift}");
    // The slopes are the data's, whatever the ratio.
    for j in 0..2 {
        assert!(
            (w1[j] - w4[j]).abs() < 0.15 * w1[j].abs(),
            "weight {j}: {} vs {}",
            w1[j],
            w4[j]
        );
    }
}

/// A context stage fitted on random maps whose positives fire more.
fn context_model(seed: u64) -> learn::ContextModel {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let (rows, cols) = (10, 12);
    let images: Vec<learn::ContextImage> = (0..20)
        .map(|_| {
            let labels: Vec<bool> = (0..rows * cols).map(|_| rng.gen_bool(0.1)).collect();
            let probability = labels
                .iter()
                .map(|&l| {
                    if l {
                        rng.gen_range(0.4..1.0)
                    } else {
                        rng.gen_range(0.0..0.6)
                    }
                })
                .collect();
            learn::ContextImage {
                probability,
                labels,
                rows,
                cols,
            }
        })
        .collect();
    let params = learn::ContextParams {
        radius: 2,
        ..Default::default()
    };
    learn::fit_context(&images, &params, 0, 1).unwrap()
}

#[test]
fn the_context_stage_reads_eq2s_map_round_trips_and_old_files_still_load() {
    let (s, mut m) = trained(false);
    let (rows, cols) = (10, 12);
    let f = Features::new(&s.x[..rows * cols * s.d], rows * cols, s.d).unwrap();
    let plain = m.general.predict_map(f, rows, cols).unwrap();
    assert_eq!(
        plain,
        m.general.predict_proba(f).unwrap(),
        "no context stage: Eq. 2 alone"
    );

    // A version 1 file (no context stage) loads and predicts as before.
    let mut doc: Value = serde_json::from_str(&m.to_json_string(Path::new("x")).unwrap()).unwrap();
    doc["format_version"] = 1.into();
    let old = ModelSet::from_json_str(&doc.to_string(), Path::new("old.json"), &layout(5)).unwrap();
    assert_eq!(old.general.predict_map(f, rows, cols).unwrap(), plain);

    let context = context_model(5);
    m.general.context = Some(context.clone());
    let staged = m.general.predict_map(f, rows, cols).unwrap();
    assert_eq!(staged, context.predict(&plain, rows, cols).unwrap());
    assert_ne!(staged, plain);
    let (map, _) = m.probability_map(None, f, rows, cols).unwrap();
    let expect = smooth_probability_map(&staged, rows, cols, GridSigma::isotropic(1.5)).unwrap();
    assert_eq!(map, expect, "Eq. 1 smooths the context stage's output");
    assert!(m.general.predict_map(f, rows, cols + 1).is_err());

    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("model.json");
    m.save(&path).unwrap();
    let back = ModelSet::load(&path, &layout(5)).unwrap();
    assert_eq!(back, m);
    let again = back.general.predict_map(f, rows, cols).unwrap();
    assert!(again
        .iter()
        .zip(&staged)
        .all(|(a, b)| a.to_bits() == b.to_bits()));

    let l = layout(5);
    let msg = load_edited(&m, |d| d["format_version"] = 1.into(), &l);
    assert!(
        msg.contains("general.context") && msg.contains("format_version 2 introduced it"),
        "{msg}"
    );
    let msg = load_edited(
        &m,
        |d| {
            d["general"]["context"]["logistic"]["weights"]
                .as_array_mut()
                .unwrap()
                .pop();
        },
        &l,
    );
    let dims = learn::context_dims(2);
    assert!(
        msg.contains("key `general.context.logistic.weights`")
            && msg.contains(&format!("expected {dims} entries")),
        "{msg}"
    );
    let msg = load_edited(&m, |d| d["general"]["context"]["radius"] = 99.into(), &l);
    assert!(
        msg.contains("general.context.radius") && msg.contains("at most 16"),
        "{msg}"
    );
}

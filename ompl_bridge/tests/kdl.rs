//! KDL half: FK against an independent DH implementation, the Jacobian
//! against finite differences, IK success, failure and input errors.

mod common;

use std::time::{Duration, Instant};

use common::*;
use nalgebra::{Isometry3, Matrix4, Translation3, UnitQuaternion, Vector3};
use ompl_bridge::{BridgeError, IkError, IkOptions, JointLimits, KdlChain};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn max_abs(m: &Matrix4<f64>) -> f64 {
    m.abs().max()
}

#[test]
fn fk_matches_pure_rust_dh_for_wam_and_katana() {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let tool = Isometry3::from_parts(
        Translation3::new(0.01, -0.02, 0.12),
        UnitQuaternion::from_euler_angles(0.1, -0.2, 0.3),
    );
    let cases = [
        (wam_rows(), wam_limits(), Some(wam_base()), None),
        (wam_rows(), wam_limits(), Some(wam_base()), Some(tool)),
        (katana_rows(), katana_limits(), None, None),
    ];
    for (rows, limits, base, tool) in cases {
        let chain = KdlChain::new(&rows, &limits, base, tool).unwrap();
        let b = base.unwrap_or_else(Isometry3::identity).to_homogeneous();
        let t = tool.unwrap_or_else(Isometry3::identity).to_homogeneous();
        for _ in 0..200 {
            let q = random_q(&mut rng, &limits);
            let kdl = chain.fk(&q).unwrap().to_homogeneous();
            let reference = dh_fk(&rows, &b, &t, &q);
            let err = max_abs(&(kdl - reference));
            assert!(err < 1e-12, "FK differs by {err:e} at q = {q:?}");
        }
    }
}

#[test]
fn theta_offset_shifts_the_joint() {
    let mut rows = katana_rows();
    rows[1].theta_offset = 0.3;
    let limits = katana_limits();
    let offset = KdlChain::new(&rows, &limits, None, None).unwrap();
    let plain = KdlChain::new(&katana_rows(), &limits, None, None).unwrap();
    let q = [0.1, 0.2, -0.3, 0.4, 0.5];
    let mut shifted = q;
    shifted[1] += 0.3;
    let a = offset.fk(&q).unwrap().to_homogeneous();
    let b = plain.fk(&shifted).unwrap().to_homogeneous();
    assert!(max_abs(&(a - b)) < 1e-12);
    let reference = dh_fk(&rows, &Matrix4::identity(), &Matrix4::identity(), &q);
    assert!(max_abs(&(a - reference)) < 1e-12);
}

#[test]
fn jacobian_matches_finite_differences() {
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    for chain in [
        wam(),
        KdlChain::new(&katana_rows(), &katana_limits(), None, None).unwrap(),
    ] {
        let n = chain.dof();
        for _ in 0..20 {
            let q = random_q(&mut rng, chain.limits());
            let j = chain.jacobian(&q).unwrap();
            assert_eq!(j.shape(), (6, n));
            let h = 1e-6;
            let p0 = chain.fk(&q).unwrap();
            for c in 0..n {
                let (mut qp, mut qm) = (q.clone(), q.clone());
                qp[c] += h;
                qm[c] -= h;
                let (fp, fm) = (chain.fk(&qp).unwrap(), chain.fk(&qm).unwrap());
                let v = (fp.translation.vector - fm.translation.vector) / (2.0 * h);
                let w = ((fp.rotation * p0.rotation.inverse()).scaled_axis()
                    - (fm.rotation * p0.rotation.inverse()).scaled_axis())
                    / (2.0 * h);
                let fd = [v.x, v.y, v.z, w.x, w.y, w.z];
                for (r, want) in fd.iter().enumerate() {
                    let got = j[(r, c)];
                    assert!(
                        (got - want).abs() < 1e-6,
                        "J[{r},{c}] = {got}, finite difference {want}"
                    );
                }
            }
        }
    }
}

#[test]
fn ik_solves_reachable_wam_poses_within_limits() {
    let chain = wam();
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    // Generous budget: this checks the solver, not the machine's load.
    let opts = IkOptions {
        time_budget: Duration::from_millis(50),
        ..IkOptions::default()
    };
    let seed = vec![0.0; 7];
    for _ in 0..30 {
        let q = random_q(&mut rng, chain.limits());
        let target = chain.fk(&q).unwrap();
        let sol = chain.ik(&target, &seed, &opts).expect("reachable pose");
        assert!(sol.residual <= 1e-5, "residual {}", sol.residual);
        assert!(chain.within_limits(&sol.q), "{:?}", sol.q);
        let reached = chain.fk(&sol.q).unwrap();
        assert!((reached.translation.vector - target.translation.vector).norm() < 1e-5);
        assert!(reached.rotation.angle_to(&target.rotation) < 1e-5);
        assert!(sol.iterations > 0);
    }
}

#[test]
fn ik_weights_let_a_five_dof_arm_ignore_a_rotation_component() {
    let chain = KdlChain::new(&katana_rows(), &katana_limits(), None, None).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let opts = IkOptions {
        time_budget: Duration::from_millis(50),
        weights: [1.0, 1.0, 1.0, 1.0, 1.0, 0.0],
        ..IkOptions::default()
    };
    for _ in 0..20 {
        let q = random_q(&mut rng, chain.limits());
        let mut target = chain.fk(&q).unwrap();
        // A rotation about world z that no 5-dof configuration may match
        // exactly; it is unweighted, so the position must still be reached.
        target.rotation =
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 0.05) * target.rotation;
        let sol = chain
            .ik(&target, &[0.0, 0.5, 0.5, 0.5, 0.0], &opts)
            .expect("reachable");
        let reached = chain.fk(&sol.q).unwrap();
        assert!((reached.translation.vector - target.translation.vector).norm() < 1e-5);
        assert!(chain.within_limits(&sol.q));
    }
}

#[test]
fn ik_same_seed_same_solution() {
    let chain = wam();
    let target = chain.fk(&[1.0, -1.2, 2.0, 2.5, -3.0, 1.0, -2.0]).unwrap();
    let opts = IkOptions {
        time_budget: Duration::from_millis(200),
        rng_seed: 42,
        ..IkOptions::default()
    };
    // A seed far from the solution, so restarts are likely to matter.
    let seed = [-2.5, 1.9, -2.7, -0.8, 1.2, -1.5, 2.9];
    let a = chain.ik(&target, &seed, &opts).unwrap();
    let b = chain.ik(&target, &seed, &opts).unwrap();
    assert_eq!(a, b);
}

#[test]
fn ik_unreachable_target_fails_within_budget_naming_the_residual() {
    let chain = wam();
    let target = Isometry3::translation(3.0, 0.0, 0.5);
    let opts = IkOptions::default();
    let started = Instant::now();
    let err = chain.ik(&target, &[0.0; 7], &opts).unwrap_err();
    let elapsed = started.elapsed();
    match &err {
        IkError::Failed {
            best_residual,
            attempts,
            ..
        } => {
            // The arm reaches about 1 m from its shoulder.
            assert!(*best_residual > 1.0, "best residual {best_residual}");
            assert!(*attempts >= 1);
        }
        other => panic!("expected IkError::Failed, got {other:?}"),
    }
    assert!(err.to_string().contains("best residual"), "{err}");
    // Budget plus at most one LMA attempt (debug build, loaded machine).
    assert!(
        elapsed < opts.time_budget + Duration::from_millis(100),
        "{elapsed:?}"
    );
}

#[test]
fn ik_input_errors_are_named() {
    let chain = wam();
    let mut target = Isometry3::translation(0.3, 0.0, 0.8);
    target.translation.vector.y = f64::NAN;
    let err = chain
        .ik(&target, &[0.0; 7], &IkOptions::default())
        .unwrap_err();
    assert!(
        matches!(
            err,
            IkError::Input(BridgeError::NotFinite { what: "target", .. })
        ),
        "{err:?}"
    );
    assert!(err.to_string().contains("target"));

    let good = Isometry3::translation(0.3, 0.0, 0.8);
    let mut seed = [0.0; 7];
    seed[3] = f64::NAN;
    let err = chain.ik(&good, &seed, &IkOptions::default()).unwrap_err();
    assert!(matches!(
        err,
        IkError::Input(BridgeError::NotFinite {
            what: "seed",
            index: 3,
            ..
        })
    ));

    let err = chain
        .ik(&good, &[0.0; 6], &IkOptions::default())
        .unwrap_err();
    assert!(matches!(
        err,
        IkError::Input(BridgeError::WrongJointCount {
            expected: 7,
            got: 6,
            ..
        })
    ));
    assert!(matches!(
        chain.fk(&[0.0; 8]),
        Err(BridgeError::WrongJointCount { got: 8, .. })
    ));
    let bad_opts = IkOptions {
        weights: [0.0; 6],
        ..IkOptions::default()
    };
    assert!(matches!(
        chain.ik(&good, &[0.0; 7], &bad_opts),
        Err(IkError::Input(BridgeError::InvalidOption(_)))
    ));
}

#[test]
fn chain_construction_errors_are_named() {
    let mut limits = wam_limits();
    limits[2] = JointLimits {
        lower: 1.0,
        upper: -1.0,
    };
    let err = KdlChain::new(&wam_rows(), &limits, None, None).unwrap_err();
    assert_eq!(
        err,
        BridgeError::LowerAboveUpper {
            joint: 2,
            lower: 1.0,
            upper: -1.0
        }
    );
    assert!(err.to_string().contains("joint 2"));
    let err = KdlChain::new(&wam_rows(), &wam_limits()[..6], None, None).unwrap_err();
    assert!(matches!(
        err,
        BridgeError::WrongJointCount {
            what: "limits",
            expected: 7,
            got: 6
        }
    ));
    assert_eq!(
        KdlChain::new(&[], &[], None, None).unwrap_err(),
        BridgeError::EmptyChain
    );
    let mut rows = wam_rows();
    rows[0].d = f64::NAN;
    assert!(matches!(
        KdlChain::new(&rows, &wam_limits(), None, None),
        Err(BridgeError::NotFinite {
            what: "DH table",
            ..
        })
    ));
}

#[test]
fn chain_is_send_and_sync() {
    fn check<T: Send + Sync>(_: &T) {}
    let chain = wam();
    check(&chain);
    // Shared use from several threads gives the same answers.
    let q = [0.3, -0.4, 0.5, 1.0, -0.6, 0.7, -0.8];
    let want = chain.fk(&q).unwrap();
    std::thread::scope(|s| {
        for _ in 0..2 {
            s.spawn(|| {
                for _ in 0..100 {
                    assert_eq!(chain.fk(&q).unwrap(), want);
                }
            });
        }
    });
}

/// Linking libompl before liborocos-kdl made KDL's LMA use OMPL's exported
/// Eigen::JacobiSVD instantiations and abort ("didn't compute U"). This
/// binary links both; it must solve after an OMPL planner exists.
#[test]
fn regression_ompl_first_breaks_lma() {
    let bounds = [JointLimits {
        lower: -1.0,
        upper: 1.0,
    }; 2];
    let mut prm = ompl_bridge::Prm::new(&bounds, |_| true, &Default::default()).unwrap();
    prm.solve(&[-0.5, 0.0], &[0.5, 0.0], Duration::from_secs(1))
        .unwrap();
    let chain = wam();
    let target = chain.fk(&[0.2, 0.3, -0.4, 1.1, 0.5, -0.6, 0.7]).unwrap();
    let opts = IkOptions {
        time_budget: Duration::from_millis(50),
        ..IkOptions::default()
    };
    let sol = chain.ik(&target, &[0.0; 7], &opts).unwrap();
    assert!(sol.residual <= 1e-5);
    assert!(ompl_bridge::kdl_link_order_ok());
}

//! Robot chains shared by the tests and the benchmarks.
#![allow(dead_code)]

use std::f64::consts::FRAC_PI_2;

use nalgebra::{Isometry3, Matrix4, Translation3};
use ompl_bridge::{DhRow, JointLimits, KdlChain};
use rand::Rng;

pub fn rows(a: &[f64], alpha: &[f64], d: &[f64]) -> Vec<DhRow> {
    a.iter()
        .zip(alpha)
        .zip(d)
        .map(|((&a, &alpha), &d)| DhRow {
            a,
            alpha,
            d,
            theta_offset: 0.0,
        })
        .collect()
}

pub fn limits(lower: &[f64], upper: &[f64]) -> Vec<JointLimits> {
    lower
        .iter()
        .zip(upper)
        .map(|(&lower, &upper)| JointLimits { lower, upper })
        .collect()
}

/// Barrett WAM, Barrett's published standard DH table.
pub fn wam_rows() -> Vec<DhRow> {
    rows(
        &[0.0, 0.0, 0.045, -0.045, 0.0, 0.0, 0.0],
        &[
            -FRAC_PI_2, FRAC_PI_2, -FRAC_PI_2, FRAC_PI_2, -FRAC_PI_2, FRAC_PI_2, 0.0,
        ],
        &[0.0, 0.0, 0.55, 0.0, 0.3, 0.0, 0.06],
    )
}

// 1.5708 is Barrett's published figure, not pi/2.
#[allow(clippy::approx_constant)]
pub fn wam_limits() -> Vec<JointLimits> {
    limits(
        &[-2.6, -2.0, -2.8, -0.9, -4.55, -1.5708, -2.95],
        &[2.6, 2.0, 2.8, 3.1, 1.25, 1.5708, 2.95],
    )
}

pub fn wam_base() -> Isometry3<f64> {
    Isometry3::from_parts(Translation3::new(0.0, 0.0, 0.346), Default::default())
}

pub fn wam() -> KdlChain {
    KdlChain::new(&wam_rows(), &wam_limits(), Some(wam_base()), None).expect("WAM chain")
}

/// 5-dof Katana-like chain.
pub fn katana_rows() -> Vec<DhRow> {
    rows(
        &[0.0, 0.19, 0.139, 0.0, 0.0],
        &[FRAC_PI_2, 0.0, 0.0, FRAC_PI_2, 0.0],
        &[0.2015, 0.0, 0.0, 0.0, 0.1883],
    )
}

pub fn katana_limits() -> Vec<JointLimits> {
    limits(&[-3.0, -0.3, -2.2, -2.0, -2.9], &[3.0, 2.2, 2.2, 2.0, 2.9])
}

pub fn random_q<R: Rng>(rng: &mut R, limits: &[JointLimits]) -> Vec<f64> {
    limits
        .iter()
        .map(|l| rng.gen_range(l.lower..=l.upper))
        .collect()
}

/// Independent forward kinematics straight from the DH definition.
pub fn dh_fk(rows: &[DhRow], base: &Matrix4<f64>, tool: &Matrix4<f64>, q: &[f64]) -> Matrix4<f64> {
    let mut t = *base;
    for (r, &qi) in rows.iter().zip(q) {
        let (st, ct) = (qi + r.theta_offset).sin_cos();
        let (sa, ca) = r.alpha.sin_cos();
        #[rustfmt::skip]
        let a = Matrix4::new(
            ct, -st * ca,  st * sa, r.a * ct,
            st,  ct * ca, -ct * sa, r.a * st,
            0.0,      sa,       ca,      r.d,
            0.0,     0.0,      0.0,      1.0,
        );
        t *= a;
    }
    t * tool
}

/// What a batch of IK solves on random reachable poses achieved.
#[derive(Debug)]
pub struct IkRun {
    pub poses: usize,
    pub solved: usize,
    pub times: Vec<std::time::Duration>,
    pub restarts: u64,
    pub iterations: u64,
}

impl IkRun {
    pub fn success_rate(&self) -> f64 {
        self.solved as f64 / self.poses as f64
    }
}

/// IK from the zero configuration to FK of `poses` random in-limit
/// configurations; every reported success is verified independently.
pub fn ik_run(chain: &KdlChain, poses: usize, opts: &ompl_bridge::IkOptions, seed: u64) -> IkRun {
    use rand::SeedableRng;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let start = vec![0.0; chain.dof()];
    let mut run = IkRun {
        poses,
        solved: 0,
        times: Vec::with_capacity(poses),
        restarts: 0,
        iterations: 0,
    };
    for i in 0..poses {
        let q = random_q(&mut rng, chain.limits());
        let target = chain.fk(&q).unwrap();
        let opts = ompl_bridge::IkOptions {
            rng_seed: i as u64,
            ..opts.clone()
        };
        let t = std::time::Instant::now();
        let result = chain.ik(&target, &start, &opts);
        run.times.push(t.elapsed());
        if let Ok(sol) = result {
            let reached = chain.fk(&sol.q).unwrap();
            let err = (reached.translation.vector - target.translation.vector).norm()
                + reached.rotation.angle_to(&target.rotation);
            assert!(
                err < 2.0 * opts.tolerance,
                "reported success with error {err}"
            );
            assert!(chain.within_limits(&sol.q));
            run.solved += 1;
            run.restarts += u64::from(sol.restarts);
            run.iterations += u64::from(sol.iterations);
        }
    }
    run
}

//! The 1-D wall model under an imposed tension (issue 17): where a finite cylinder snaps through
//! on loading and unloading, against the theory's tension maximum and minimum, for Gamma = 8 and
//! 10 and L = 40, 100, 200 a; every answer a stable state under load; independence of the
//! imperfection; the separated states' instability under load
//! (`cargo test --release --test wall1d_load -- --nocapture` prints the table).

use stretch_rig::physics::hysteresis::Phase;
use stretch_rig::physics::model::{ModelError, RigModel};
use stretch_rig::physics::theory::{GradientCoefficient, Theory};
use stretch_rig::physics::wall1d::Wall1dModel;

/// The last tension of a quasi-static ramp from the model's state towards `to` at which the
/// cylinder is still on its branch (mean stretch within `same_branch`), bracketed to `tol`
/// (relative) by bisection on checkpoints; returns (last on the branch, first off it, the stretch
/// it lands at).
fn jump(
    model: &mut Wall1dModel,
    from: f64,
    to: f64,
    step: f64,
    tol: f64,
    same_branch: impl Fn(f64) -> bool,
) -> (f64, f64, f64) {
    let n = ((to - from) / step).abs().ceil() as usize;
    let mut last = from;
    for i in 1..=n {
        let t = from + (to - from) * i as f64 / n as f64;
        let saved = model.checkpoint().unwrap();
        let answer = model.step_tension(t).unwrap_or_else(|e| panic!("T = {t}: {e}"));
        assert_eq!(answer.phase, Phase::Homogeneous, "T = {t}: a separated answer under load");
        if same_branch(answer.stretch) {
            last = t;
            continue;
        }
        // Off the branch between `last` and `t`: bisect from the saved state at `last` (the
        // model ends at the last state on the branch).
        assert!(model.restore(saved));
        let (mut lo, mut hi, mut landed) = (last, t, answer.stretch);
        while (hi - lo).abs() > tol * hi.abs() {
            let base = model.checkpoint().unwrap();
            let mid = 0.5 * (lo + hi);
            let a = model.step_tension(mid).unwrap();
            if same_branch(a.stretch) {
                lo = mid;
            } else {
                (hi, landed) = (mid, a.stretch);
                assert!(model.restore(base));
            }
        }
        return (lo, hi, landed);
    }
    panic!("no jump between {from} and {to}");
}

#[test]
fn a_finite_cylinder_snaps_at_the_spinodal_tensions_under_load() {
    println!(
        "Gamma  L [a]  loading jump T [pi mu a^2] (theory T_max)   rel.   unloading jump (theory T_min)   rel."
    );
    for gamma in [8.0, 10.0] {
        let theory = Theory::new(gamma).unwrap();
        let lc = theory.load_control().unwrap();
        let sp = theory.spinodals().unwrap();
        for length in [40.0, 100.0, 200.0] {
            let mut model = Wall1dModel::new(gamma, length, GradientCoefficient::NeoHookean).unwrap();
            // Load from rest to 0.95 T_max in steps of 5% of it, then finely to 1.05 T_max.
            let t_max = lc.loading.tension;
            for i in 1..=19 {
                let a = model.step_tension(0.05 * t_max * i as f64).unwrap();
                assert!(a.stretch < sp.lambda_minus && a.phase == Phase::Homogeneous);
            }
            let (lo, hi, landed) =
                jump(&mut model, 0.95 * t_max, 1.05 * t_max, 0.002 * t_max, 1e-6, |s| s < sp.lambda_plus);
            let load = 0.5 * (lo + hi);
            // Carry on to 1.05 T_max on the string, then unload.
            model.step_tension(1.05 * t_max).unwrap();
            let t_min = lc.unloading.tension;
            let (lo2, hi2, landed2) =
                jump(&mut model, 1.05 * t_max, 0.9 * t_min, 0.002 * t_max, 1e-6, |s| s > sp.lambda_minus);
            let unload = 0.5 * (lo2 + hi2);
            let (e_load, e_unload) = ((load / t_max - 1.0).abs(), (unload / t_min - 1.0).abs());
            println!(
                "{gamma:<5}  {length:<5}  {load:.7} ({t_max:.7}) -> lambda {landed:.4}   {e_load:.1e}   \
                 {unload:.7} ({t_min:.7}) -> lambda {landed2:.4}   {e_unload:.1e}"
            );
            // The acceptance bound is 1%; the homogeneous fold is the theory's, so it is far closer.
            assert!(e_load < 1e-4 && e_unload < 1e-4, "Gamma {gamma} L {length}: {e_load:e} {e_unload:e}");
            assert!((landed / lc.loading.to - 1.0).abs() < 1e-3, "lands {landed} vs {}", lc.loading.to);
            assert!((landed2 / lc.unloading.to - 1.0).abs() < 1e-3, "lands {landed2} vs {}", lc.unloading.to);
        }
    }
}

#[test]
fn the_jump_does_not_depend_on_the_imperfection() {
    let theory = Theory::new(10.0).unwrap();
    let lc = theory.load_control().unwrap();
    let sp = theory.spinodals().unwrap();
    let mut jumps = Vec::new();
    for imperfection in [1e-9, 1e-7, 1e-4] {
        let mut model =
            Wall1dModel::with_imperfection(10.0, 100.0, GradientCoefficient::NeoHookean, imperfection)
                .unwrap();
        model.step_tension(0.9 * lc.loading.tension).unwrap();
        let (lo, hi, _) = jump(
            &mut model,
            0.9 * lc.loading.tension,
            1.05 * lc.loading.tension,
            0.005 * lc.loading.tension,
            1e-7,
            |s| s < sp.lambda_plus,
        );
        jumps.push(0.5 * (lo + hi));
    }
    println!("loading jump for imperfections 1e-9, 1e-7, 1e-4: {jumps:?}");
    for j in &jumps {
        assert!((j / jumps[1] - 1.0).abs() < 1e-6, "{jumps:?}");
    }
}

#[test]
fn separated_states_of_a_finite_cylinder_are_unstable_under_load() {
    // Displacement control: a separated branch whose tension falls as the mean stretch grows.
    let mut model = Wall1dModel::new(10.0, 40.0, GradientCoefficient::NeoHookean).unwrap();
    let mut states = Vec::new();
    for s in [0.8, 1.2, 1.6, 2.0, 2.4, 2.8] {
        let a = model.step(s).unwrap();
        assert_eq!(a.phase, Phase::Separated, "stretch {s}");
        states.push((s, a.tension));
    }
    println!("L = 40 a, Gamma = 10, separated branch (<lambda>, T): {states:?}");
    assert!(states.windows(2).all(|w| w[1].1 < w[0].1), "dT/d<lambda> < 0: {states:?}");
    // Under its own tension the separated state is not a minimum: load control leaves it for a
    // homogeneous state (all bead or all string).
    let (_, t) = states[3];
    let a = model.step_tension(t).unwrap();
    assert_eq!(a.phase, Phase::Homogeneous, "{a:?}");
    // Bad tensions are refused with the state kept.
    let before = model.stretch();
    for bad in [f64::NAN, -1e250, 1e150] {
        let e = model.step_tension(bad).unwrap_err();
        assert!(matches!(e, ModelError::Tension(_)), "{e}");
    }
    assert_eq!(model.stretch(), before);
}

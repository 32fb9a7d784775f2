//! The FEM cylinder under an imposed tension (issue 17): the grip force as the natural boundary
//! condition, every answer stable under load, the snap-throughs at the theory's tension maximum
//! and minimum for Gamma = 8 and 10, L = 100 a, independence of the imperfection, homogeneous
//! answers on the theory's `T(lambda)` (`cargo test --release --test fem_load -- --nocapture`
//! prints the table and the times).

use std::time::Instant;

use stretch_rig::physics::fem::rig::FemModel;
use stretch_rig::physics::fem::{FemConfig, FemError};
use stretch_rig::physics::hysteresis::Phase;
use stretch_rig::physics::load_control::HomogeneousBranch;
use stretch_rig::physics::model::{ModelError, RigModel, StepAnswer};
use stretch_rig::physics::theory::Theory;

/// A tension command whose answer must be a homogeneous state stable under load on `branch`,
/// at the theory's stretch for that tension (the patch test: homogeneous states are exact), with
/// the grip force equal to the imposed tension.
fn held(model: &mut FemModel, theory: &Theory, tension: f64, branch: HomogeneousBranch) -> StepAnswer {
    let a = model.step_tension(tension).unwrap_or_else(|e| panic!("T = {tension}: {e}"));
    let r = model.last_load_report().unwrap();
    assert!(r.stability.stable_under_load(), "T = {tension}: not stable under load: {:?}", r.stability);
    assert_eq!(a.phase, Phase::Homogeneous, "T = {tension}");
    assert_eq!(a.tension, tension);
    assert!(
        (r.grip_force - tension).abs() < 1e-10 * tension.abs().max(1.0),
        "grip {} vs {tension}",
        r.grip_force
    );
    let expected = theory.stretch_at_tension(tension, branch).unwrap().unwrap_or_else(|| {
        panic!("T = {tension}: the theory has no {branch:?} state (the FEM answered {})", a.stretch)
    });
    assert!(
        (a.stretch / expected - 1.0).abs() < 1e-9,
        "T = {tension}: stretch {} vs theory {expected}",
        a.stretch
    );
    // The imposed tension is exact, a homogeneous amplitude 0 by definition; the stretch's
    // estimated error is the refined solves' rounding (or exactly 0 by the patch test).
    assert_eq!(a.error_estimate.map(|e| (e.tension, e.amplitude)), Some((0.0, 0.0)));
    assert!(r.stretch_error.is_some_and(|e| e.abs() < 1e-12), "T = {tension}: {:?}", r.stretch_error);
    a
}

/// A tension command past a fold: exactly one snap-through, whose bracket `[held, at]` (the last
/// tension the branch held, the first it did not) must contain the theory's fold tension
/// `fold` (the homogeneous fold is exact on every mesh); returns the held tension and the answer's
/// stretch.
fn snapped(
    model: &mut FemModel,
    theory: &Theory,
    tension: f64,
    branch: HomogeneousBranch,
    fold: f64,
) -> (f64, f64) {
    let tick = Instant::now();
    let a = held(model, theory, tension, branch);
    let seconds = tick.elapsed().as_secs_f64();
    let r = model.last_load_report().unwrap();
    assert_eq!(r.snaps.len(), 1, "{r:?}");
    let snap = r.snaps[0];
    println!(
        "  snap at T = {tension:.6}: held {:.9} at {:.9} (theory {fold:.9}), lambda {:.5} -> {:.5}, {} march steps \
         ({} separated), {} sub-steps, {} halvings, {seconds:.2} s",
        snap.held,
        snap.at,
        snap.from_stretch,
        snap.to_stretch,
        snap.march_steps,
        snap.separated_on_the_way,
        r.substeps,
        r.halvings
    );
    let (lo, hi) = (snap.held.min(snap.at), snap.held.max(snap.at));
    assert!(lo - 1e-9 * fold <= fold && fold <= hi + 1e-9 * fold, "[{lo}, {hi}] misses {fold}");
    (snap.held, a.stretch)
}

/// Loading from rest through the tension maximum and unloading through the minimum on a cylinder
/// of length `length` on `nr x nz` elements: (the snap tension on loading, on unloading, the
/// stretches landed at, the run time in s).
fn cycle(gamma: f64, length: f64, nr: usize, nz: usize, imperfection: f64, direct: bool) -> [f64; 5] {
    let theory = Theory::new(gamma).unwrap();
    let lc = theory.load_control().unwrap();
    let (t_max, t_min) = (lc.loading.tension, lc.unloading.tension);
    let mut model = FemModel::new(FemConfig::new(gamma, length, nr, nz))
        .unwrap()
        .with_direct_jumps(direct)
        .with_imperfection(imperfection)
        .unwrap();
    let clock = Instant::now();
    for i in 1..=9 {
        held(&mut model, &theory, 0.11 * t_max * i as f64, HomogeneousBranch::Bead);
    }
    let (load, landed) = snapped(&mut model, &theory, 1.01 * t_max, HomogeneousBranch::String, t_max);
    held(&mut model, &theory, 1.02 * t_max, HomogeneousBranch::String);
    held(&mut model, &theory, 0.5 * (t_min + t_max), HomogeneousBranch::String);
    let (unload, landed2) = snapped(&mut model, &theory, 0.99 * t_min, HomogeneousBranch::Bead, t_min);
    [load, unload, landed, landed2, clock.elapsed().as_secs_f64()]
}

#[test]
fn a_long_cylinder_snaps_at_the_theory_tension_maximum_and_minimum() {
    println!("Gamma  L [a]  mesh    loading snap / T_max - 1   unloading snap / T_min - 1   time [s]");
    for gamma in [8.0, 10.0] {
        let lc = Theory::new(gamma).unwrap().load_control().unwrap();
        let [load, unload, _, _, time] = cycle(gamma, 100.0, 2, 200, 1e-3, true);
        let (e_load, e_unload) = (load / lc.loading.tension - 1.0, unload / lc.unloading.tension - 1.0);
        println!(
            "{gamma:<5}  100    2x200   {e_load:+.2e}                  {e_unload:+.2e}                    {time:.1}"
        );
        // The acceptance bound is 1%; the homogeneous fold is the theory's on every mesh (the
        // patch test), so the snap is within the ramp's resolution of it.
        assert!(e_load.abs() < 1e-2 && e_unload.abs() < 1e-2, "Gamma {gamma}: {e_load:e} {e_unload:e}");
        assert!(e_load.abs() < 1e-5 && e_unload.abs() < 1e-5, "Gamma {gamma}: {e_load:e} {e_unload:e}");
    }
}

#[test]
fn the_snap_does_not_depend_on_the_imperfection() {
    // The continuation only (no direct separation), so the imperfection load is what carries the
    // march through the separated branch.
    let a = cycle(10.0, 40.0, 2, 80, 3e-4, false);
    let b = cycle(10.0, 40.0, 2, 80, 3e-3, false);
    let d: Vec<f64> = (0..4).map(|i| (a[i] / b[i] - 1.0).abs()).collect();
    let shown: Vec<String> = d.iter().map(|x| format!("{x:.1e}")).collect();
    println!(
        "imperfection 3e-4: {a:?}\nimperfection 3e-3: {b:?}\nrelative differences (loading snap, unloading \
         snap, landed, landed): {shown:?}"
    );
    // The snaps are bracketed to the ramp's resolution (1e-6 of T): the brackets agree within it
    // (measured: to 0 and 6e-11); the landed states to rounding.
    assert!(d[0] < 1e-6 && d[1] < 1e-6, "{d:?}");
    assert!(d[2] < 1e-9 && d[3] < 1e-9, "{d:?}");
}

#[test]
fn a_separated_state_left_by_stretch_control_goes_homogeneous_under_its_own_tension() {
    let theory = Theory::new(10.0).unwrap();
    let mut model = FemModel::new(FemConfig::new(10.0, 40.0, 2, 40)).unwrap();
    let mut a = model.step(0.5).unwrap();
    for s in [1.0, 1.5, 2.0] {
        a = model.step(s).unwrap();
    }
    assert_eq!(a.phase, Phase::Separated);
    // Just above its tension it goes to the string, just below to the bead.
    let saved = model.checkpoint().unwrap();
    let up = held(&mut model, &theory, a.tension * (1.0 + 1e-3), HomogeneousBranch::String);
    assert!(model.restore(saved));
    let down = held(&mut model, &theory, a.tension * (1.0 - 1e-3), HomogeneousBranch::Bead);
    println!("separated at 2.0 (T {}): string {} / bead {}", a.tension, up.stretch, down.stretch);
}

#[test]
fn bad_tensions_are_refused_and_keep_the_state() {
    let mut model = FemModel::new(FemConfig::new(10.0, 20.0, 1, 10)).unwrap();
    let theory = Theory::new(10.0).unwrap();
    held(&mut model, &theory, 2.0, HomogeneousBranch::Bead);
    let before = (model.stretch(), model.cylinder().free_values());
    for bad in [f64::NAN, f64::INFINITY, -1e250, 1e150] {
        let e = model.step_tension(bad).unwrap_err();
        assert!(matches!(e, ModelError::Tension(_)), "{e}");
        println!("T = {bad:e}: {e}");
    }
    assert_eq!((model.stretch(), model.cylinder().free_values()), before);
    assert!(matches!(
        FemModel::new(FemConfig::new(10.0, 20.0, 1, 10)).unwrap().with_imperfection(0.0),
        Err(FemError::InvalidImperfection { .. })
    ));
}

#[test]
fn the_adaptive_mesh_snaps_too() {
    // The rig's default FEM is the adaptive mesh: its march refines through the separated
    // branch (and its aspect bound keeps the string stable).
    let theory = Theory::new(10.0).unwrap();
    let lc = theory.load_control().unwrap();
    let mut model = FemModel::adaptive(10.0, 40.0, 1e-3).unwrap();
    held(&mut model, &theory, 0.99 * lc.loading.tension, HomogeneousBranch::Bead);
    snapped(&mut model, &theory, 1.01 * lc.loading.tension, HomogeneousBranch::String, lc.loading.tension);
    let t_min = lc.unloading.tension;
    snapped(&mut model, &theory, 0.99 * t_min, HomogeneousBranch::Bead, t_min);
    println!(
        "adaptive mesh after the cycle: {:?}",
        model.adaptive_mesh().map(|m| (m.radial, m.axial, m.largest))
    );
}

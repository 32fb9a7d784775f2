//! The solver's command handling without DDS (`SolverCore`), against the hostile inputs of issue
//! 14 and the failure reporting of issue 13 item 5: tiny and huge stretches, exact jump-ratio
//! boundaries, non-finite answers, refused commands that must leave the cylinder as it was, one
//! cylinder per rig, the error-estimate fields, time spent failing, and bead_fraction.

use std::time::Duration;

use stretch_rig::physics::hysteresis::Phase;
use stretch_rig::physics::model::{Checkpoint, ErrorEstimate, ModelError, RigModel, StepAnswer, TheoryModel};
use stretch_rig::physics::theory::{
    GradientCoefficient, STRETCH_MAX, STRETCH_MIN, Theory, bead_string_divide,
};
use stretch_rig::physics::wall1d::Wall1dModel;
use stretch_rig::rig::core::{DEFAULT_MAX_JUMP_RATIO, MAX_SESSIONS, SolverCore};
use stretch_rig::rig::model::ModelBuildError;
use stretch_rig::ros::msgs::{RigState, StretchCommand};

fn theory_core() -> SolverCore {
    SolverCore::new(Box::new(TheoryModel::new(10.0).unwrap()), DEFAULT_MAX_JUMP_RATIO).unwrap()
}

fn command(seq: u64, stretch: f64) -> StretchCommand {
    StretchCommand::quasi_static(seq, stretch)
}

/// Every float of a state that is not PHASE_ERROR is finite.
fn assert_finite(state: &RigState) {
    if state.is_error() {
        return;
    }
    for (name, v) in [
        ("stretch", state.stretch),
        ("tension", state.tension),
        ("amplitude", state.amplitude),
        ("bead_fraction", state.bead_fraction),
        ("solve_time", state.solve_time),
        ("residual", state.residual),
        ("error_vs_theory", state.error_vs_theory),
        ("tension_error_estimate", state.tension_error_estimate),
        ("amplitude_error_estimate", state.amplitude_error_estimate),
    ] {
        assert!(v.is_finite(), "seq {} (stretch {:e}): {name} = {v}", state.seq, state.stretch);
    }
}

/// Issue 14 item 2: walking down by x9 gave phase 0 with tension -inf from ~2.6e-155 on, and
/// after 5e-324 the solver rejected everything ("factor inf").
#[test]
fn walking_the_theory_solver_down_and_up_never_gives_a_non_finite_answer_or_jams_it() {
    let mut core = theory_core();
    let mut seq = 0;
    let mut next = |core: &mut SolverCore, stretch: f64| {
        seq += 1;
        let (state, _) = core.answer(&command(seq, stretch));
        assert_finite(&state);
        state
    };
    let mut stretch = 1.0;
    let mut refused_below = None;
    for _ in 0..400 {
        stretch /= 9.0;
        let before = core.model("").map(|m| m.stretch());
        let state = next(&mut core, stretch);
        if stretch < STRETCH_MIN {
            assert!(state.is_error(), "{stretch:e} answered: {state:?}");
            let needle = if stretch > 0.0 { "outside [1e-100, 1e100]" } else { "finite and > 0, got 0" };
            assert!(state.error.contains(needle), "{}", state.error);
            assert!(state.error.len() < 200, "short numbers: {}", state.error);
            assert_eq!(core.model("").map(|m| m.stretch()), before, "refused: state kept");
            refused_below.get_or_insert(stretch);
        } else {
            assert!(!state.is_error(), "{stretch:e}: {}", state.error);
        }
    }
    assert!(refused_below.is_some());
    // Not jammed: a command within x10 of the last good state is answered, and so is the walk
    // back up to ordinary stretches.
    let last = core.model("").unwrap().stretch();
    assert!((STRETCH_MIN..STRETCH_MIN * 9.0).contains(&last), "{last:e}");
    let mut s = last;
    while s < 1.0 {
        s = (s * 9.0).min(1.0);
        assert!(!next(&mut core, s).is_error(), "walking back up at {s:e}");
    }
    // Back on the plateau: the loading ramp crossed the spinodal, so the state is separated.
    let state = next(&mut core, 1.0);
    assert_eq!(state.phase, RigState::PHASE_SEPARATED);
    assert_eq!(state.tension, Theory::new(10.0).unwrap().coexistence().unwrap().tension);
    // The same walk upwards hits the upper limit.
    let mut s = 1.0;
    for _ in 0..200 {
        s *= 9.0;
        let state = next(&mut core, s);
        assert_eq!(state.is_error(), s > STRETCH_MAX, "{s:e}: {}", state.error);
    }
}

/// Issue 14 item 2: a jump of exactly x10 was rejected ("factor 10.000, more than ... (x10)"),
/// and the message for 1e300 printed a 600-digit number.
#[test]
fn an_exact_jump_of_the_limit_is_accepted_and_messages_print_short_numbers() {
    let mut core = theory_core();
    assert!(!core.answer(&command(1, 0.49)).0.is_error());
    // 4.9 / 0.49 = 10.000000000000002 in f64.
    assert!(4.9 / 0.49 > 10.0);
    let (state, _) = core.answer(&command(2, 4.9));
    assert!(!state.is_error(), "{}", state.error);
    let (state, _) = core.answer(&command(3, 0.49));
    assert!(!state.is_error(), "x10 down: {}", state.error);
    let (state, _) = core.answer(&command(4, 4.9 * (1.0 + 1e-9)));
    assert!(state.is_error() && state.error.contains("jump"), "{}", state.error);
    assert!(state.error.contains("(x10)"), "{}", state.error);
    assert_eq!(core.model("").unwrap().stretch(), 0.49);
    for (seq, stretch) in [(5, 1e300), (6, 1e100), (7, -1e300), (8, 5e-324), (9, f64::MAX)] {
        let (state, _) = core.answer(&command(seq, stretch));
        assert!(state.is_error());
        assert!(state.error.len() < 200, "{stretch:e}: {} characters: {}", state.error.len(), state.error);
        assert!(longest_digit_run(&state.error) <= 19, "{}", state.error);
    }
    let (state, _) = core.answer(&command(10, 1e100));
    assert!(state.error.contains("0.49 -> 1e100 is a factor 2.04"), "{}", state.error);
}

/// The longest run of decimal digits in a text (a short-form f64 has at most 17 significant
/// digits and two leading zeros).
pub fn longest_digit_run(text: &str) -> usize {
    text.split(|c: char| !c.is_ascii_digit()).map(str::len).max().unwrap_or(0)
}

/// A model that answers with a NaN tension (a model bug the solver must not pass on), with a
/// checkpoint so the solver can undo the step.
struct Faulty {
    stretch: f64,
    undoable: bool,
    sleep: Duration,
    fail: bool,
}

impl RigModel for Faulty {
    fn name(&self) -> &'static str {
        "faulty"
    }
    fn gamma(&self) -> f64 {
        10.0
    }
    fn material(&self) -> stretch_rig::physics::material::Material {
        stretch_rig::physics::material::Material::NEO_HOOKEAN
    }
    fn stretch(&self) -> f64 {
        self.stretch
    }
    fn step(&mut self, stretch: f64) -> Result<StepAnswer, ModelError> {
        std::thread::sleep(self.sleep);
        if self.fail {
            return Err(ModelError::SolverFailed { model: "faulty", stretch, reason: "gave up".into() });
        }
        self.stretch = stretch;
        Ok(StepAnswer {
            stretch,
            tension: if stretch > 2.0 { f64::NAN } else { 1.0 },
            amplitude: 0.0,
            bead_fraction: 1.0,
            phase: Phase::Homogeneous,
            newton_iterations: 3,
            residual: 0.0,
            profile: None,
            error_estimate: Some(ErrorEstimate { tension: 1e-6, amplitude: 2e-6 }),
        })
    }
    fn checkpoint(&self) -> Option<Checkpoint> {
        self.undoable.then(|| Checkpoint::new(self.stretch))
    }
    fn restore(&mut self, checkpoint: Checkpoint) -> bool {
        checkpoint.take::<f64>().map(|s| self.stretch = s).is_some()
    }
}

fn faulty(undoable: bool) -> Faulty {
    Faulty { stretch: 1.0, undoable, sleep: Duration::ZERO, fail: false }
}

#[test]
fn a_non_finite_answer_becomes_an_error_naming_the_field_and_the_step_is_undone() {
    let mut core = SolverCore::new(Box::new(faulty(true)), DEFAULT_MAX_JUMP_RATIO).unwrap();
    let (good, _) = core.answer(&command(1, 1.5));
    assert!(!good.is_error());
    assert_eq!((good.tension_error_estimate, good.amplitude_error_estimate), (1e-6, 2e-6));
    let (bad, _) = core.answer(&command(2, 2.5));
    assert!(bad.is_error());
    assert!(bad.error.contains("non-finite tension (NaN)"), "{}", bad.error);
    assert!(bad.error.contains("the cylinder is as it was"), "{}", bad.error);
    assert_eq!(core.model("").unwrap().stretch(), 1.5);
    assert_eq!(core.reference("").unwrap().stretch(), 1.5, "the theory reference did not move either");
    // A model that cannot undo says so.
    let mut core = SolverCore::new(Box::new(faulty(false)), DEFAULT_MAX_JUMP_RATIO).unwrap();
    let (bad, _) = core.answer(&command(1, 2.5));
    assert!(bad.error.contains("cannot undo"), "{}", bad.error);
}

/// Issue 13 item 5: a failed command showed a solve time of 0 ms (the run had spent 44 s failing).
#[test]
fn a_failed_step_carries_the_time_spent_failing() {
    let model = Faulty { stretch: 1.0, undoable: true, sleep: Duration::from_millis(30), fail: true };
    let mut core = SolverCore::new(Box::new(model), DEFAULT_MAX_JUMP_RATIO).unwrap();
    let (state, _) = core.answer(&command(1, 1.2));
    assert!(state.is_error() && state.error.contains("gave up"), "{}", state.error);
    assert!(state.solve_time >= 0.03, "solve_time {}", state.solve_time);
    assert_eq!(state.tension_error_estimate, RigState::NO_ESTIMATE);
}

/// The estimate fields: 0 for the closed-form theory, -1 for a model that gives none.
#[test]
fn error_estimates_map_to_the_rig_state() {
    let mut core = theory_core();
    let (state, _) = core.answer(&command(1, 1.0));
    assert_eq!((state.tension_error_estimate, state.amplitude_error_estimate), (0.0, 0.0));
    let wall = Wall1dModel::new(10.0, 40.0, GradientCoefficient::NeoHookean).unwrap();
    let mut core = SolverCore::new(Box::new(wall), DEFAULT_MAX_JUMP_RATIO).unwrap();
    let (state, _) = core.answer(&command(1, 1.0));
    assert!(!state.is_error());
    assert_eq!(state.tension_error_estimate, RigState::NO_ESTIMATE);
    assert_eq!(state.amplitude_error_estimate, RigState::NO_ESTIMATE);
}

/// Issue 14 item 3, in the core: each rig_id has its own cylinder; states echo the rig_id.
#[test]
fn each_rig_gets_its_own_cylinder_and_states_echo_its_id() {
    let factory = || -> Result<Box<dyn RigModel>, ModelBuildError> { Ok(Box::new(TheoryModel::new(10.0)?)) };
    let mut core =
        SolverCore::new(factory().unwrap(), DEFAULT_MAX_JUMP_RATIO).unwrap().with_factory(Box::new(factory));
    let a = |seq, s| command(seq, s).from_rig("/rig/a#1");
    let b = |seq, s| command(seq, s).from_rig("/rig/b#2");
    assert_eq!(core.answer(&a(1, 2.0)).0.rig_id, "/rig/a#1");
    let (state, _) = core.answer(&b(1, 1.5));
    assert_eq!(state.rig_id, "/rig/b#2");
    assert!(!state.is_error(), "{}", state.error);
    assert_eq!(core.model("/rig/a#1").unwrap().stretch(), 2.0);
    assert_eq!(core.model("/rig/b#2").unwrap().stretch(), 1.5);
    // b started from rest like a did: its answer is the theory's for the jump rest -> 1.5.
    let mut alone = TheoryModel::new(10.0).unwrap();
    assert_eq!(state.tension, alone.step(1.5).unwrap().tension);
    // Bounded: beyond MAX_SESSIONS the one idle longest expires, and is refused by name.
    for i in 0..MAX_SESSIONS {
        assert!(!core.answer(&command(1, 1.0).from_rig(&format!("/rig/r{i}#0"))).0.is_error());
    }
    assert_eq!(core.sessions(), MAX_SESSIONS);
    let (state, _) = core.answer(&a(2, 2.1));
    assert!(state.is_error() && state.error.contains("session expired"), "{}", state.error);
    // Without a factory the core serves one rig and refuses the second by name.
    let mut single = theory_core();
    assert!(!single.answer(&a(1, 1.0)).0.is_error());
    let (state, _) = single.answer(&b(1, 1.0));
    assert!(state.is_error() && state.error.contains("serves one rig, '/rig/a#1'"), "{}", state.error);
    assert!(!single.answer(&a(2, 1.1)).0.is_error());
}

/// Issue 14 item 7: after the early drop (a finite cylinder leaves the plateau before lambda2),
/// the homogeneous string reported bead_fraction = 1.0; the infinite theory did the same for a
/// metastable string on unloading (lambda_+ < stretch < lambda2).
#[test]
fn homogeneous_string_states_have_bead_fraction_0_and_bead_states_1_in_every_model() {
    let theory = Theory::new(10.0).unwrap();
    let co = theory.coexistence().unwrap();
    let sp = theory.spinodals().unwrap();
    let mut model = TheoryModel::new(10.0).unwrap();
    let bead = model.step(0.4).unwrap();
    assert_eq!((bead.phase, bead.bead_fraction), (Phase::Homogeneous, 1.0));
    model.step(2.0).unwrap();
    model.step(5.0).unwrap();
    let string = model.step(0.5 * (sp.lambda_plus + co.lambda2)).unwrap();
    assert_eq!((string.phase, string.bead_fraction), (Phase::Homogeneous, 0.0), "metastable string");
    // The 1-D wall model on L = 40 a drops to the string before lambda2 on loading.
    let mut wall = Wall1dModel::new(10.0, 40.0, GradientCoefficient::NeoHookean).unwrap();
    let mut dropped = None;
    let mut s = wall.stretch();
    while s < co.lambda2 {
        s = (s + 0.05).min(co.lambda2 - 1e-3);
        let answer = wall.step(s).unwrap();
        if answer.phase == Phase::Homogeneous {
            let expected = if s < bead_string_divide(10.0) { 1.0 } else { 0.0 };
            assert_eq!(answer.bead_fraction, expected, "stretch {s}");
            if s > sp.lambda_plus {
                dropped.get_or_insert(s);
            }
        }
        if s >= co.lambda2 - 1e-3 {
            break;
        }
    }
    let dropped = dropped.expect("the finite cylinder drops to the string before lambda2");
    println!("wall1d L = 40: homogeneous string from stretch {dropped} (lambda2 = {})", co.lambda2);
    assert!(dropped < co.lambda2);
}

/// Issue 13 item 5: a long in-process `report` printed nothing for minutes. It reports progress
/// (the CLI every 2 s; here after every command), counting failures, the last call at the end.
#[test]
fn an_in_process_run_reports_its_progress_and_failures() {
    use stretch_rig::app::report::{Progress, run_in_process_with_progress};
    use stretch_rig::scene::{Overrides, Scene};
    let text =
        "[cylinder]\ngamma = 10\n[protocol]\nspec = \"steps:1,1.5,50,1.6\"\n[outputs]\nrecord = false\n";
    let scene = Scene::parse(text, "t.toml", "t", &Overrides::default()).unwrap();
    let mut seen: Vec<Progress> = Vec::new();
    let record = run_in_process_with_progress(&scene, Duration::ZERO, |p| seen.push(p)).unwrap();
    assert_eq!(seen.len(), 4);
    assert_eq!(
        seen.iter().map(|p| (p.done, p.total, p.failed)).collect::<Vec<_>>(),
        [(1, 4, 0), (2, 4, 0), (3, 4, 1), (4, 4, 1)]
    );
    assert!(seen.windows(2).all(|w| w[1].elapsed_s >= w[0].elapsed_s));
    let failed = &record.states[2];
    assert!(failed.is_error() && failed.error.contains("jump") && failed.solve_time > 0.0, "{failed:?}");
}

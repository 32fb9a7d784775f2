//! The solver's command handling without a transport: [`SolverCore::answer`] turns a
//! `StretchCommand` into the `RigState` (and, for models that resolve the shape, the
//! `CylinderProfile`) of one quasi-static step of its model. It talks to `dyn RigModel` only, so a
//! new fidelity needs no change here; the ROS 2 solver node ([`crate::ros::solver`]) and the
//! in-process report run the same code.
//!
//! One cylinder per rig: the solver keeps a session (a model and its theory reference) per
//! `rig_id` of the commands, so two rigs on one solver never step each other's cylinder (see
//! `msg/msg/RigState.msg`). Every answer is made in [`SolverCore::answer`], which is also where
//! it is checked: an answer that is not `PHASE_ERROR` carries only finite values, and a refused
//! command leaves the rig's session as it was.

use std::collections::{HashMap, VecDeque};
use std::time::Instant;

use crate::numfmt::Short;
use crate::physics::load_control::TensionError;
use crate::physics::material::Material;
use crate::physics::model::{AxialProfile, ModelError, RigModel, StepAnswer, TheoryModel};
use crate::physics::theory::{STRETCH_MAX, STRETCH_MIN, TheoryError, check_stretch};

use super::material::model_field;
use super::messages::{CylinderProfile, RigState, StretchCommand};
use super::model::ModelBuildError;
use super::protocol::Command;

/// Default limit on one command's stretch change, as a factor either way. A quasi-static step
/// of more than x10 is almost surely a units or typing error (a model with a tighter limit
/// reports its own `JumpTooLarge`).
pub const DEFAULT_MAX_JUMP_RATIO: f64 = 10.0;

/// The largest `max_jump_ratio`: the ratio of the largest to the smallest stretch the models take.
pub const MAX_JUMP_RATIO_LIMIT: f64 = STRETCH_MAX / STRETCH_MIN;

/// Relative tolerance of the jump-ratio comparison: a jump of exactly the limit is accepted
/// although its quotient may round above it (`3.0 / 0.3 = 10.000000000000002`).
pub const JUMP_RATIO_TOLERANCE: f64 = 1e-12;

/// The most cylinders (rig sessions) a solver keeps; a new rig beyond them takes the place of
/// the session idle longest.
pub const MAX_SESSIONS: usize = 8;

/// How many expired rig ids the solver remembers, to refuse their commands by name instead of
/// answering them from a fresh cylinder at rest.
pub const MAX_EXPIRED_SESSIONS: usize = 1024;

/// The `seq` of the state a [`SolverCore::reset`] answers (no command has seq 0: rigs count from 1).
pub const RESET_SEQ: u64 = 0;

/// Floor of the tension scale in `error_vs_theory`, in `pi mu a^2`: the theory's tension is 0
/// at the zero-tension stretch, where a relative difference means nothing.
const TENSION_SCALE_FLOOR: f64 = 1e-12;

/// Builds the model of a new rig session (a fresh cylinder at rest, like the first one).
pub type ModelFactory = Box<dyn Fn() -> Result<Box<dyn RigModel>, ModelBuildError> + Send>;

/// Why a solver core cannot be made: the configuration is the user's to fix.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CoreError {
    #[error("the maximum jump ratio must be finite and > 1, got {}", Short(*value))]
    JumpRatio { value: f64 },
    #[error(transparent)]
    Gamma(#[from] ModelError),
}

/// Why a command was refused (the text of its `PHASE_ERROR` state).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Refusal {
    #[error(transparent)]
    Stretch(#[from] TheoryError),
    #[error(transparent)]
    Tension(#[from] TensionError),
    #[error("stretch rate must be finite, got {}", Short(*rate))]
    Rate { rate: f64 },
    #[error(
        "unknown control {value}: StretchCommand.control must be CONTROL_STRETCH (0, impose `stretch`) \
         or CONTROL_TENSION (1, impose `tension`)"
    )]
    Control { value: u8 },
    #[error(
        "stretch jump {} -> {} is a factor {}, more than this solver takes in one step (x{})",
        Short(*from), Short(*to), Short(*ratio), Short(*max_ratio)
    )]
    Jump { from: f64, to: f64, ratio: f64, max_ratio: f64 },
    #[error(transparent)]
    Model(#[from] ModelError),
    #[error(
        "the {model} model's answer at stretch {} has a non-finite {field} ({}); refused, {}",
        Short(*stretch), Short(*value),
        if *restored { "the cylinder is as it was" } else { "and the model cannot undo the step" }
    )]
    NonFinite { model: &'static str, stretch: f64, field: String, value: f64, restored: bool },
    #[error("the theory reference refused stretch {}: {reason}", Short(*stretch))]
    Reference { stretch: f64, reason: String },
    #[error(
        "rig '{rig_id}': its session expired (this solver keeps at most {MAX_SESSIONS} rigs' \
         cylinders and gave its place to a newer rig); start a new rig run"
    )]
    SessionExpired { rig_id: String },
    #[error(
        "rig '{rig_id}' refused: this solver serves one rig, '{serving}' (it was built without a \
         model factory for more cylinders)"
    )]
    OneRigOnly { rig_id: String, serving: String },
    #[error("cannot build a cylinder for rig '{rig_id}': {reason}")]
    NewSession { rig_id: String, reason: String },
}

/// One rig's cylinder: its model and the infinite-cylinder theory fed the same accepted
/// commands (for `error_vs_theory`).
struct Session {
    model: Box<dyn RigModel>,
    reference: TheoryModel,
    /// [`SolverCore::clock`] at the last command.
    last_used: u64,
}

/// The command handling of the solver, without DDS: validation, the model step, the answer.
pub struct SolverCore {
    sessions: HashMap<String, Session>,
    /// The model the first rig gets.
    first: Option<Box<dyn RigModel>>,
    /// Builds the models of further rigs; without it the core serves one rig.
    factory: Option<ModelFactory>,
    /// Oldest first, at most [`MAX_EXPIRED_SESSIONS`].
    expired: VecDeque<String>,
    /// Commands handled so far (orders the sessions by last use).
    clock: u64,
    name: &'static str,
    /// `RigState.model`: the fidelity and, unless neo-Hookean, the law (see
    /// [`model_field`]).
    model_field: String,
    gamma: f64,
    /// The law of every cylinder (the factory's are the first one's) and of their references.
    material: Material,
    max_jump_ratio: f64,
    /// Whether answers carry the shape for `/rig/profile` (off: no profile publisher at all).
    publish_profile: bool,
    expected_readers: ExpectedReaders,
}

/// How many readers each output topic must have matched before the first answer goes out. A
/// RustDDS writer matches a new reader up to about a second after the reader has seen the writer,
/// and a reliable volatile writer does not deliver to a reader it has not matched: an in-process
/// recorder or Rerun bridge that is "ready" (its readers see every writer) could still miss the
/// first answers without this. Waited for at most [`READER_WAIT`], once.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ExpectedReaders {
    pub state: usize,
    pub tension: usize,
    pub amplitude: usize,
    pub profile: usize,
}

/// The longest the solver holds its first answer for [`ExpectedReaders`].
pub const READER_WAIT: std::time::Duration = std::time::Duration::from_secs(5);

/// The first non-finite value of a state and its profile, by field name.
fn first_non_finite(state: &RigState, profile: Option<&AxialProfile>) -> Option<(String, f64)> {
    let scalars = [
        ("stretch", state.stretch),
        ("gamma", state.gamma),
        ("tension", state.tension),
        ("amplitude", state.amplitude),
        ("bead_fraction", state.bead_fraction),
        ("solve_time", state.solve_time),
        ("residual", state.residual),
        ("error_vs_theory", state.error_vs_theory),
        ("tension_error_estimate", state.tension_error_estimate),
        ("amplitude_error_estimate", state.amplitude_error_estimate),
    ];
    if let Some(&(field, value)) = scalars.iter().find(|(_, v)| !v.is_finite()) {
        return Some((field.to_owned(), value));
    }
    let profile = profile?;
    for (name, values) in [
        ("z", &profile.z),
        ("radius", &profile.radius),
        ("stretch", &profile.stretch),
        ("pressure", &profile.pressure),
    ] {
        if let Some((i, &value)) = values.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Some((format!("profile.{name}[{i}]"), value));
        }
    }
    None
}

impl SolverCore {
    /// A core whose first rig gets `model`; a second rig is refused unless
    /// [`with_factory`](Self::with_factory) says how to build more cylinders.
    pub fn new(model: Box<dyn RigModel>, max_jump_ratio: f64) -> Result<Self, CoreError> {
        if !(max_jump_ratio.is_finite() && max_jump_ratio > 1.0) {
            return Err(CoreError::JumpRatio { value: max_jump_ratio });
        }
        let material = model.material();
        TheoryModel::with_material(model.gamma(), material)?;
        Ok(Self {
            name: model.name(),
            model_field: model_field(model.name(), &material),
            gamma: model.gamma(),
            material,
            sessions: HashMap::new(),
            first: Some(model),
            factory: None,
            expired: VecDeque::new(),
            clock: 0,
            max_jump_ratio,
            publish_profile: true,
            expected_readers: ExpectedReaders::default(),
        })
    }

    /// A new jump limit, checked as in [`new`](Self::new); it applies from the next command on,
    /// for every rig's cylinder.
    pub fn set_max_jump_ratio(&mut self, max_jump_ratio: f64) -> Result<(), CoreError> {
        if !(max_jump_ratio.is_finite() && max_jump_ratio > 1.0) {
            return Err(CoreError::JumpRatio { value: max_jump_ratio });
        }
        self.max_jump_ratio = max_jump_ratio;
        Ok(())
    }

    /// The jump limit in force.
    pub fn max_jump_ratio(&self) -> f64 {
        self.max_jump_ratio
    }

    /// Serves up to [`MAX_SESSIONS`] rigs at once, each on a cylinder `factory` builds.
    pub fn with_factory(mut self, factory: ModelFactory) -> Self {
        self.factory = Some(factory);
        self
    }

    /// Turns `/rig/profile` on or off (on by default; a scene turns it off when nothing consumes
    /// it, and then the node creates no profile publisher).
    pub fn with_profile(mut self, publish: bool) -> Self {
        self.publish_profile = publish;
        self
    }

    /// Readers to wait for before the first answer (see [`ExpectedReaders`]).
    pub fn with_expected_readers(mut self, readers: ExpectedReaders) -> Self {
        self.expected_readers = readers;
        self
    }

    /// The readers the node waits for before its first answer.
    pub fn expected_readers(&self) -> ExpectedReaders {
        self.expected_readers
    }

    pub fn publishes_profile(&self) -> bool {
        self.publish_profile
    }

    /// The fidelity: `theory`, `wall1d` or `fem`.
    pub fn model_name(&self) -> &'static str {
        self.name
    }

    /// What the states' `model` says: the fidelity, and the law unless neo-Hookean.
    pub fn model_field(&self) -> &str {
        &self.model_field
    }

    /// The law of the cylinders.
    pub fn material(&self) -> Material {
        self.material
    }

    pub fn gamma(&self) -> f64 {
        self.gamma
    }

    /// The model of rig `rig_id`'s cylinder (`None` before its first command).
    pub fn model(&self, rig_id: &str) -> Option<&dyn RigModel> {
        self.sessions.get(rig_id).map(|s| s.model.as_ref())
    }

    /// The theory reference of rig `rig_id`'s cylinder (`None` before its first command).
    pub fn reference(&self, rig_id: &str) -> Option<&TheoryModel> {
        self.sessions.get(rig_id).map(|s| &s.reference)
    }

    /// How many rigs have a cylinder.
    pub fn sessions(&self) -> usize {
        self.sessions.len()
    }

    /// The answer to one command: a state with the model's step, or a `PHASE_ERROR` state naming
    /// what was wrong. A rejected command leaves the rig's cylinder as it was; a rejection's
    /// `solve_time` is the time spent on it (a failed model step included).
    pub fn answer(&mut self, command: &StretchCommand) -> (RigState, Option<CylinderProfile>) {
        let control = command.command();
        let refusal = match control {
            _ if command.has_rate && !command.rate.is_finite() => Some(Refusal::Rate { rate: command.rate }),
            Err(value) => Some(Refusal::Control { value }),
            Ok(_) => None,
        };
        if let Some(refusal) = refusal {
            let mut state = RigState::rejection(
                command.seq,
                command.stretch,
                self.gamma,
                &self.model_field,
                refusal.to_string(),
            );
            self.clock += 1;
            if let Ok(Command::Tension(t)) = control {
                (state.stretch, state.tension) = (f64::NAN, t);
            }
            command.rig_id.clone_into(&mut state.rig_id);
            return (state, None);
        }
        let control = control.expect("an unknown control is refused above");
        self.answer_control(command.seq, &command.rig_id, control)
    }

    /// The answer to one command that imposes a stretch or (load control) a tension, as
    /// [`answer`](Self::answer). For a tension command the state's `stretch` is the mean stretch
    /// the cylinder took, `error_vs_theory` compares that stretch with the theory's (the tension
    /// is imposed), and a rejection echoes the commanded tension with a NaN stretch.
    pub fn answer_control(
        &mut self,
        seq: u64,
        rig_id: &str,
        control: Command,
    ) -> (RigState, Option<CylinderProfile>) {
        let started = Instant::now();
        self.clock += 1;
        let (mut state, profile) = match self.try_answer(seq, rig_id, control) {
            Ok(answer) => answer,
            Err(refusal) => {
                let commanded = match control {
                    Command::Stretch(s) => s,
                    Command::Tension(_) => f64::NAN,
                };
                let mut state =
                    RigState::rejection(seq, commanded, self.gamma, &self.model_field, refusal.to_string());
                if let Command::Tension(t) = control {
                    state.tension = t;
                }
                state.solve_time = started.elapsed().as_secs_f64();
                (state, None)
            }
        };
        rig_id.clone_into(&mut state.rig_id);
        (state, profile)
    }

    /// The session of `rig_id`, made (from the first model or the factory) on its first command.
    fn session(&mut self, rig_id: &str) -> Result<&mut Session, Refusal> {
        if !self.sessions.contains_key(rig_id) {
            if self.expired.iter().any(|id| id == rig_id) {
                return Err(Refusal::SessionExpired { rig_id: rig_id.to_owned() });
            }
            let session = self.fresh_session(rig_id)?;
            self.insert_session(rig_id, session);
        }
        let session = self.sessions.get_mut(rig_id).expect("inserted above");
        session.last_used = self.clock;
        Ok(session)
    }

    /// A cylinder at rest for `rig_id`: the first model while it is unused, else the factory's.
    fn fresh_session(&mut self, rig_id: &str) -> Result<Session, Refusal> {
        let model = match (self.first.take(), &self.factory) {
            (Some(model), _) => model,
            (None, Some(factory)) => factory()
                .map_err(|e| Refusal::NewSession { rig_id: rig_id.to_owned(), reason: e.to_string() })?,
            (None, None) => {
                let serving = self.sessions.keys().next().cloned().unwrap_or_default();
                return Err(Refusal::OneRigOnly { rig_id: rig_id.to_owned(), serving });
            }
        };
        let reference = TheoryModel::with_material(model.gamma(), self.material)
            .map_err(|e| Refusal::NewSession { rig_id: rig_id.to_owned(), reason: e.to_string() })?;
        Ok(Session { model, reference, last_used: self.clock })
    }

    /// Keeps `session` for `rig_id` (in place of its old one), expiring the session idle longest
    /// when [`MAX_SESSIONS`] other rigs have one.
    fn insert_session(&mut self, rig_id: &str, session: Session) {
        if self.sessions.remove(rig_id).is_none()
            && self.sessions.len() >= MAX_SESSIONS
            && let Some(idle) =
                self.sessions.iter().min_by_key(|(_, s)| s.last_used).map(|(id, _)| id.clone())
        {
            self.sessions.remove(&idle);
            if self.expired.len() >= MAX_EXPIRED_SESSIONS {
                self.expired.pop_front();
            }
            self.expired.push_back(idle);
        }
        self.expired.retain(|id| id != rig_id);
        self.sessions.insert(rig_id.to_owned(), session);
    }

    /// `srv/Reset.srv`: rig `rig_id`'s cylinder back to rest — a fresh one, as its first command
    /// would get (an expired or unknown `rig_id` gets one too) — and its state there: the answer
    /// to a command of seq [`RESET_SEQ`] to the rest stretch. When no fresh cylinder can be made
    /// the old one is kept and the answer is a `PHASE_ERROR` naming why.
    pub fn reset(&mut self, rig_id: &str) -> RigState {
        let started = Instant::now();
        self.clock += 1;
        let answered = self.fresh_session(rig_id).and_then(|session| {
            let rest = session.model.stretch();
            let old = self.sessions.remove(rig_id);
            self.insert_session(rig_id, session);
            let answer = self.try_answer(RESET_SEQ, rig_id, Command::Stretch(rest));
            if answer.is_err()
                && let Some(old) = old
            {
                // The fresh cylinder did not answer at rest: keep the one the rig had.
                self.sessions.insert(rig_id.to_owned(), old);
            }
            answer.map(|(state, _)| state)
        });
        let mut state = answered.unwrap_or_else(|refusal| {
            let mut state =
                RigState::rejection(RESET_SEQ, f64::NAN, self.gamma, &self.model_field, refusal.to_string());
            state.solve_time = started.elapsed().as_secs_f64();
            state
        });
        rig_id.clone_into(&mut state.rig_id);
        state
    }

    fn try_answer(
        &mut self,
        seq: u64,
        rig_id: &str,
        control: Command,
    ) -> Result<(RigState, Option<CylinderProfile>), Refusal> {
        // Cheap checks before a session is made.
        match control {
            Command::Stretch(s) => {
                check_stretch(s)?;
            }
            Command::Tension(t) if !t.is_finite() => return Err(TensionError::NotFinite { value: t }.into()),
            Command::Tension(_) => {}
        }
        let (gamma, name, max_ratio, publish_profile) =
            (self.gamma, self.name, self.max_jump_ratio, self.publish_profile);
        let field = self.model_field.clone();
        let session = self.session(rig_id)?;
        // The reference steps on a copy, kept only if the whole answer is accepted.
        let mut reference = session.reference.clone();
        let checkpoint;
        let (answer, solve_time, error_vs_theory, at) = match control {
            Command::Stretch(to) => {
                let from = session.model.stretch();
                // Both are within the models' stretch range, so the quotient is finite.
                let ratio = (to / from).max(from / to);
                if ratio > max_ratio * (1.0 + JUMP_RATIO_TOLERANCE) {
                    return Err(Refusal::Jump { from, to, ratio, max_ratio });
                }
                let theory = reference
                    .step(to)
                    .map_err(|e| Refusal::Reference { stretch: to, reason: e.to_string() })?;
                checkpoint = session.model.checkpoint();
                // Models are quasi-static: a requested rate is accepted and not used.
                let start = Instant::now();
                let answer: StepAnswer = session.model.step(to)?;
                let solve_time = start.elapsed().as_secs_f64();
                let error = (answer.tension - theory.tension) / theory.tension.abs().max(TENSION_SCALE_FLOOR);
                (answer, solve_time, error, to)
            }
            Command::Tension(t) => {
                // No jump limit: a snap-through is the physics of load control. The model checks
                // the tension (and names the range) before the reference does.
                checkpoint = session.model.checkpoint();
                let start = Instant::now();
                let answer: StepAnswer = session.model.step_tension(t)?;
                let solve_time = start.elapsed().as_secs_f64();
                let theory = match reference.step_tension(t) {
                    Ok(theory) => theory,
                    Err(e) => {
                        if let Some(c) = checkpoint {
                            session.model.restore(c);
                        }
                        return Err(Refusal::Reference { stretch: answer.stretch, reason: e.to_string() });
                    }
                };
                let error = (answer.stretch - theory.stretch) / theory.stretch;
                let at = answer.stretch;
                (answer, solve_time, error, at)
            }
        };
        let state = RigState::from_answer(seq, &answer, gamma, &field, solve_time, error_vs_theory);
        let profile = answer
            .profile
            .as_ref()
            .filter(|_| publish_profile)
            .map(|p| CylinderProfile::from_profile(seq, p));
        if let Some((field, value)) = first_non_finite(&state, answer.profile.as_ref()) {
            let restored = checkpoint.is_some_and(|c| session.model.restore(c));
            if !restored {
                // The model moved on: keep the reference with it.
                session.reference = reference;
            }
            return Err(Refusal::NonFinite { model: name, stretch: at, field, value, restored });
        }
        session.reference = reference;
        Ok((state, profile))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn command(seq: u64, stretch: f64) -> StretchCommand {
        StretchCommand::quasi_static(seq, stretch)
    }

    #[test]
    fn bad_commands_get_error_states_and_the_solver_keeps_serving() {
        let mut core =
            SolverCore::new(Box::new(TheoryModel::new(10.0).unwrap()), DEFAULT_MAX_JUMP_RATIO).unwrap();
        let (good, _) = core.answer(&command(1, 1.0));
        assert_eq!(good.phase, RigState::PHASE_SEPARATED);
        assert_eq!(good.error_vs_theory, 0.0);
        assert_eq!(good.model, "theory");
        for (seq, stretch, needle) in [
            (2, f64::NAN, "finite"),
            (3, 0.0, "> 0"),
            (4, -1.0, "> 0"),
            (5, f64::INFINITY, "finite"),
            (6, 50.0, "jump"),
        ] {
            let (state, profile) = core.answer(&command(seq, stretch));
            assert!(state.is_error(), "{stretch}");
            assert_eq!(state.seq, seq);
            assert!(state.error.contains(needle), "{}", state.error);
            assert!(profile.is_none());
        }
        let mut with_bad_rate = command(7, 1.1);
        with_bad_rate.has_rate = true;
        with_bad_rate.rate = f64::NAN;
        assert!(core.answer(&with_bad_rate).0.error.contains("rate"));
        assert_eq!(core.model("").unwrap().stretch(), 1.0);
        let (again, _) = core.answer(&command(8, 1.0));
        assert_eq!((again.tension, again.phase, again.seq), (good.tension, good.phase, 8));
    }

    #[test]
    fn a_model_with_a_shape_answers_with_a_profile_of_the_same_seq() {
        let model = crate::physics::wall1d::Wall1dModel::new(
            10.0,
            40.0,
            crate::physics::theory::GradientCoefficient::NeoHookean,
        )
        .unwrap();
        let mut core = SolverCore::new(Box::new(model), DEFAULT_MAX_JUMP_RATIO).unwrap();
        let (state, profile) = core.answer(&command(3, 1.2));
        assert_eq!((state.model.as_str(), state.phase), ("wall1d", RigState::PHASE_SEPARATED));
        assert!(state.newton_iterations > 0 && state.error.is_empty());
        // Finite cylinder: near, not at, the infinite-cylinder plateau.
        assert!(
            state.error_vs_theory != 0.0 && state.error_vs_theory.abs() < 1e-3,
            "{}",
            state.error_vs_theory
        );
        let profile = profile.expect("wall1d publishes its shape");
        assert_eq!(profile.seq, 3);
        let n = profile.z.len();
        assert!(
            n > 100 && profile.radius.len() == n && profile.stretch.len() == n && profile.pressure.is_empty()
        );
        assert!(profile.z.windows(2).all(|w| w[1] > w[0]), "current z ascending");
        let (bad, none) = core.answer(&command(4, f64::NAN));
        assert!(bad.is_error() && none.is_none());
    }

    #[test]
    fn a_reset_puts_the_rigs_cylinder_back_to_rest_and_keeps_the_others() {
        let model = || Box::new(TheoryModel::new(10.0).unwrap()) as Box<dyn RigModel>;
        let mut core = SolverCore::new(model(), DEFAULT_MAX_JUMP_RATIO)
            .unwrap()
            .with_factory(Box::new(move || Ok(model())));
        let rest = core.reset("a");
        let zero_tension = TheoryModel::new(10.0).unwrap().stretch();
        assert_eq!(
            (rest.seq, rest.rig_id.as_str(), rest.stretch),
            (RESET_SEQ, "a", zero_tension),
            "{rest:?}"
        );
        assert!(!rest.is_error() && rest.tension.abs() < 1e-12, "{rest:?}");
        for (seq, stretch) in [(1, 1.0), (2, 2.0)] {
            assert!(!core.answer(&command(seq, stretch).from_rig("a")).0.is_error());
        }
        core.answer(&command(1, 1.5).from_rig("b"));
        let again = core.reset("a");
        assert_eq!((again.stretch, again.tension), (rest.stretch, rest.tension));
        assert_eq!(core.model("a").unwrap().stretch(), zero_tension);
        assert_eq!(core.model("b").unwrap().stretch(), 1.5, "another rig's cylinder is untouched");
        // The next command's jump is checked from the rest stretch: 0.21 -> 2.5 is x11.7 > x10.
        let jump = core.answer(&command(3, 2.5).from_rig("a")).0;
        assert!(jump.is_error() && jump.error.contains("jump"), "{jump:?}");
        // A core without a factory cannot make a second cylinder: the reset says so, and the old
        // cylinder stays.
        let mut single = SolverCore::new(model(), DEFAULT_MAX_JUMP_RATIO).unwrap();
        single.answer(&command(1, 1.0).from_rig("a"));
        let refused = single.reset("a");
        assert!(refused.is_error() && refused.error.contains("serves one rig"), "{refused:?}");
        assert_eq!(single.model("a").unwrap().stretch(), 1.0);
    }

    #[test]
    fn tension_commands_mix_with_stretch_commands_and_bad_tensions_keep_the_state() {
        let mut core =
            SolverCore::new(Box::new(TheoryModel::new(10.0).unwrap()), DEFAULT_MAX_JUMP_RATIO).unwrap();
        let (a, _) = core.answer_control(1, "", Command::Stretch(0.4));
        assert_eq!(a.phase, RigState::PHASE_HOMOGENEOUS);
        // Load past T_max = 10.738: a snap to the string at 10.8 (a x10+ stretch jump, allowed).
        let (b, _) = core.answer_control(2, "", Command::Tension(10.8));
        assert!(!b.is_error() && b.stretch > 6.9 && b.tension == 10.8, "{b:?}");
        assert_eq!(b.error_vs_theory, 0.0);
        for (seq, t, needle) in [(3, f64::NAN, "finite"), (4, -1e250, "beyond"), (5, 1e150, "beyond")] {
            let (bad, _) = core.answer_control(seq, "", Command::Tension(t));
            assert!(bad.is_error() && bad.error.contains(needle), "{}", bad.error);
            assert!(bad.stretch.is_nan());
        }
        assert_eq!(core.model("").unwrap().stretch(), b.stretch);
        // Back to stretch control from the string state.
        let (c, _) = core.answer_control(6, "", Command::Stretch(5.0));
        assert!(!c.is_error() && c.phase == RigState::PHASE_HOMOGENEOUS, "{c:?}");
    }

    #[test]
    fn a_command_says_its_control_and_an_unknown_one_is_refused_naming_the_allowed_values() {
        let mut core =
            SolverCore::new(Box::new(TheoryModel::new(10.0).unwrap()), DEFAULT_MAX_JUMP_RATIO).unwrap();
        let (a, _) = core.answer(&command(1, 0.4));
        let (b, _) = core.answer(&StretchCommand::imposing(2, Command::Tension(10.8)));
        assert!(!b.is_error() && b.tension == 10.8 && b.stretch > 6.9, "{b:?}");
        let mut odd = StretchCommand::imposing(3, Command::Tension(9.0));
        odd.control = 7;
        let (refused, _) = core.answer(&odd);
        assert!(refused.is_error(), "{refused:?}");
        for needle in ["unknown control 7", "CONTROL_STRETCH (0", "CONTROL_TENSION (1"] {
            assert!(refused.error.contains(needle), "{}", refused.error);
        }
        assert_eq!(core.model("").unwrap().stretch(), b.stretch, "the state is kept");
        // A bad rate of a tension command echoes the tension.
        let mut fast = StretchCommand::imposing(4, Command::Tension(9.0));
        (fast.has_rate, fast.rate) = (true, f64::INFINITY);
        let (rate, _) = core.answer(&fast);
        assert!(rate.error.contains("rate") && rate.tension == 9.0 && rate.stretch.is_nan(), "{rate:?}");
        assert!(a.stretch == 0.4 && !a.is_error());
    }

    #[test]
    fn the_jump_limit_is_checked() {
        let model = || Box::new(TheoryModel::new(10.0).unwrap());
        assert!(SolverCore::new(model(), 1.0).is_err());
        assert!(SolverCore::new(model(), f64::NAN).is_err());
    }
}

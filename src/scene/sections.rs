//! The validation of a scene, one function per section: each takes its section as written
//! (with the command-line overrides applied) and returns its typed, checked values, or the first
//! problem with its key and line.

use std::ops::Range;
use std::path::PathBuf;

use toml::Spanned;

use crate::numfmt::Short;
use crate::physics::material::Material;
use crate::physics::theory::{Theory, check_gamma};
use crate::report::PaperFigure;
use crate::rig::core::{DEFAULT_MAX_JUMP_RATIO, MAX_JUMP_RATIO_LIMIT};
use crate::rig::material::{I2_FRACTION_KEY, JM_KEY, LawKind, material_from};
use crate::rig::model::{DEFAULT_LENGTH, ModelKind, ModelSpec, ModelSpecError, check_length};
use crate::rig::options::{
    DEFAULT_ANSWER_TIMEOUT_S, DEFAULT_DISCOVERY_TIMEOUT_S, DEFAULT_SETTLE_S, MAX_SETTLE_S, MAX_TIMEOUT_S,
};
use crate::rig::protocol::{
    Command, DEFAULT_PROTOCOL, Protocol, ProtocolError, Segment as ProtocolSegment, StretchPoint,
};
use crate::ros::context::MAX_DOMAIN_ID;
use crate::ros::{DEFAULT_NAMESPACE, DEFAULT_RIG_NODE, DEFAULT_SOLVER_NODE, NodeIdentity, TOPIC_PROFILE};

use super::check::Checker;
use super::file::{
    Choice, CylinderSection, MaterialSection, ModelSection, OutputsSection, ProtocolSection, RosSection,
    SceneSection, Segment, StretchValue, names, quoted_names,
};
use super::rerun::RerunOutput;
use super::{ALL_TOPICS, DEFAULT_BAG_DIR, Outputs, RosSettings, SceneError};

/// `[scene] name`, or `default_name`: it names the bag folder.
pub(super) fn scene_name(
    check: &Checker,
    s: &SceneSection,
    default_name: &str,
) -> Result<String, SceneError> {
    let name = match &s.name {
        Some(n) => (n.get_ref().clone(), Some(n.span())),
        None => (default_name.to_owned(), None),
    };
    let name_ok = !name.0.is_empty()
        && name.0.chars().all(|c| c.is_ascii_alphanumeric() || "_-.".contains(c))
        && !name.0.starts_with('.');
    if !name_ok {
        return check.invalid(
            name.1.as_ref(),
            format!(
                "[scene] name '{}' must be letters, digits, '_', '-' or '.' (it names the bag folder)",
                name.0
            ),
        );
    }
    Ok(name.0)
}

/// `[cylinder]`: Gamma (or the SI values it is made of) and the length.
pub(super) struct Cylinder {
    pub gamma: f64,
    pub gamma_si: Option<(f64, f64, f64)>,
    /// The length and its span, when given.
    pub length: Option<(f64, Range<usize>)>,
}

pub(super) fn cylinder(
    check: &Checker,
    c: &CylinderSection,
    notes: &mut Vec<String>,
) -> Result<Cylinder, SceneError> {
    let (gamma, gamma_si) = match (&c.gamma, &c.gamma_si, &c.mu, &c.radius) {
        (Some(g), None, None, None) => {
            let value = *g.get_ref();
            let gamma = check_gamma(value)
                .or_else(|e| check.invalid(Some(&g.span()), format!("[cylinder] gamma: {e}")))?;
            (gamma, None)
        }
        (Some(g), _, _, _) => {
            return check.invalid(
                Some(&g.span()),
                "[cylinder] give either gamma (= gamma/(mu a)) or gamma_si with mu and radius, not both",
            );
        }
        (None, Some(g), Some(mu), Some(r)) => {
            let g_si = check.positive("[cylinder] gamma_si", g, " N/m")?;
            let mu_si = check.positive("[cylinder] mu", mu, " Pa")?;
            let r_si = check.positive("[cylinder] radius", r, " m")?;
            let gamma = g_si / (mu_si * r_si);
            let gamma = check_gamma(gamma).or_else(|e| {
                check.invalid(
                    Some(&g.span()),
                    format!("[cylinder] gamma_si/(mu radius) = {}: {e}", Short(gamma)),
                )
            })?;
            notes.push(format!("Gamma = gamma/(mu a) = {g_si} N/m / ({mu_si} Pa x {r_si} m) = {gamma}"));
            (gamma, Some((g_si, mu_si, r_si)))
        }
        (None, None, None, None) => {
            return check.invalid(None, "[cylinder] needs gamma (or gamma_si, mu and radius in SI units)");
        }
        (None, g, mu, r) => {
            let missing: Vec<&str> =
                [("gamma_si", g.is_none()), ("mu", mu.is_none()), ("radius", r.is_none())]
                    .into_iter()
                    .filter_map(|(k, m)| m.then_some(k))
                    .collect();
            let span = g.as_ref().or(mu.as_ref()).or(r.as_ref()).map(|s| s.span());
            return check.invalid(
                span.as_ref(),
                format!(
                    "[cylinder] SI units need gamma_si, mu and radius together; missing {}",
                    missing.join(", ")
                ),
            );
        }
    };
    let length = match &c.length {
        Some(l) => {
            let v = *l.get_ref();
            if let Err(e) = check_length(v) {
                return check.invalid(Some(&l.span()), format!("[cylinder] {e}"));
            }
            Some((v, l.span()))
        }
        None => None,
    };
    Theory::new(gamma).or_else(|e| check.invalid(None, e.to_string()))?;
    Ok(Cylinder { gamma, gamma_si, length })
}

/// A key naming one of `T`'s variants (`T::default()` when absent), or the error listing them.
fn choice<T: clap::ValueEnum + Copy + Default>(
    check: &Checker,
    key: &str,
    value: &Option<Spanned<Choice<T>>>,
) -> Result<T, SceneError> {
    match value.as_ref().map(|v| (v.get_ref(), v.span())) {
        None => Ok(T::default()),
        Some((Choice::Known(known), _)) => Ok(*known),
        Some((Choice::Unknown(other), span)) => {
            check.invalid(Some(&span), format!("{key} = \"{other}\" is not one of {}", quoted_names::<T>()))
        }
    }
}

/// `[material]`: the law and its parameter, checked by [`material_from`] (the flags' check).
pub(super) fn material(check: &Checker, m: &MaterialSection) -> Result<Material, SceneError> {
    let law_span = m.law.as_ref().map(|l| l.span());
    let law: LawKind = choice(check, "[material] law", &m.law)?;
    let value = |v: &Option<Spanned<f64>>| v.as_ref().map(|v| *v.get_ref());
    material_from(law, value(&m.i2_fraction), value(&m.jm)).or_else(|e| {
        let span = match e.key() {
            key if key == I2_FRACTION_KEY => m.i2_fraction.as_ref().map(|v| v.span()),
            key if key == JM_KEY => m.jm.as_ref().map(|v| v.span()),
            _ => None,
        };
        check.invalid(span.or(law_span).as_ref(), format!("[material] {e}"))
    })
}

/// `[model]`: the model and its options for a cylinder of `material`, and the jump limit.
pub(super) fn model(
    check: &Checker,
    m: &ModelSection,
    cylinder: &Cylinder,
    material: Material,
    notes: &mut Vec<String>,
) -> Result<(ModelSpec, f64), SceneError> {
    let (gamma, length) = (cylinder.gamma, &cylinder.length);
    let kind_span = m.kind.as_ref().map(|k| k.span());
    let kind: ModelKind = choice(check, "[model] kind", &m.kind)?;
    let mesh_keys: Vec<(&str, Range<usize>)> = [
        ("radial", m.radial.as_ref().map(|s| s.span())),
        ("axial", m.axial.as_ref().map(|s| s.span())),
        ("grading", m.grading.as_ref().map(|s| s.span())),
        ("accuracy", m.accuracy.as_ref().map(|s| s.span())),
    ]
    .into_iter()
    .filter_map(|(k, s)| s.map(|s| (k, s)))
    .collect();
    if kind != ModelKind::Fem
        && let Some((key, span)) = mesh_keys.first()
    {
        return check
            .invalid(Some(span), format!("[model] {key} is a FEM option; kind = \"{kind}\" takes none"));
    }
    let length_value = length.as_ref().map_or(DEFAULT_LENGTH, |l| l.0);
    let model = match kind {
        ModelKind::Theory => {
            if let Some((l, _)) = length {
                notes.push(format!(
                    "the theory is the infinite cylinder: length = {l} is not used by the model"
                ));
            }
            ModelSpec::Theory
        }
        ModelKind::Wall1d => ModelSpec::Wall1d { length: length_value },
        ModelKind::Fem => ModelSpec::fem_from_keys(
            gamma,
            length_value,
            m.radial.as_ref().map(|v| *v.get_ref()),
            m.axial.as_ref().map(|v| *v.get_ref()),
            m.grading.as_ref().map(|v| *v.get_ref()),
            m.accuracy.as_ref().map(|v| *v.get_ref()),
        ),
    };
    if let Err(e) = model.validate(gamma, material) {
        let span = match &e {
            ModelSpecError::Length(_) => length.as_ref().map(|l| l.1.clone()),
            ModelSpecError::NoPhaseSeparation { .. } => kind_span.clone(),
            ModelSpecError::TooCoarse { .. } => {
                m.axial.as_ref().map(|s| s.span()).or(length.as_ref().map(|l| l.1.clone()))
            }
            other => mesh_keys.iter().find(|(k, _)| *k == other.key()).map(|(_, s)| s.clone()),
        };
        let section = if matches!(e, ModelSpecError::Length(_)) { "cylinder" } else { "model" };
        return check.invalid(span.as_ref(), format!("[{section}] {e}"));
    }
    if let (Some(accuracy), Some((key, _))) = (&m.accuracy, mesh_keys.iter().find(|(k, _)| *k != "accuracy"))
    {
        return check.invalid(
            Some(&accuracy.span()),
            format!(
                "[model] accuracy chooses the mesh: give either accuracy or {key} (the fixed mesh), not both"
            ),
        );
    }
    let max_jump_ratio = match &m.max_jump_ratio {
        None => DEFAULT_MAX_JUMP_RATIO,
        Some(r) if *r.get_ref() > 1.0 && *r.get_ref() <= MAX_JUMP_RATIO_LIMIT => *r.get_ref(),
        Some(r) => {
            return check.invalid(
                Some(&r.span()),
                format!(
                    "[model] max_jump_ratio must be > 1 and at most {} (the ratio of the largest to \
                     the smallest stretch), got {}",
                    Short(MAX_JUMP_RATIO_LIMIT),
                    Short(*r.get_ref())
                ),
            );
        }
    };
    Ok((model, max_jump_ratio))
}

/// `[protocol]`: the protocol in `--protocol` syntax and its commands for the cylinder of
/// `theory` (its law's `min`, within its locking stretches, tensions its states carry).
pub(super) fn protocol(
    check: &Checker,
    p: &ProtocolSection,
    theory: &Theory,
) -> Result<(Protocol, Vec<Command>), SceneError> {
    let bad = |span: Option<Range<usize>>| {
        move |e: ProtocolError| check.error(span.as_ref(), format!("[protocol] {e}"))
    };
    let (protocol, protocol_span) = match (&p.spec, &p.segments) {
        (Some(_), Some(segments)) if !segments.is_empty() => {
            return check
                .invalid(Some(&segments[0].span()), "[protocol] give either spec or segments, not both");
        }
        (Some(spec), _) => {
            (Protocol::parse(spec.get_ref()).map_err(bad(Some(spec.span())))?, Some(spec.span()))
        }
        (None, Some(segments)) if !segments.is_empty() => {
            let typed =
                segments.iter().map(|segment| typed_segment(check, segment)).collect::<Result<_, _>>()?;
            let span = Some(segments[0].span());
            (Protocol::new(typed).map_err(bad(span.clone()))?, span)
        }
        (None, Some(_)) => return check.invalid(None, "[protocol] segments is empty"),
        (None, None) => (Protocol::parse(DEFAULT_PROTOCOL).map_err(bad(None))?, None),
    };
    let commands = protocol.commands_for(theory).map_err(bad(protocol_span))?;
    Ok((protocol, commands))
}

/// `[ros]`: the domain, namespace, node names and the rig's waits.
pub(super) fn ros(check: &Checker, r: &RosSection) -> Result<RosSettings, SceneError> {
    let domain_id = match &r.domain_id {
        None => None,
        Some(d) => match u16::try_from(*d.get_ref()) {
            Ok(id) if id <= MAX_DOMAIN_ID => Some(id),
            _ => {
                return check.invalid(
                    Some(&d.span()),
                    format!(
                        "[ros] domain_id must be an integer from 0 to {MAX_DOMAIN_ID}, got {}",
                        d.get_ref()
                    ),
                );
            }
        },
    };
    let text_or = |v: &Option<Spanned<String>>, default: &str| {
        (v.as_ref().map_or(default.to_owned(), |s| s.get_ref().clone()), v.as_ref().map(|s| s.span()))
    };
    let namespace = text_or(&r.namespace, DEFAULT_NAMESPACE);
    let rig_name = text_or(&r.rig_name, DEFAULT_RIG_NODE);
    let solver_name = text_or(&r.solver_name, DEFAULT_SOLVER_NODE);
    for (node, span) in [(&rig_name.0, &rig_name.1), (&solver_name.0, &solver_name.1)] {
        if let Err(e) = NodeIdentity::new(&namespace.0, node).node_name() {
            return check.invalid(span.as_ref().or(namespace.1.as_ref()), format!("[ros] {e}"));
        }
    }
    Ok(RosSettings {
        domain_id,
        namespace: namespace.0,
        localhost_only: r.localhost_only.unwrap_or(false),
        rig_name: rig_name.0,
        solver_name: solver_name.0,
        settle_s: check.seconds("[ros] settle_s", r.settle_s.as_ref(), DEFAULT_SETTLE_S, MAX_SETTLE_S)?,
        discovery_timeout_s: check.seconds(
            "[ros] discovery_timeout_s",
            r.discovery_timeout_s.as_ref(),
            DEFAULT_DISCOVERY_TIMEOUT_S,
            MAX_TIMEOUT_S,
        )?,
        answer_timeout_s: check.seconds(
            "[ros] answer_timeout_s",
            r.answer_timeout_s.as_ref(),
            DEFAULT_ANSWER_TIMEOUT_S,
            MAX_TIMEOUT_S,
        )?,
    })
}

/// `[outputs]`: what the run records, publishes, draws and writes (`ros` for the topics' namespace,
/// `model` for whether it has a shape to publish).
pub(super) fn outputs(
    check: &Checker,
    o: &OutputsSection,
    ros: &RosSettings,
    model: &ModelSpec,
    notes: &mut Vec<String>,
) -> Result<Outputs, SceneError> {
    let rerun = match &o.rerun {
        None => RerunOutput::Off,
        Some(text) => RerunOutput::parse(text.get_ref())
            .or_else(|e| check.invalid(Some(&text.span()), format!("[outputs] {e}")))?,
    };
    let profile = match &o.profile {
        Some(p) if !*p.get_ref() && rerun.is_on() => {
            return check.invalid(
                Some(&p.span()),
                "[outputs] profile = false with rerun on: the Rerun bridge draws the shapes from /rig/profile",
            );
        }
        Some(p) => *p.get_ref(),
        // The Rerun bridge is a consumer of the profile.
        None => rerun.is_on(),
    };
    // Checked after the options' consistency: a contradictory scene is wrong in any build.
    if rerun.is_on() && !cfg!(feature = "rerun") {
        return Err(SceneError::FeatureMissing {
            origin: check.origin.to_owned(),
            feature: "rerun",
            why: format!("[outputs] rerun = \"{}\"", o.rerun.as_ref().map_or("", |r| r.get_ref())),
        });
    }
    let profile = if profile && !model.resolves_shape() {
        notes.push("profile = true, but the theory model resolves no shape: no profile publisher".into());
        false
    } else {
        profile
    };
    let record = o.record.as_ref().is_none_or(|r| *r.get_ref());
    if !record {
        if let Some(topics) = &o.topics {
            return check.invalid(
                Some(&topics.span()),
                "[outputs] topics is set but record = false: nothing would record them",
            );
        }
        if let Some(dir) = &o.bag_dir {
            return check.invalid(Some(&dir.span()), "[outputs] bag_dir is set but record = false");
        }
    }
    let topics: Vec<String> = if !record {
        Vec::new()
    } else if let Some(list) = &o.topics {
        let mut topics = Vec::new();
        for topic in list.get_ref() {
            let relative = topic
                .strip_prefix(&format!("{}/", ros.namespace.trim_end_matches('/')))
                .unwrap_or(topic.as_str());
            if !ALL_TOPICS.contains(&relative) {
                return check.invalid(
                    Some(&list.span()),
                    format!(
                        "[outputs] topics: '{topic}' is not a rig topic (one of {} below {})",
                        ALL_TOPICS.join(", "),
                        ros.namespace
                    ),
                );
            }
            if relative == TOPIC_PROFILE && !profile {
                return check.invalid(
                    Some(&list.span()),
                    "[outputs] topics lists profile, but no profile is published (set profile = true \
                     with the wall1d or fem model)",
                );
            }
            if topics.iter().any(|t| t == relative) {
                return check.invalid(Some(&list.span()), format!("[outputs] topics lists '{topic}' twice"));
            }
            topics.push(relative.to_owned());
        }
        if topics.is_empty() {
            return check.invalid(Some(&list.span()), "[outputs] topics is empty (use record = false)");
        }
        topics
    } else {
        ALL_TOPICS.iter().filter(|t| profile || **t != TOPIC_PROFILE).map(|t| (*t).to_owned()).collect()
    };
    let figures = match &o.figures {
        None => Vec::new(),
        Some(list) => {
            let mut figures = Vec::new();
            for f in list.get_ref() {
                match f {
                    Choice::Known(figure) => figures.push(*figure),
                    Choice::Unknown(other) => {
                        return check.invalid(
                            Some(&list.span()),
                            format!(
                                "[outputs] figures: '{other}' is not one of {}",
                                names::<PaperFigure>().join(", ")
                            ),
                        );
                    }
                }
            }
            figures
        }
    };
    Ok(Outputs {
        record,
        topics,
        bag_dir: PathBuf::from(o.bag_dir.as_ref().map_or(DEFAULT_BAG_DIR, |d| d.get_ref().as_str())),
        rerun,
        profile,
        csv: o.csv.as_ref().map(PathBuf::from),
        report: o.report.as_ref().map(PathBuf::from),
        figures,
    })
}

/// A `[protocol] segments` table as the protocol segment it stands for.
pub(super) fn typed_segment(
    check: &Checker,
    segment: &Spanned<Segment>,
) -> Result<ProtocolSegment, SceneError> {
    let span = segment.span();
    let s = segment.get_ref();
    let fail = |m: String| check.error(Some(&span), format!("[protocol] segment kind = \"{}\": {m}", s.kind));
    let allowed: &[&str] = match s.kind.as_str() {
        "ramp" | "cycle" | "force-ramp" | "force-cycle" => &["from", "to", "step"],
        "steps" => &["stretches"],
        "force-steps" => &["tensions"],
        "hold" => &["count"],
        other => {
            return check.invalid(
                Some(&span),
                format!(
                    "[protocol] segment kind = \"{other}\" is not one of ramp, cycle, steps, hold, \
                     force-ramp, force-cycle, force-steps"
                ),
            );
        }
    };
    let present = [
        ("from", s.from.is_some()),
        ("to", s.to.is_some()),
        ("step", s.step.is_some()),
        ("stretches", s.stretches.is_some()),
        ("tensions", s.tensions.is_some()),
        ("count", s.count.is_some()),
    ];
    for (key, is_set) in present {
        if is_set && !allowed.contains(&key) {
            return Err(fail(format!("takes {}, not {key}", allowed.join(", "))));
        }
        if !is_set && allowed.contains(&key) {
            return Err(fail(format!("needs {key}")));
        }
    }
    let point = |value: &Option<StretchValue>, key: &str| match value {
        Some(StretchValue::Number(x)) => Ok(StretchPoint::Value(*x)),
        Some(StretchValue::Word(w)) if w.trim() == "min" => Ok(StretchPoint::Min),
        Some(StretchValue::Word(w)) => Err(fail(format!("{key} = '{w}' is not a number (or \"min\")"))),
        None => Err(fail(format!("needs {key}"))),
    };
    // A tension is a number (`min` is a stretch), finite: the theory checks its range later.
    let tension = |value: &Option<StretchValue>, key: &str| match value {
        Some(StretchValue::Number(x)) if x.is_finite() => Ok(*x),
        Some(StretchValue::Number(x)) => Err(fail(format!("{key} = {x}: a tension must be finite"))),
        Some(StretchValue::Word(w)) => {
            Err(fail(format!("{key} = '{w}' is not a tension (a number in pi mu a^2)")))
        }
        None => Err(fail(format!("needs {key}"))),
    };
    let step = s.step.unwrap_or_default();
    Ok(match s.kind.as_str() {
        "ramp" => ProtocolSegment::Ramp { from: point(&s.from, "from")?, to: point(&s.to, "to")?, step },
        "cycle" => ProtocolSegment::Cycle { from: point(&s.from, "from")?, to: point(&s.to, "to")?, step },
        "steps" => {
            let list = s.stretches.as_deref().unwrap_or_default();
            if list.is_empty() {
                return Err(fail("stretches is empty".into()));
            }
            ProtocolSegment::Steps(list.iter().map(|&x| StretchPoint::Value(x)).collect())
        }
        "force-ramp" => {
            ProtocolSegment::ForceRamp { from: tension(&s.from, "from")?, to: tension(&s.to, "to")?, step }
        }
        "force-cycle" => {
            ProtocolSegment::ForceCycle { from: tension(&s.from, "from")?, to: tension(&s.to, "to")?, step }
        }
        "force-steps" => {
            let list = s.tensions.as_deref().unwrap_or_default();
            if list.is_empty() {
                return Err(fail("tensions is empty".into()));
            }
            if let Some(bad) = list.iter().find(|t| !t.is_finite()) {
                return Err(fail(format!("tensions holds {bad}: a tension must be finite")));
            }
            ProtocolSegment::ForceSteps(list.to_vec())
        }
        _ => ProtocolSegment::Hold(s.count.unwrap_or_default()),
    })
}

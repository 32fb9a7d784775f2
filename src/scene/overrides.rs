//! Command-line values that replace a scene's (`run` / `launch` flags), applied to the file as
//! written so they are validated as the scene's own keys are; each applied one is noted as
//! `key=value`.

use std::path::PathBuf;

use crate::rig::material::{I2_FRACTION_KEY, JM_KEY, LawKind};
use crate::rig::model::ModelKind;

use toml::Spanned;

use super::check::over;
use super::file::{Choice, CylinderSection, ProtocolSection, SceneFile};

/// Command-line values that replace the scene's (the old `run`/`launch` flags).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Overrides {
    pub gamma: Option<f64>,
    /// The law; a law other than the scene's drops the scene's law parameters.
    pub law: Option<LawKind>,
    pub i2_fraction: Option<f64>,
    pub jm: Option<f64>,
    pub model: Option<ModelKind>,
    pub max_jump_ratio: Option<f64>,
    /// Joined with `;` when given several times.
    pub protocol: Vec<String>,
    pub namespace: Option<String>,
    pub localhost_only: bool,
    pub rig_name: Option<String>,
    pub solver_name: Option<String>,
    pub settle_s: Option<f64>,
    pub discovery_timeout_s: Option<f64>,
    pub answer_timeout_s: Option<f64>,
    pub no_record: bool,
    pub bag_dir: Option<PathBuf>,
    /// The scene (and bag) name.
    pub name: Option<String>,
    /// Write no report.
    pub no_report: bool,
    /// Where the answers go as CSV (`-`: stdout).
    pub csv: Option<PathBuf>,
}

/// Whether a scene's choice key (absent: the default) already names `value`.
fn names<T: PartialEq + Default>(current: &Option<Spanned<Choice<T>>>, value: T) -> bool {
    match current.as_ref().map(|c| c.get_ref()) {
        None => value == T::default(),
        Some(Choice::Known(previous)) => *previous == value,
        Some(Choice::Unknown(_)) => false,
    }
}

impl Overrides {
    pub(super) fn apply(&self, file: &mut SceneFile, applied: &mut Vec<String>) {
        if let Some(g) = self.gamma {
            file.cylinder = CylinderSection {
                gamma: Some(over(g)),
                length: file.cylinder.length.take(),
                ..Default::default()
            };
            applied.push(format!("gamma={g}"));
        }
        let material = &mut file.material;
        if let Some(law) = self.law {
            if !names(&material.law, law) {
                // The parameters belong to the scene's law, not the one asked for.
                material.i2_fraction = None;
                material.jm = None;
            }
            material.law = Some(over(Choice::Known(law)));
            applied.push(format!("law={law}"));
        }
        for (target, value, key) in [
            (&mut material.i2_fraction, self.i2_fraction, I2_FRACTION_KEY),
            (&mut material.jm, self.jm, JM_KEY),
        ] {
            if let Some(v) = value {
                *target = Some(over(v));
                applied.push(format!("{key}={v}"));
            }
        }
        if let Some(kind) = self.model {
            if !names(&file.model.kind, kind) {
                // The mesh options belong to the scene's model, not the one asked for.
                file.model.radial = None;
                file.model.axial = None;
                file.model.grading = None;
                file.model.accuracy = None;
            }
            file.model.kind = Some(over(Choice::Known(kind)));
            applied.push(format!("model={kind}"));
        }
        if let Some(r) = self.max_jump_ratio {
            file.model.max_jump_ratio = Some(over(r));
            applied.push(format!("max_jump_ratio={r}"));
        }
        if !self.protocol.is_empty() {
            let spec = self.protocol.join(";");
            file.protocol = ProtocolSection { spec: Some(over(spec.clone())), segments: None };
            applied.push(format!("protocol={spec}"));
        }
        let ros = &mut file.ros;
        for (target, value, key) in [
            (&mut ros.namespace, &self.namespace, "namespace"),
            (&mut ros.rig_name, &self.rig_name, "rig_name"),
            (&mut ros.solver_name, &self.solver_name, "solver_name"),
        ] {
            if let Some(v) = value {
                *target = Some(over(v.clone()));
                applied.push(format!("{key}={v}"));
            }
        }
        for (target, value, key) in [
            (&mut ros.settle_s, self.settle_s, "settle_s"),
            (&mut ros.discovery_timeout_s, self.discovery_timeout_s, "discovery_timeout_s"),
            (&mut ros.answer_timeout_s, self.answer_timeout_s, "answer_timeout_s"),
        ] {
            if let Some(v) = value {
                *target = Some(over(v));
                applied.push(format!("{key}={v}"));
            }
        }
        if self.localhost_only {
            ros.localhost_only = Some(true);
            applied.push("localhost_only=true".into());
        }
        if self.no_record {
            let outputs = &mut file.outputs;
            outputs.record = Some(over(false));
            outputs.topics = None;
            outputs.bag_dir = None;
            applied.push("record=false".into());
        } else if let Some(dir) = &self.bag_dir {
            file.outputs.bag_dir = Some(over(dir.display().to_string()));
            applied.push(format!("bag_dir={}", dir.display()));
        }
        if self.no_report {
            file.outputs.report = None;
            file.outputs.figures = None;
            applied.push("report=none".into());
        }
        if let Some(csv) = &self.csv {
            file.outputs.csv = Some(csv.display().to_string());
            applied.push(format!("csv={}", csv.display()));
        }
        if let Some(name) = &self.name {
            file.scene.name = Some(over(name.clone()));
            applied.push(format!("name={name}"));
        }
    }
}

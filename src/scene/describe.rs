//! What `--dry-run` prints: the nodes, topics, model and outputs a run would start.

use crate::ros::{
    NodeIdentity, TOPIC_AMPLITUDE, TOPIC_PROFILE, TOPIC_STATE, TOPIC_STRETCH_COMMAND, TOPIC_TENSION,
};

use super::Scene;
use crate::physics::material::{Hyperelastic, Material};

/// The law, its critical Gamma and, for a law that locks, its locking stretches.
pub(crate) fn describe_material(material: &Material) -> String {
    let critical = crate::physics::law_theory::critical_point(material)
        .map(|c| format!(", Gamma_c = {:.6}", c.gamma))
        .unwrap_or_default();
    let range = material.uniaxial_range();
    let locking = if range.is_bounded() {
        format!(", locks at stretch {:.4} (compression) and {:.4} (tension)", range.lower, range.upper)
    } else {
        String::new()
    };
    format!("{material}{critical}{locking}")
}

impl Scene {
    /// What `--dry-run` prints: the nodes, topics, model and outputs a run would start.
    pub fn describe(&self, launch: bool) -> String {
        let ns = |t: &str| NodeIdentity::new(&self.ros.namespace, "x").topic_path(t);
        let mut out = String::new();
        let mut line = |s: String| {
            out.push_str(&s);
            out.push('\n');
        };
        line(format!("scene:    {} ({})", self.name, self.origin));
        if let Some(d) = &self.description {
            line(format!("          {d}"));
        }
        if !self.overrides.is_empty() {
            line(format!("overrides: {}", self.overrides.join(", ")));
        }
        line(format!(
            "cylinder: Gamma = {}{}",
            self.gamma,
            self.model.length().map(|l| format!(", L = {l} a")).unwrap_or_default()
        ));
        line(format!("material: {}", describe_material(&self.material)));
        line(format!("model:    {}", self.model.describe()));
        // The span of each imposed quantity: `stretch 0.2 .. 5`, `tension 8.4 .. 11`.
        let span = |control: &str| {
            let values: Vec<f64> =
                self.commands.iter().filter(|c| c.control_name() == control).map(|c| c.value()).collect();
            (!values.is_empty()).then(|| {
                let lo = values.iter().copied().fold(f64::INFINITY, f64::min);
                let hi = values.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                format!(", {control} {lo:.4} .. {hi:.4}")
            })
        };
        line(format!(
            "protocol: {} ({} commands{}{})",
            self.protocol,
            self.commands.len(),
            span("stretch").unwrap_or_default(),
            span("tension").unwrap_or_default()
        ));
        let domain = self.ros.domain_id.map_or("ROS_DOMAIN_ID (default 0)".to_owned(), |d| d.to_string());
        line(format!(
            "ros:      domain {domain}, namespace {}, {}",
            self.ros.namespace,
            if self.ros.localhost_only { "localhost only" } else { "discovery range from the environment" }
        ));
        let how = if launch { "process" } else { "participant in this process" };
        line("nodes:".into());
        line(format!(
            "  {}/{} ({how}): {} model",
            self.ros.namespace.trim_end_matches('/'),
            self.ros.solver_name,
            self.model.kind()
        ));
        let mut published = vec![ns(TOPIC_STATE), ns(TOPIC_TENSION), ns(TOPIC_AMPLITUDE)];
        if self.outputs.profile {
            published.push(ns(TOPIC_PROFILE));
        }
        line(format!("    subscribes {}; publishes {}", ns(TOPIC_STRETCH_COMMAND), published.join(", ")));
        line(format!(
            "  {}/{} ({how}): {} commands, one in flight",
            self.ros.namespace.trim_end_matches('/'),
            self.ros.rig_name,
            self.commands.len()
        ));
        line(format!("    publishes {}; subscribes {}", ns(TOPIC_STRETCH_COMMAND), ns(TOPIC_STATE)));
        if self.outputs.record {
            let where_ = if launch { "in the launcher" } else { "participant in this process" };
            line(format!(
                "  {}/recorder ({where_}): {}",
                self.ros.namespace.trim_end_matches('/'),
                self.outputs.topics.iter().map(|t| ns(t)).collect::<Vec<_>>().join(", ")
            ));
        }
        if self.outputs.rerun.is_on() {
            line(format!("  rerun bridge: {}", self.outputs.rerun.describe()));
        }
        line("outputs:".into());
        line(format!(
            "  bag:     {}",
            if self.outputs.record {
                format!(
                    "{}/{}-<UTC>/{}_0.mcap (+ metadata.yaml; scene and config attached)",
                    self.outputs.bag_dir.display(),
                    self.name,
                    self.name
                )
            } else {
                "none (record = false)".into()
            }
        ));
        line(format!("  profile: {}", if self.outputs.profile { "published" } else { "not published" }));
        line(format!("  rerun:   {}", self.outputs.rerun.describe()));
        line(format!(
            "  csv:     {}",
            self.outputs.csv.as_ref().map_or("none (--csv FILE, or --csv - for stdout)".into(), |p| {
                if p.as_os_str() == "-" { "stdout".into() } else { p.display().to_string() }
            })
        ));
        line(format!(
            "  report:  {}",
            self.outputs.report.as_ref().map_or("none".into(), |p| {
                let figures: Vec<&str> = self.outputs.figures.iter().map(|f| f.name()).collect();
                format!(
                    "{}{}",
                    p.display(),
                    if figures.is_empty() { String::new() } else { format!(" (+ {})", figures.join(", ")) }
                )
            })
        ));
        for note in &self.notes {
            line(format!("note:     {note}"));
        }
        out
    }
}

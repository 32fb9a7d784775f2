//! What `run` and `launch` share: a scene made ready to run, the node configurations it
//! resolves to, its bag, its Rerun bridge, its recorder and its report.

use tokio::sync::watch;

use crate::record::recorder::{
    DEFAULT_RECORDER_NODE, RecordError, RecordReport, RecorderOptions, rig_topics, run_recorder,
};
use crate::record::write::check_writable;
use crate::record::{BagOptions, BagWriter};
use crate::report::RunRecord;
use crate::rig::core::ExpectedReaders;
use crate::rig::options::RigOptions;
use crate::ros::{
    NodeIdentity, ParticipantOptions, TOPIC_AMPLITUDE, TOPIC_PROFILE, TOPIC_STATE, TOPIC_TENSION,
};
use crate::scene::{SCENE_ATTACHMENT, SCENE_METADATA, Scene};
use crate::viz::{BridgeHandle, BridgeOptions, BridgeTopics, RerunSink, VizError};

use super::AppError;
use super::nodes::{Graph, RigConfig, SolverConfig};

/// A validated scene ready to start: its notes printed, its Rerun sink resolved (refused in a
/// build without the feature) and its bag folder checked.
#[derive(Debug, Clone)]
pub struct SceneRun {
    pub scene: Scene,
    /// The Rerun bridge's sink (`--rerun`, else the scene's `[outputs] rerun`).
    pub sink: Option<RerunSink>,
}

impl SceneRun {
    pub fn prepare(scene: Scene, sink: Option<RerunSink>) -> Result<Self, AppError> {
        for note in &scene.notes {
            log::info!("scene: {note}");
        }
        if sink.is_some() && !cfg!(feature = "rerun") {
            return Err(VizError::NotBuilt.into());
        }
        if scene.outputs.record {
            check_writable(&scene.outputs.bag_dir)?;
        }
        Ok(Self { scene, sink })
    }

    /// The solver publishes `/rig/profile` when the scene asks, or when the bridge draws it.
    pub fn publishes_profile(&self) -> bool {
        self.scene.outputs.profile || self.sink.is_some()
    }

    pub fn graph(&self) -> Graph {
        Graph { namespace: self.scene.ros.namespace.clone(), localhost_only: self.scene.ros.localhost_only }
    }

    pub fn solver_config(&self) -> SolverConfig {
        let scene = &self.scene;
        SolverConfig {
            graph: self.graph(),
            name: scene.ros.solver_name.clone(),
            gamma: scene.gamma,
            material: scene.material,
            model: scene.model,
            max_jump_ratio: scene.max_jump_ratio,
            profile: self.publishes_profile(),
        }
    }

    pub fn rig_config(&self) -> RigConfig {
        let scene = &self.scene;
        RigConfig {
            graph: self.graph(),
            name: scene.ros.rig_name.clone(),
            gamma: scene.gamma,
            material: scene.material,
            protocol: Some(scene.protocol.clone()),
            discovery_timeout_s: scene.ros.discovery_timeout_s,
            answer_timeout_s: scene.ros.answer_timeout_s,
            settle_s: scene.ros.settle_s,
            csv: scene.outputs.csv.clone(),
            wait_for_recorder: scene.outputs.record,
        }
    }

    /// The rig's waits (checked at load already; checked again so a scene built in code cannot
    /// bypass the limits).
    pub fn rig_options(&self) -> Result<RigOptions, AppError> {
        let ros = &self.scene.ros;
        Ok(RigOptions::from_seconds(
            ros.discovery_timeout_s,
            ros.answer_timeout_s,
            ros.settle_s,
            ["[ros] discovery_timeout_s", "[ros] answer_timeout_s", "[ros] settle_s"],
        )?)
    }

    /// The DDS participant options: the scene's domain (else `ROS_DOMAIN_ID`) and range.
    pub fn participant(&self) -> Result<ParticipantOptions, AppError> {
        let mut options = ParticipantOptions::from_env(self.scene.ros.localhost_only)?;
        if let Some(domain) = self.scene.ros.domain_id {
            options.domain_id = domain;
        }
        Ok(options)
    }

    pub fn recorder_identity(&self) -> NodeIdentity {
        NodeIdentity::new(&self.scene.ros.namespace, DEFAULT_RECORDER_NODE)
    }

    /// The readers of the solver's topics in a one-process run: the rig (state), the recorder
    /// (the topics the scene records) and the Rerun bridge (state and profile).
    pub fn expected_readers(&self) -> ExpectedReaders {
        let outputs = &self.scene.outputs;
        let bridge = self.sink.is_some();
        let recorded = |topic: &str| usize::from(outputs.record && outputs.topics.iter().any(|t| t == topic));
        ExpectedReaders {
            state: 1 + recorded(TOPIC_STATE) + usize::from(bridge),
            tension: recorded(TOPIC_TENSION),
            amplitude: recorded(TOPIC_AMPLITUDE),
            profile: if self.publishes_profile() { recorded(TOPIC_PROFILE) + usize::from(bridge) } else { 0 },
        }
    }

    /// Starts the Rerun bridge (before any other node, so an .rrd that cannot be created fails
    /// before anything else is started or written).
    pub fn start_bridge(&self, participant: ParticipantOptions) -> Result<Option<BridgeHandle>, AppError> {
        let Some(sink) = &self.sink else { return Ok(None) };
        let options = BridgeOptions {
            participant,
            namespace: self.scene.ros.namespace.clone(),
            topics: BridgeTopics::Outputs,
            recording_name: self.scene.name.clone(),
            commands: self.scene.commands.clone(),
        };
        Ok(Some(BridgeHandle::start(sink, &options)?))
    }

    /// The bag, with the scene text and the resolved configuration attached, when the scene
    /// records. The folder was checked before (so a failure here is exit 1, and leaves nothing
    /// behind).
    pub fn create_bag(&self) -> Result<Option<BagWriter>, AppError> {
        let scene = &self.scene;
        if !scene.outputs.record {
            return Ok(None);
        }
        let recorder = self.recorder_identity();
        let topics: Vec<_> = rig_topics(&recorder)
            .into_iter()
            .filter(|t| scene.outputs.topics.iter().any(|name| recorder.topic_path(name) == t.topic))
            .collect();
        let options = BagOptions {
            parent: scene.outputs.bag_dir.clone(),
            scene: scene.name.clone(),
            run_config: Some(scene.config_json()),
        };
        let mut bag = BagWriter::create(&options, &topics)?;
        if let Err(e) = bag.attach(
            SCENE_ATTACHMENT,
            "application/toml",
            scene.text.as_bytes(),
            Some((SCENE_METADATA, scene.metadata())),
        ) {
            let dir = bag.dir().to_owned();
            drop(bag);
            let _ = std::fs::remove_dir_all(dir);
            return Err(e.into());
        }
        Ok(Some(bag))
    }

    /// Writes the scene's report (if it asks for one) from a run's answers.
    pub fn write_report(&self, record: RunRecord) -> Result<(), AppError> {
        let Some(dir) = &self.scene.outputs.report else { return Ok(()) };
        for path in crate::report::write(&record, dir)? {
            eprintln!("report: {}", path.display());
        }
        Ok(())
    }
}

/// How a run talks to its recorder: `stop` asks it to drain what is still in flight and close
/// the bag; `ready` turns true when its readers match every rig topic; `done` when it has closed
/// the bag (at once when the scene does not record).
pub struct RecorderLink {
    pub stop: watch::Sender<bool>,
    pub ready: watch::Receiver<bool>,
    pub done: watch::Receiver<bool>,
}

/// The recorder of a scene and its link (the recorder is `None` when the scene does not record):
/// it runs once the future is polled, until [`RecorderLink::stop`].
pub fn recorder<'a>(
    bag: Option<BagWriter>,
    context: Option<&'a ros2_client::Context>,
    identity: &'a NodeIdentity,
) -> (RecorderLink, impl Future<Output = Option<Result<RecordReport, RecordError>>> + 'a) {
    let (stop, stopped) = watch::channel(false);
    let (ready_sender, ready) = watch::channel(false);
    let (done_sender, done) = watch::channel(false);
    let recorder = async move {
        let recorded = match (bag, context) {
            (Some(bag), Some(context)) => Some(
                run_recorder(context, identity, bag, &RecorderOptions::default(), ready_sender, stopped)
                    .await,
            ),
            _ => None,
        };
        let _ = done_sender.send(true);
        recorded
    };
    (RecorderLink { stop, ready, done }, recorder)
}

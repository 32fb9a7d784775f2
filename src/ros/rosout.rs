//! A node's log lines: through the `log` facade (so stderr and `RUST_LOG` filtering, see
//! `app::console`) and, at the levels the filter lets through, on `/rosout` as the node
//! (`rcl_interfaces/msg/Log`, logger name `rig.solver` for `/rig/solver`, as rclcpp names it).
//! Write them with [`node_log!`](crate::node_log).

use std::fmt;
use std::sync::Arc;

use ros2_client::Node;
use ros2_client::builtin_interfaces::Time;
use ros2_client::log::LogLevel;
use ros2_client::rosout::{NodeLoggingHandle, RosoutRaw};

/// A node's logger (cheap to clone; it shares the node's `/rosout` writer).
#[derive(Clone)]
pub struct NodeLogger {
    name: String,
    rosout: Arc<NodeLoggingHandle>,
}

impl NodeLogger {
    pub fn new(node: &Node) -> Self {
        let name = node.fully_qualified_name().trim_start_matches('/').replace('/', ".");
        Self { name, rosout: Arc::new(node.logging_handle()) }
    }

    /// The logger name on `/rosout`.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// One line at `level` from `target` (the caller's module): to the facade and, if it lets the
    /// line through, to `/rosout`.
    pub fn log(&self, level: log::Level, target: &str, file: &'static str, line: u32, args: fmt::Arguments) {
        if !log::log_enabled!(target: target, level) {
            return;
        }
        log::logger().log(
            &log::Record::builder()
                .args(args)
                .level(level)
                .target(target)
                .file_static(Some(file))
                .line(Some(line))
                .build(),
        );
        let ros_level = match level {
            log::Level::Error => LogLevel::Error,
            log::Level::Warn => LogLevel::Warn,
            log::Level::Info => LogLevel::Info,
            log::Level::Debug | log::Level::Trace => LogLevel::Debug,
        };
        self.rosout.rosout_raw(Time::now(), ros_level, &self.name, &args.to_string(), file, "", line);
    }
}

/// `node_log!(logger, Warn, "solver: ...", ...)`: a line of the node `logger` (a
/// [`NodeLogger`]) at a `log::Level`, to stderr and `/rosout`.
#[macro_export]
macro_rules! node_log {
    ($logger:expr, $level:ident, $($arg:tt)+) => {
        $logger.log(
            ::log::Level::$level,
            ::std::module_path!(),
            ::std::file!(),
            ::std::line!(),
            ::std::format_args!($($arg)+),
        )
    };
}

//! What a loop is asked to be: its name, period and real-time request.
//!
//! Configuration is plain data (serde, so daemons can read it from TOML) and is
//! validated before any thread starts: a bad value is refused with an error
//! that names the loop and the field.

use serde::{Deserialize, Serialize};

use crate::sys;

/// Shortest period accepted, in ns (1 µs). Below that the kernel's timer
/// path (~1-50 µs wake latency) cannot keep a schedule anyway.
pub const MIN_PERIOD_NS: u64 = 1_000;
/// Longest period accepted, in ns (60 s). A stop request takes effect at the
/// next deadline, so very long periods would make `stop()` slow.
pub const MAX_PERIOD_NS: u64 = 60_000_000_000;
/// Default interval at which the loop publishes its histograms (100 ms).
pub const DEFAULT_STATS_INTERVAL_NS: u64 = 100_000_000;

/// Real-time privileges a loop asks for. All of them are best-effort: when
/// the OS refuses, the loop still runs and [`crate::RtStatus`] says why.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RtRequest {
    /// SCHED_FIFO at this priority (1..=99 on Linux); `None` keeps SCHED_OTHER.
    pub fifo_priority: Option<u8>,
    /// `mlockall(MCL_CURRENT | MCL_FUTURE)`: no page faults after start-up.
    /// Process-wide: one loop asking locks the whole process.
    pub lock_memory: bool,
    /// Pin the loop thread to this CPU index.
    pub cpu: Option<usize>,
    /// Hold `/dev/cpu_dma_latency` at this many µs while the loop runs
    /// (0 = idle CPUs poll instead of sleeping; see [`crate::pm_qos`]).
    /// System-wide and costs power; cyclictest does it by default.
    pub cpu_dma_latency_us: Option<u32>,
}

impl RtRequest {
    /// The usual `--rt` request: SCHED_FIFO at `priority` and locked memory.
    pub fn fifo(priority: u8) -> Self {
        Self {
            fifo_priority: Some(priority),
            lock_memory: true,
            cpu: None,
            cpu_dma_latency_us: None,
        }
    }

    /// Adds a `/dev/cpu_dma_latency` hold of `max_us` µs.
    pub fn with_cpu_dma_latency(mut self, max_us: u32) -> Self {
        self.cpu_dma_latency_us = Some(max_us);
        self
    }

    /// True when nothing beyond minimal timer slack is asked for.
    pub fn is_best_effort_only(&self) -> bool {
        self.fifo_priority.is_none()
            && !self.lock_memory
            && self.cpu.is_none()
            && self.cpu_dma_latency_us.is_none()
    }
}

/// One periodic loop.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LoopConfig {
    /// Name used for the OS thread (first 15 bytes) and in reports.
    pub name: String,
    /// Period in nanoseconds; deadlines are `start + k * period_ns`.
    pub period_ns: u64,
    /// Real-time request.
    #[serde(default)]
    pub rt: RtRequest,
    /// How often the loop copies its histograms to the slot readers see, ns.
    /// Copying costs tens of µs, done after the callback, never while the
    /// slot is locked by a reader.
    #[serde(default = "default_stats_interval")]
    pub stats_interval_ns: u64,
}

fn default_stats_interval() -> u64 {
    DEFAULT_STATS_INTERVAL_NS
}

/// A refused loop configuration.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum ConfigError {
    /// The name is empty or contains a NUL byte.
    #[error("loop name {name:?} is invalid: {why}")]
    BadName {
        /// The name as given.
        name: String,
        /// What is wrong with it.
        why: &'static str,
    },
    /// `period_ns` is outside [`MIN_PERIOD_NS`]..=[`MAX_PERIOD_NS`].
    #[error(
        "loop {name:?}: period_ns = {period_ns} is out of range {MIN_PERIOD_NS}..={MAX_PERIOD_NS} (1 µs to 60 s)"
    )]
    PeriodOutOfRange {
        /// Loop name.
        name: String,
        /// The period as given.
        period_ns: u64,
    },
    /// `stats_interval_ns` is zero.
    #[error("loop {name:?}: stats_interval_ns must be > 0")]
    ZeroStatsInterval {
        /// Loop name.
        name: String,
    },
    /// `rt.fifo_priority` is outside the system's SCHED_FIFO range.
    #[error(
        "loop {name:?}: rt.fifo_priority = {priority} is out of range: SCHED_FIFO priorities are {min}..={max} on this system"
    )]
    FifoPriorityOutOfRange {
        /// Loop name.
        name: String,
        /// The priority as given.
        priority: u8,
        /// Lowest valid priority.
        min: i32,
        /// Highest valid priority.
        max: i32,
    },
    /// `rt.cpu_dma_latency_us` does not fit the kernel's signed 32-bit value.
    #[error("loop {name:?}: rt.cpu_dma_latency_us = {value} is out of range 0..=2147483647")]
    CpuDmaLatencyOutOfRange {
        /// Loop name.
        name: String,
        /// The value as given.
        value: u32,
    },
    /// `rt.cpu` names a CPU this system does not have.
    #[error("loop {name:?}: rt.cpu = {cpu} does not exist: this system has CPUs 0..={last}")]
    NoSuchCpu {
        /// Loop name.
        name: String,
        /// The CPU as given.
        cpu: usize,
        /// Highest CPU index configured.
        last: usize,
    },
}

impl LoopConfig {
    /// A loop with no real-time request and the default stats interval.
    pub fn new(name: impl Into<String>, period_ns: u64) -> Self {
        Self {
            name: name.into(),
            period_ns,
            rt: RtRequest::default(),
            stats_interval_ns: DEFAULT_STATS_INTERVAL_NS,
        }
    }

    /// Sets the real-time request.
    pub fn with_rt(mut self, rt: RtRequest) -> Self {
        self.rt = rt;
        self
    }

    /// Checks every field; the loop runner calls this before spawning.
    pub fn validate(&self) -> Result<(), ConfigError> {
        if self.name.is_empty() {
            return Err(ConfigError::BadName {
                name: self.name.clone(),
                why: "it is empty",
            });
        }
        if self.name.contains('\0') {
            return Err(ConfigError::BadName {
                name: self.name.clone(),
                why: "it contains a NUL byte",
            });
        }
        if !(MIN_PERIOD_NS..=MAX_PERIOD_NS).contains(&self.period_ns) {
            return Err(ConfigError::PeriodOutOfRange {
                name: self.name.clone(),
                period_ns: self.period_ns,
            });
        }
        if self.stats_interval_ns == 0 {
            return Err(ConfigError::ZeroStatsInterval {
                name: self.name.clone(),
            });
        }
        if let Some(priority) = self.rt.fifo_priority {
            let (min, max) = sys::fifo_priority_range();
            if !(min..=max).contains(&i32::from(priority)) {
                return Err(ConfigError::FifoPriorityOutOfRange {
                    name: self.name.clone(),
                    priority,
                    min,
                    max,
                });
            }
        }
        if let Some(value) = self.rt.cpu_dma_latency_us
            && i32::try_from(value).is_err()
        {
            return Err(ConfigError::CpuDmaLatencyOutOfRange {
                name: self.name.clone(),
                value,
            });
        }
        if let Some(cpu) = self.rt.cpu {
            let count = sys::configured_cpus();
            if cpu >= count || cpu >= sys::cpu_set_size() {
                return Err(ConfigError::NoSuchCpu {
                    name: self.name.clone(),
                    cpu,
                    last: count - 1,
                });
            }
        }
        Ok(())
    }

    /// Ticks between two publications of the histograms (at least 1).
    pub(crate) fn ticks_per_publish(&self) -> u64 {
        (self.stats_interval_ns / self.period_ns.max(1)).max(1)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_plain_config_validates() {
        LoopConfig::new("ok", 1_000_000).validate().unwrap();
        LoopConfig::new("ok", 1_000_000)
            .with_rt(RtRequest::fifo(80))
            .validate()
            .unwrap();
    }

    #[test]
    fn priority_out_of_range_is_refused_with_a_clear_error() {
        for bad in [0u8, 100, 255] {
            let cfg = LoopConfig::new("arm", 2_000_000).with_rt(RtRequest::fifo(bad));
            let err = cfg.validate().unwrap_err();
            assert!(
                matches!(err, ConfigError::FifoPriorityOutOfRange { priority, .. } if priority == bad)
            );
            let text = err.to_string();
            assert!(text.contains("\"arm\""), "{text}");
            assert!(
                text.contains(&format!("rt.fifo_priority = {bad}")),
                "{text}"
            );
            assert!(text.contains("1..=99"), "{text}");
        }
    }

    #[test]
    fn bad_names_periods_and_cpus_are_refused() {
        assert!(matches!(
            LoopConfig::new("", 1_000_000).validate(),
            Err(ConfigError::BadName { .. })
        ));
        assert!(matches!(
            LoopConfig::new("a\0b", 1_000_000).validate(),
            Err(ConfigError::BadName { .. })
        ));
        for period in [0, MIN_PERIOD_NS - 1, MAX_PERIOD_NS + 1] {
            let err = LoopConfig::new("p", period).validate().unwrap_err();
            assert!(err.to_string().contains(&format!("period_ns = {period}")));
        }
        let cpu = sys::configured_cpus();
        let cfg = LoopConfig::new("c", 1_000_000).with_rt(RtRequest {
            cpu: Some(cpu),
            ..RtRequest::default()
        });
        assert!(matches!(cfg.validate(), Err(ConfigError::NoSuchCpu { .. })));
        let qos = LoopConfig::new("q", 1_000_000)
            .with_rt(RtRequest::default().with_cpu_dma_latency(u32::MAX));
        assert!(
            qos.validate()
                .unwrap_err()
                .to_string()
                .contains("rt.cpu_dma_latency_us = 4294967295")
        );
        let mut zero = LoopConfig::new("z", 1_000_000);
        zero.stats_interval_ns = 0;
        assert!(matches!(
            zero.validate(),
            Err(ConfigError::ZeroStatsInterval { .. })
        ));
    }

    #[test]
    fn publish_cadence_follows_the_interval() {
        let cfg = LoopConfig::new("x", 1_000_000);
        assert_eq!(cfg.ticks_per_publish(), 100);
        let slow = LoopConfig::new("y", 1_000_000_000);
        assert_eq!(slow.ticks_per_publish(), 1);
    }

    #[test]
    fn config_reads_from_json_with_defaults_and_rejects_unknown_keys() {
        let cfg: LoopConfig =
            serde_json::from_str(r#"{"name":"robotd","period_ns":10000000}"#).unwrap();
        assert_eq!(cfg.rt, RtRequest::default());
        assert_eq!(cfg.stats_interval_ns, DEFAULT_STATS_INTERVAL_NS);
        let err = serde_json::from_str::<LoopConfig>(
            r#"{"name":"r","period_ns":1000000,"rt":{"fifo_prio":3}}"#,
        )
        .unwrap_err();
        assert!(err.to_string().contains("fifo_prio"), "{err}");
    }
}

//! Wake latency of the daemons' loop runner against cyclictest.
//!
//! Our side is [`palanquin_rt::spawn_loop`], the runner every daemon uses,
//! with an empty callback: what is measured is the runner itself (sleep to an
//! absolute CLOCK_MONOTONIC deadline, wake, bookkeeping). The baseline is
//! Debian's cyclictest through palanquin-rt's runner
//! ([`palanquin_rt::run_cyclictest`]) with the matching settings: same
//! interval, same policy and priority, same mlockall, same PM QoS and the
//! same 1 ns timer slack. Both are defined alike: `woke - deadline slept for`.
//! cyclictest reports whole µs (truncated), so its percentiles can be up to
//! 1 µs low; the ratios therefore read slightly high for sub-10 µs medians.

use anyhow::Context as _;
use palanquin_rt::{
    Control, CyclictestConfig, CyclictestError, CyclictestSamples, LoopConfig, LoopStats, RtStatus,
    run_cyclictest_samples, spawn_loop,
};

/// Runs our loop for `ticks` periods and returns its statistics and status.
pub fn measure_loop(config: LoopConfig, ticks: u64) -> anyhow::Result<(LoopStats, RtStatus)> {
    let name = config.name.clone();
    let handle = spawn_loop(config, move |tick| {
        if tick.index + 1 >= ticks {
            Control::Stop
        } else {
            Control::Continue
        }
    })
    .with_context(|| format!("starting loop {name:?}"))?;
    let summary = handle.join().with_context(|| format!("loop {name:?}"))?;
    Ok((summary.stats, summary.status))
}

/// `config` reduced to what the loop was granted: a refused SCHED_FIFO,
/// mlockall or PM QoS hold is dropped, so cyclictest runs on the same terms
/// as our loop did (like with like) instead of failing.
pub fn as_granted(config: &LoopConfig, status: &RtStatus) -> LoopConfig {
    let mut c = config.clone();
    if status.fifo.is_denied() {
        c.rt.fifo_priority = None;
    }
    if status.memory_lock.is_denied() {
        c.rt.lock_memory = false;
    }
    if status.cpu_dma_latency.is_denied() {
        c.rt.cpu_dma_latency_us = None;
    }
    if status.cpu.is_denied() {
        c.rt.cpu = None;
    }
    c
}

/// Runs cyclictest matching `config` for `seconds` whole seconds with
/// `program`; also returns the command line it ran, for the report.
pub fn measure_cyclictest(
    config: &LoopConfig,
    seconds: u64,
    program: &std::path::Path,
) -> (String, Result<CyclictestSamples, CyclictestError>) {
    let ct = match CyclictestConfig::matching(config, seconds) {
        Ok(c) => CyclictestConfig {
            program: program.to_path_buf(),
            ..c
        },
        Err(e) => return (String::new(), Err(e)),
    };
    let command = std::iter::once(ct.program.to_string_lossy().into_owned())
        .chain(
            ct.args(std::path::Path::new("<json>"))
                .iter()
                .map(|a| a.to_string_lossy().into_owned()),
        )
        .collect::<Vec<_>>()
        .join(" ");
    (command, run_cyclictest_samples(&ct))
}

#[cfg(test)]
mod tests {
    use super::*;
    use palanquin_rt::{Denial, Grant, Observed, Policy, RtRequest};

    fn status(fifo: Grant, memory_lock: Grant) -> RtStatus {
        RtStatus {
            loop_name: "w".into(),
            requested: RtRequest::fifo(80),
            timer_slack: Grant::Granted,
            fifo,
            memory_lock,
            cpu: Grant::NotRequested,
            cpu_dma_latency: Grant::NotRequested,
            observed: Observed {
                policy: Policy::Other,
                priority: 0,
                timer_slack_ns: Some(1),
                cpus: vec![0, 1],
                cpu_dma_latency_us: None,
            },
        }
    }

    fn denied() -> Grant {
        Grant::Denied(Denial {
            call: "pthread_setschedparam".into(),
            errno: 1,
            errno_name: "EPERM".into(),
            description: "Operation not permitted".into(),
            hint: "needs root".into(),
        })
    }

    #[test]
    fn cyclictest_gets_only_what_the_loop_was_granted() {
        let config = LoopConfig::new("w", 1_000_000).with_rt(RtRequest::fifo(80));
        let all = as_granted(&config, &status(Grant::Granted, Grant::Granted));
        assert_eq!(all, config);
        let none = as_granted(&config, &status(denied(), denied()));
        assert_eq!(none.rt.fifo_priority, None);
        assert!(!none.rt.lock_memory);
        assert_eq!(none.period_ns, config.period_ns);
        let ct = CyclictestConfig::matching(&none, 1).unwrap();
        let args: Vec<_> = ct
            .args(std::path::Path::new("x"))
            .iter()
            .map(|a| a.to_string_lossy().into_owned())
            .collect();
        assert!(args.contains(&"--policy=other".to_string()), "{args:?}");
        assert!(!args.contains(&"-m".to_string()), "{args:?}");
    }
}

//! The floor to compare against: Debian's `cyclictest` (package rt-tests).
//!
//! [`run_cyclictest`] runs one measurement thread with the same period,
//! priority, memory locking and CPU as one of our loops and returns its
//! numbers as a [`TimingReport`]. It asks cyclictest for its JSON summary
//! (`--json`, rt-tests >= 2.0) with a latency histogram (`-h`) in whole µs,
//! because that is what it can give (its `-N` ns mode does not work together
//! with `-h` in 2.x: every sample lands in the overflow bucket). Consequences,
//! all documented on the report fields:
//! - cyclictest truncates each latency to whole µs, so its percentiles are up
//!   to 1 µs below the true value; our loop's are exact to 0.1 %;
//! - samples above the histogram limit are counted at cyclictest's exact
//!   maximum;
//! - cyclictest skips missed deadlines like our loop does but does not count
//!   them; `missed` is recovered from the histogram as
//!   `sum(count * floor(latency / interval))`, the same rule as ours;
//! - cyclictest has no callback, so there is no compute time.
//!
//! cyclictest holds `/dev/cpu_dma_latency` at 0 by default; here it does so
//! only when [`CyclictestConfig::cpu_dma_latency_us`] is set (`--latency=N`),
//! else it gets `--default-system`, so that it runs on the same system our
//! loop does ([`crate::RtRequest::cpu_dma_latency_us`] is the loop's switch).
//!
//! cyclictest is started with 1 ns timer slack inherited from the spawning
//! thread ([`CyclictestConfig::min_timer_slack`]), the slack our loops use;
//! otherwise a SCHED_OTHER cyclictest keeps the kernel's default 50 µs.
//!
//! [`parse_json`] is the pure part and never panics on bad input.

use std::ffi::OsString;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

use serde_json::Value;

use crate::config::LoopConfig;
use crate::report::{Distribution, Source, TimingReport};
use crate::stats::time_histogram;
use crate::status::TIMER_SLACK_NS;
use crate::sys;

/// Default histogram range of cyclictest, µs (100 ms).
pub const DEFAULT_HISTOGRAM_LIMIT_US: u64 = 100_000;
/// Extra time granted beyond the run's duration before cyclictest is killed.
const GRACE: Duration = Duration::from_secs(30);

/// One cyclictest run.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct CyclictestConfig {
    /// The program to run (`cyclictest`, found on PATH).
    pub program: PathBuf,
    /// Length of the run, s (`-D`).
    pub duration_s: u64,
    /// Period, µs (`-i`).
    pub interval_us: u64,
    /// SCHED_FIFO priority (`-p`); `None` runs SCHED_OTHER (`--policy=other`).
    pub fifo_priority: Option<u8>,
    /// `-m`: mlockall.
    pub lock_memory: bool,
    /// `-a CPU`: pin the measurement thread.
    pub cpu: Option<usize>,
    /// Histogram range, µs (`-h`).
    pub histogram_limit_us: u64,
    /// Let cyclictest hold `/dev/cpu_dma_latency` at this many µs
    /// (`--latency`); `None` passes `--default-system`, so it measures the same
    /// system our loops run on unless they hold it too.
    pub cpu_dma_latency_us: Option<u32>,
    /// Start cyclictest with 1 ns timer slack, as our loops run (on by
    /// default). cyclictest itself never sets its slack, and a child inherits
    /// the slack of the thread that forks it; left at the default 50 µs, a
    /// SCHED_OTHER cyclictest wakes ~50 µs later than our loop and is no floor.
    /// (SCHED_FIFO threads get zero slack on Linux >= 6.7 either way.)
    pub min_timer_slack: bool,
}

/// Why a cyclictest run produced no report.
#[derive(Debug, thiserror::Error)]
pub enum CyclictestError {
    /// The program is not installed.
    #[error(
        "{program:?} not found: install it with `apt-get install rt-tests` (Debian/Ubuntu) or `dnf install rt-tests`"
    )]
    NotInstalled {
        /// The program looked for.
        program: PathBuf,
    },
    /// The settings cannot be expressed to cyclictest.
    #[error("cyclictest settings: {0}")]
    Config(String),
    /// Starting or waiting for it failed.
    #[error("running {program:?}: {source}")]
    Io {
        /// The program.
        program: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// It exited unsuccessfully.
    #[error("{program:?} exited with {status}: {stderr}")]
    Failed {
        /// The program.
        program: PathBuf,
        /// Its exit status.
        status: String,
        /// What it printed on stderr (trimmed).
        stderr: String,
    },
    /// It ran past its duration plus a grace period and was killed.
    #[error("{program:?} did not finish within {seconds} s and was killed")]
    Timeout {
        /// The program.
        program: PathBuf,
        /// Seconds waited.
        seconds: u64,
    },
    /// Its JSON output is not what rt-tests 2.x writes.
    #[error("cyclictest JSON output: {0}")]
    Parse(String),
}

impl CyclictestConfig {
    /// A SCHED_OTHER run of `duration_s` seconds at `interval_us`.
    pub fn new(duration_s: u64, interval_us: u64) -> Self {
        Self {
            program: PathBuf::from("cyclictest"),
            duration_s,
            interval_us,
            fifo_priority: None,
            lock_memory: false,
            cpu: None,
            histogram_limit_us: DEFAULT_HISTOGRAM_LIMIT_US,
            cpu_dma_latency_us: None,
            min_timer_slack: true,
        }
    }

    /// The run that matches `config` (same period, priority, locking, CPU).
    pub fn matching(config: &LoopConfig, duration_s: u64) -> Result<Self, CyclictestError> {
        if !config.period_ns.is_multiple_of(1_000) {
            return Err(CyclictestError::Config(format!(
                "loop {:?}: period_ns = {} is not a whole number of µs, which is all cyclictest's -i takes",
                config.name, config.period_ns
            )));
        }
        Ok(Self {
            fifo_priority: config.rt.fifo_priority,
            lock_memory: config.rt.lock_memory,
            cpu: config.rt.cpu,
            cpu_dma_latency_us: config.rt.cpu_dma_latency_us,
            ..Self::new(duration_s, config.period_ns / 1_000)
        })
    }

    /// Checks the settings.
    pub fn validate(&self) -> Result<(), CyclictestError> {
        if self.duration_s == 0 {
            return Err(CyclictestError::Config("duration_s must be >= 1".into()));
        }
        if self.interval_us == 0 {
            return Err(CyclictestError::Config("interval_us must be >= 1".into()));
        }
        if self.histogram_limit_us == 0 {
            return Err(CyclictestError::Config(
                "histogram_limit_us must be >= 1".into(),
            ));
        }
        if let Some(p) = self.fifo_priority
            && !(1..=99).contains(&p)
        {
            return Err(CyclictestError::Config(format!(
                "fifo_priority = {p} is out of range 1..=99"
            )));
        }
        Ok(())
    }

    /// The command-line arguments, writing JSON to `json_path`.
    pub fn args(&self, json_path: &Path) -> Vec<OsString> {
        let mut a: Vec<OsString> = vec![
            "-q".into(),
            "-t".into(),
            "1".into(),
            "-D".into(),
            self.duration_s.to_string().into(),
            "-i".into(),
            self.interval_us.to_string().into(),
            "-h".into(),
            self.histogram_limit_us.to_string().into(),
            // The bucket listing would go to stdout; the JSON has the data.
            "--histfile=/dev/null".into(),
        ];
        let mut json = OsString::from("--json=");
        json.push(json_path.as_os_str());
        a.push(json);
        match self.fifo_priority {
            Some(p) => {
                a.push("--policy=fifo".into());
                a.push("-p".into());
                a.push(p.to_string().into());
            }
            None => a.push("--policy=other".into()),
        }
        if self.lock_memory {
            a.push("-m".into());
        }
        if let Some(cpu) = self.cpu {
            a.push("-a".into());
            a.push(cpu.to_string().into());
        }
        match self.cpu_dma_latency_us {
            Some(us) => a.push(format!("--latency={us}").into()),
            None => a.push("--default-system".into()),
        }
        a
    }
}

fn temp_json_path() -> PathBuf {
    static COUNTER: AtomicU64 = AtomicU64::new(0);
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    std::env::temp_dir().join(format!(
        "palanquin-rt-cyclictest-{}-{n}.json",
        std::process::id()
    ))
}

/// Runs cyclictest and returns its report (blocks for about `duration_s`).
pub fn run_cyclictest(config: &CyclictestConfig) -> Result<TimingReport, CyclictestError> {
    Ok(run_cyclictest_samples(config)?.report())
}

/// Like [`run_cyclictest`], keeping the histogram so runs can be merged.
pub fn run_cyclictest_samples(
    config: &CyclictestConfig,
) -> Result<CyclictestSamples, CyclictestError> {
    config.validate()?;
    let json_path = temp_json_path();
    let stderr_path = json_path.with_extension("stderr");
    let io_err = |source| CyclictestError::Io {
        program: config.program.clone(),
        source,
    };
    let stderr_file = std::fs::File::create(&stderr_path).map_err(io_err)?;
    let mut command = Command::new(&config.program);
    command
        .args(config.args(&json_path))
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(stderr_file);
    let spawned = spawn_with_slack(&mut command, config.min_timer_slack);
    let mut child = match spawned {
        Ok(c) => c,
        Err(e) => {
            let _ = std::fs::remove_file(&stderr_path);
            return Err(if e.kind() == std::io::ErrorKind::NotFound {
                CyclictestError::NotInstalled {
                    program: config.program.clone(),
                }
            } else {
                io_err(e)
            });
        }
    };
    let limit = Duration::from_secs(config.duration_s) + GRACE;
    let started = Instant::now();
    // IO shell: poll the child, nothing else runs here.
    let status = loop {
        match child.try_wait() {
            Ok(Some(status)) => break Ok(status),
            Ok(None) if started.elapsed() > limit => {
                let _ = child.kill();
                let _ = child.wait();
                break Err(CyclictestError::Timeout {
                    program: config.program.clone(),
                    seconds: limit.as_secs(),
                });
            }
            Ok(None) => std::thread::sleep(Duration::from_millis(20)),
            Err(e) => break Err(io_err(e)),
        }
    };
    let stderr = std::fs::read_to_string(&stderr_path).unwrap_or_default();
    let _ = std::fs::remove_file(&stderr_path);
    let json = std::fs::read_to_string(&json_path);
    let _ = std::fs::remove_file(&json_path);
    let status = status?;
    if !status.success() {
        return Err(CyclictestError::Failed {
            program: config.program.clone(),
            status: status.to_string(),
            stderr: stderr.trim().to_string(),
        });
    }
    let json = json.map_err(io_err)?;
    parse_json_samples(&json, config.interval_us.saturating_mul(1_000))
}

/// Spawns `command`, from a helper thread with 1 ns timer slack when
/// `min_slack` is set so the child inherits it.
fn spawn_with_slack(command: &mut Command, min_slack: bool) -> std::io::Result<Child> {
    if !min_slack {
        return command.spawn();
    }
    std::thread::scope(|scope| {
        scope
            .spawn(|| {
                // Best-effort: on refusal the child keeps the default slack.
                let _ = sys::set_timer_slack_ns(TIMER_SLACK_NS);
                command.spawn()
            })
            .join()
            .unwrap_or_else(|_| Err(std::io::Error::other("spawning thread panicked")))
    })
}

fn field<'a>(v: &'a Value, key: &str, at: &str) -> Result<&'a Value, CyclictestError> {
    v.get(key)
        .ok_or_else(|| CyclictestError::Parse(format!("missing `{key}` in {at}")))
}

fn as_u64(v: &Value, what: &str) -> Result<u64, CyclictestError> {
    v.as_u64()
        .or_else(|| {
            v.as_f64()
                .filter(|f| *f >= 0.0 && f.is_finite())
                .map(|f| f as u64)
        })
        .ok_or_else(|| {
            CyclictestError::Parse(format!("`{what}` is not a non-negative number: {v}"))
        })
}

/// Parses cyclictest's `--json` output of a `-t 1 -h N` run (latencies in µs)
/// into a report; `interval_ns` is the period that was measured.
pub fn parse_json(text: &str, interval_ns: u64) -> Result<TimingReport, CyclictestError> {
    Ok(parse_json_samples(text, interval_ns)?.report())
}

/// The raw result of one or more cyclictest runs, mergeable across runs.
#[derive(Clone, Debug)]
pub struct CyclictestSamples {
    /// Period measured, ns.
    pub interval_ns: u64,
    /// Cycles run.
    pub cycles: u64,
    /// Exact smallest latency, ns (µs resolution).
    pub min_ns: u64,
    /// Exact largest latency, ns (µs resolution).
    pub max_ns: u64,
    /// Deadlines skipped (recovered from the histogram).
    pub missed: u64,
    /// Cycles that skipped at least one deadline.
    pub overruns: u64,
    /// Wake latency histogram, ns.
    pub wake_latency_ns: hdrhistogram::Histogram<u64>,
}

impl CyclictestSamples {
    /// Adds another run (same interval) into this one.
    pub fn merge(&mut self, other: &CyclictestSamples) {
        if other.cycles == 0 {
            return;
        }
        self.min_ns = if self.cycles == 0 {
            other.min_ns
        } else {
            self.min_ns.min(other.min_ns)
        };
        self.max_ns = self.max_ns.max(other.max_ns);
        self.cycles += other.cycles;
        self.missed = self.missed.saturating_add(other.missed);
        self.overruns += other.overruns;
        // Same bounds, saturated values: cannot fail.
        let _ = self.wake_latency_ns.add(&other.wake_latency_ns);
    }

    /// The report of these samples.
    pub fn report(&self) -> TimingReport {
        let mut wake_latency =
            Distribution::from_histogram(&self.wake_latency_ns, Some(self.max_ns));
        if self.cycles > 0 {
            wake_latency.min_ns = self.min_ns;
        }
        TimingReport {
            name: "cyclictest".into(),
            source: Source::Cyclictest,
            period_ns: self.interval_ns,
            ticks: self.cycles,
            wake_latency,
            compute: None,
            missed: self.missed,
            overruns: self.overruns,
            achieved_period_mean_ns: None,
        }
    }
}

/// Like [`parse_json`], keeping the histogram so runs can be merged.
pub fn parse_json_samples(
    text: &str,
    interval_ns: u64,
) -> Result<CyclictestSamples, CyclictestError> {
    let root: Value =
        serde_json::from_str(text).map_err(|e| CyclictestError::Parse(format!("not JSON: {e}")))?;
    if interval_ns == 0 {
        return Err(CyclictestError::Parse("interval must be > 0".into()));
    }
    let rc = field(&root, "return_code", "the top level").and_then(|v| {
        v.as_i64()
            .ok_or_else(|| CyclictestError::Parse(format!("`return_code` is not an integer: {v}")))
    })?;
    if rc != 0 {
        return Err(CyclictestError::Parse(format!(
            "cyclictest reported return_code {rc}"
        )));
    }
    if let Some(cmdline) = root.get("cmdline:").and_then(Value::as_str)
        && cmdline
            .split_whitespace()
            .any(|a| a == "-N" || a == "--nsecs")
    {
        return Err(CyclictestError::Parse(
            "the run used -N (ns), whose histogram cyclictest 2.x leaves empty; run without -N"
                .into(),
        ));
    }
    let threads = field(&root, "thread", "the top level")?;
    let t0 = field(threads, "0", "`thread`")?;
    let cycles = as_u64(field(t0, "cycles", "thread 0")?, "thread.0.cycles")?;
    let min_us = as_u64(field(t0, "min", "thread 0")?, "thread.0.min")?;
    let max_us = as_u64(field(t0, "max", "thread 0")?, "thread.0.max")?;
    let bins = field(t0, "histogram", "thread 0 (was cyclictest run with -h?)")?
        .as_object()
        .ok_or_else(|| CyclictestError::Parse("`thread.0.histogram` is not an object".into()))?;

    let interval_us = (interval_ns / 1_000).max(1);
    let mut hist = time_histogram();
    let mut binned = 0u64;
    let mut missed = 0u64;
    let mut overruns = 0u64;
    for (bin, count) in bins {
        let us: u64 = bin.parse().map_err(|_| {
            CyclictestError::Parse(format!("histogram bucket {bin:?} is not a whole µs value"))
        })?;
        let count = as_u64(count, &format!("thread.0.histogram.{bin}"))?;
        hist.saturating_record_n(us.saturating_mul(1_000), count);
        binned = binned.saturating_add(count);
        if us >= interval_us {
            overruns = overruns.saturating_add(count);
            missed = missed.saturating_add(count.saturating_mul(us / interval_us));
        }
    }
    if binned > cycles {
        return Err(CyclictestError::Parse(format!(
            "histogram holds {binned} samples but only {cycles} cycles ran"
        )));
    }
    // Samples beyond the histogram limit: counted at the exact maximum.
    let overflow = cycles - binned;
    if overflow > 0 {
        hist.saturating_record_n(max_us.saturating_mul(1_000), overflow);
        if max_us >= interval_us {
            overruns = overruns.saturating_add(overflow);
            missed = missed.saturating_add(overflow.saturating_mul(max_us / interval_us));
        }
    }
    Ok(CyclictestSamples {
        interval_ns,
        cycles,
        min_ns: min_us.saturating_mul(1_000),
        max_ns: max_us.saturating_mul(1_000),
        missed,
        overruns,
        wake_latency_ns: hist,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn doc(hist: &str, cycles: u64, min: u64, max: u64) -> String {
        format!(
            r#"{{"file_version":1,"cmdline:":"cyclictest -q -h 100","return_code":0,
               "thread":{{"0":{{"histogram":{{{hist}}},"cycles":{cycles},"min":{min},"max":{max},"avg":1.0}}}}}}"#
        )
    }

    #[test]
    fn args_match_the_request() {
        let mut c = CyclictestConfig::new(5, 1000);
        let plain: Vec<String> = c
            .args(Path::new("/tmp/x.json"))
            .into_iter()
            .map(|a| a.into_string().unwrap())
            .collect();
        assert!(plain.contains(&"--policy=other".to_string()));
        assert!(plain.contains(&"--json=/tmp/x.json".to_string()));
        assert!(plain.contains(&"--default-system".to_string()));
        assert!(!plain.contains(&"-m".to_string()));
        c.fifo_priority = Some(80);
        c.lock_memory = true;
        c.cpu = Some(1);
        c.cpu_dma_latency_us = Some(0);
        let rt: Vec<String> = c
            .args(Path::new("/tmp/x.json"))
            .into_iter()
            .map(|a| a.into_string().unwrap())
            .collect();
        let joined = rt.join(" ");
        assert!(joined.contains("--policy=fifo -p 80 -m -a 1"), "{joined}");
        assert!(joined.contains("-D 5 -i 1000"), "{joined}");
        assert!(joined.contains("--latency=0"), "{joined}");
        assert!(!joined.contains("--default-system"), "{joined}");
    }

    #[test]
    fn matching_copies_the_loop_and_refuses_sub_microsecond_periods() {
        let cfg = LoopConfig::new("x", 2_000_000).with_rt(crate::RtRequest::fifo(70));
        let c = CyclictestConfig::matching(&cfg, 3).unwrap();
        assert_eq!(
            (c.interval_us, c.fifo_priority, c.lock_memory),
            (2000, Some(70), true)
        );
        let odd = LoopConfig::new("odd", 1_500_500);
        let err = CyclictestConfig::matching(&odd, 3).unwrap_err();
        assert!(err.to_string().contains("1500500"), "{err}");
    }

    #[test]
    fn parses_histogram_overflow_and_misses() {
        // interval 100 µs; 3 samples at 10 µs, 1 at 250 µs (2 missed), 1 overflow at max 420 µs (4 missed).
        let r = parse_json(&doc(r#""10":3,"250":1"#, 5, 9, 420), 100_000).unwrap();
        assert_eq!(r.ticks, 5);
        assert_eq!(r.wake_latency.count, 5);
        assert_eq!(r.wake_latency.min_ns, 9_000);
        assert_eq!(r.wake_latency.max_ns, 420_000);
        assert!(
            r.wake_latency.p50_ns.abs_diff(10_000) <= 10,
            "{:?}",
            r.wake_latency
        );
        assert_eq!((r.missed, r.overruns), (6, 2));
        assert_eq!(r.source, Source::Cyclictest);
        assert!(r.compute.is_none());
    }

    #[test]
    fn merged_runs_equal_one_run_of_all_samples() {
        let a = parse_json_samples(&doc(r#""10":3,"250":1"#, 4, 9, 250), 100_000).unwrap();
        let b = parse_json_samples(&doc(r#""12":2"#, 3, 12, 700), 100_000).unwrap();
        let all = parse_json_samples(&doc(r#""10":3,"12":2,"250":1"#, 7, 9, 700), 100_000).unwrap();
        let mut m = parse_json_samples(&doc("", 0, 0, 0), 100_000).unwrap();
        m.merge(&a);
        m.merge(&b);
        assert_eq!(m.report(), all.report());
        assert_eq!(
            (m.cycles, m.min_ns, m.max_ns, m.missed),
            (7, 9_000, 700_000, 9)
        );
    }

    #[test]
    fn parses_a_real_rt_tests_2_40_capture() {
        let text = include_str!("../tests/fixtures/cyclictest-2.40-fifo80.json");
        let r = parse_json(text, 1_000_000).unwrap();
        assert_eq!(r.ticks, 2000);
        assert_eq!(r.wake_latency.count, 2000);
        assert_eq!(r.wake_latency.min_ns, 23_000);
        assert_eq!(r.wake_latency.max_ns, 453_000);
        let w = &r.wake_latency;
        assert!(w.min_ns <= w.p50_ns && w.p50_ns <= w.p99_ns && w.p99_ns <= w.max_ns);
        // The capture's own average is 59.12 µs; binning truncates to whole µs.
        assert!((w.mean_ns - 59_120.0).abs() < 1_500.0, "{w:?}");
        assert_eq!(r.missed, 0);
    }

    #[test]
    fn bad_documents_are_errors_naming_the_problem() {
        let cases = [
            ("not json", "not JSON"),
            (r#"{"return_code":0}"#, "missing `thread`"),
            (r#"{"return_code":3,"thread":{}}"#, "return_code 3"),
            (
                r#"{"return_code":0,"thread":{"0":{"cycles":1,"min":1,"max":1}}}"#,
                "missing `histogram`",
            ),
            (&doc(r#""x":1"#, 1, 1, 1), "bucket \"x\""),
            (&doc(r#""5":-1"#, 1, 1, 1), "thread.0.histogram.5"),
            (&doc(r#""5":9"#, 2, 1, 5), "holds 9 samples but only 2"),
            (
                r#"{"cmdline:":"cyclictest -N -h 10","return_code":0,"thread":{}}"#,
                "-N",
            ),
        ];
        for (text, needle) in cases {
            let err = parse_json(text, 1_000_000).unwrap_err().to_string();
            assert!(err.contains(needle), "{text:?} -> {err}");
        }
        assert!(parse_json(&doc("", 0, 0, 0), 0).is_err());
    }

    #[test]
    fn missing_program_says_how_to_install_it() {
        let mut c = CyclictestConfig::new(1, 1000);
        c.program = PathBuf::from("/nonexistent/palanquin-no-such-cyclictest");
        let err = run_cyclictest(&c).unwrap_err();
        assert!(
            matches!(err, CyclictestError::NotInstalled { .. }),
            "{err:?}"
        );
        assert!(
            err.to_string().contains("apt-get install rt-tests"),
            "{err}"
        );
    }

    fn child_slack(min_slack: bool) -> String {
        let mut cat = Command::new("cat");
        cat.arg("/proc/self/timerslack_ns").stdout(Stdio::piped());
        let child = spawn_with_slack(&mut cat, min_slack).unwrap();
        let out = child.wait_with_output().unwrap();
        String::from_utf8(out.stdout).unwrap().trim().to_string()
    }

    #[test]
    fn the_child_inherits_minimal_timer_slack() {
        assert_eq!(child_slack(true), TIMER_SLACK_NS.to_string());
        // Without it the child has this test thread's slack, normally 50 µs.
        let own = std::thread::spawn(|| sys::timer_slack_ns().unwrap())
            .join()
            .unwrap();
        assert_eq!(child_slack(false), own.to_string());
    }

    #[test]
    fn invalid_settings_are_refused_before_running() {
        let mut c = CyclictestConfig::new(0, 1000);
        assert!(
            run_cyclictest(&c)
                .unwrap_err()
                .to_string()
                .contains("duration_s")
        );
        c.duration_s = 1;
        c.fifo_priority = Some(0);
        assert!(
            run_cyclictest(&c)
                .unwrap_err()
                .to_string()
                .contains("fifo_priority")
        );
    }
}

//! CPU wake-up latency requests through `/dev/cpu_dma_latency` (PM QoS).
//!
//! While the file is held open with a value written to it, the kernel keeps
//! every CPU out of idle states whose exit latency exceeds that many µs. With
//! 0, idle CPUs poll instead of halting: on this project's KVM guests
//! (cpuidle driver `haltpoll`) that cuts the median wake latency of an idle
//! machine about threefold, at the price of idle CPUs burning power. It is a
//! system-wide setting; the kernel applies the smallest value any process
//! holds, and drops a request when its file is closed. cyclictest does the
//! same by default (`--latency`, 0).

use std::fs::{File, OpenOptions};
use std::io::{Read, Write};

use crate::sys::Errno;

/// The PM QoS device.
pub const CPU_DMA_LATENCY_PATH: &str = "/dev/cpu_dma_latency";

/// A held latency request; dropping it withdraws the request.
#[derive(Debug)]
pub struct CpuLatencyRequest {
    file: File,
}

fn errno(call: &'static str, e: &std::io::Error) -> Errno {
    Errno {
        call,
        errno: e.raw_os_error().unwrap_or(0),
    }
}

impl CpuLatencyRequest {
    /// Asks that no CPU enter an idle state with more than `max_us` µs exit
    /// latency for as long as the returned value lives.
    pub fn hold(max_us: i32) -> Result<Self, Errno> {
        let mut file = OpenOptions::new()
            .read(true)
            .write(true)
            .open(CPU_DMA_LATENCY_PATH)
            .map_err(|e| errno("open(/dev/cpu_dma_latency)", &e))?;
        // A 4-byte write is taken as a binary s32 (other lengths as hex text).
        file.write_all(&max_us.to_ne_bytes())
            .map_err(|e| errno("write(/dev/cpu_dma_latency)", &e))?;
        Ok(Self { file })
    }

    /// The system-wide target now in force, µs (the minimum of all holders).
    pub fn current_target_us(&mut self) -> Option<i32> {
        let mut buf = [0u8; 4];
        self.file.read_exact(&mut buf).ok()?;
        Some(i32::from_ne_bytes(buf))
    }
}

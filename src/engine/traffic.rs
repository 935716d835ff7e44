//! The device-traffic report an engine gives per kernel (`Engine::traffic`; the GPU engine counts it in
//! `gpu::traffic`, `wgdem bench` prints it).

/// Bytes one kernel (or copy/clear) reads and writes in a step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct KernelTraffic {
    pub kernel: &'static str,
    pub read: u64,
    pub write: u64,
}

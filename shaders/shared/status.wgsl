// The status counters, written atomically. Twin: Rust `gpu::layout::GpuStatus`.
struct Status {
    step: atomic<u32>,
    overflow: atomic<u32>,
    contacts: atomic<u32>,
    max_contacts: atomic<u32>,
}

// The status counters, written atomically. Twin: Rust `gpu::layout::GpuStatus`.
struct Status {
    step: atomic<u32>,
    overflow: atomic<u32>,
    contacts: atomic<u32>,
    max_contacts: atomic<u32>,
    rebuild_at: atomic<u32>,
    rebuilds: atomic<u32>,
    _pad0: u32,
    _pad1: u32,
}

// The same counters as plain numbers (read-only views).
struct StatusView {
    step: u32,
    overflow: u32,
    contacts: u32,
    max_contacts: u32,
    rebuild_at: u32,
    rebuilds: u32,
    _pad0: u32,
    _pad1: u32,
}

// A contact list overflowed at step `status.step`: the device is frozen (every kernel that writes state or the
// lists returns at once) until the host grows the lists and redoes the steps from there (Rust `GpuEngine::check`).
// The lists are rebuilt (the hash, the lists' count, scan and fill) at the step `status.rebuild_at` names and
// reused at the others (`contacts.wgsl`).

// Whether this step builds the lists, on a device that is not frozen (for stages holding a `StatusView`;
// `contacts.wgsl`, which holds the atomic `Status`, has its `builds_now`).
fn builds(s: StatusView) -> bool {
    return s.overflow == 0u && s.rebuild_at == s.step;
}

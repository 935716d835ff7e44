// The status counters, written atomically. Twin: Rust `gpu::layout::GpuStatus`.
struct Status {
    step: atomic<u32>,
    overflow: atomic<u32>,
    contacts: atomic<u32>,
    max_contacts: atomic<u32>,
    rebuild_at: atomic<u32>,
    rebuilds: atomic<u32>,
    // The most plane walls a sphere will be within reach of at the next step (step two's guard), and a sphere's
    // touching walls that found no slot in `forces` (zero unless that guard failed).
    wall_slots_needed: atomic<u32>,
    wall_slots_lost: atomic<u32>,
    // The entries the workgroups of this step's build have taken so far (`contacts_fill`); cleared by `step_end`.
    list_fill: atomic<u32>,
}

// The same counters as plain numbers (read-only views).
struct StatusView {
    step: u32,
    overflow: u32,
    contacts: u32,
    max_contacts: u32,
    rebuild_at: u32,
    rebuilds: u32,
    wall_slots_needed: u32,
    wall_slots_lost: u32,
    list_fill: u32,
}

// A contact list overflowed at step `status.step`, or a sphere is about to touch more plane walls than it has
// slots for (`step_end` sees `wall_slots_needed` above `params.wall_slots`): the device is frozen (every kernel
// that writes state or the lists returns at once) until the host grows the lists or the wall slots and redoes the
// steps from there (Rust `GpuEngine::check`).
// The lists are rebuilt (the hash, the lists' fill and commit) at the step `status.rebuild_at` names and
// reused at the others (`contacts.wgsl`).

// Whether this step builds the lists, on a device that is not frozen (for stages holding a `StatusView`;
// `contacts.wgsl`, which holds the atomic `Status`, has its `builds_now`).
fn builds(s: StatusView) -> bool {
    return s.overflow == 0u && s.rebuild_at == s.step;
}

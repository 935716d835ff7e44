//! Energy bookkeeping of the reference engine: the per-step increments behind the books (`engine::Energies`).

/// Per-step increments of the centred quantities (local and viscous damping, boundary work), so a report at the
/// step can take half of the current increment back (trapezoidal accounting at whole steps).
#[derive(Clone, Copy, Debug, Default)]
pub struct Increments {
    pub viscous: f64,
    pub local_damping: f64,
    pub boundary_work: f64,
}

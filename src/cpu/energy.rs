//! Energy bookkeeping of the reference engine: the balance of stored, dissipated and supplied energy.
use serde::{Deserialize, Serialize};

/// Energies at one step [J]. Kinetic energies are the mean of the two half-step values around the step;
/// dissipation and boundary work are cumulative since the start.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Energies {
    pub kinetic: f64,
    pub rotational: f64,
    /// Gravitational potential -sum m g.x (zero at the origin).
    pub potential: f64,
    /// Elastic energy stored in contact springs (normal and shear).
    pub strain: f64,
    /// Dissipated by contact dashpots.
    pub viscous: f64,
    /// Dissipated by local damping.
    pub local_damping: f64,
    /// Dissipated by Coulomb sliding.
    pub friction: f64,
    /// Work done on the spheres by moving walls and fixed spheres.
    pub boundary_work: f64,
}

impl Energies {
    pub fn dissipated(&self) -> f64 {
        self.viscous + self.local_damping + self.friction
    }

    /// kinetic + rotational + potential + strain + dissipated - boundary work: constant in an exact integration.
    pub fn total(&self) -> f64 {
        self.kinetic + self.rotational + self.potential + self.strain + self.dissipated()
            - self.boundary_work
    }

    /// The size of the energies in play, to judge the balance residual against.
    pub fn scale(&self, initial_potential: f64) -> f64 {
        self.kinetic
            + self.rotational
            + self.strain
            + self.dissipated()
            + self.boundary_work.abs()
            + (self.potential - initial_potential).abs()
    }
}

/// Per-step increments of the centred quantities (local and viscous damping, boundary work), so a report at the
/// step can take half of the current increment back (trapezoidal accounting at whole steps).
#[derive(Clone, Copy, Debug, Default)]
pub struct Increments {
    pub viscous: f64,
    pub local_damping: f64,
    pub boundary_work: f64,
}

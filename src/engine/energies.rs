//! The energy books and contact statistics every engine reports at a step (`Observation`); both engines fill
//! them, the run loop and `io::output` read them.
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

/// Contact statistics of one step.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ContactStats {
    /// Sphere–sphere plus sphere–wall contacts.
    pub contacts: usize,
    /// The sphere–sphere ones among them (so the mean coordination is (contacts + sphere_contacts) / N).
    pub sphere_contacts: usize,
    pub max_overlap: f64,
    pub max_normal_force: f64,
    /// Parallel bonds intact and broken so far, and the elastic energy in the intact ones [J].
    pub bonds: usize,
    pub broken_bonds: usize,
    pub bond_energy: f64,
}

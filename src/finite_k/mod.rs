//! Transport at finite k measured from the simulation's own particles (issue 26 item 1;
//! docs/finite-k.md): the conserved densities at the box's lowest wave vectors ([`fields`]),
//! their time correlations over many origins ([`correlator`]), the estimators of the shear, heat
//! and sound rates ([`estimators`]), C⊥ over origins split by the shear modes' energy ([`split`]), the shear decay split into its streaming and collisional parts ([`flux`]) and the streaming part into the resolved modes' convective stress and the thermal rest ([`convective`]), and ν(k), the heat diffusivity and the sound modes with
//! jackknife errors over replicas ([`analysis`]). The run protocol's observer that feeds it is
//! `protocol::currents`; `granhcs-gpu transport` is the command.

pub mod analysis;
pub mod convective;
pub mod correlator;
pub mod estimators;
pub mod fields;
pub mod flux;
pub mod split;

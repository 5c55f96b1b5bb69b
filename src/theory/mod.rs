//! Kinetic theory (placeholder until the theory module lands).

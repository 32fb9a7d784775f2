//! The models of an elastocapillary cylinder, from the closed-form phase-separation theory
//! (the reference) up.

pub mod fem;
pub mod hysteresis;
pub mod model;
pub mod quadrature;
pub mod roots;
pub mod theory;
pub mod wall1d;

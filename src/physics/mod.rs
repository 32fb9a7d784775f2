//! The models of an elastocapillary cylinder, from the closed-form phase-separation theory
//! (the reference) up.

pub mod continuum_wall;
pub mod effective_energy;
pub mod fem;
pub mod hysteresis;
pub mod law_theory;
pub mod load_control;
pub mod material;
pub mod model;
pub mod quadrature;
pub mod roots;
pub mod solver_settings;
pub mod theory;
pub mod wall1d;

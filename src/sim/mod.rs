//! Execution of a plan: in a rapier multibody world ([`physics`]) or kinematically, and the
//! exact collision check of the executed motion ([`check`]).

pub mod check;
pub mod exact_distance;
pub mod execute;
pub mod physics;

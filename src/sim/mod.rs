//! Execution of a plan: in a rapier multibody world ([`physics`]) or kinematically, and the
//! exact collision check of the executed motion ([`check`]).

pub mod check;
pub mod execute;
pub mod mesh_query;
pub mod physics;

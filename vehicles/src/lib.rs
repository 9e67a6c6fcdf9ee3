//! tvapf vehicles: vehicle descriptions from URDF, the prediction models of
//! the planners (Eqs. (11)–(12) and (18)–(19)), and the Rapier physics plant.
//!
//! Empty until its issue lands; the crate exists so that the workspace
//! layout shows the data flow roads → vehicles → planner → sim.

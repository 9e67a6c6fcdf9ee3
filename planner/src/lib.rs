//! tvapf planner: static APFs and the TVAPF (Eqs. (1)–(10)), the Local
//! Trajectory Planner (Eqs. (13)–(17)), resampling, and the NMPC motion
//! controller (Eqs. (20)–(22)). Knows nothing of Rapier.
//!
//! Empty until its issues land; the crate exists so that the workspace
//! layout shows the data flow roads → vehicles → planner → sim.

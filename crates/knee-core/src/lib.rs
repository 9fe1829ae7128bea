//! # knee-core: the passive knee of the CYBERLEGs Alpha prosthesis
//!
//! Conventions are those of `ankle-core` (SI units; knee flexion positive, knee torque
//! extension-promoting positive; ankle dorsiflexion positive).

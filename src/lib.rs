//! SANS

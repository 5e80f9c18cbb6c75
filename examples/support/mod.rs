//! What the windowed examples share: the source and screenshot options of the command line, a
//! humanoid built from Bevy primitives that follows the fused pose, and the overlays.
//!
//! Each example declares `mod support;`; nothing here is part of the library's API, but every
//! piece is small enough to copy into a game.

pub mod command_line;
pub mod humanoid;
pub mod screenshot;

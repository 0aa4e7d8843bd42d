//! The 2-D drawing kit that every picture of the project uses: house plans
//! ([`crate::house::topdown`]), scene-graph pictures ([`crate::ssg::render`]) and the
//! observations of `spatialnav-env` (its spatial map and compass image).
//!
//! - [`glyphs`]: a small embedded bitmap font, so pictures carry labels without a font file.

pub mod glyphs;

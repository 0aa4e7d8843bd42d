//! The 2-D drawing kit that every picture of the project uses: house plans
//! ([`crate::house::topdown`]), scene-graph pictures ([`crate::ssg::render`]) and the
//! observations of `spatialnav-env` (its spatial map and compass image).
//!
//! The kit knows how to draw, not what: nothing here reads a [`Scene`](crate::Scene) or an
//! [`Ssg`](crate::ssg::Ssg). A picture module collects what it shows, fits a frame around it
//! and draws with these parts, so that every plan has the same look (north up, the same
//! room colours, font, title, scale bar and north arrow) and a change of look is made once.
//!
//! - [`glyphs`]: a small embedded bitmap font, so pictures carry labels without a font file;
//! - [`palette`]: the room colours and the inks plans share;
//! - `canvas`: a plan's extent (`Bounds`), its world-to-pixel frame (`Frame`, and
//!   [`PlanFrame`], the public view of it that a finished picture returns), the shapes drawn in
//!   it (`Canvas`) and PNG encoding (`encode`);
//! - [`labels`]: labels placed so that they cover neither one another nor what a picture
//!   marks (the one placer every picture uses);
//! - [`marks`]: a picture's annotations, the title, the legend, the scale bar and the north
//!   arrow.
//!
//! `glyphs`, `palette`, `labels` and `marks` are public, as other crates draw with them (the
//! spatial map places its labels and draws its legend with them); the rest is the crate's
//! own.

pub(crate) mod canvas;
pub use canvas::{blank_plan, PlanFrame};
pub mod glyphs;
pub mod labels;
pub mod marks;
pub mod palette;

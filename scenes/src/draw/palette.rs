//! The colours of plans: one pastel fill per room type, one saturated marker colour per room
//! id, and the inks that house plans and scene-graph pictures share (walls, door frames,
//! text and the halo behind it).
//!
//! Colours are straight-alpha RGB(A) bytes, as [`tiny_skia::Paint::set_color_rgba8`] and the
//! [`glyphs`](super::glyphs) take them. A colour that only one kind of picture uses (the stair
//! treads of a house plan, the match colours of a scene-graph comparison) stays with that
//! picture.

use crate::category::RoomType;

/// The colour of a picture where nothing is drawn.
pub const BACKGROUND: [u8; 3] = [255, 255, 255];

/// The pastel fill of a room type on a plan.
pub fn room_colour(t: RoomType) -> [u8; 3] {
    use RoomType::*;
    match t {
        Bathroom => [196, 224, 246],
        Toilet => [206, 234, 250],
        Spa => [190, 232, 240],
        Bedroom => [222, 212, 242],
        Closet => [232, 226, 212],
        DiningRoom => [252, 222, 190],
        DiningBooth => [250, 228, 200],
        Kitchen => [255, 242, 170],
        LivingRoom => [206, 236, 196],
        FamilyRoom => [224, 240, 186],
        TvRoom => [246, 216, 236],
        Lounge => [236, 222, 246],
        RecRoom => [250, 214, 200],
        Gym => [248, 204, 204],
        Entryway => [236, 234, 206],
        Hallway => [236, 236, 236],
        Stairs => [222, 222, 232],
        Garage => [216, 216, 216],
        LaundryRoom => [198, 236, 232],
        UtilityRoom => [222, 218, 204],
        Library => [228, 208, 186],
        Office => [210, 230, 218],
        MeetingRoom => [214, 222, 236],
        Classroom => [226, 232, 210],
        Bar => [242, 206, 222],
        Porch => [226, 240, 216],
        Outdoor => [206, 240, 196],
        Balcony => [218, 240, 236],
        OtherRoom | Junk | Unlabeled => [242, 242, 242],
    }
}

/// A distinct, saturated colour per room id, for the viewpoint dots of that room (and the
/// swatch beside the room's id), so a viewpoint assigned to the wrong room stands out.
pub fn room_marker_colour(room: usize) -> [u8; 3] {
    const PALETTE: [[u8; 3]; 12] = [
        [31, 119, 180],
        [214, 39, 40],
        [44, 160, 44],
        [148, 103, 189],
        [255, 127, 14],
        [23, 190, 207],
        [140, 86, 75],
        [227, 119, 194],
        [127, 127, 127],
        [188, 189, 34],
        [57, 59, 121],
        [99, 121, 57],
    ];
    PALETTE[room % PALETTE.len()]
}

/// Walls (and, on scene-graph pictures, room outlines).
pub(crate) const WALL: [u8; 4] = [58, 58, 62, 255];
/// Door frames (and the door bars of scene-graph pictures).
pub(crate) const DOOR_FRAME: [u8; 4] = [150, 110, 70, 255];
/// Text and arrows.
pub(crate) const INK: [u8; 4] = [25, 25, 30, 255];
/// The halo behind labels on busy parts of a picture.
pub(crate) const HALO: [u8; 4] = [255, 255, 255, 235];

//! Top-down pictures of a house floor: rooms coloured and labelled, objects, the navigation graph.

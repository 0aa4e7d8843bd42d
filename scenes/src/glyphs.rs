//! A small embedded bitmap font, so pictures can carry labels without a font file.

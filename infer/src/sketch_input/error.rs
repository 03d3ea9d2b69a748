//! What can be wrong with an input file, [`SketchError`], and the mapping
//! of the image crate's decoding errors onto it.

/// What is wrong with an input drawing or mask.
#[derive(Debug, Clone, PartialEq)]
pub enum SketchErrorKind {
    Io(String),
    /// Not a PNG or JPEG, or damaged.
    NotAnImage(String),
    /// The file ends before the image data does.
    Truncated(String),
    TooLarge {
        width: u32,
        height: u32,
        max_side: u32,
        max_pixels: u64,
    },
    /// All pixels (nearly) the same grey.
    Uniform {
        contrast: u8,
    },
    /// No stroke pixels after binarisation.
    Empty,
    /// The flood from the border reaches everything but the strokes.
    EnclosesNothing {
        enclosed_px: f64,
    },
    /// A mask whose size differs from the sketch's.
    MaskSize {
        mask: (u32, u32),
        sketch: (u32, u32),
    },
}

/// An error about one input file.
#[derive(Debug, Clone, PartialEq)]
pub struct SketchError {
    pub file: String,
    pub kind: SketchErrorKind,
}

impl std::fmt::Display for SketchError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        use SketchErrorKind::*;
        write!(f, "{}: ", self.file)?;
        match &self.kind {
            Io(m) => write!(f, "cannot read: {m}"),
            NotAnImage(m) => write!(f, "not a PNG or JPEG image: {m}"),
            Truncated(m) => write!(f, "truncated image: {m}"),
            TooLarge { width, height, max_side, max_pixels } => write!(
                f,
                "image of {width}x{height} pixels is above the size limit ({max_side} pixels a side, {} Mpx)",
                max_pixels >> 20
            ),
            Uniform { contrast } => {
                write!(f, "empty or uniform image (grey levels differ by {contrast} at most; no strokes to find)")
            }
            Empty => write!(f, "no strokes found"),
            EnclosesNothing { enclosed_px } => write!(
                f,
                "the strokes enclose nothing: a flood from the border reaches all but {enclosed_px:.1} pixels \
                 (close the outline, or give --mask)"
            ),
            MaskSize { mask, sketch } => {
                write!(f, "mask is {}x{} pixels, the sketch {}x{}", mask.0, mask.1, sketch.0, sketch.1)
            }
        }
    }
}

impl std::error::Error for SketchError {}

pub(super) fn classify(e: image::ImageError, name: &str) -> SketchError {
    let msg = e.to_string();
    let lower = msg.to_ascii_lowercase();
    let truncated = matches!(&e, image::ImageError::IoError(io) if io.kind() == std::io::ErrorKind::UnexpectedEof)
        || lower.contains("eof")
        || lower.contains("end of")
        || lower.contains("truncat")
        || lower.contains("not enough")
        || lower.contains("no more data");
    let kind = if truncated { SketchErrorKind::Truncated(msg) } else { SketchErrorKind::NotAnImage(msg) };
    SketchError { file: name.to_string(), kind }
}

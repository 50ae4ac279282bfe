//! SVG figures rendered to PNG (resvg) and PDF (svg2pdf), with one embedded font.
//!
//! The figures' text is set in DejaVu Sans, compiled into the binary from the `dejavu` crate
//! (the DejaVu fonts' licence is Bitstream Vera's, a permissive one; the crate ships it), and
//! the font database holds that font only: a machine without fonts renders the same pixels as
//! one with many. DejaVu Sans has the Greek letters, super- and subscripts and the maths signs
//! that the axis labels use.

use resvg::tiny_skia;
use resvg::usvg::{self, fontdb};
use std::path::Path;
use std::sync::{Arc, OnceLock};

/// The family name that DejaVu Sans declares; every generic family maps to it.
const FAMILY: &str = "DejaVu Sans";

/// PNG pixels per SVG pixel: a 1200 px wide figure becomes 2400 px, 8 inches at 300 dpi.
pub const PNG_SCALE: u32 = 2;

fn fonts() -> Arc<fontdb::Database> {
    static DB: OnceLock<Arc<fontdb::Database>> = OnceLock::new();
    DB.get_or_init(|| {
        let mut db = fontdb::Database::new();
        db.load_font_data(dejavu::sans::regular().to_vec());
        db.load_font_data(dejavu::sans::bold().to_vec());
        db.load_font_data(dejavu::sans::oblique().to_vec());
        db.set_sans_serif_family(FAMILY);
        db.set_serif_family(FAMILY);
        db.set_monospace_family(FAMILY);
        db.set_cursive_family(FAMILY);
        db.set_fantasy_family(FAMILY);
        Arc::new(db)
    })
    .clone()
}

fn tree(svg: &str) -> Result<usvg::Tree, String> {
    let options = usvg::Options {
        font_family: FAMILY.to_string(),
        fontdb: fonts(),
        ..usvg::Options::default()
    };
    usvg::Tree::from_str(svg, &options).map_err(|e| format!("the figure is not valid SVG: {e}"))
}

/// The PNG of an SVG document, `scale` pixels per SVG pixel (rounded to whole pixels), on
/// white.
///
/// # Errors
/// The document does not parse or has no area.
pub fn png(svg: &str, scale: f32) -> Result<Vec<u8>, String> {
    let tree = tree(svg)?;
    let size = tree.size().to_int_size();
    let px = |n: u32| (n as f32 * scale).round() as u32;
    let (w, h) = (px(size.width()), px(size.height()));
    let mut pixmap =
        tiny_skia::Pixmap::new(w, h).ok_or_else(|| format!("a figure of {w} × {h} pixels"))?;
    pixmap.fill(tiny_skia::Color::WHITE);
    let s = scale;
    resvg::render(
        &tree,
        tiny_skia::Transform::from_scale(s, s),
        &mut pixmap.as_mut(),
    );
    pixmap
        .encode_png()
        .map_err(|e| format!("cannot encode the PNG: {e}"))
}

#[cfg(feature = "pdf")]
/// The PDF of an SVG document: one page of the figure's size at 96 SVG pixels per inch
/// (1 px = 0.75 pt), vector graphics, the font subset embedded.
///
/// # Errors
/// The document does not parse, or the conversion fails.
pub fn pdf(svg: &str) -> Result<Vec<u8>, String> {
    let tree = tree(svg)?;
    svg2pdf::to_pdf(
        &tree,
        svg2pdf::ConversionOptions::default(),
        // 96 SVG px per inch, as browsers and the PNG's dpi assume (svg2pdf's default is 72:
        // a 324 px column figure would be a 4.5 in page).
        svg2pdf::PageOptions { dpi: 96.0 },
    )
    .map_err(|e| format!("cannot convert the figure to PDF: {e}"))
}

/// Writes `svg` to `path` (which ends in `.svg`) and its PNG (`png_scale` pixels per SVG
/// pixel) and PDF beside it, same stem (the PDF with the default feature `pdf`).
///
/// # Errors
/// A file cannot be written or the figure cannot be rendered.
pub fn write_all(path: &Path, svg: &str, png_scale: f32) -> Result<(), String> {
    let write = |p: &Path, bytes: &[u8]| {
        std::fs::write(p, bytes).map_err(|e| format!("{}: {e}", p.display()))
    };
    write(path, svg.as_bytes())?;
    let name = |ext: &str| path.with_extension(ext);
    let in_file = |e: String| format!("{}: {e}", path.display());
    write(&name("png"), &png(svg, png_scale).map_err(in_file)?)?;
    #[cfg(feature = "pdf")]
    write(&name("pdf"), &pdf(svg).map_err(in_file)?)?;
    Ok(())
}
